"""The ``doremi`` command's surface: one vocabulary of flags, defaults in every --help, --version, status."""

import argparse
import importlib.metadata
import json
import subprocess
import sys

import pytest

from doremi.cli import build_parser, main
from orchestrator.cli import build_task

# One name per concept across the commands that run episodes (README "Running episodes").
EPISODE_FLAGS = {
    "--task",
    "--instruction",
    "--policy",
    "--seed",
    "--drop-p",
    "--place-noise-cm",
    "--pick-failure-p",
    "--obstacle-density",
    "--detector-mode",
    "--period",
    "--ensemble",
    "--time-limit",
    "--planner-backend",
    "--detector-backend",
}
RETIRED = {"--noise-cm", "--detector", "--time-limit-s"}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Every (nested) subcommand's parser by its full name, e.g. 'sim demo'."""
    out = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out[name] = sub
                out.update({f"{name} {k}": v for k, v in _subparsers(sub).items()})
    return out


def _flags(parser: argparse.ArgumentParser) -> set[str]:
    return {flag for action in parser._actions for flag in action.option_strings}


COMMANDS = _subparsers(build_parser())


def test_run_and_video_share_the_episode_vocabulary() -> None:
    for name in ("run", "video"):
        assert EPISODE_FLAGS <= _flags(COMMANDS[name]), name
    assert {"--drop-p", "--place-noise-cm", "--pick-failure-p", "--obstacle-density", "--time-limit"} <= _flags(
        COMMANDS["sim demo"]
    )
    assert {"--detector-mode", "--planner-backend", "--detector-backend", "--seeds"} <= _flags(COMMANDS["eval"])
    for name, parser in COMMANDS.items():
        assert not RETIRED & _flags(parser), f"doremi {name} still has {RETIRED & _flags(parser)}"


@pytest.mark.parametrize("command", ["run", "video"])
def test_episode_flags_build_the_same_task(command: str) -> None:
    argv = [
        command,
        "--task",
        "stack_in_order",
        "--detector-mode",
        "oracle",
        "--place-noise-cm",
        "2",
        "--drop-p",
        "0.1",
    ]
    argv += ["--seed", "3", "--time-limit", "12"] + (["--out", "ep.mp4"] if command == "video" else [])
    task = build_task(build_parser().parse_args(argv), clock="fast")
    assert task.detector == "oracle" and task.seed == 3 and task.time_limit_s == 12
    assert task.disturbances.place_noise_cm == 2 and task.disturbances.drop_p == 0.1
    args = build_parser().parse_args(["eval", "--suite", "table1", "--out", "x", "--detector-mode", "oracle"])
    assert args.detector_mode == "oracle"


def test_every_help_shows_every_default() -> None:
    for name, parser in COMMANDS.items():
        text = " ".join(parser.format_help().split())
        for action in parser._actions:
            default = action.default
            if not action.option_strings or default is None or default is False or default is argparse.SUPPRESS:
                continue
            assert "default" in (action.help or "") or f"(default: {default})" in text, (
                f"doremi {name} --help: {action.option_strings[0]} hides its default {default!r}"
            )


def test_theory_help_shows_its_defaults() -> None:
    text = " ".join(COMMANDS["theory"].format_help().split())
    assert "--monte-carlo N simulated skills (default: 1000000)" in text
    assert "Monte-Carlo simulation (default: 0)" in text


def test_eval_help_says_how_many_episodes_a_choice_runs() -> None:
    text = " ".join(COMMANDS["eval"].format_help().split())
    assert "levels × policies × S seeds × E episodes" in text
    assert "table1 11 × 5 = 55" in text
    assert "--suite table1 --seeds 1 --episodes 2 runs 55 × 1 × 2 = 110 episodes" in text


def test_version_comes_from_the_package_metadata(capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"doremi {importlib.metadata.version('doremi-service')}"


def test_status_without_a_detached_stack(tmp_path, capsys) -> None:
    assert main(["status", "--state-dir", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "no detached services" in out and "doremi up --detach" in out


def test_status_reports_a_recorded_service_that_exited(tmp_path, capsys) -> None:
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    record = {"name": "planner", "url": "http://127.0.0.1:9", "pid": gone.pid, "log": str(tmp_path / "planner.log")}
    (tmp_path / "services.json").write_text(json.dumps({"services": [record]}))
    assert main(["status", "--state-dir", str(tmp_path), "--json"]) == 1
    (row,) = json.loads(capsys.readouterr().out)["services"]
    assert row["name"] == "planner" and row["pid"] == gone.pid and row["state"] == "exited"
