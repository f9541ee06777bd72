"""Skill lifecycle: open-loop preconditions, abort at any tick, stall and timeout, busy, unknown names."""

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


def _unmet(events) -> list[str]:
    return [e.detail["reason"] for e in events if e.kind == "precondition_unmet"]


def test_a_place_with_nothing_held_runs_open_loop_to_its_target(stack_session):
    """C.1: the primitive goes to its target and releases whatever world it is in; the unmet
    precondition is ground truth in the events, never the skill's failure."""
    s = stack_session
    status = s.start_skill("Place the red block on the blue block")
    assert status.state == "running" and status.reason is None
    lowest = np.inf
    events = []
    while s.state().skill.state == "running":
        events += s.step(0.02).events
        tip = s.scene.arm.tip_pos()
        if np.linalg.norm(tip[:2] - s.scene.object_pos("blue block")[:2]) < 0.01:
            lowest = min(lowest, float(tip[2]))
    assert s.state().skill.state == "succeeded"
    assert any("not holding the red block" in r for r in _unmet(events))
    assert not any(e.kind in ("released", "grasped") for e in events)
    blue_top = s.scene.object_pos("blue block")[2] + s.scene.object_half_height("blue block")
    assert lowest < blue_top + 0.1  # it went down over the blue block, as if it held the red one


def test_pick_while_holding_and_pick_under_a_block_run_with_the_fact_recorded(stack_session):
    s = stack_session
    run_skill(s, "Pick the red block")
    _, events = run_skill(s, "Pick the green block")
    assert any("already holding the red block" in r for r in _unmet(events))
    assert s.state().held == "red block"  # the cup was taken: nothing more is sucked
    run_skill(s, "Place the red block on the blue block")
    assert s.check(["the red block is on the blue block"]).results[0].satisfied
    _, events = run_skill(s, "Pick the blue block")
    assert any("red block is on the blue block" in r for r in _unmet(events))
    s.step(1.0)
    run_skill(s, "Place the blue block on the table")
    held = s.state().held
    if held is not None:
        run_skill(s, f"Place the {held} on the table")
    run_skill(s, "Pick the green block")
    if s.check(["the red block is on the blue block"]).results[0].satisfied:
        _, events = run_skill(s, "Place the green block on the blue block")
        assert any("occupied by the red block" in r for r in _unmet(events))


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


def test_a_pick_of_a_falling_block_waits_for_it_to_rest_then_grasps_it(stack_session):
    """As the room's pick: the tabletop's pick targets where its block comes to rest, not a frame
    of its fall (a re-pick issued the moment a block drops must not grasp at the air)."""
    s = stack_session
    assert run_skill(s, "Pick the red block")[0] == "succeeded"
    assert s.scene.suction.release() == "red block"
    s.step(0.02)
    assert s.scene.object_speed("red block") > 0.1  # it falls
    tip0 = s.scene.arm.tip_pos()
    s.start_skill("Pick the red block")
    moved_while_falling = 0.0
    while s.scene.object_speed("red block") > 0.02:
        assert s.state().skill.state == "running"
        moved_while_falling = max(moved_while_falling, float(np.linalg.norm(s.scene.arm.tip_pos() - tip0)))
        s.step(0.02)
    assert moved_while_falling < 0.005
    while s.state().skill.state == "running":
        s.step(0.02)
    assert s.state().skill.state == "succeeded"
    assert s.state().held == "red block"
