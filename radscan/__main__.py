"""``python -m radscan``: the radscan command line."""

import sys

from radscan.cli import main

if __name__ == "__main__":
    sys.exit(main())
