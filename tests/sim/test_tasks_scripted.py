"""Acceptance (issue #3): scripted skills succeed without disturbances; disturbances show in ground truth."""

import pytest

from services.sim.runner import run_expert
from tests.sim.conftest import STACK, STACK_SKILLS, make_session, run_skill

SEEDS = range(50)


@pytest.mark.slow
def test_pick_place_succeeds_in_at_least_49_of_50_seeds():
    successes = 0
    for seed in SEEDS:
        session = make_session(task="pick_place", seed=seed)
        block = session.scene.task_def.colors[0]
        states = [
            run_skill(session, s)[0] for s in (f"Pick the {block} block", f"Place the {block} block in the fixture")
        ]
        successes += session.scene.goal_satisfied() and states == ["succeeded", "succeeded"]
    assert successes >= 49


@pytest.mark.slow
def test_three_block_stack_succeeds_in_at_least_49_of_50_seeds():
    successes = 0
    sim_times = []
    for seed in SEEDS:
        session = make_session(task="stack_in_order", params={"blocks": STACK}, seed=seed)
        states = [run_skill(session, s)[0] for s in STACK_SKILLS]
        successes += session.scene.goal_satisfied() and set(states) == {"succeeded"}
        sim_times.append(session.sim_time)
    assert successes >= 49
    # Table 1: a 3-block stack takes about 7.2 s of sim time; each skill 1-2 s.
    assert 4.0 <= sorted(sim_times)[len(sim_times) // 2] <= 10.0


def test_drop_at_one_per_second_is_logged_and_holding_turns_false():
    session = make_session(task="pick_place", params={"block": "red"}, seed=3, disturbances={"drop_p": 1.0})
    state, events = run_skill(session, "Pick the red block")
    assert state == "succeeded"
    assert any(e.kind == "grasped" and e.object == "red block" for e in events)
    drops = [e for e in events if e.kind == "drop"]
    for _ in range(100):  # at p = 1/s a drop within 20 s of holding is all but certain (e^-20)
        if session.state().held is None:
            break
        drops += [e for e in session.step(0.2).events if e.kind == "drop"]
    assert drops and drops[0].object == "red block" and drops[0].sim_time_s > 0
    assert session.state().held is None
    assert session.check(["The robot is holding red block"]).results[0].satisfied is False
    assert session.check(["The robot is not holding red block"]).results[0].satisfied is True


def test_expert_recovers_from_drops_in_pick_place():
    dropped = 0
    for seed in range(5, 12):  # seeds until one saw a drop; every episode must succeed
        session = make_session(task="pick_place", seed=seed, disturbances={"drop_p": 0.3})
        log = run_expert(session, time_limit_s=40.0)
        assert log.success and session.scene.goal_satisfied()
        dropped += any(e.kind == "drop" for e in log.events)
        if dropped:
            break
    assert dropped


def test_place_noise_of_3_cm_collapses_some_stacks_and_on_reports_it():
    outcomes = []
    collapses = 0
    for seed in range(12):
        session = make_session(
            task="stack_in_order", params={"blocks": STACK}, seed=seed, disturbances={"place_noise_cm": 3.0}
        )
        events = []
        for skill in STACK_SKILLS:
            events += run_skill(session, skill)[1]
        session.step(0.5)
        truth = session.check(["the red block is on the blue block", "the green block is on the red block"]).results
        intact = all(r.satisfied for r in truth)
        outcomes.append(intact)
        assert any(e.kind == "place_noise" for e in events)
        assert intact == session.scene.goal_satisfied()
        collapses += any(e.kind == "collapse" for e in events)
    assert not all(outcomes), "no stack collapsed at n = 3 cm"
    assert any(outcomes), "every stack collapsed at n = 3 cm"
    assert collapses >= 1


def test_pick_failure_leaves_the_block_on_the_table():
    session = make_session(task="pick_place", params={"block": "red"}, seed=2, disturbances={"pick_failure_p": 1.0})
    state, events = run_skill(session, "Pick the red block")
    assert state == "succeeded"  # open-loop primitive: the controller does not sense the grip
    assert [e.kind for e in events if e.kind in ("pick_failure", "grasped")] == ["pick_failure"]
    assert session.state().held is None
    assert session.check(["red block on table"]).results[0].satisfied
