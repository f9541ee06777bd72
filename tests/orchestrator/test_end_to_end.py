"""End to end on the real planner and sim services (in this process), and the `doremi run` CLI."""

import argparse
import json
from pathlib import Path

import pytest

from orchestrator.cli import register
from orchestrator.config import OrchestratorSettings
from orchestrator.stack import needed_services, open_stack
from schemas.orchestrator import TaskCreate
from tests.orchestrator.conftest import run_episode, stack_task

COMPACT_WEIGHTS = Path(__file__).resolve().parents[2] / "services" / "detector" / "weights" / "compact.safetensors"


@pytest.fixture
async def real_services():
    settings = OrchestratorSettings(db_path=":memory:")
    async with open_stack(settings, include=needed_services("oracle")) as services:
        yield settings, services


async def test_noise_free_stack_with_the_ground_truth_detector(real_services):
    settings, services = real_services
    for seed in (0, 3):
        _, result = await run_episode(stack_task(seed=seed, detector="oracle"), services, settings)
        assert result.success, result.ended_reason
        assert result.violations == [] and result.misalignment_events == 0
        assert result.n_plans == len(result.steps) == 4
        assert all(s.outcome == "succeeded" for s in result.steps)
        assert result.detector_confusion.fp == result.detector_confusion.fn == 0


@pytest.mark.slow
async def test_drops_at_half_per_second_are_detected_and_recovered(real_services):
    settings, services = real_services
    seeds = range(4)
    successes, drops, detected = 0, 0, 0
    for seed in seeds:
        _, result = await run_episode(
            stack_task(seed=seed, detector="oracle", disturbances={"drop_p": 0.5}), services, settings
        )
        successes += result.success
        drops += result.misalignment_events
        detected += len(result.detection_times_s)
        assert all(v.ground_truth_satisfied is False for v in result.violations)  # no false alarms
        assert all(0 < t <= 3 * 0.2 for t in result.detection_times_s)
    assert drops >= 2
    assert successes >= 3  # "recovers in most seeds"
    assert detected >= drops - 1  # a drop on the last tick of a skill may be left to the next step's check


def test_cli_run_prints_the_result_as_json(capsys):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(
        [
            "run",
            "--task",
            "stack_in_order",
            "--instruction",
            "Stack blocks in the order of blue, red, and green",
            "--policy",
            "doremi",
            "--seed",
            "3",
            "--drop-p",
            "0.1",
            "--place-noise-cm",
            "2",
            "--clock",
            "fast",
            "--detector-mode",
            "oracle",
            "--json",
        ]
    )
    code = args.func(args)
    result = json.loads(capsys.readouterr().out)
    assert code == (0 if result["success"] else 1)
    for key in (
        "success",
        "exec_time_s",
        "n_plans",
        "steps",
        "violations",
        "detection_times_s",
        "abort_latencies_s",
        "detector_confusion",
    ):
        assert key in result
    assert set(result["detector_confusion"]) == {"tp", "tn", "fp", "fn"}
    assert all({"skill", "constraints", "outcome"} <= set(step) for step in result["steps"])


def test_the_demo_episode_runs_on_the_default_planner_the_fine_tuned_smollm2(capsys, monkeypatch):
    """``make demo``'s episode on the embedded defaults: the hf planner with the committed adapter
    (not the symbolic rules this suite pins elsewhere), the compact detector, realtime clock."""
    from services.planner.config import PlannerSettings

    monkeypatch.delenv("PLANNER_BACKEND", raising=False)
    assert PlannerSettings().backend == "hf" and PlannerSettings().hf_adapter == "auto"
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    instruction = "Stack blocks in the order of blue, red, and green"
    args = parser.parse_args(
        ["run", "--task", "stack_in_order", "--instruction", instruction, "--policy", "doremi", "--seed", "18"]
        + ["--drop-p", "0.3", "--json"]
    )
    code = args.func(args)
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["success"], result["ended_reason"]
    assert result["violations"], "seed 18 drops the red block: the episode recovers from a violation"
    assert [s["skill"] for s in result["steps"]][-2:] == [
        "Pick the green block",
        "Place the green block on the red block",
    ]


def test_cli_refuses_a_bad_task():
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["run", "--task", "stack_in_order", "--ensemble", "0", "--detector-mode", "oracle"])
    with pytest.raises(SystemExit, match="ensemble_k"):
        args.func(args)


@pytest.mark.skipif(
    not COMPACT_WEIGHTS.exists(), reason="the compact detector's trained weights are not in this checkout"
)
async def test_stack_with_the_compact_detector_service():
    settings = OrchestratorSettings(db_path=":memory:")
    async with open_stack(settings) as services:
        _, result = await run_episode(stack_task(seed=3), services, settings)
    c = result.detector_confusion
    assert result.detector_ticks > 0 and result.missed_ticks == 0
    assert c.tp + c.tn + c.fp + c.fn >= result.detector_ticks  # every answer labelled by the ground truth
    assert result.ended_reason in ("done", "time_limit")


async def test_room_obstacle_in_the_first_walk_is_detected_and_walked_around(real_services):
    # step 1 is monitored with the planner's "(0) Start" set (D.2: "no obstacle in the front")
    settings, services = real_services
    spec = TaskCreate.model_validate(
        {
            "task": "obstacle_avoidance",
            "seed": 1,
            "policy": "doremi",
            "clock": "fast",
            "detector": "oracle",
            "disturbances": {"obstacle_density": 0.6},
        }
    )
    _, result = await run_episode(spec, services, settings)
    assert result.success, result.ended_reason
    first = result.steps[0]
    assert first.skill == "Go forward" and first.constraints == ["no obstacle in the front"]
    assert first.outcome == "aborted_violation"
    assert result.violations[0].step_index == 1 and result.violations[0].ground_truth_satisfied is False
    assert result.steps[1].skill.startswith("Turn")
    assert not any(s.reason and "collided" in s.reason for s in result.steps)


async def test_collapse_recovery_never_plans_a_skill_the_sim_refuses(real_services):
    # seed 22: planner and sim used to disagree on the held block after an aborted place, and the
    # refusals went unreported: it looped to the step limit
    settings, services = real_services
    spec = stack_task(seed=22, detector="oracle", disturbances={"drop_p": 0.1, "place_noise_cm": 2.0})
    _, result = await run_episode(spec, services, settings)
    assert result.success, result.ended_reason
    refused = [s for s in result.steps if s.outcome == "failed" and s.reason and "holding" in s.reason]
    assert refused == []
    assert len(result.steps) < 16


async def test_periodic_baseline_reads_a_fallen_block_in_the_scene_and_does_not_stop_early(real_services):
    # seed 2: "red block is on the table" in the scene used to leave "red on blue" believed: a false Done
    settings, services = real_services
    spec = stack_task(seed=2, policy="periodic", detector="oracle", disturbances={"drop_p": 0.1, "place_noise_cm": 2.0})
    _, result = await run_episode(spec, services, settings)
    assert result.ended_reason == "done"
    assert result.success
