"""The probyolox version: the one place it is written (packages/probyolox reads it)."""

#: The version of the probyolox distribution.
__version__ = "0.1.0"
