"""Room labels only where the frame can answer them: what the camera's segmentation shows, on the real sim."""

import json
import random

import mujoco
import numpy as np
import pytest

import collection.detector_frames as frames
from collection.detector_frames import RECIPES, CollectConfig, collect_episode
from collection.observability import MIN_SHARE, SUPPORT_MIN_SHARE, answerable, in_view
from language import Predicate, normalize_name, parse_constraint
from schemas.tasks import Disturbances, TaskParams, TaskSpec
from services.detector.dataset.format import LabelledRow, read_split
from services.sim.runner import open_session
from services.sim.scenes.base import HAND

HAND_NAME = normalize_name(HAND)


def test_what_a_frame_can_answer_reads_only_what_is_in_view():
    small, large = 0.001, 0.02  # shares of the frame: a food, a plate in front
    assert answerable(Predicate("obstacle_ahead", ()), {})
    assert answerable(Predicate("holding", ("apple",)), {"apple": small})
    assert answerable(Predicate("holding", ("apple",)), {HAND_NAME: small}), "an empty hand in view answers no"
    assert not answerable(Predicate("holding", ("apple",)), {"plate": large})
    assert answerable(Predicate("on", ("apple", "plate")), {"plate": large}), (
        "the plate in front: the apple on it or not"
    )
    assert not answerable(Predicate("on", ("apple", "plate")), {"apple": small}), "the plate behind the robot"
    assert not answerable(Predicate("on", ("apple", "plate")), {"apple": small, "plate": SUPPORT_MIN_SHARE / 2}), (
        "a plate across the room: what lies on it cannot be made out"
    )
    assert answerable(Predicate("near", ("place a",)), {"place a": large})
    assert not answerable(Predicate("near", ("banana",)), {"apple": small, HAND_NAME: small})


def _segmenter(scene):
    renderer = mujoco.Renderer(scene.model, height=224, width=224)
    renderer.enable_segmentation_rendering()
    return [("first_person", renderer)]


def test_turning_the_robot_around_takes_what_it_faced_out_of_view():
    spec = TaskSpec(scene="room", task="prepare_food", seed=200002, params=TaskParams(), disturbances=Disturbances())
    session = open_session(spec, "view")
    scene = session.scene
    segmenter = _segmenter(scene)
    try:
        ahead = in_view(scene, segmenter)
        assert all(share >= MIN_SHARE for share in ahead.values())
        things = set(ahead) - {HAND_NAME}
        assert things, f"the robot starts facing a table: {ahead}"
        assert things <= {normalize_name(o) for o in scene.objects}, "names as questions write them"
        scene.robot.set_pose(scene.robot.xy(), scene.robot.yaw() + np.pi)
        mujoco.mj_forward(scene.model, scene.data)
        behind = in_view(scene, segmenter)
        assert not things & set(behind), f"turned around, none of {things} is in view: {behind}"
    finally:
        segmenter[0][1].close()
        session.close()


@pytest.mark.parametrize("answerable_only", [True, False])
def test_room_collection_labels_only_answerable_questions(tmp_path, monkeypatch, answerable_only):
    seen: list[tuple[float, dict[str, float]]] = []

    def recorded(scene, renderers):
        visible = in_view(scene, renderers)
        seen.append((float(scene.data.time), visible))
        return visible

    monkeypatch.setattr(frames, "in_view", recorded)
    spec = TaskSpec(
        scene="room", task="prepare_food", seed=7, params=TaskParams(), disturbances=Disturbances(drop_p=0.2)
    )
    config = CollectConfig(scene="room", time_limit_s=12.0, answerable_only=answerable_only, label_every=5)
    rows: list[LabelledRow] = collect_episode(RECIPES["room"], spec, config, tmp_path, "train", random.Random(0))
    assert rows
    if not answerable_only:
        assert not seen, "no segmentation rendered when every question is labelled"
        return
    assert len(seen) >= len({r.sim_time_s for r in rows}), "one look per labelled frame"
    for row in rows:
        _, visible = min(seen, key=lambda entry: abs(entry[0] - row.sim_time_s))
        asked = parse_constraint(row.constraint).positive()
        assert str(asked) == row.predicate and answerable(asked, visible), (row, visible)


@pytest.mark.parametrize(("flag", "expected"), [([], True), (["--questions", "all"], False)])
def test_the_collect_command_records_which_questions_it_labelled(tmp_path, capsys, flag, expected):
    from doremi.cli import main as doremi

    out = tmp_path / "room"
    args = ["dataset", "collect", "--scene", "room", "--out", str(out), "--splits", "test"]
    assert doremi([*args, "--episodes", "test=1", "--time-limit", "1", "--label-every", "5", *flag]) == 0
    capsys.readouterr()
    assert json.loads((out / "meta.json").read_text())["config"]["answerable_only"] is expected


def test_collect_takes_only_the_task_families_named_and_refuses_one_the_scene_lacks(tmp_path, capsys):
    from doremi.cli import main as doremi

    out = tmp_path / "room"
    args = ["dataset", "collect", "--scene", "room", "--out", str(out), "--splits", "test", "--label-every", "5"]
    assert doremi([*args, "--episodes", "test=2", "--time-limit", "1", "--tasks", "move_box"]) == 0
    capsys.readouterr()
    meta = json.loads((out / "meta.json").read_text())
    assert meta["config"]["tasks"] == ["move_box"] and meta["splits"]["test"]["episodes"] == 2
    rows = read_split(out, "test")
    assert rows and {r.task for r in rows} == {"move_box"}
    frames = sorted((out / "frames" / "test").glob("*.jpg"))
    with pytest.raises(SystemExit, match="stack_in_order not a task of the room scene"):
        doremi([*args, "--episodes", "test=1", "--tasks", "stack_in_order"])
    assert sorted((out / "frames" / "test").glob("*.jpg")) == frames  # refused before any frame was deleted
