"""The smallest settings of the suites on the project's own services in-process: the MuJoCo sim,
the symbolic planner, and ground-truth detector answers (no VLM weights ship with the tests)."""

import pytest

from evaluation.report import load_results, records_of
from evaluation.sweep import SweepOptions, run_suites

pytest.importorskip("mujoco")

REAL = dict(planner_backend="symbolic", detector_mode="oracle", seeds=1, episodes=1, max_levels=1, quiet=True)


@pytest.mark.parametrize("suite", ["table1", "table8", "table9"])
def test_tabletop_suites_smallest_setting(tmp_path, suite: str) -> None:
    run_suites(suite, tmp_path, SweepOptions(**REAL))
    records = records_of(load_results(tmp_path))
    assert records and all(r.error is None for r in records), [r.error for r in records if r.error]
    for r in records:
        assert r.result["exec_time_s"] > 0
        assert r.task["detector"] == "oracle"
    monitored = [r for r in records if r.policy == "doremi"]
    undisturbed = [r for r in monitored if not any(r.task["disturbances"].values())]
    for r in undisturbed:  # DESIGN: no disturbance, perfect detector: success, no violation, no re-plan
        assert r.success, r.result["ended_reason"]
        assert r.result["violations"] == []


def test_constraints_suite_symbolic_against_itself(tmp_path) -> None:
    run_suites("constraints", tmp_path, SweepOptions(**{**REAL, "max_levels": 2}))
    rows = load_results(tmp_path)["rows"]
    assert all(r["errors"] == 0 for r in rows)
    assert all(r["constraint_match_rate"] == 1.0 for r in rows if r["plans"])
    assert all(r["verdict_consistency"] == 1.0 for r in rows if r["frames"])
