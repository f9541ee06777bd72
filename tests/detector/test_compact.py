"""CompactNet: train on a synthetic dataset, save, load through the backend, predict, calibrate, evaluate."""

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from services.detector.backends.compact import CompactDetector
from services.detector.compact.config import CompactConfig
from services.detector.compact.model import CompactNet, load_compact, save_compact
from services.detector.config import DetectorSettings
from services.detector.training.calibrate import calibrate
from services.detector.training.evaluate import evaluate
from services.detector.training.train_compact import TrainRecipe, train
from tests.detector.synthetic import synthetic_frame, write_synthetic_dataset

SMALL = CompactConfig(image_size=32, stem_channels=(16, 32, 32), film_blocks=2, text_hidden=64, head_hidden=32)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, encoder):
    root = write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), {"train": 240, "val": 40, "test": 40})
    out = root / "weights"
    record = train(
        root, out, SMALL, TrainRecipe(epochs=16, frames_per_batch=12, lr=5e-3, shift_px=1, threads=1), encoder=encoder
    )
    return root, out, record


def test_question_embeddings_are_cached_and_carry_subject_and_object(encoder):
    q = [
        "Question: Is the red block on the blue block? Answer:",
        "Question: Is the blue block on the red block? Answer:",
        "Question: Is there any obstacle in the front? Answer:",
    ]
    a = encoder(q)
    assert a.shape == (3, 3 * 384)
    slots = a.view(3, 3, 384)
    torch.testing.assert_close(slots[:2].norm(dim=2), torch.ones(2, 3))
    torch.testing.assert_close(slots[0, 1], slots[1, 2])  # subject of one is the object of the other
    assert not torch.allclose(slots[0, 1], slots[0, 2])
    assert slots[2, 1:].abs().sum() == 0, "a question without objects has empty subject and object slots"
    assert set(q) <= set(encoder.cache)
    torch.testing.assert_close(encoder([q[1], q[0]]), a[:2].flip(0))


def test_training_learns_the_synthetic_task_and_records_how(trained):
    _, out, record = trained
    assert record["val_balanced_accuracy"] >= 0.9, record["history"]
    assert (out / "compact.safetensors").is_file() and (out / "compact.json").is_file()
    assert load_compact(out).config.training["best_epoch"] == record["best_epoch"]


def test_backend_loads_saved_weights_and_answers_a_batch(trained, encoder):
    _, out, _ = trained
    det = CompactDetector(DetectorSettings(backend="compact", model=str(out)), encoder=encoder)
    rng = np.random.default_rng(7)
    questions = [f"Question: Is the robot holding the {c} block? Answer:" for c in ("red", "green", "blue")]
    p = det.answer(synthetic_frame(rng, "green"), questions)
    assert len(p) == 3 and all(0 <= x <= 1 for x in p)
    assert p[1] > 0.5 > max(p[0], p[2])
    big = np.kron(synthetic_frame(rng, "blue"), np.ones((4, 4, 1), np.uint8))  # any frame size is resized
    assert np.argmax(det.answer(big, questions)) == 2
    single = [det.answer(synthetic_frame(np.random.default_rng(3), "red"), [q])[0] for q in questions]
    batched = det.answer(synthetic_frame(np.random.default_rng(3), "red"), questions)
    np.testing.assert_allclose(batched, single, atol=1e-5)


def test_evaluation_counts_with_the_paper_definitions(trained, encoder):
    root, out, _ = trained
    det = CompactDetector(DetectorSettings(backend="compact", model=str(out)), encoder=encoder)
    report = evaluate(det, root, "test")
    assert report["TP"] + report["TN"] + report["FP"] + report["FN"] == report["n"] == 120
    assert report["TPR"] >= 0.9 and report["TNR"] >= 0.9
    assert set(report["per_task"]) == {"pick_place", "stack_in_order"}
    assert sum(t["n"] for t in report["per_task"].values()) == 120


def test_calibrate_saves_the_point_with_the_weights_and_the_backend_and_eval_use_it(trained, tmp_path, encoder):
    root, out, _ = trained
    weights = shutil.copytree(out, tmp_path / "weights")
    assert (
        CompactDetector(DetectorSettings(backend="compact", model=str(weights)), encoder=encoder).violation_confidence
        is None
    )
    point = calibrate(weights, root, "val", encoder=encoder)
    saved = json.loads((weights / "compact.json").read_text())["operating_point"]
    assert saved == json.loads(json.dumps(point)) and saved["split"] == "val"
    assert 0.05 <= point["violation_confidence"] <= 0.95 and point["at_choice"]["n"] == 120
    backend = CompactDetector(DetectorSettings(backend="compact", model=str(weights)), encoder=encoder)
    assert backend.violation_confidence == point["violation_confidence"]
    report = evaluate(backend, root, "val")
    assert report["violation_confidence"] == point["violation_confidence"]
    assert {k: report[k] for k in ("TP", "TN", "FP", "FN")} == {
        k: point["at_choice"][k] for k in ("TP", "TN", "FP", "FN")
    }
    assert evaluate(backend, root, "val", violation_confidence=0.5)["violation_confidence"] == 0.5
    with pytest.raises(ValueError, match="choose the operating point on val"):
        calibrate(weights, root, "test", encoder=encoder)


def test_calibrated_weights_name_the_committed_splits_relative_to_the_repository():
    from services.detector.dataset.checksums import COMMITTED_SPLITS
    from services.detector.training.calibrate import recorded_path

    assert recorded_path(COMMITTED_SPLITS / "tabletop") == "services/detector/splits/tabletop"
    assert recorded_path(Path("/elsewhere/data")) == "/elsewhere/data"


def test_save_and_load_round_trip_is_exact(tmp_path):
    model = CompactNet(SMALL).eval()
    save_compact(model, tmp_path)
    loaded = load_compact(tmp_path)
    x, t = torch.rand(2, 3, 32, 32), torch.randn(2, 3 * 384)
    torch.testing.assert_close(model(x, t), loaded(x, t))
    with pytest.raises(FileNotFoundError, match="compact.json"):
        load_compact(tmp_path / "missing")


async def test_a_request_for_another_scene_than_the_weights_were_trained_on_is_refused(tmp_path, encoder, caplog):
    from schemas.detector import DescribeRequest, DetectRequest
    from services.common.errors import ServiceError
    from services.detector.detection import Detector
    from services.detector.frames import encode_frame

    config = dataclasses.replace(SMALL, training={"name": "tabletop-only", "data": {"config": {"scene": "tabletop"}}})
    save_compact(CompactNet(config), tmp_path)
    settings = DetectorSettings(backend="compact", model=str(tmp_path))
    detector = Detector(CompactDetector(settings, encoder=encoder), settings)
    assert detector.backend.trained_scene == "tabletop"
    frame = encode_frame(synthetic_frame(np.random.default_rng(0), "red"), "png")
    constraints = ["The robot is holding the red block"]
    for ask in (
        detector.detect(frame, DetectRequest(constraints=constraints, scene="room")),
        detector.describe(frame, DescribeRequest(objects=["red block"], scene="room")),
    ):
        with pytest.raises(ServiceError) as refused:
            await ask
        assert refused.value.status == 422 and refused.value.errors[0].field == "scene"
        assert "tabletop-only was trained on tabletop frames only" in refused.value.detail
        assert "DETECTOR_ALLOW_UNTRAINED_SCENE" in refused.value.detail
    for scene in ("tabletop", None):
        assert (await detector.detect(frame, DetectRequest(constraints=constraints, scene=scene))).warnings == []

    allowed = DetectorSettings(backend="compact", model=str(tmp_path), allow_untrained_scene=True)
    detector = Detector(CompactDetector(allowed, encoder=encoder), allowed)
    with caplog.at_level("WARNING", logger="doremi.detector"):
        room = [await detector.detect(frame, DetectRequest(constraints=constraints, scene="room")) for _ in range(2)]
        described = await detector.describe(frame, DescribeRequest(objects=["red block"], scene="room"))
    assert room[0].warnings == room[1].warnings == described.warnings
    assert "tabletop-only was trained on tabletop frames only" in room[0].warnings[0] and "room" in room[0].warnings[0]
    assert sum("tabletop-only" in r.getMessage() for r in caplog.records) == 1, "logged once per scene, not per frame"


async def test_a_request_s_scene_picks_the_weights_trained_on_it(tmp_path, encoder):
    from schemas.detector import DetectRequest
    from services.common.errors import ServiceError
    from services.detector.detection import Detector
    from services.detector.frames import encode_frame
    from services.detector.main import load_scene_backend

    folders = {}
    for scene in ("tabletop", "room"):
        config = dataclasses.replace(SMALL, training={"name": f"{scene}-net", "data": {"config": {"scene": scene}}})
        save_compact(CompactNet(config), tmp_path / scene)
        folders[scene] = tmp_path / scene
    settings = DetectorSettings(backend="compact", model=str(folders["tabletop"]), violation_confidence=None)
    tabletop = CompactDetector(settings, encoder=encoder)
    room = load_scene_backend(lambda s: CompactDetector(s, encoder=encoder), settings, "room", str(folders["room"]))
    room.violation_confidence = 0.7
    detector = Detector(tabletop, settings, scene_backends=[room])
    assert detector.trained_scenes == ["tabletop", "room"]
    frame = encode_frame(synthetic_frame(np.random.default_rng(0), "red"), "png")
    ask = ["The robot is holding the red block"]
    answered = {s: await detector.detect(frame, DetectRequest(constraints=ask, scene=s)) for s in ("tabletop", "room")}
    assert answered["tabletop"].model == "tabletop-net" and answered["tabletop"].violation_confidence == 0.5
    assert answered["room"].model == "room-net" and answered["room"].violation_confidence == 0.7
    assert answered["room"].warnings == [] and len(detector.batchers) == 2
    assert (await detector.detect(frame, DetectRequest(constraints=ask))).model == "tabletop-net"  # no scene: default

    only_room = Detector(room, settings)
    with pytest.raises(ServiceError) as refused:
        await only_room.detect(frame, DetectRequest(constraints=ask, scene="tabletop"))
    assert refused.value.errors[0].field == "scene" and "trained on room frames only" in refused.value.detail
    with pytest.raises(ValueError, match="trained on tabletop frames, not room"):
        load_scene_backend(lambda s: CompactDetector(s, encoder=encoder), settings, "room", str(folders["tabletop"]))


def test_scene_models_default_to_the_committed_room_weights_beside_the_default_ones_only(tmp_path):
    from services.detector.config import DEFAULT_SCENE_WEIGHTS

    assert DetectorSettings().scene_models_or_default() == DEFAULT_SCENE_WEIGHTS
    assert DetectorSettings(model=str(tmp_path)).scene_models_or_default() == {}
    assert DetectorSettings(scene_models={}).scene_models_or_default() == {}
    assert DetectorSettings(backend="blip").scene_models_or_default() == {}
    with pytest.raises(ValueError, match="blip-family backends answer any scene"):
        DetectorSettings(backend="blip", scene_models={"room": str(tmp_path)})


def test_describe_writes_the_positive_answers_of_a_question_bank(trained, encoder):
    _, out, _ = trained
    det = CompactDetector(DetectorSettings(backend="compact", model=str(out)), encoder=encoder)
    objects = ["red block", "green block", "blue block", "table", "fixture"]
    text = det.describe(synthetic_frame(np.random.default_rng(11), "green"), objects, 0.5)
    assert "The robot is holding the green block." in text
    assert "holding the red block" not in text and "holding the table" not in text


def test_question_bank_asks_sensible_questions():
    from services.detector.backends.base import question_bank

    bank = {str(p) for p in question_bank(["red block", "blue block", "table", "fixture"])}
    assert {
        "holding(red block)",
        "on(red block, blue block)",
        "on(blue block, table)",
        "in(red block, fixture)",
    } <= bank
    assert not any(s.startswith("holding(table") or s.startswith("on(table") or "fixture, " in s for s in bank)
