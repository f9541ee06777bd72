"""ObjectNet and its colour grounding: learn the synthetic task, batch = single, save/load, lexicon."""

import json

import numpy as np
import pytest
import torch

from services.detector.backends.compact import CompactDetector
from services.detector.compact.config import CompactConfig
from services.detector.compact.grounding import COLOUR_INDEX, NO_COLOUR, colour_of, question_colours
from services.detector.compact.model import build_compact, load_compact, save_compact
from services.detector.compact.object_net import ObjectNet
from services.detector.config import DetectorSettings
from services.detector.training.evaluate import evaluate
from services.detector.training.train_compact import TrainRecipe, train
from services.sim.objects.colors import COLORS
from tests.detector.synthetic import COLOURS, synthetic_frame, write_synthetic_dataset

SMALL = CompactConfig(image_size=32, stem_channels=(8, 16, 16), text_hidden=32, head_hidden=16, architecture="object")


@pytest.fixture(scope="module")
def trained(tmp_path_factory, encoder):
    root = write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), {"train": 240, "val": 40, "test": 40})
    out = root / "weights"
    record = train(
        root, out, SMALL, TrainRecipe(epochs=12, frames_per_batch=12, lr=5e-3, shift_px=1, threads=1), encoder=encoder
    )
    return root, out, record


def test_every_block_colour_of_the_sim_is_in_the_lexicon():
    assert {name: colour_of(f"the {name} block") for name in COLORS} == {name: COLOUR_INDEX[name] for name in COLORS}


def test_question_colours_name_the_subject_and_the_object():
    got = question_colours(
        [
            "Question: Is the red block on the blue block? Answer:",
            "Question: Is the robot holding the lime block? Answer:",
            "Question: Is the green block on the table? Answer:",
            "Question: Is there any obstacle in the front? Answer:",
        ]
    )
    assert got.tolist() == [
        [COLOUR_INDEX["red"], COLOUR_INDEX["blue"]],
        [COLOUR_INDEX["lime"], NO_COLOUR],
        [COLOUR_INDEX["green"], NO_COLOUR],
        [NO_COLOUR, NO_COLOUR],
    ]
    assert question_colours([]).shape == (0, 2)


def test_object_words_are_grounded_by_their_colour_only_with_weights_that_ask_for_it():
    from language.scenes import ROOM_DISTRACTORS, TRAINING_FOODS, UNSEEN_FOODS
    from services.detector.compact.grounding import OBJECT_COLOURS

    questions = [
        "Question: Is the robot holding the apple? Answer:",
        "Question: Is the green apple on the plate? Answer:",
        "Question: Is the carrot on the plate? Answer:",
        "Question: Is the robot holding the blue cup? Answer:",
        "Question: Is the red box on place b? Answer:",
        "Question: Is the red block on the table? Answer:",
    ]
    grounded = question_colours(questions, OBJECT_COLOURS)
    assert grounded.tolist() == [
        [COLOUR_INDEX["red"], NO_COLOUR],
        [COLOUR_INDEX["green"], COLOUR_INDEX["white"]],  # a colour word in the phrase wins over 'apple'
        [COLOUR_INDEX["orange"], COLOUR_INDEX["white"]],
        [COLOUR_INDEX["blue"], NO_COLOUR],
        [COLOUR_INDEX["red"], NO_COLOUR],
        [COLOUR_INDEX["red"], NO_COLOUR],
    ]
    # colour words only (the tabletop's weights): what the table adds is gone, colour words stay
    assert question_colours(questions).tolist() == [
        [NO_COLOUR, NO_COLOUR],
        [COLOUR_INDEX["green"], NO_COLOUR],
        [NO_COLOUR, NO_COLOUR],
        [COLOUR_INDEX["blue"], NO_COLOUR],
        [COLOUR_INDEX["red"], NO_COLOUR],
        [COLOUR_INDEX["red"], NO_COLOUR],
    ]
    every_object = [*TRAINING_FOODS, *UNSEEN_FOODS, *ROOM_DISTRACTORS, "plate"]
    assert all(colour_of(f"the {name}", tuple(OBJECT_COLOURS.items())) != NO_COLOUR for name in every_object)
    with pytest.raises(ValueError, match="not in the colour lexicon"):
        CompactConfig(architecture="object", object_colours={"apple": "scarlet"})


def test_object_net_learns_the_synthetic_task(trained, encoder):
    root, out, record = trained
    assert record["val_balanced_accuracy"] >= 0.9, record["history"]
    assert isinstance(load_compact(out), ObjectNet)
    det = CompactDetector(DetectorSettings(backend="compact", model=str(out)), encoder=encoder)
    report = evaluate(det, root, "test")
    assert report["TPR"] >= 0.9 and report["TNR"] >= 0.9, report


def test_colours_never_seen_in_training_keep_their_lexicon_prototype(trained):
    _, out, _ = trained
    model = load_compact(out)
    offsets = model.colour_offset.detach()
    seen = [COLOUR_INDEX[c] for c in COLOURS]
    unseen = [i for i in range(len(offsets)) if i not in seen]
    assert offsets[seen].abs().sum() > 0, "training moves the prototypes of the colours it saw"
    assert offsets[unseen].abs().sum() == 0, "a colour absent from training keeps the shared lexicon → render map"


def test_training_recolours_the_prototypes_as_it_recolours_the_frame():
    from services.detector.training.train_compact import augment

    model = build_compact(SMALL)
    rgb = torch.tensor([0.8, 0.3, 0.1])
    images = (rgb * 255).round().to(torch.uint8).view(1, 3, 1, 1).expand(4, 3, 8, 8).contiguous()
    recoloured, maps = augment(images, 0, torch.Generator().manual_seed(1), hue_p=1.0)
    assert not torch.allclose(recoloured[0, :, 0, 0], recoloured[1, :, 0, 0]), "each frame is recoloured its own way"
    with torch.no_grad():
        model.colour_transform.weight.copy_(torch.eye(3))
        model.colour_transform.bias.zero_()
        model.colour_offset[0] = torch.tensor([0.05, -0.02, 0.01])
        model.lexicon[0] = (rgb * 255).round() / 255 - model.colour_offset[
            0
        ]  # entry 0's prototype is the frame's colour
        protos = model.colour_prototypes(torch.zeros(4, 2, dtype=torch.long), maps)
    torch.testing.assert_close(protos[:, 0], recoloured[:, :, 0, 0], atol=1e-5, rtol=0)


def test_batched_answers_equal_one_question_at_a_time(trained, encoder):
    _, out, _ = trained
    det = CompactDetector(DetectorSettings(backend="compact", model=str(out)), encoder=encoder)
    questions = [f"Question: Is the robot holding the {c} block? Answer:" for c in COLOURS]
    frame = synthetic_frame(np.random.default_rng(5), "blue")
    batched = det.answer(frame, questions)
    single = [det.answer(frame, [q])[0] for q in questions]
    np.testing.assert_allclose(batched, single, atol=1e-5)
    assert int(np.argmax(batched)) == list(COLOURS).index("blue")


def test_object_net_save_and_load_round_trip_is_exact(tmp_path):
    model = build_compact(SMALL).eval()
    save_compact(model, tmp_path)
    loaded = load_compact(tmp_path)
    x, t = torch.rand(2, 3, 32, 32), torch.randn(2, 3 * 384)
    colours = torch.tensor([[0, 2], [1, NO_COLOUR]])
    torch.testing.assert_close(model(x, t, colours), loaded(x, t, colours))
    with pytest.raises(ValueError, match="colours"):
        model(x, t)


def test_an_unknown_architecture_is_refused_with_the_valid_names(tmp_path):
    save_compact(build_compact(SMALL), tmp_path)
    config = json.loads((tmp_path / "compact.json").read_text())
    (tmp_path / "compact.json").write_text(json.dumps({**config, "architecture": "transformer"}))
    with pytest.raises(ValueError, match="film, object, relation"):
        load_compact(tmp_path)


def test_training_can_continue_a_saved_model_and_records_where_it_started(trained, encoder, tmp_path):
    root, out, record = trained
    continued = train(
        root,
        tmp_path,
        CompactConfig(),
        TrainRecipe(epochs=1, frames_per_batch=12, lr=1e-3, threads=1),
        encoder=encoder,
        init=out,
    )
    model = load_compact(tmp_path)
    assert isinstance(model, ObjectNet) and model.config.image_size == SMALL.image_size, "the saved model's config wins"
    assert model.config.training["init"]["from"] == str(out)
    assert model.config.training["init"]["best_epoch"] == record["best_epoch"]
    assert continued["val_balanced_accuracy"] >= 0.9
    torch.testing.assert_close(model.text_mean, load_compact(out).text_mean)  # the standardisation it was trained under


def test_model_input_cuts_the_views_and_crops_only_the_first():
    from services.detector.compact.image import FrameShapeError, model_input

    front = np.zeros((40, 40, 3), np.uint8)
    front[:20] = 200  # the top half, which the crop keeps
    wrist = np.full((40, 40, 3), 50, np.uint8)
    x = model_input(np.concatenate([front, wrist], axis=1), 20, crop=(0.0, 0.0, 0.5, 1.0), views=2)
    assert x.shape == (20, 20, 6)
    assert (x[..., :3] == 200).all() and (x[..., 3:] == 50).all()
    with pytest.raises(FrameShapeError, match="2 camera views side by side"):
        model_input(front, 20, views=2)


async def test_two_view_objectnet_answers_from_the_second_view(tmp_path, encoder):
    """The first view never shows what is held, so all it learns it learns from the second."""
    from dataclasses import replace

    from schemas.detector import DetectRequest
    from services.common.errors import ServiceError
    from services.detector.detection import Detector
    from services.detector.frames import encode_frame

    root = write_synthetic_dataset(tmp_path, {"train": 240, "val": 40}, views=2)
    config = replace(SMALL, views=2)
    record = train(
        root,
        root / "weights",
        config,
        TrainRecipe(epochs=12, frames_per_batch=12, lr=5e-3, shift_px=1, threads=1),
        encoder=encoder,
    )
    assert record["val_balanced_accuracy"] >= 0.9, record["history"]

    settings = DetectorSettings(backend="compact", model=str(root / "weights"))
    detector = Detector(CompactDetector(settings, encoder=encoder), settings)
    rng = np.random.default_rng(11)
    frame = np.concatenate([synthetic_frame(rng, None), synthetic_frame(rng, "blue")], axis=1)
    answers = (
        await detector.detect(
            encode_frame(frame, "png"),
            DetectRequest(constraints=["The robot is holding blue block", "The robot is holding red block"]),
        )
    ).answers
    assert [a.satisfied for a in answers] == [True, False]
    with pytest.raises(ServiceError) as refused:
        await detector.detect(
            encode_frame(synthetic_frame(rng, "blue"), "png"),
            DetectRequest(constraints=["The robot is holding blue block"]),
        )
    assert refused.value.status == 422 and "front+wrist" in refused.value.detail


def test_several_views_need_the_object_architecture():
    with pytest.raises(ValueError, match="views=2"):
        CompactConfig(views=2)
