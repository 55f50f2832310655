"""The version of mhw (one place: the package, its command line and its wheel read it)."""

__version__ = "0.1.0"
