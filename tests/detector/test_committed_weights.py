"""The committed compact weights: they load as the service's default and read a real sim frame."""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from schemas.sim import view_cameras
from schemas.tasks import TaskSpec
from services.common.testing import running_app
from services.detector.config import DEFAULT_COMPACT_WEIGHTS, DetectorSettings
from services.detector.frames import encode_frame
from services.detector.main import create_app
from services.sim.experts.tabletop import next_skill, task_blocks
from services.sim.scenes import SCENES
from services.sim.session import Session

pytestmark = pytest.mark.skipif(
    not (DEFAULT_COMPACT_WEIGHTS / "compact.safetensors").is_file(), reason="no committed weights"
)


def weights_camera() -> str:
    """The camera (or '+'-joined views) the committed weights were trained on."""
    config = json.loads((DEFAULT_COMPACT_WEIGHTS / "compact.json").read_text())
    return config.get("training", {}).get("data", {}).get("config", {}).get("camera") or "front"


@pytest.fixture(scope="module")
def lifted_frame():
    """A frame of the weights' camera 0.6 s after the expert grasped its first block, and which block it holds."""
    spec = TaskSpec(task="pick_place", seed=424242)
    scene = SCENES.resolve("tabletop")(spec)
    session = Session("weights-test", scene)
    info = session.info()
    session.start_skill(next_skill(info.task, task_blocks(info.task, info.instruction), session.state()))
    while session.state().held is None and session.sim_time < 10:
        session.step(0.2)
    session.step(0.6)
    held = session.state().held
    others = [b for b in scene.block_names if b != held]
    views = []
    with mujoco.Renderer(scene.model, height=224, width=224) as renderer:
        for camera in view_cameras(weights_camera()):
            renderer.update_scene(scene.data, camera=camera)
            views.append(renderer.render())
    rgb = np.concatenate(views, axis=1)
    session.close()
    assert held is not None
    return encode_frame(rgb, "jpeg", 90), held, others


# The opt-in RelationNet weights (services/detector/weights/relation/README.md), served with DETECTOR_MODEL.
RELATION_WEIGHTS = DEFAULT_COMPACT_WEIGHTS / "relation"


def _settings(model: Path | None) -> DetectorSettings:
    return DetectorSettings() if model is None else DetectorSettings(model=str(model), throughput_probe=False)


async def _detect(frame: bytes, constraints: list[str], model: Path | None = None) -> dict:
    async with running_app(create_app(_settings(model))) as client:
        ready = (await client.get("/readyz")).json()
        assert ready["backend"] == "compact" and ready["model"].startswith("doremi-compact")
        r = await client.post(
            "/v1/detect",
            files={"frame": ("f.jpg", frame, "image/jpeg")},
            data={"request": json.dumps({"constraints": constraints})},
        )
    assert r.status_code == 200, r.text
    return r.json()


async def test_default_service_loads_the_committed_weights_and_answers(lifted_frame):
    frame, held, others = lifted_frame
    body = await _detect(frame, [f"The robot is holding {held}", f"{others[0]} on {others[1]}"])
    assert len(body["answers"]) == 2 and all(0.0 <= a["p_yes"] <= 1.0 for a in body["answers"])


@pytest.mark.parametrize("model", [None, RELATION_WEIGHTS], ids=["default", "relation"])
async def test_committed_weights_see_the_held_block(lifted_frame, model):
    frame, held, others = lifted_frame
    constraints = [
        f"The robot is holding {held}",
        f"The robot is holding {others[0]}",
        f"The robot is not holding {others[1]}",
    ]
    answers = (await _detect(frame, constraints, model))["answers"]
    assert [a["satisfied"] for a in answers] == [True, False, True], answers


@pytest.mark.parametrize("model", [None, RELATION_WEIGHTS], ids=["default", "relation"])
async def test_committed_weights_run_at_the_operating_point_chosen_on_their_validation_split(lifted_frame, model):
    point = json.loads(((model or DEFAULT_COMPACT_WEIGHTS) / "compact.json").read_text())["operating_point"]
    assert point["split"] == "val" and point["meets_targets"], point
    assert point["at_choice"]["TPR"] >= 0.98 and point["at_choice"]["TNR"] >= 0.95
    frame, held, _ = lifted_frame
    async with running_app(create_app(_settings(model))) as client:
        assert (await client.get("/readyz")).json()["violation_confidence"] == point["violation_confidence"]
    assert (await _detect(frame, [f"The robot is holding {held}"], model))["violation_confidence"] == point[
        "violation_confidence"
    ]


def test_the_relation_weights_are_a_colour_blind_relation_net_grounded_by_the_xkcd_table():
    config = json.loads((RELATION_WEIGHTS / "compact.json").read_text())
    assert config["architecture"] == "relation" and config["colour_table"] == "xkcd", config
    assert config["training"]["data"]["config"].get("camera", "front") == "front"


async def test_the_committed_room_weights_answer_room_frames_beside_the_tabletop_default():
    """The default service loads the tabletop weights and the room's: /readyz lists both scenes, a
    room request is answered by the room weights and a tabletop one (or one naming no scene) by v3."""
    from services.detector.config import DEFAULT_SCENE_WEIGHTS

    frame = sorted((DEFAULT_COMPACT_WEIGHTS.parent / "splits" / "room" / "frames" / "test").glob("*.jpg"))[0]
    body = {"constraints": ["The robot is holding the apple", "There is no obstacle in the front"]}
    async with running_app(create_app(DetectorSettings(throughput_probe=False))) as client:
        ready = (await client.get("/readyz")).json()
        answers = {}
        for scene in ("room", "tabletop", None):
            r = await client.post(
                "/v1/detect",
                files={"frame": ("f.jpg", frame.read_bytes(), "image/jpeg")},
                data={"request": json.dumps({**body, **({"scene": scene} if scene else {})})},
            )
            assert r.status_code == 200, r.text
            answers[scene] = r.json()
    room_name = json.loads((Path(DEFAULT_SCENE_WEIGHTS["room"]) / "compact.json").read_text())["training"]["name"]
    assert ready["trained_scene"] == "tabletop" and ready["trained_scenes"] == ["tabletop", "room"]
    assert (
        ready["scene_models"]["room"]["model"] == room_name
        and ready["scene_models"]["room"]["camera"] == "first_person"
    )
    assert answers["room"]["model"] == room_name and answers["room"]["warnings"] == []
    assert answers["tabletop"]["model"] == answers[None]["model"] == ready["model"] != room_name
