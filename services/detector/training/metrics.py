"""Detector accuracy with the paper's definitions (C.3, Tables 4 and 9).

Positive = the constraint is satisfied. TP: the detector says satisfied and it is; TN: it says
violated and it is (a violation caught); FP: it says satisfied but the constraint is violated
(a violation missed); FN: it says violated but the constraint holds (a needless re-plan).
"""

from dataclasses import dataclass


@dataclass
class Confusion:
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

    @property
    def n(self) -> int:
        return self.tp + self.tn + self.fp + self.fn

    def as_dict(self) -> dict:
        return {
            "TP": self.tp, "TN": self.tn, "FP": self.fp, "FN": self.fn,
            "TPR": _rate(self.tp, self.tp + self.fn),  # TP / (TP + FN)
            "TNR": _rate(self.tn, self.tn + self.fp),  # TN / (TN + FP)
            "PPV": _rate(self.tp, self.tp + self.fp),  # TP / (TP + FP)
            "NPV": _rate(self.tn, self.tn + self.fn),  # TN / (TN + FN)
            "n": self.n,
        }


def _rate(num: int, den: int) -> float | None:
    """None where the paper writes N/A (no samples of that kind)."""
    return round(num / den, 4) if den else None
