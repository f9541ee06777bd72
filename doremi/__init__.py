"""DoReMi: the `doremi` command line and the launcher of the four services."""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _installed_version

DISTRIBUTION = "doremi-service"  # the [project] name in pyproject.toml


def version() -> str:
    """The installed package's version (``pip install -e .`` records it from pyproject.toml)."""
    try:
        return _installed_version(DISTRIBUTION)
    except PackageNotFoundError:
        return "unknown (not installed; run scripts/setup.sh)"
