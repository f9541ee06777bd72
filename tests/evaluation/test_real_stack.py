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
    # docs/design.md "One episode": no disturbance, perfect detector: success, no violation, no re-plan
    for r in undisturbed:
        assert r.success, r.result["ended_reason"]
        assert r.result["violations"] == []


def test_constraints_suite_symbolic_against_itself(tmp_path) -> None:
    run_suites("constraints", tmp_path, SweepOptions(**{**REAL, "max_levels": 2}))
    rows = load_results(tmp_path)["rows"]
    assert all(r["errors"] == 0 for r in rows)
    assert all(r["constraint_match_rate"] == 1.0 for r in rows if r["plans"])
    assert all(r["verdict_consistency"] == 1.0 for r in rows if r["frames"])


def test_video_of_a_monitored_episode(tmp_path) -> None:
    import numpy as np
    from PIL import Image

    from evaluation.record import record_episode
    from orchestrator.films.render import GREEN
    from schemas.orchestrator import TaskCreate

    task = TaskCreate(task="pick_place", seed=0, policy="doremi", detector="oracle", clock="fast")
    result, path = record_episode(task, tmp_path / "episode.gif", planner_backend="symbolic")
    assert result.success
    gif = Image.open(path)
    # real speed: one frame per 0.2 s of sim time, each shown 0.2 s (the recorder films unmonitored steps too)
    assert abs(gif.n_frames - result.exec_time_s * 5) <= 1 and gif.info["duration"] == 200
    tops = []
    for i in range(gif.n_frames):
        gif.seek(i)
        rgb = np.asarray(gif.convert("RGB"))
        tops.append(tuple(int(v) for v in rgb[2, rgb.shape[1] // 2]))
    assert sum(np.allclose(top, GREEN, atol=10) for top in tops) >= 3  # the monitored place step


def test_video_command_rejects_a_bad_suffix(tmp_path, capsys) -> None:
    import argparse

    from evaluation.cli import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["video", "--task", "pick_place", "--out", str(tmp_path / "x.avi")])
    assert args.func(args) == 2
    assert ".mp4 or .gif" in capsys.readouterr().err
