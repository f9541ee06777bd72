"""When a detector's answer counts as a violation: the operating point on P(violated).

The models give P('yes') for the positive question (paper 4.3). A plain constraint is violated
on 'no', a negated one ('The robot is not holding meat') on 'yes', so

    P(violated) = 1 - P('yes')   for a plain constraint,
    P(violated) = P('yes')       for a negated one,

and a constraint is reported violated when P(violated) >= ``violation_confidence``. 0.5 is the
symmetric rule (the 'yes' and 'no' logits compared, as the paper does). A value above 0.5 asks for
more evidence before aborting a skill. The two errors do not cost the same in the loop: a
false violation (FN, C.3) aborts the running skill at the first tick that makes it, while a real
violation (a dropped block stays dropped) is asked about again every 0.2 s until one tick catches
it. Which point a model should run at is measured on its validation split by ``choose`` below and
saved with its weights (compact.json ``operating_point``); the service uses it unless
``DETECTOR_VIOLATION_CONFIDENCE`` says otherwise.
"""

from collections.abc import Iterable
from dataclasses import dataclass

from schemas.confusion import Confusion

SYMMETRIC = 0.5
# The project's bar on the held-out split (TPR >= 0.98, TNR >= 0.95; the paper's fine-tuned
# BLIP-2, Table 4: TPR 0.94-1.00, TNR 0.84-0.94).
TARGET_TPR, TARGET_TNR = 0.98, 0.95
GRID = tuple(round(0.05 + 0.01 * i, 2) for i in range(91))  # 0.05 … 0.95


def effective(setting: float | None, model: float | None) -> float:
    """The point to run at: the one asked for, else the model's own (saved with its weights), else 0.5."""
    if setting is not None:
        return setting
    return model if model is not None else SYMMETRIC


def p_violated(p_yes: float, negated: bool) -> float:
    return p_yes if negated else 1.0 - p_yes


def is_violated(p_yes: float, negated: bool, violation_confidence: float) -> bool:
    return p_violated(p_yes, negated) >= violation_confidence


def answer_is_yes(p_yes: float, negated: bool, violation_confidence: float) -> bool:
    """The answer that the reported ``satisfied`` implies (a negated constraint holds on 'no')."""
    return is_violated(p_yes, negated, violation_confidence) == negated


@dataclass(frozen=True)
class Scored:
    """One labelled question: the model's P('yes'), whether the constraint is negated, the truth."""

    p_yes: float
    negated: bool
    satisfied: bool


def confusion_at(scores: Iterable[Scored], violation_confidence: float) -> Confusion:
    confusion = Confusion()
    for s in scores:
        confusion.add(not is_violated(s.p_yes, s.negated, violation_confidence), s.satisfied)
    return confusion


def choose(
    scores: list[Scored], target_tpr: float = TARGET_TPR, target_tnr: float = TARGET_TNR, grid: Iterable[float] = GRID
) -> dict:
    """The grid point with the largest worst margin to both targets, min(TPR - target_tpr, TNR - target_tnr).

    It sits in the middle of the acceptable region where there is one and is the nearest point to
    it where there is not; ties go to the point nearest 0.5. Run it on a validation split, never
    on the split that is reported.
    """
    if not scores:
        raise ValueError("no labelled questions to choose an operating point from")
    best: tuple[float, float, Confusion] | None = None
    for c in sorted(grid, key=lambda v: abs(v - SYMMETRIC)):
        if not 0.0 < c < 1.0:
            raise ValueError(f"violation confidence {c} is outside (0, 1)")
        confusion = confusion_at(scores, c)
        if confusion.tpr is None or confusion.tnr is None:
            raise ValueError("an operating point needs both satisfied and violated constraints in the split")
        margin = min(confusion.tpr - target_tpr, confusion.tnr - target_tnr)
        if best is None or margin > best[0] + 1e-12:
            best = (margin, c, confusion)
    margin, c, confusion = best
    symmetric = confusion_at(scores, SYMMETRIC)
    return {
        "violation_confidence": c,
        "rule": f"max over c in [{min(grid):.2f}, {max(grid):.2f}] of min(TPR - {target_tpr}, TNR - {target_tnr})",
        "margin": round(margin, 4),
        "meets_targets": margin >= 0.0,
        "at_choice": confusion.as_dict(),
        "at_symmetric": symmetric.as_dict(),
    }
