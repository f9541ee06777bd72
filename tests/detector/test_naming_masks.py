"""Naming masks (CompactConfig.colour_masks = "naming"): a pixel belongs to the colour word nearest it in
the colour table, so a gold block lit brighter than the table's gold is still gold and a yellow block
beside it is not; the masks of the table's colours share every pixel out; a recoloured frame with its
words still gets the same answers."""

import math

import pytest
import torch

from services.detector.compact.config import CompactConfig
from services.detector.compact.grounding import COLOUR_INDEX, COLOUR_NAMES
from services.detector.compact.model import build_compact, load_compact, save_compact
from tests.detector.test_relation_net import SMALL, answers, hue_rotation, mid_range

NAMING = CompactConfig(**{**SMALL.__dict__, "colour_table": "xkcd", "colour_masks": "naming"})
SIMILARITY = CompactConfig(**{**NAMING.__dict__, "colour_masks": "similarity"})


def masks_of(model, frame: torch.Tensor, words: list[str]) -> torch.Tensor:
    """[len(words), S/4 · S/4]: each word's mask over a frame [3, S, S] (before objectness)."""
    packed = model.encode_image(frame[None])[:, : 3 * model.downsample**2]
    colours = torch.tensor([[COLOUR_INDEX[w], -1] for w in words])
    with torch.no_grad():
        return model._colour_masks(packed, colours, torch.zeros(len(words), dtype=torch.long), None)[:, 0]


def identity_colours(model, width: float = 0.15) -> None:
    """The table's values as rendered colours (no learnt map), a mask width of ``width``."""
    with torch.no_grad():
        model.colour_transform.weight.copy_(torch.eye(3))
        model.colour_transform.bias.zero_()
        model.log_width.fill_(math.log(width))


def test_a_pixel_is_named_by_the_nearest_colour_of_the_table_however_far_the_light_moved_it():
    """Left: a gold block in light that moved it away from the table's gold (still nearer gold than any
    other colour); right: a yellow block. By closeness the gold word covers a third of the lit gold
    block, and what the network reads as its visible area shrinks with the light; by naming it is whole."""
    gold_lit = torch.tensor([219, 180, 12]) / 255 + torch.tensor([0.08, 0.08, 0.06])  # xkcd gold, brighter
    yellow = torch.tensor([1.00, 1.00, 0.08])  # xkcd yellow
    frame = torch.empty(3, 32, 32)
    frame[:, :, :16] = gold_lit[:, None, None]
    frame[:, :, 16:] = yellow[:, None, None]
    left, right = torch.arange(64).view(8, 8)[:, :4].flatten(), torch.arange(64).view(8, 8)[:, 4:].flatten()
    by_closeness, by_name = build_compact(SIMILARITY).eval(), build_compact(NAMING).eval()
    identity_colours(by_closeness, width=0.086)  # the width the committed RelationNet learnt
    identity_colours(by_name, width=0.086)
    near = masks_of(by_closeness, frame, ["gold"])[0]
    assert near[left].max() < 0.5 and near[right].max() < 0.01
    gold, named_yellow = masks_of(by_name, frame, ["gold", "yellow"])
    assert gold[left].min() > 0.8 and gold[right].max() < 0.01
    assert named_yellow[right].min() > 0.99 and named_yellow[left].max() < 0.2


def test_the_masks_of_the_tables_colours_share_every_pixel_out():
    model = build_compact(NAMING).eval()
    identity_colours(model, width=0.2)
    frame = torch.rand(3, 32, 32, generator=torch.Generator().manual_seed(5))
    distinct = [COLOUR_NAMES[i] for i in model.distinct_colours.tolist()]
    assert "gray" in distinct and "grey" not in distinct, "one colour, two names: counted once"
    torch.testing.assert_close(masks_of(model, frame, distinct).sum(0), torch.ones(64))
    # 'grey' names what 'gray' names
    torch.testing.assert_close(*masks_of(model, frame, ["gray", "grey"]))


@pytest.mark.parametrize("angle", [0.7, -2.6])
def test_a_frame_recoloured_with_its_words_gets_the_same_answers_with_naming_masks(angle):
    """Training recolours frames and the words' colours alike; the naming masks recolour the whole
    table with them, so RelationNet stays colour-blind but for its masks."""
    frames = 0.25 + 0.5 * torch.rand(2, 3, 32, 32, generator=torch.Generator().manual_seed(1))
    rotation = hue_rotation(angle)
    rotated = torch.einsum("ij,bjhw->bihw", rotation[:, :3], frames)
    model = build_compact(NAMING).eval()
    mid_range(model)
    torch.testing.assert_close(answers(model, rotated, rotation), answers(model, frames, None), atol=1e-4, rtol=0)


def test_weights_say_how_their_masks_read_a_pixel(tmp_path):
    model = build_compact(NAMING)
    save_compact(model, tmp_path / "w")
    assert load_compact(tmp_path / "w").config.colour_masks == "naming"
    assert CompactConfig().colour_masks == "similarity", "weights saved before the option read pixels by closeness"
    with pytest.raises(ValueError, match="colour_masks 'hue'"):
        CompactConfig(colour_masks="hue")
