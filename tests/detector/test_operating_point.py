"""The operating point: when P('yes') counts as a violation, how it is chosen, saved and served."""

import numpy as np
import pytest

from schemas.detector import DetectRequest
from services.detector.backends.base import DetectorBackend
from services.detector.config import DetectorSettings
from services.detector.detection import Detector
from services.detector.frames import encode_frame
from services.detector.operating_point import Scored, answer_is_yes, choose, confusion_at, is_violated, p_violated
from tests.detector.synthetic import synthetic_frame


def test_a_negated_constraint_is_violated_by_yes_and_a_plain_one_by_no():
    assert p_violated(0.2, negated=False) == pytest.approx(0.8)
    assert p_violated(0.2, negated=True) == pytest.approx(0.2)
    # symmetric rule: the more likely answer decides
    assert is_violated(0.2, False, 0.5) and not is_violated(0.8, False, 0.5)
    assert is_violated(0.8, True, 0.5) and not is_violated(0.2, True, 0.5)
    # asking for 90 % confidence keeps an uncertain 'no' from aborting the skill
    assert not is_violated(0.2, False, 0.9) and is_violated(0.05, False, 0.9)
    assert not is_violated(0.8, True, 0.9) and is_violated(0.95, True, 0.9)
    for p in (0.05, 0.2, 0.5, 0.8, 0.95):
        for negated in (False, True):
            for c in (0.5, 0.9):
                # the reported answer always agrees with the reported satisfied (answer 'yes' ⇔ satisfied for plain)
                assert answer_is_yes(p, negated, c) == ((not is_violated(p, negated, c)) != negated)


def _scores() -> list[Scored]:
    """20 satisfied plain constraints, 4 of them with an unsure P('yes') of 0.3; 20 violated, all P('yes') ≤ 0.15."""
    satisfied = [Scored(0.9, False, True)] * 16 + [Scored(0.3, False, True)] * 4
    violated = [Scored(0.05, False, False)] * 18 + [Scored(0.15, False, False)] * 2
    return satisfied + violated


def test_choose_moves_the_point_into_the_targets_region_on_the_split_it_is_given():
    scores = _scores()
    assert confusion_at(scores, 0.5).tpr == pytest.approx(0.8)  # the symmetric rule calls the unsure ones violated
    point = choose(scores, target_tpr=0.98, target_tnr=0.95)
    c = point["violation_confidence"]
    # P(violated) of the unsure satisfied is 0.7 and of the violated ≥ 0.85: any c in (0.7, 0.85] separates them
    assert 0.7 < c <= 0.85
    assert point["meets_targets"] and point["at_choice"]["TPR"] == 1.0 and point["at_choice"]["TNR"] == 1.0
    assert point["at_symmetric"]["TPR"] == 0.8
    # ties go to the point nearest the symmetric rule
    assert c == pytest.approx(0.71)


def test_choose_reports_a_point_short_of_the_targets_and_refuses_splits_it_cannot_measure():
    overlapping = [Scored(0.4, False, True)] * 10 + [Scored(0.4, False, False)] * 10
    point = choose(overlapping)
    assert not point["meets_targets"] and point["margin"] < 0
    with pytest.raises(ValueError, match="no labelled questions"):
        choose([])
    with pytest.raises(ValueError, match="both satisfied and violated"):
        choose([Scored(0.9, False, True)] * 5)
    with pytest.raises(ValueError, match="outside"):
        choose(_scores(), grid=[0.5, 1.0])


class FixedBackend(DetectorBackend):
    """P('yes') = 0.2 for every question, with a saved operating point of 0.9."""

    name, model_id, violation_confidence = "fixed", "fixed-0.2", 0.9

    def preprocess(self, frames):
        return [q for _, questions in frames for q in questions]

    def forward(self, inputs):
        return inputs

    def postprocess(self, outputs):
        return [0.2] * len(outputs)


async def test_the_service_runs_at_the_models_operating_point_unless_the_settings_say_otherwise():
    frame = encode_frame(synthetic_frame(np.random.default_rng(0), "red"), "png")
    request = DetectRequest(
        constraints=["The robot is holding the red block", "The robot is not holding the blue block"]
    )
    own = await Detector(FixedBackend(), DetectorSettings(backend="compact")).detect(frame, request)
    assert own.violation_confidence == 0.9
    # P(violated) 0.8 and 0.2: under 0.9 neither aborts; the answers agree with satisfied
    assert [(a.satisfied, a.answer) for a in own.answers] == [(True, "yes"), (True, "no")]
    symmetric = await Detector(FixedBackend(), DetectorSettings(backend="compact", violation_confidence=0.5)).detect(
        frame, request
    )
    assert symmetric.violation_confidence == 0.5
    assert [(a.satisfied, a.answer) for a in symmetric.answers] == [(False, "no"), (True, "no")]
    assert [a.p_yes for a in own.answers] == [a.p_yes for a in symmetric.answers] == [0.2, 0.2]

    class Uncalibrated(FixedBackend):
        violation_confidence = None

    assert Detector(Uncalibrated(), DetectorSettings(backend="compact")).violation_confidence == 0.5


def test_settings_refuse_an_operating_point_outside_the_unit_interval():
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="violation_confidence"):
            DetectorSettings(backend="compact", violation_confidence=bad)
