"""The version of the radscan application (its own module: every layer of radscan may read it)."""

__version__ = "0.1.0"
