"""The constraints suite (D.1): planner constraints against reference constraints on the same frames."""

from evaluation.consistency import ConsistencyProbe, predicate_key, summarize_consistency
from evaluation.report import load_results
from evaluation.sweep import SweepOptions, run_suites


def test_predicate_key_ignores_phrasing() -> None:
    assert predicate_key("The robot is holding red block") == predicate_key("robot holding the red block")
    assert predicate_key("The red block is on the blue block") != predicate_key("The blue block is on the red block")
    assert predicate_key("gibberish words").startswith("unparsed:")


def test_probe_monitors_the_previous_plan_and_prunes_like_the_monitor() -> None:
    probe = ConsistencyProbe()
    probe.record_plan(["The robot is holding red block"], ["robot is holding red block"])
    assert probe.monitored_tested == []  # step 1 runs unmonitored
    probe.record_plan(
        ["The red block is on the blue block", "The robot is holding green block"], ["red block on blue block"]
    )
    assert probe.monitored_tested == ["The robot is holding red block"]
    assert probe.plans == 2 and probe.plans_matching == 1
    assert probe.reference_constraints == 2 and probe.reference_covered == 2
    probe.record_plan([], [])
    asked = ["The red block is on the blue block"]
    assert probe.is_monitor_request(asked)
    assert probe.reference_for(asked) == ["red block on blue block"]
    # the monitor left out on(red block, blue block): so does the reference
    assert probe.reference_for(["The robot is holding green block"]) == []
    assert not probe.is_monitor_request(["The robot is holding yellow block"])  # a success check


def run(tmp_path, runner: str) -> list[dict]:
    options = SweepOptions(seeds=1, episodes=2, runner=runner, max_levels=2, quiet=True)
    run_suites("constraints", tmp_path, options)
    document = load_results(tmp_path)
    assert all(e["error"] is None for e in document["episodes"]), [e["error"] for e in document["episodes"]]
    return document["rows"]


def test_same_planner_is_fully_consistent(tmp_path) -> None:
    rows = run(tmp_path, "tests.evaluation.toy_runner:consistency_on_fakes")
    assert sum(r["plans"] for r in rows) > 0 and sum(r["frames"] for r in rows) > 0
    assert all(r["constraint_match_rate"] == 1.0 and r["verdict_consistency"] == 1.0 for r in rows)
    assert "Verdict consistency" in (tmp_path / "table.md").read_text()


def test_forgetful_planner_is_caught(tmp_path) -> None:
    rows = run(tmp_path, "tests.evaluation.toy_runner:forgetful_consistency_on_fakes")
    stack = next(r for r in rows if r["setting"].startswith("Stack"))
    assert stack["constraint_match_rate"] < 1.0
    assert stack["reference_coverage"] < 1.0


def test_summary_counts_crashed_episodes() -> None:
    from evaluation.aggregate import EpisodeRecord

    crashed = EpisodeRecord("constraints", "A", "-", "DoReMi", "doremi", 0, 0, 0, {}, None, "boom", None)
    fine = EpisodeRecord(
        "constraints",
        "A",
        "-",
        "DoReMi",
        "doremi",
        0,
        1,
        1,
        {},
        {},
        None,
        {
            "plans": 2,
            "plans_matching": 1,
            "reference_constraints": 2,
            "reference_covered": 1,
            "frames": 4,
            "frames_consistent": 3,
        },
    )
    (row,) = summarize_consistency([crashed, fine])
    assert row["errors"] == 1 and row["episodes"] == 2
    assert row["constraint_match_rate"] == 0.5 and row["verdict_consistency"] == 0.75
