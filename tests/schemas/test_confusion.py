"""The one confusion type (C.3): positive = the constraint is satisfied."""

import pytest

from schemas.confusion import Confusion
from schemas.orchestrator import EpisodeResult


def test_add_counts_each_cell_by_the_papers_definitions():
    c = Confusion()
    c.add(True, True)  # satisfied, and it is: TP
    c.add(False, False)  # a violation caught: TN
    c.add(True, False)  # a violation missed: FP
    c.add(False, True)  # a needless re-plan: FN
    c.add(False, True)
    assert (c.tp, c.tn, c.fp, c.fn, c.n) == (1, 1, 1, 2, 5)
    assert c.tpr == pytest.approx(1 / 3)
    assert c.tnr == pytest.approx(1 / 2)


def test_sum_and_rates_where_the_paper_writes_na():
    total = sum([Confusion(tp=2, fn=1), Confusion(tn=3, fp=1)], Confusion())
    assert total == Confusion(tp=2, tn=3, fp=1, fn=1)
    assert Confusion(tp=4).tnr is None
    assert Confusion(tp=4).as_dict() == {
        "TP": 4,
        "TN": 0,
        "FP": 0,
        "FN": 0,
        "TPR": 1.0,
        "TNR": None,
        "PPV": 1.0,
        "NPV": None,
        "n": 4,
    }


def test_it_is_the_type_an_episode_result_carries_on_the_wire():
    assert EpisodeResult.model_fields["detector_confusion"].annotation is Confusion
    assert Confusion.model_validate({"tp": 1, "tn": 2, "fp": 3, "fn": 4}).n == 10
