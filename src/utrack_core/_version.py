"""The package version: the one place it is written (pyproject reads it through hatch)."""

#: The version of the utrack-core distribution (both packages).
__version__ = "0.1.0"
