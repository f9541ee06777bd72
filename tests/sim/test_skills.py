"""Skill lifecycle: preconditions, abort at any tick, stall and timeout, busy, unknown names."""

import numpy as np
import pytest

from services.sim.errors import SceneError
from services.sim.session import SkillBusy
from services.sim.skills.base import StallDetector
from tests.sim.conftest import make_session, run_skill


def test_abort_mid_place_stops_the_arm_and_keeps_the_block_held(stack_session):
    s = stack_session
    assert run_skill(s, "Pick the red block")[0] == "succeeded"
    s.start_skill("Place the red block on the blue block")
    s.step(0.3)
    aborted = s.abort()
    assert aborted.skill.state == "aborted" and aborted.skill.reason
    events = s.step(0.5).events
    assert [e.kind for e in events if e.kind.startswith("skill_")] == ["skill_aborted"]
    arm_speed = np.abs(s.scene.arm.qvel()).max()
    assert arm_speed < 0.05
    state = s.state()
    assert state.held == "red block" and state.skill.state == "aborted"
    assert s.check(["The robot is holding red block"]).results[0].satisfied
    # Consistent: the same skill can run again from where the arm stopped and succeed.
    assert run_skill(s, "Place the red block on the blue block")[0] == "succeeded"
    assert s.check(["the red block is on the blue block"]).results[0].satisfied


def test_abort_mid_pick_descent_then_pick_again(stack_session):
    s = stack_session
    s.start_skill("Pick the red block")
    s.step(0.9)
    assert s.abort().skill.state == "aborted"
    assert s.state().held is None
    assert run_skill(s, "Pick the red block")[0] == "succeeded"
    assert s.state().held == "red block"


def test_abort_without_a_running_skill_answers_idle(stack_session):
    assert stack_session.abort().skill.state == "idle"
    run_skill(stack_session, "Pick the red block")
    assert stack_session.abort().skill.state == "idle"


def test_second_skill_while_running_is_busy(stack_session):
    stack_session.start_skill("Pick the red block")
    with pytest.raises(SkillBusy):
        stack_session.start_skill("Pick the green block")


@pytest.mark.parametrize(
    ("skill", "reason"),
    [
        ("Place the red block on the blue block", "not holding the red block"),
    ],
)
def test_failed_precondition_starts_and_fails_at_once(stack_session, skill, reason):
    status = stack_session.start_skill(skill)
    assert status.state == "failed" and reason in status.reason
    assert status.started_at_s == status.ended_at_s == 0.0
    kinds = [e.kind for e in stack_session.step(0.01).events]
    assert kinds == ["skill_started", "skill_failed"]


def test_pick_while_holding_and_pick_under_a_block_fail(stack_session):
    s = stack_session
    run_skill(s, "Pick the red block")
    assert "already holding the red block" in s.start_skill("Pick the green block").reason
    run_skill(s, "Place the red block on the blue block")
    status = s.start_skill("Pick the blue block")
    assert status.state == "failed" and "red block is on the blue block" in status.reason
    run_skill(s, "Pick the green block")
    status = s.start_skill("Place the green block on the blue block")
    assert status.state == "failed" and "occupied by the red block" in status.reason


@pytest.mark.parametrize(
    ("skill", "words"),
    [
        ("Pick the magenta block", "unknown object"),
        ("Pick the fixture", "must be a block"),
        ("Place the red block on the red block", "on itself"),
        ("Place the red block on the moon", "unknown object"),
        ("Go to the kitchen", "no 'go_to' skill"),
        ("Juggle the red block", "expected pick X"),
        ("done", "no sim skill"),
    ],
)
def test_unknown_skill_or_object_is_a_scene_error(stack_session, skill, words):
    with pytest.raises(SceneError) as err:
        stack_session.start_skill(skill)
    assert err.value.field == "skill" and words in err.value.reason


def test_every_admissible_skill_parses_and_builds(stack_session):
    from language import parse_skill

    for text in stack_session.scene.admissible_skills():
        controller = stack_session.scene.make_skill(parse_skill(text), text)
        assert controller.state == "idle"


def test_blocked_arm_stalls_and_fails():
    s = make_session(task="pick_place", params={"block": "red"}, seed=1)
    run_skill(s, "Pick the red block")
    s.start_skill("Place the red block on the table")
    # Pin the arm: a wall of zero-gain actuators means the joints cannot follow their targets.
    s.scene.model.actuator_gainprm[:, 0] = 0.0
    s.scene.model.actuator_biasprm[:, 1:3] = 0.0
    s.scene.model.dof_damping[:] = 1e6
    state, events = "running", []
    for _ in range(30):
        step = s.step(0.2)
        events += step.events
        state = step.skill.state
        if state != "running":
            break
    assert state == "failed"
    assert "stalled" in s.state().skill.reason or "timed out" in s.state().skill.reason
    assert s.state().held == "red block"


def test_skill_timeout_fails_with_reason():
    s = make_session(task="pick_place", params={"block": "red"}, seed=1)
    s.start_skill("Pick the red block")
    s.skill.timeout_s = 0.3
    for _ in range(5):
        s.step(0.1)
    assert s.state().skill.state == "failed" and "timed out after 0.3 s" in s.state().skill.reason


def test_stall_detector():
    stall = StallDetector(window_s=0.4, min_progress=0.002)
    stall.reset(0.0)
    assert not any(stall.update(t, 1.0 - t) for t in np.arange(0.0, 2.0, 0.01))
    assert not stall.update(2.1, 0.0)
    assert stall.update(2.6, 0.0)
