"""Theorem 1's corrected prediction (docs/theory.md "Measured mode") on hand-made episode records."""

import pytest

from evaluation.measured import (
    conditional_residuals,
    conditional_saving,
    corrected_saving,
    detection_probability,
    other_misalignments_term,
    recovery_term,
    settle_wait_term,
)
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


PICK_PLACE = [("Pick the red block", 0.0, 1.0), ("Place the red block in the fixture", 1.0, 3.0)]


def test_the_settle_wait_is_paid_per_drop_caught_mid_step_where_the_effect_is_asked():
    # the place holds 1.0-2.5 s; caught mid-step where e − τ > δ = 0.3: all 1.5 s of the hold;
    # each such drop costs the 0.2 s wait before the effect check: −p_d λ w · 1.5
    result = _episode(PICK_PLACE, [("grasped", 0.5), ("released", 2.5)])
    assert settle_wait_term([result], lam=0.2, p_d=0.5, reaction_s=0.3, wait_s=0.2) == pytest.approx(
        -0.5 * 0.2 * 0.2 * 1.5
    )
    # a pick that began holding asks no effect after its "holding" violation: no wait
    repick = _episode([("Pick the red block", 0.0, 1.0), ("Pick the red block", 1.0, 2.0)], [("grasped", 0.5)])
    assert settle_wait_term([repick], lam=0.2, p_d=1.0, reaction_s=0.3, wait_s=0.2) == 0.0


def test_the_conditional_saving_counts_the_drops_that_happened():
    # a drop at 1.5 s in the place (ends 3.0 s) saves 3.0 − 1.5 − δ − w = 1.0 s; one in the pick's
    # lift (0.8 s) and one within δ of a step's end save nothing
    place_drop = _episode(PICK_PLACE, [("grasped", 0.5), ("drop", 1.5)])
    lift_drop = _episode(PICK_PLACE, [("grasped", 0.5), ("drop", 0.8)])
    late_drop = _episode(PICK_PLACE, [("grasped", 0.5), ("drop", 2.8)])
    got = conditional_saving([place_drop, lift_drop, late_drop], p_d=0.9, reaction_s=0.3, wait_s=0.2)
    assert got == pytest.approx(0.9 * 1.0 / 3)


def _result(exec_time, steps, events, violations=()):
    return {
        "exec_time_s": exec_time,
        **_episode(steps, events),
        "violations": [{"raised_at_s": r, "detection_time_s": d} for r, d in violations],
    }


def test_p_d_is_the_share_of_drops_detected_not_of_every_misalignment():
    # a drop at 1.5 s detected 0.3 s later; a place-noise collapse never raised as a violation
    # is no part of λ: p_d = 1, where the share of all events would be 1/2
    ours = _result(3.0, PICK_PLACE, [("grasped", 0.5), ("drop", 1.5), ("collapse", 2.9)], violations=[(1.8, 0.3)]) | {
        "misalignment_events": 2,
        "detection_times_s": [0.3],
    }
    assert detection_probability([ours]) == 1.0
    missed = ours | {"violations": []}
    assert detection_probability([missed]) == 0.0
    no_drop = {"ground_truth": [], "misalignment_events": 2, "detection_times_s": [0.1]}
    assert detection_probability([no_drop]) == 0.5


def test_steps_after_an_abort_and_pairs_without_a_drop_are_separate_measured_terms():
    # pair 1: a drop; IM's steps after it take 0.4 s longer. pair 2: no drop, IM 1.0 s slower
    # (a collapse handled differently). Both per pair both solved (2 pairs).
    im_drop = _result(5.0, [*PICK_PLACE, ("Pick the red block", 3.0, 4.4)], [("grasped", 0.5), ("drop", 1.5)])
    ours_drop = _result(
        4.0,
        [*PICK_PLACE[:1], ("Place the red block in the fixture", 1.0, 1.8), ("Pick the red block", 2.0, 3.0)],
        [("grasped", 0.5), ("drop", 1.5)],
    )
    im_none = _result(7.0, PICK_PLACE, [("grasped", 0.5), ("collapse", 2.9)])
    ours_none = _result(6.0, PICK_PLACE, [("grasped", 0.5), ("collapse", 2.9)])
    pairs = [(im_drop, ours_drop), (im_none, ours_none)]
    assert recovery_term(pairs) == pytest.approx(0.4 / 2)
    assert other_misalignments_term(pairs) == pytest.approx(1.0 / 2)
    assert recovery_term([]) is None and other_misalignments_term([]) is None


def test_the_residual_at_the_drops_that_happened_is_what_the_model_gets_wrong_per_pair():
    # IM: a drop at 1.5 s in the place (ends 3.0 s), then a 1.4 s re-pick; DoReMi aborted at 1.8 s,
    # waited 0.2 s, re-picked 2.0-3.0 s. Predicted: 3.0 − 1.5 − 0.3 − 0.2 = 1.0 s plus the measured
    # 0.4 s of the re-pick; measured 4.4 − 3.0 = 1.4 s: residual 0. DoReMi 0.1 s slower: residual −0.1.
    im = _result(4.4, [*PICK_PLACE, ("Pick the red block", 3.0, 4.4)], [("grasped", 0.5), ("drop", 1.5)])
    steps = [PICK_PLACE[0], ("Place the red block in the fixture", 1.0, 1.8), ("Pick the red block", 2.0, 3.0)]
    ours = _result(3.0, steps, [("grasped", 0.5), ("drop", 1.5)])
    slower = ours | {"exec_time_s": 3.1}
    got = conditional_residuals([(im, ours), (im, slower)], p_d=1.0, reaction_s=0.3, wait_s=0.2)
    assert got == pytest.approx([0.0, -0.1])
