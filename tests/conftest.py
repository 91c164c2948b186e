"""The Hypothesis profiles of the whole suite (the markers are declared in pyproject.toml).

Under CI (the environment variable ``CI`` set, as most CI services do) Hypothesis is
derandomized and keeps no example database, so a run is the same run on every machine and a red
test stays red until fixed; the failing example's reproduction blob is printed so it can be pinned
with ``@example``. Elsewhere it draws at random, to find new failures. Neither profile has a
deadline: the time one example takes depends on the machine's load, not on the code.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
