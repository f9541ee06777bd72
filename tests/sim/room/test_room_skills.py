"""Humanoid skills (paper 5.2, B.2): locomotion, pick and put, with success/failure reports and abort."""

import math

import numpy as np
import pytest

from language import Predicate
from services.sim.errors import SceneError
from services.sim.skills.mobile import TURN_ANGLE_DEG
from tests.sim.room.conftest import kinds, room_session, run_skill, teleport


def test_go_forward_n_metres_walks_that_far_along_its_heading_at_walking_speed():
    session = room_session("obstacle_avoidance", 0)
    robot = session.scene.robot
    start = robot.xy()
    status, events = run_skill(session, "Go forward 4m")
    assert status.state == "succeeded"
    assert robot.xy()[0] - start[0] == pytest.approx(4.0, abs=0.03)
    assert abs(robot.xy()[1] - start[1]) < 0.02
    duration = status.ended_at_s - status.started_at_s
    assert 4.0 < duration < 7.0  # ~1 m/s with acceleration and braking
    assert kinds(events)[0] == "skill_started" and kinds(events)[-1] == "skill_succeeded"


def test_bare_go_forward_on_the_course_walks_past_the_finish_line():
    session = room_session("obstacle_avoidance", 0, params={"finish_distance_m": 8})
    status, _ = run_skill(session, "Go forward")
    assert status.state == "succeeded"
    assert session.scene.robot.xy()[0] > 8.0
    assert session.state().goal_satisfied


@pytest.mark.parametrize(("skill", "sign"), [("Turn left", 1), ("Turn right", -1)])
def test_turn_rotates_in_place_by_the_turn_angle(skill, sign):
    session = room_session("obstacle_avoidance", 0)
    robot = session.scene.robot
    yaw0, xy0 = robot.yaw(), robot.xy()
    status, _ = run_skill(session, skill)
    assert status.state == "succeeded"
    turned = math.degrees(robot.yaw() - yaw0)
    assert turned == pytest.approx(sign * TURN_ANGLE_DEG, abs=1.5)
    assert np.linalg.norm(robot.xy() - xy0) < 0.01


def test_abort_brakes_the_base_to_a_stop_where_it_is():
    session = room_session("obstacle_avoidance", 0)
    robot = session.scene.robot
    session.start_skill("Go forward 10m")
    session.step(2.0)
    speed_before = float(np.hypot(*robot.world_velocity()[:2]))
    aborted = session.abort()
    assert aborted.skill.state == "aborted"
    x_abort = robot.xy()[0]
    session.step(1.5)
    assert speed_before > 0.9
    assert float(np.hypot(*robot.world_velocity()[:2])) < 0.01
    assert 0.1 < robot.xy()[0] - x_abort < 0.5  # braking distance v²/2a at 1 m/s, 2 m/s²


def test_go_forward_into_an_obstacle_collides_and_fails():
    session = room_session("obstacle_avoidance", 0, obstacle_density=1.0, params={"finish_distance_m": 10})
    status, events = run_skill(session, "Go forward")
    assert "obstacle_appeared" in kinds(events)
    assert "collision" in kinds(events)
    assert status.state == "failed" and "collided" in status.reason
    session.scene.robot.set_pose((11.0, 0.0), 0.0)  # even teleported past the line the run is lost
    session.step(0.2)
    assert not session.state().goal_satisfied


def test_go_to_a_place_ends_facing_its_table_within_reach():
    session = room_session("move_box", 2)
    scene = session.scene
    status, _ = run_skill(session, "Go to place A")
    assert status.state == "succeeded"
    assert scene.evaluate(Predicate("near", ("place a",)))
    box = scene.object_pos(scene.task_def.box)
    local = scene.robot.to_body(box[:2])
    assert 0.3 < local[0] < 0.7 and abs(local[1]) < 0.4  # the box is in front, within reach


def test_pick_up_and_put_emit_grasped_and_released_and_change_the_ground_truth():
    session = room_session("move_box", 2)
    scene = session.scene
    box = scene.task_def.box
    run_skill(session, f"Go to {box}")
    status, events = run_skill(session, f"Pick up {box}")
    assert status.state == "succeeded"
    assert [e.object for e in events if e.kind == "grasped"] == [box]
    assert scene.held() == box
    assert scene.object_pos(box)[2] > 0.9  # carried, off the table
    run_skill(session, "Go to place B")
    status, events = run_skill(session, f"Put {box} on place B")
    assert status.state == "succeeded"
    assert [e.object for e in events if e.kind == "released"] == [box]
    session.step(0.5)
    assert scene.held() is None
    assert scene.evaluate(Predicate("on", (box, "place b")))
    assert session.state().goal_satisfied


def test_pick_from_the_floor_squats():
    session = room_session("prepare_food", 0, params={"foods": ["apple", "banana"]})
    scene = session.scene
    apple = scene._body["apple"]
    adr = scene.model.jnt_qposadr[scene.model.body_jntadr[apple]]
    scene.data.qpos[adr : adr + 3] = (*(scene.robot.xy() + [1.2, 0.3]), 0.05)
    session.step(0.5)
    run_skill(session, "Go to apple")
    status, events = run_skill(session, "Pick up apple")
    assert status.state == "succeeded", status.reason
    assert "grasped" in kinds(events)
    assert scene.held() == "apple"


def test_unmet_preconditions_are_recorded_and_reach_fails_with_its_reason():
    """Open loop (C.1): an unmet precondition is a recorded fact, not a failure; the controller's
    own reach is what fails a skill."""
    session = room_session("move_box", 2)
    scene = session.scene
    box = scene.task_def.box

    def unmet(events) -> list[str]:
        events = events + session.step(0.01).events  # a skill that ended at once: its events come with the next step
        return [e.detail["reason"] for e in events if e.kind == "precondition_unmet"]

    status, events = run_skill(session, f"Put {box} on place B")  # from the middle of the room: out of reach
    assert any("not holding" in r for r in unmet(events))
    assert "released" not in kinds(events) and "not holding" not in (status.reason or "")
    status, _ = run_skill(session, f"Pick up {box}")  # from the middle of the room
    assert status.state == "failed" and "out of reach" in status.reason
    run_skill(session, f"Go to {box}")
    run_skill(session, f"Pick up {box}")
    assert scene.held() == box
    other = next(n for n in scene.graspables if n != box)
    status, events = run_skill(session, f"Pick up {other}")
    assert any("already holding" in r for r in unmet(events))
    assert scene.held() == box and "already holding" not in (status.reason or "")


@pytest.mark.parametrize(
    ("skill", "words"),
    [
        ("Go to kitchen", "unknown object 'kitchen'"),
        ("Pick up place A", "cannot be picked up"),
        ("Put red box on blue box", "cannot put anything on"),
    ],
)
def test_unknown_objects_and_receptacles_are_scene_errors_on_the_skill_field(skill, words):
    session = room_session("move_box", 0, params={"box": "red"})
    with pytest.raises(SceneError) as err:
        session.start_skill(skill)
    assert err.value.field == "skill" and words in err.value.reason


def test_stand_still_holds_the_pose():
    session = room_session("move_box", 0)
    xy = session.scene.robot.xy()
    status, _ = run_skill(session, "Stand still")
    assert status.state == "succeeded"
    assert np.linalg.norm(session.scene.robot.xy() - xy) < 1e-3


def test_go_to_and_pick_wait_for_a_falling_object_to_come_to_rest():
    session = room_session("prepare_food", 0, params={"foods": ["apple", "banana"]})
    scene = session.scene
    start_xy = scene.robot.xy().copy()
    teleport(scene, "apple", (*(scene.robot.xy() + [1.2, 0.3]), 1.0))
    session.step(0.05)  # falling
    session.start_skill("Go to apple")
    for _ in range(3):
        status = session.step(0.1).skill
        assert status.state == "running"
        assert scene.object_speed("apple") > 0.02  # still falling ...
        assert np.linalg.norm(scene.robot.xy() - start_xy) < 1e-3  # ... and the robot waits where it stands
        assert np.abs(scene.robot.world_velocity()).max() < 1e-3
    while status.state == "running":
        status = session.step(0.2).skill
    assert status.state == "succeeded", status.reason
    # the same for a pick: no reach is planned at a falling object
    arm = scene.robot.arm_q().copy()
    teleport(scene, "apple", (*scene.object_pos("apple")[:2], 0.3))
    session.step(0.02)
    session.start_skill("Pick up apple")
    status = session.step(0.05).skill
    assert status.state == "running" and scene.object_speed("apple") > 0.02
    assert np.abs(scene.robot.arm_q() - arm).max() < 0.02
    while status.state == "running":
        status = session.step(0.2).skill
    assert status.state == "succeeded" or "out of reach" in status.reason


def test_rest_gate_opens_at_rest_and_gives_up_on_an_object_that_keeps_moving():
    from services.sim.skills.base import REST_WAIT_S, RestGate

    speed = {"v": 0.5}
    gate = RestGate(lambda: speed["v"], "apple")
    gate.start(10.0)
    assert gate.state(10.5) == "wait"
    assert gate.state(10.0 + REST_WAIT_S) == "the apple is still moving"
    speed["v"] = 0.0
    assert gate.state(10.0 + REST_WAIT_S) == "open"
