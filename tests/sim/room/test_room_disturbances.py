"""Disturbances occur at their configured rates (paper 5.2.1): drops p per second, pick failures p1, obstacles d.

Each test counts events over many independent draws and accepts the count within four standard
deviations of its expectation (a false alarm about once in 16 000 runs); the draws are seeded,
so a run is reproducible.
"""

import math

import numpy as np
import pytest

from schemas.tasks import Disturbances, TaskParams, TaskSpec
from services.sim.scenes.room import RoomScene
from services.sim.scenes.room_obstacles import CLEAR_BEFORE_FINISH_M, FIRST_AT_M, STRETCH_M, trigger_points
from services.sim.session import Session
from tests.sim.room.conftest import SETTINGS, kinds, room_session, run_skill, teleport

Z = 4.0


def within(count: int, n: int, q: float) -> bool:
    expected = n * q
    return abs(count - expected) <= Z * math.sqrt(n * q * (1.0 - q))


@pytest.mark.parametrize("control_dt", [SETTINGS.control_dt_s, 2 * SETTINGS.control_dt_s])
def test_held_objects_drop_at_p_per_second_whatever_the_control_period(control_dt):
    rate = 3.0
    spec = TaskSpec(
        task="prepare_food",
        seed=5,
        params=TaskParams(foods=["apple", "banana"]),
        disturbances=Disturbances(drop_p=rate),
    )
    session = Session("drops", RoomScene(spec, physics_dt=SETTINGS.physics_dt_s, control_dt=control_dt))
    scene = session.scene
    held_ticks, drops = 0, 0
    for _ in range(int(60.0 / control_dt)):
        if scene.held() is None:
            teleport(scene, "apple", scene.robot.hand_pos() - [0.0, 0.0, scene.grip_offset("apple")])
            scene.suction.grasp("apple", scene.grip_offset("apple"))
        held_ticks += 1
        events = session.step(control_dt).events
        drops += sum(1 for e in events if e.kind == "drop")
        assert all(e.object == "apple" for e in events if e.kind == "drop")
    q = 1.0 - math.exp(-rate * control_dt)
    assert within(drops, held_ticks, q), (drops, held_ticks * q)
    assert drops / (held_ticks * control_dt) == pytest.approx(rate, rel=0.3)


def test_nothing_drops_when_nothing_is_held_or_p_is_zero():
    session = room_session("move_box", 1, drop_p=5.0)
    assert "drop" not in kinds(session.step(5.0).events)
    quiet = room_session("move_box", 1)
    box = quiet.scene.task_def.box
    run_skill(quiet, f"Go to {box}")
    run_skill(quiet, f"Pick up {box}")
    assert "drop" not in kinds(quiet.step(10.0).events)
    assert quiet.scene.held() == box


def test_picks_fail_with_probability_p1_and_a_failed_pick_holds_nothing():
    p1 = 0.4
    session = room_session("prepare_food", 2, params={"foods": ["apple", "lemon"]}, pick_failure_p=p1)
    scene = session.scene
    run_skill(session, "Go to apple")
    start = scene.object_pos("apple")
    failures, picks = 0, 80
    for _ in range(picks):
        status, events = run_skill(session, "Pick up apple")
        assert status.state == "succeeded"  # open loop: the motion completes either way
        happened = kinds(events)
        assert ("pick_failure" in happened) != ("grasped" in happened)
        if "pick_failure" in happened:
            failures += 1
            assert scene.held() is None
        else:
            assert scene.held() == "apple"
            scene.suction.release()
        teleport(scene, "apple", start)
        session.step(0.3)
    assert within(failures, picks, p1), failures


def test_obstacles_appear_in_a_fraction_d_of_the_course_stretches():
    finish = 16.0
    stretches = math.ceil((finish - CLEAR_BEFORE_FINISH_M - FIRST_AT_M) / STRETCH_M)
    for density in (0.3, 0.6):
        rng = np.random.default_rng(7)
        runs = 1000
        points = [trigger_points(rng, density, finish) for _ in range(runs)]
        count = sum(len(p) for p in points)
        assert within(count, runs * stretches, density), (count, runs * stretches * density)
        assert all(FIRST_AT_M <= x <= finish - CLEAR_BEFORE_FINISH_M for p in points for x in p)
    assert trigger_points(np.random.default_rng(0), 0.0, finish) == []
