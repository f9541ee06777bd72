"""DoReMi: the `doremi` command line and the launcher of the four services."""

__version__ = "0.1.0"
