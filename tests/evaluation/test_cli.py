"""``doremi theory`` and ``doremi eval`` through the argparse entry points the lead wires in."""

import argparse
import json

import pytest

from evaluation.cli import register
from evaluation.measured import compare_measured
from evaluation.report import load_results
from evaluation.sweep import SweepOptions, run_suites


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doremi")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_theory_json_has_the_documented_keys(capsys) -> None:
    code = run_cli(
        [
            "theory",
            "--mu",
            "2.5",
            "--sigma",
            "0.5",
            "--lam",
            "0.2",
            "--pd",
            "0.95",
            "--dt",
            "0.2",
            "--monte-carlo",
            "200000",
            "--seed",
            "3",
            "--json",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["closed_form"]["time_saving_s"] == pytest.approx(0.95 * 0.2 * 6.5 / 2 - 0.95 * 0.2 * 2.5 * 0.2)
    assert abs(out["monte_carlo"]["time_saving_s"] / out["closed_form"]["time_saving_s"] - 1) < 0.05
    assert {"success_gain", "time_saving_s"} <= out["monte_carlo"].keys()
    assert out["monte_carlo"]["n"] == 200000


def test_theory_text_output(capsys) -> None:
    assert (
        run_cli(
            [
                "theory",
                "--mu",
                "2",
                "--sigma",
                "0",
                "--lam",
                "0.1",
                "--pd",
                "1",
                "--dt",
                "0.2",
                "--monte-carlo",
                "10000",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "eq. (2)" in text and "second-order" in text


def test_theory_rejects_bad_and_missing_values(capsys) -> None:
    assert run_cli(["theory", "--mu", "2", "--sigma", "0", "--lam", "0.1", "--pd", "1.5", "--dt", "0.2"]) == 2
    assert "p_d must be in [0, 1]" in capsys.readouterr().err
    assert run_cli(["theory", "--mu", "2"]) == 2
    assert "--sigma" in capsys.readouterr().err


def test_eval_cli_with_toy_runner(tmp_path, capsys) -> None:
    code = run_cli(
        [
            "eval",
            "--suite",
            "table8",
            "--seeds",
            "1",
            "--episodes",
            "1",
            "--out",
            str(tmp_path),
            "--max-levels",
            "1",
            "--runner",
            "tests.evaluation.toy_runner:ToyRunner",
        ]
    )
    assert code == 0
    assert "Table 8" in capsys.readouterr().out
    assert load_results(tmp_path)["suite"] == "table8"


def test_eval_cli_rejects_unknown_suite() -> None:
    with pytest.raises(SystemExit):
        run_cli(["eval", "--suite", "table3", "--out", "x"])


def test_measured_mode_predicts_and_measures_saving(tmp_path, capsys) -> None:
    run_suites(
        "table1",
        tmp_path,
        SweepOptions(seeds=2, episodes=3, runner="tests.evaluation.toy_runner:ToyRunner", quiet=True),
    )
    rows = compare_measured(load_results(tmp_path))
    by_level = {(r["setting"], r["level"]): r for r in rows}
    row = by_level[("Pick and place with random drop p", "p=0.2")]
    # toy engine: IM steps last half the episode time, DoReMi saves 10·p s whenever both succeed
    assert row["params"]["lam"] == 0.2
    assert row["params"]["p_d"] == 1.0
    assert row["steps_per_episode"] == 2
    assert row["measured_saving_s"] == pytest.approx(2.0)
    assert row["predicted_saving_s"] > 0
    assert all(r["level"] != "p=0" for r in rows)  # no drop rate, nothing to predict
    assert run_cli(["theory", "--measured", str(tmp_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(rows))


def test_report_only_rewrites_the_table(tmp_path, capsys) -> None:
    run_suites(
        "table8",
        tmp_path,
        SweepOptions(seeds=1, episodes=1, runner="tests.evaluation.toy_runner:ToyRunner", max_levels=1, quiet=True),
    )
    (tmp_path / "table.md").write_text("stale")
    assert run_cli(["eval", "--suite", "table8", "--out", str(tmp_path), "--report-only"]) == 0
    assert "Table 8" in (tmp_path / "table.md").read_text()
    assert run_cli(["eval", "--suite", "table1", "--out", str(tmp_path), "--report-only"]) == 2
    assert "holds suite 'table8'" in capsys.readouterr().err


def test_columns_run_only_the_named_variants_with_the_full_runs_episodes(tmp_path, capsys) -> None:
    toy = "tests.evaluation.toy_runner:ToyRunner"
    common = ["eval", "--suite", "table1", "--seeds", "1", "--episodes", "2", "--max-levels", "2", "--runner", toy]
    assert run_cli([*common, "--out", str(tmp_path / "full")]) == 0
    assert run_cli([*common, "--out", str(tmp_path / "two"), "--columns", "DoReMi, IM"]) == 0
    full, two = load_results(tmp_path / "full"), load_results(tmp_path / "two")
    assert {e["variant"] for e in two["episodes"]} == {"DoReMi", "IM"}
    assert two["columns"] == ["DoReMi", "IM"] and full["columns"] == "all"
    key = lambda e: (e["setting"], e["level"], e["variant"], e["seed_index"], e["episode_index"])  # noqa: E731
    kept = {key(e): e for e in full["episodes"] if e["variant"] in {"DoReMi", "IM"}}
    assert {key(e): e["task"] for e in two["episodes"]} == {k: e["task"] for k, e in kept.items()}
    assert {key(e): e["result"] for e in two["episodes"]} == {k: e["result"] for k, e in kept.items()}
    capsys.readouterr()
    assert run_cli([*common, "--out", str(tmp_path / "bad"), "--columns", "DoReMi,Oracle"]) == 2
    err = capsys.readouterr().err
    assert "'Oracle' not a column of table1" in err and "SayCan, CLIPort, IM, DoReMi, IM-Oracle" in err
    assert run_cli(["eval", "--suite", "constraints", "--out", str(tmp_path / "c"), "--columns", "DoReMi"]) == 2
    assert "one column" in capsys.readouterr().err
