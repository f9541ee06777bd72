"""RelationNet: colour-blind but for the masks — the property by construction, the synthetic task, save/load."""

import math

import pytest
import torch

from services.detector.backends.compact import CompactDetector
from services.detector.compact.config import CompactConfig
from services.detector.compact.model import build_compact, load_compact, save_compact
from services.detector.compact.relation_net import RelationNet
from services.detector.config import DetectorSettings
from services.detector.training.evaluate import evaluate
from services.detector.training.train_compact import TrainRecipe, train
from tests.detector.synthetic import write_synthetic_dataset

SMALL = CompactConfig(image_size=32, stem_channels=(8, 16, 16), text_hidden=32, head_hidden=16, architecture="relation")


def hue_rotation(angle: float) -> torch.Tensor:
    """[3, 4] affine map: a rotation of RGB about the grey axis, which keeps every pixel's mean."""
    axis = torch.full((3,), 1.0 / math.sqrt(3))
    cross = torch.tensor([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    rotation = (
        math.cos(angle) * torch.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * torch.outer(axis, axis)
    )
    return torch.cat([rotation, torch.zeros(3, 1)], dim=1)


def answers(model, frames: torch.Tensor, colour_map: torch.Tensor | None) -> torch.Tensor:
    gen = torch.Generator().manual_seed(3)
    text = torch.randn(4, 3 * 384, generator=gen)
    colours = torch.tensor([[0, 1], [2, -1], [17, 16], [20, 5]])  # red on green, blue alone, teal on maroon …
    index = torch.tensor([0, 0, 1, 1])
    with torch.no_grad():
        maps = None if colour_map is None else colour_map.expand(len(frames), 3, 4)
        return model.answer_logits(model.encode_image(frames), text, colours, index, colour_map=maps)


def description(model, frames: torch.Tensor, colour_map: torch.Tensor | None) -> torch.Tensor:
    """What the head reads of each question: the view's description (before the question's embedding)."""
    colours, index = torch.tensor([[0, 1], [16, 17]]), torch.tensor([0, 1])
    with torch.no_grad():
        maps = None if colour_map is None else colour_map.expand(len(index), 3, 4)
        return model._describe_view(model.encode_image(frames), colours, index, maps)


def mid_range(model) -> None:
    """Prototypes and frames kept inside [0.25, 0.75], where a hue rotation clamps nothing."""
    with torch.no_grad():
        model.colour_transform.weight.copy_(0.5 * torch.eye(3))
        model.colour_transform.bias.fill_(0.25)


@pytest.mark.parametrize("angle", [0.7, 2.0, -2.6])
def test_a_frame_recoloured_with_its_words_gets_the_same_answers(angle):
    """Rotate every colour of the frame and of the words' prototypes alike (as a palette never seen
    would): RelationNet answers as before, to float precision; ObjectNet, whose backbone reads RGB, does not."""
    frames = 0.25 + 0.5 * torch.rand(2, 3, 32, 32, generator=torch.Generator().manual_seed(1))
    rotation = hue_rotation(angle)
    rotated = torch.einsum("ij,bjhw->bihw", rotation[:, :3], frames)
    assert rotated.min() >= 0 and rotated.max() <= 1
    relation = build_compact(SMALL).eval()
    mid_range(relation)
    torch.testing.assert_close(answers(relation, rotated, rotation), answers(relation, frames, None), atol=1e-4, rtol=0)
    object_net = build_compact(CompactConfig(**{**SMALL.__dict__, "architecture": "object"})).eval()
    mid_range(object_net)
    torch.testing.assert_close(description(relation, rotated, rotation), description(relation, frames, None))
    changed = (description(object_net, rotated, rotation) - description(object_net, frames, None)).abs().amax()
    assert changed > 1e-3, "ObjectNet's features see the hue"  # the check can fail: the same test, another net


def test_relation_net_has_no_per_colour_correction_and_reads_one_view():
    model = build_compact(SMALL)
    assert isinstance(model, RelationNet)
    assert not any("colour_offset" in name for name in model.state_dict())
    assert model.backbone[0][0].in_channels == 1, "the backbone reads intensity only"
    with pytest.raises(ValueError, match="views=2: one view"):
        CompactConfig(**{**SMALL.__dict__, "views": 2})


def test_relation_net_learns_the_synthetic_task_and_round_trips(tmp_path, encoder):
    root = write_synthetic_dataset(tmp_path / "data", {"train": 240, "val": 40, "test": 40})
    out = tmp_path / "weights"
    record = train(
        root, out, SMALL, TrainRecipe(epochs=12, frames_per_batch=12, lr=5e-3, shift_px=1, threads=1), encoder=encoder
    )
    assert record["val_balanced_accuracy"] >= 0.9, record["history"]
    loaded = load_compact(out)
    assert isinstance(loaded, RelationNet)
    det = CompactDetector(DetectorSettings(backend="compact", model=str(out)), encoder=encoder)
    report = evaluate(det, root, "test")
    assert report["TPR"] >= 0.9 and report["TNR"] >= 0.9, report
    save_compact(loaded, tmp_path / "again")
    x, t, colours = torch.rand(2, 3, 32, 32), torch.randn(2, 3 * 384), torch.tensor([[0, 2], [1, -1]])
    torch.testing.assert_close(loaded(x, t, colours), load_compact(tmp_path / "again")(x, t, colours))


def test_a_warm_started_relation_net_reads_a_grey_frame_as_its_objectnet_did():
    from services.detector.compact.relation_net import warm_start

    source = build_compact(CompactConfig(**{**SMALL.__dict__, "architecture": "object"})).eval()
    with torch.no_grad():
        for p in source.parameters():
            p.normal_(0.0, 0.3)
    model = build_compact(SMALL).eval()
    fresh = warm_start(model, source)
    assert fresh and all(name.startswith("relation.") for name in fresh), fresh
    grey = torch.rand(2, 1, 32, 32).expand(2, 3, 32, 32)
    torch.testing.assert_close(model.encode_image(grey), source.encode_image(grey))
    width = source.head[0].weight.shape[1]
    torch.testing.assert_close(model.head[0].weight[:, :width], source.head[0].weight)
    assert (model.head[0].weight[:, width:] == 0).all(), "the relation branch's columns start at zero"
    xkcd = build_compact(CompactConfig(**{**SMALL.__dict__, "colour_table": "xkcd"}))
    warm_start(xkcd, source)
    assert not torch.allclose(xkcd.lexicon, source.lexicon), "the new net keeps its own colour table"


def test_warm_start_takes_an_objectnet_into_a_relation_net_only(tmp_path, encoder):
    root = write_synthetic_dataset(tmp_path / "data", {"train": 24, "val": 8})
    save_compact(build_compact(SMALL), tmp_path / "relation")
    with pytest.raises(ValueError, match="from an ObjectNet"):
        train(
            root,
            tmp_path / "out",
            SMALL,
            TrainRecipe(epochs=1, threads=1),
            encoder=encoder,
            warm_start=tmp_path / "relation",
        )
    with pytest.raises(ValueError, match="not both"):
        train(
            root, tmp_path / "out", SMALL, TrainRecipe(epochs=1, threads=1), encoder=encoder, init=root, warm_start=root
        )


def test_the_xkcd_colour_table_is_the_surveys_and_weights_name_theirs():
    from matplotlib.colors import XKCD_COLORS

    from services.detector.compact.grounding import COLOUR_NAMES, XKCD, lexicon_rgb

    assert set(XKCD) == set(COLOUR_NAMES)
    for name, rgb in XKCD.items():
        assert "#{:02x}{:02x}{:02x}".format(*rgb) == XKCD_COLORS["xkcd:" + ("grey" if name == "gray" else name)], name
    model = build_compact(CompactConfig(**{**SMALL.__dict__, "colour_table": "xkcd"}))
    torch.testing.assert_close(model.lexicon, lexicon_rgb("xkcd"))
    assert not torch.allclose(lexicon_rgb("xkcd"), lexicon_rgb("css"))
    with pytest.raises(ValueError, match="colour_table 'pantone'"):
        CompactConfig(colour_table="pantone")
