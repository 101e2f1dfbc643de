"""The package version, in one place: pyproject reads it, ``etpc --version`` prints it."""

__version__ = "0.2.0.dev0"
