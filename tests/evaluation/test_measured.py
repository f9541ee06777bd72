"""Theorem 1's corrected prediction (docs/theory.md "Measured mode") on hand-made episode records."""

import pytest

from evaluation.measured import corrected_saving
from evaluation.theory import SkillModel, closed_form_time_saving


def _episode(steps, events):
    return {
        "steps": [{"skill": s, "started_s": a, "ended_s": b} for s, a, b in steps],
        "ground_truth": [{"kind": k, "sim_time_s": t, "object": "red block"} for k, t in events],
    }


def test_a_step_held_throughout_gives_eq_2_without_its_negative_tail():
    # one 2 s step that starts holding and keeps holding to its end: eq. (2) with σ = 0, except
    # that a drop in the step's last δ costs DoReMi nothing (the step-end check finds it as IM
    # does), where eq. (2) charges it: + p_d λ δ² / 2
    result = _episode(
        [("Pick the red block", 0.0, 1.0), ("Place the red block in the fixture", 1.0, 3.0)], [("grasped", 0.5)]
    )
    got = corrected_saving([result], lam=0.3, p_d=0.9, reaction_s=0.2)
    eq2 = closed_form_time_saving(SkillModel(mu=2.0, sigma=0.0, lam=0.3, p_d=0.9, dt=0.2))
    assert got == pytest.approx(eq2 + 0.9 * 0.3 * 0.2**2 / 2)


def test_only_the_held_part_of_a_step_that_began_holding_counts():
    # the pick's lift (0.5-1.0 s) is found at the pick's end by both policies: no saving there;
    # the place holds 1.0-2.5 s and ends at 3.0 s: ∫_0^1.5 (2 − τ − 0.3) dτ = 1.5·1.7 − 1.5²/2
    result = _episode(
        [("Pick the red block", 0.0, 1.0), ("Place the red block in the fixture", 1.0, 3.0)],
        [("grasped", 0.5), ("released", 2.5)],
    )
    got = corrected_saving([result], lam=0.2, p_d=1.0, reaction_s=0.3)
    assert got == pytest.approx(0.2 * (1.5 * 1.7 - 1.5**2 / 2))


def test_a_drop_closer_to_the_end_than_the_reaction_saves_nothing():
    result = _episode([("Pick", 0.0, 1.0), ("Place", 1.0, 1.25)], [("grasped", 0.5), ("released", 1.2)])
    assert corrected_saving([result], lam=0.3, p_d=1.0, reaction_s=0.3) == 0.0
    assert corrected_saving([{"steps": [], "ground_truth": []}], lam=0.3, p_d=1.0, reaction_s=0.3) is None
