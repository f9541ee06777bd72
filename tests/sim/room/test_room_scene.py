"""The room scene's body, layout and cameras (paper 5.2, B.1, Figure 9)."""

import math

import mujoco
import numpy as np
import pytest

from language import Predicate
from language.scenes import ROOM_DISTRACTORS as DISTRACTORS
from language.scenes import TRAINING_FOODS, UNSEEN_FOODS
from services.sim.robots.humanoid import FIRST_PERSON_CAMERA, THIRD_PERSON_CAMERA
from services.sim.runner import run_episode
from services.sim.scenes.room_layout import TABLE_HEIGHT
from tests.sim.room.conftest import expert_for, room_session


def render(session, camera: str, size: int = 224) -> np.ndarray:
    with mujoco.Renderer(session.scene.model, height=size, width=size) as renderer:
        renderer.update_scene(session.scene.data, camera=camera)
        return renderer.render()


def test_first_person_camera_is_the_first_listed_and_renders_224():
    session = room_session("move_box", 1)
    info = session.info()
    assert info.cameras == [FIRST_PERSON_CAMERA, THIRD_PERSON_CAMERA]
    for camera in info.cameras:
        rgb = render(session, camera)
        assert rgb.shape == (224, 224, 3)
        assert rgb.std() > 10  # a picture, not a blank


def test_first_person_camera_rides_on_the_head_and_turns_with_the_base():
    session = room_session("obstacle_avoidance", 0)
    scene = session.scene
    cam = scene.model.camera(FIRST_PERSON_CAMERA).id
    before = scene.data.cam_xpos[cam].copy()
    assert before[2] > 1.4
    scene.robot.set_pose((1.0, 2.0), math.pi / 2)
    mujoco.mj_forward(scene.model, scene.data)
    after = scene.data.cam_xpos[cam]
    assert after[0] == pytest.approx(1.0, abs=0.02) and after[1] == pytest.approx(2.11, abs=0.02)
    looking = -scene.data.cam_xmat[cam].reshape(3, 3)[:, 2]
    assert looking[1] > 0.7 and looking[2] < 0  # ahead (+y after the turn) and down


def test_move_box_layout_puts_the_box_on_place_a_with_other_coloured_boxes_elsewhere():
    for seed in range(5):
        scene = room_session("move_box", seed).scene
        box = scene.task_def.box

        assert scene.evaluate(Predicate("on", (box, "place a")))
        assert not scene.evaluate(Predicate("on", (box, "place b")))
        boxes = [n for n in scene.graspables if n.endswith(" box")]
        assert len(boxes) == 3 and len(set(boxes)) == 3
        assert {"place A", "place B"} <= set(scene.objects)


def test_prepare_food_layout_has_foods_distractors_and_the_plate_on_tables():
    scene = room_session("prepare_food", 3, params={"foods": ["apple", "banana", "lemon"]}).scene
    assert set(TRAINING_FOODS) | set(DISTRACTORS) == set(scene.graspables)
    assert "plate" in scene.objects
    for name in [*scene.graspables, "plate"]:
        assert scene.object_pos(name)[2] > TABLE_HEIGHT - 0.01, name  # resting on a table after settling
    unseen = room_session("prepare_food", 3, params={"unseen": True}).scene
    assert set(UNSEEN_FOODS) <= set(unseen.graspables)


def test_unseen_flag_draws_random_background_colours():
    seen = room_session("move_box", 4).scene
    a = room_session("move_box", 4, params={"unseen": True}).scene
    b = room_session("move_box", 5, params={"unseen": True}).scene
    floor = seen.model.mat_rgba[seen.model.material("wall").id]
    assert not np.allclose(a.model.mat_rgba[a.model.material("wall").id], floor)
    assert not np.allclose(a.model.mat_rgba[a.model.material("wall").id], b.model.mat_rgba[b.model.material("wall").id])


def test_same_seed_same_layout_and_robot_start():
    a = room_session("prepare_food", 11).scene
    b = room_session("prepare_food", 11).scene
    c = room_session("prepare_food", 12).scene
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert not np.array_equal(a.data.qpos, c.data.qpos)


def test_base_slides_along_world_axes_whatever_the_heading():
    session = room_session("obstacle_avoidance", 0)
    robot = session.scene.robot
    robot.set_pose((0.0, 0.0), math.pi / 2)
    for _ in range(200):
        robot.command_velocity(1.0, 0.0, 0.0, session.scene.control_dt)
        session.step(session.scene.control_dt)
    x, y = robot.xy()
    assert abs(x) < 0.01 and y > 1.0
    assert robot.yaw() == pytest.approx(math.pi / 2, abs=0.01)


def test_squat_keeps_the_feet_on_the_floor():
    session = room_session("move_box", 0)
    scene = session.scene
    foot_id = scene.model.body("right_foot").id
    standing = scene.data.xpos[foot_id].copy()
    scene.robot.command_squat(0.5)
    session.step(1.0)
    assert scene.robot.squat() == pytest.approx(0.5, abs=0.02)
    squatting = scene.data.xpos[foot_id]
    assert np.allclose(squatting, standing, atol=0.03)


def test_same_seed_and_skills_give_bit_identical_states():
    finals = []
    for _ in range(2):
        session = room_session("move_box", 6, drop_p=0.2)
        record = run_episode(session, expert_for(session), time_limit_s=30.0)
        finals.append((session.scene.data.qpos.copy(), [(e.kind, e.sim_time_s) for e in record.events]))
    assert np.array_equal(finals[0][0], finals[1][0])
    assert finals[0][1] == finals[1][1]


def test_the_largest_food_scene_fits_on_the_tables_without_overlaps():
    named = list(TRAINING_FOODS[:5])
    for seed in range(3):
        scene = room_session("prepare_food", seed, params={"foods": named, "unseen": True}).scene
        assert len(scene.graspables) == 5 + len(UNSEEN_FOODS) + len(DISTRACTORS)
        xy = {n: scene.object_pos(n) for n in scene.graspables}
        for name, pos in xy.items():
            assert pos[2] > TABLE_HEIGHT - 0.01, name
        names = list(xy)
        gaps = [np.linalg.norm(xy[a][:2] - xy[b][:2]) for i, a in enumerate(names) for b in names[i + 1 :]]
        assert min(gaps) > 0.05
