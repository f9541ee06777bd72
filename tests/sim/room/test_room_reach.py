"""A go-to X ends where ``Pick up X`` reaches X (paper 5.2: a dropped object is walked to and picked up again).

A dropped object lies somewhere new: deep on a table, or on the floor beside or behind the
robot. The go-to's end pose must be one from which the pick reaches it, squatting for the
floor, or the go-to fails at once saying why.
"""

import math

import mujoco
import numpy as np
import pytest

from tests.sim.room.conftest import kinds, room_session, run_skill


def _put(scene, name: str, xyz) -> None:
    body = scene._body[name]
    adr = scene.model.jnt_qposadr[scene.model.body_jntadr[body]]
    scene.data.qpos[adr : adr + 3] = xyz
    scene.data.qvel[scene.model.jnt_dofadr[scene.model.body_jntadr[body]] :][:6] = 0.0
    mujoco.mj_forward(scene.model, scene.data)


def _go_and_pick(session, name: str):
    go, _ = run_skill(session, f"Go to {name}")
    assert go.state == "succeeded", go.reason
    pick, events = run_skill(session, f"Pick up {name}")
    return pick, events


@pytest.mark.parametrize("depth", [0.45, 0.52, 0.56])
def test_an_object_fallen_deep_onto_a_table_is_walked_to_and_picked_up(depth):
    session = room_session("prepare_food", 0, params={"foods": ["apple", "banana"]})
    scene = session.scene
    table = scene._table_under("apple")
    along, _ = table.local(scene.object_pos("apple")[:2])
    _put(scene, "apple", (*table.surface_point(along, depth), scene.object_pos("apple")[2]))
    session.step(0.5)
    pick, events = _go_and_pick(session, "apple")
    assert pick.state == "succeeded", pick.reason
    assert "grasped" in kinds(events)
    assert scene.held() == "apple"


@pytest.mark.parametrize("bearing_deg", [0, 90, 150, 180, 240])
@pytest.mark.parametrize("distance_m", [0.25, 0.6])
def test_an_object_dropped_to_the_floor_beside_or_behind_the_robot_is_picked_up_squatting(bearing_deg, distance_m):
    session = room_session("prepare_food", 0, params={"foods": ["apple", "banana"]})
    scene = session.scene
    yaw = scene.robot.yaw() + math.radians(bearing_deg)
    spot = scene.robot.xy() + distance_m * np.array([math.cos(yaw), math.sin(yaw)])
    _put(scene, "apple", (*spot, 0.05))
    session.step(0.5)
    pick, events = _go_and_pick(session, "apple")
    assert pick.state == "succeeded", pick.reason
    assert "grasped" in kinds(events)
    assert scene.held() == "apple"


def test_a_go_to_an_object_under_a_table_fails_at_once_saying_why():
    session = room_session("prepare_food", 0, params={"foods": ["apple", "banana"]})
    scene = session.scene
    run_skill(session, "Go to apple")
    table = scene._table_under("apple")
    along, _ = table.local(scene.object_pos("apple")[:2])
    _put(scene, "apple", (*table.surface_point(along, 0.1), 0.05))
    session.step(0.5)
    go, _ = run_skill(session, "Go to apple")
    assert go.state == "failed"
    assert go.reason == f"the apple lies on the floor under the {table.name}, where the arm cannot lift it out"
