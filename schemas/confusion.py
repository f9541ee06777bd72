"""Detector accuracy with the paper's definitions (C.3, Tables 4 and 9): the one confusion type of
the project, carried in episode results and used by the recorder, the detector's evaluation and
calibration, and the evaluation reports.

Positive = the constraint is satisfied. TP: the detector says satisfied and it is; TN: it says
violated and it is (a violation caught); FP: it says satisfied but the constraint is violated
(a violation missed); FN: it says violated but the constraint holds (a needless re-plan).
"""

from schemas.base import WireModel


class Confusion(WireModel):
    """Detector answers against ground truth; positive = constraint satisfied (C.3)."""

    tp: int = 0
    tn: int = 0
    fp: int = 0
    fn: int = 0

    def add(self, predicted_satisfied: bool, truly_satisfied: bool) -> None:
        if predicted_satisfied and truly_satisfied:
            self.tp += 1
        elif not predicted_satisfied and not truly_satisfied:
            self.tn += 1
        elif predicted_satisfied:
            self.fp += 1
        else:
            self.fn += 1

    def __add__(self, other: "Confusion") -> "Confusion":
        return Confusion(tp=self.tp + other.tp, tn=self.tn + other.tn, fp=self.fp + other.fp, fn=self.fn + other.fn)

    @property
    def n(self) -> int:
        return self.tp + self.tn + self.fp + self.fn

    @property
    def tpr(self) -> float | None:
        """TP / (TP + FN): how often normal conditions are recognised."""
        return _ratio(self.tp, self.tp + self.fn)

    @property
    def tnr(self) -> float | None:
        """TN / (TN + FP): how often violations are detected."""
        return _ratio(self.tn, self.tn + self.fp)

    @property
    def ppv(self) -> float | None:
        return _ratio(self.tp, self.tp + self.fp)

    @property
    def npv(self) -> float | None:
        return _ratio(self.tn, self.tn + self.fn)

    def as_dict(self) -> dict:
        """Counts and rates in the paper's table form (rates rounded; None where the paper writes N/A)."""
        rounded = {
            name: None if value is None else round(value, 4)
            for name, value in (("TPR", self.tpr), ("TNR", self.tnr), ("PPV", self.ppv), ("NPV", self.npv))
        }
        return {"TP": self.tp, "TN": self.tn, "FP": self.fp, "FN": self.fn, **rounded, "n": self.n}


def _ratio(num: int, den: int) -> float | None:
    """None where the paper writes N/A (no samples of that kind)."""
    return num / den if den else None
