"""The package version (one place; the package and the result files read it)."""

__version__ = "0.2.0"
