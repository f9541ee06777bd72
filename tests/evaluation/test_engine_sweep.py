"""The sweep on the orchestrator's real episode engine (fast clock), in-process stack.

Over the orchestrator's fake tabletop services now; the smallest setting of each tabletop suite.
"""

from evaluation.report import load_results, records_of
from evaluation.runner import run_jobs
from evaluation.suites import get_suite, jobs
from evaluation.sweep import SweepOptions, run_suites

FAKES = "tests.evaluation.toy_runner:engine_on_fakes"


def test_table1_smallest_setting_on_the_engine(tmp_path) -> None:
    options = SweepOptions(seeds=1, episodes=1, runner=FAKES, max_levels=1, quiet=True)
    run_suites("table1", tmp_path, options)
    records = records_of(load_results(tmp_path))
    assert {r.policy for r in records} == {"saycan", "repeat", "inner_monologue", "doremi", "im_oracle"}
    assert all(r.error is None for r in records), [r.error for r in records if r.error]
    undisturbed = [r for r in records if r.level in ("p=0", "n=0") and "drop" not in r.setting]
    assert undisturbed and all(r.success for r in undisturbed)
    # docs/design.md "One episode": no disturbance and a perfect detector: no violation, no re-plan
    for r in undisturbed:
        if r.policy == "doremi":
            assert r.result["violations"] == []


def test_same_seed_same_episode_on_the_engine() -> None:
    suite = get_suite("table1")
    job_list = [j for j in jobs(suite, seeds=1, episodes=2) if j.level == "p=0.3" and j.variant == "DoReMi"]
    first = run_jobs(job_list, factory=FAKES)
    again = run_jobs(job_list, factory=FAKES)
    assert all(r.error is None for r in first), [r.error for r in first if r.error]
    sim_side = ("success", "exec_time_s", "n_plans", "steps", "misalignment_events", "detector_confusion")
    assert [[r.result[k] for k in sim_side] for r in first] == [[r.result[k] for k in sim_side] for r in again]


def test_table8_and_table9_smallest_settings(tmp_path) -> None:
    for name in ("table8", "table9"):
        run_suites(name, tmp_path / name, SweepOptions(seeds=1, episodes=1, runner=FAKES, max_levels=1, quiet=True))
        records = records_of(load_results(tmp_path / name))
        assert records and all(r.error is None for r in records)
