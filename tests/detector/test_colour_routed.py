"""The compact backend's colour routing: the default's weights for the colours they learnt, RelationNet for the rest."""

import random

import pytest
import torch

from services.detector.backends.colour_routed import ColourRoutedDetector, align, compact_detector
from services.detector.backends.compact import CompactDetector, trained_colours
from services.detector.compact.config import CompactConfig
from services.detector.compact.grounding import COLOUR_INDEX
from services.detector.compact.model import build_compact
from services.detector.config import DEFAULT_COMPACT_WEIGHTS, DEFAULT_OTHER_COLOURS_WEIGHTS, DetectorSettings
from services.detector.dataset.checksums import COMMITTED_SPLITS
from services.detector.dataset.format import iter_frames, load_frames, read_split
from services.detector.operating_point import is_violated

SMALL = CompactConfig(image_size=32, stem_channels=(8, 16, 16), text_hidden=32, head_hidden=16, architecture="object")


@pytest.mark.parametrize(("point_from", "point_to"), [(0.91, 0.87), (0.6, 0.95), (0.5, 0.8), (0.87, 0.87)])
def test_align_keeps_every_decision_of_the_other_models_point(point_from, point_to):
    rng = random.Random(0)
    ps = [rng.random() for _ in range(2000)] + [0.0, 1.0, 0.5]
    ps = [p for p in ps if min(abs(p - point_from), abs(p - (1 - point_from))) > 1e-9]
    aligned = align(ps, point_from, point_to)
    for p, q in zip(ps, aligned, strict=True):
        for negated in (False, True):
            assert is_violated(q, negated, point_to) == is_violated(p, negated, point_from), (p, q, negated)
    order = sorted(range(len(ps)), key=ps.__getitem__)
    assert [aligned[i] for i in order] == sorted(aligned), "the map is monotone"
    assert align([0.0, 1.0], point_from, point_to) == [0.0, 1.0]
    with pytest.raises(ValueError, match="below 0.5"):
        align([0.5], 0.4, 0.87)


def test_trained_colours_are_the_ones_with_a_learnt_correction():
    model = build_compact(SMALL)
    assert trained_colours(model) == frozenset()
    with torch.no_grad():
        model.colour_offset[COLOUR_INDEX["red"]] = 0.01
        model.colour_offset[COLOUR_INDEX["teal"], 2] = -0.02
    assert trained_colours(model) == {COLOUR_INDEX["red"], COLOUR_INDEX["teal"]}
    assert trained_colours(build_compact(CompactConfig(**{**SMALL.__dict__, "architecture": "relation"}))) is None


@pytest.fixture(scope="module")
def routed() -> ColourRoutedDetector:
    backend = compact_detector(DetectorSettings(throughput_probe=False))
    assert isinstance(backend, ColourRoutedDetector)
    return backend


def _frame(split: str, index: int = 0):
    root = COMMITTED_SPLITS / "tabletop"
    rows = read_split(root, split)
    frame, group = list(iter_frames(rows))[index]
    return load_frames(root, group)[frame], [r.question for r in group]


def test_the_default_routes_a_frame_by_the_colours_its_questions_name(routed):
    seen, unseen = _frame("test"), _frame("unseen")
    assert sorted(routed.trained.trained_colours) == sorted(
        COLOUR_INDEX[c] for c in ("red", "green", "blue", "yellow", "purple", "orange", "brown", "cyan", "gray", "pink")
    ), "v3's training palette, read from its weights"
    assert routed.routes([seen, unseen]) == [False, True]
    both = routed.answer_frames([seen, unseen, seen])
    # (a batch of several frames differs from a lone frame's forward in the last float bits)
    assert both[0] == pytest.approx(routed.trained.answer(*seen), abs=1e-6), "a seen-colour frame: v3's answer"
    assert both[2] == pytest.approx(both[0], abs=1e-6)
    other = routed.other
    expected = align(other.answer(*unseen), other.violation_confidence, routed.trained.violation_confidence)
    assert both[1] == pytest.approx(expected, abs=1e-6) and both[1] != pytest.approx(other.answer(*unseen), abs=1e-6)
    assert routed.model_id == f"{routed.trained.model_id}+{other.model_id}"
    assert routed.violation_confidence == routed.trained.violation_confidence


def test_one_model_answers_every_frame_when_asked_or_when_a_model_is_named():
    assert isinstance(compact_detector(DetectorSettings(other_colours_model="none")), CompactDetector)
    assert isinstance(compact_detector(DetectorSettings(model=str(DEFAULT_COMPACT_WEIGHTS))), CompactDetector)
    named = compact_detector(
        DetectorSettings(model=str(DEFAULT_COMPACT_WEIGHTS), other_colours_model=DEFAULT_OTHER_COLOURS_WEIGHTS)
    )
    assert isinstance(named, ColourRoutedDetector)
    relation = compact_detector(DetectorSettings(model=DEFAULT_OTHER_COLOURS_WEIGHTS, other_colours_model="none"))
    assert isinstance(relation, CompactDetector) and relation.trained_colours is None
    with pytest.raises(ValueError, match="other_colours_model is a compact weights folder"):
        DetectorSettings(backend="blip", other_colours_model=DEFAULT_OTHER_COLOURS_WEIGHTS)


def test_weights_of_another_scene_are_refused_for_the_other_colours():
    with pytest.raises(ValueError, match="reads room frames"):
        compact_detector(DetectorSettings(other_colours_model=str(DEFAULT_COMPACT_WEIGHTS / "room")))
