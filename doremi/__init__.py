"""DoReMi: the command line, the launcher, and the constraint/skill language every part shares."""

__version__ = "0.1.0"
