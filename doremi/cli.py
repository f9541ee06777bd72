"""The ``doremi`` command: each part of the project registers its own subcommands."""

import argparse
import copy
import importlib
import importlib.util
import logging
import sys

from doremi import version

# Each module has ``register(subparsers)``; they import heavy libraries (torch, mujoco) only
# inside their handlers, so ``doremi --help`` stays fast.
COMMAND_MODULES = (
    "doremi.launcher",
    "services.sim.cli",
    "services.planner.cli",
    "collection.cli",  # doremi dataset: needs the sim and the detector's format, so outside services/
    "services.detector.cli",
    "orchestrator.cli",
    "evaluation.cli",
)


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless it has none (None, a flag) or names it itself;
    an option without help text gets a line with its default."""

    def _format_action(self, action: argparse.Action) -> str:
        if not action.help and _has_default(action):
            action = copy.copy(action)
            action.help = "(default: %(default)s)"
        return super()._format_action(action)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not _has_default(action) or "default" in text:
            return text
        return f"{text} (default: %(default)s)".strip()


def _has_default(action: argparse.Action) -> bool:
    return bool(action.option_strings) and not any(
        action.default is nothing for nothing in (None, False, argparse.SUPPRESS)
    )


class Parser(argparse.ArgumentParser):
    """The ``doremi`` parser; its subcommands' parsers are of this class too, so all show defaults."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="doremi",
        description="DoReMi: an LLM plans skills and constraints, a VLM checks the constraints every 0.2 s, "
        "a violation aborts the skill and triggers a re-plan.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        if not _exists(module_name):
            continue
        importlib.import_module(module_name).register(subparsers)
    return parser


def _exists(module_name: str) -> bool:
    try:
        return importlib.util.find_spec(module_name) is not None
    except ModuleNotFoundError:  # its parent package is not installed
        return False


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
