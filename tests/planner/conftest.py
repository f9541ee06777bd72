import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest

from schemas.planner import Feedback, HistoryEntry

D3_INSTRUCTION = "Stack blocks in the order of brown, red, and green"


@pytest.fixture
def d3_history() -> list[HistoryEntry]:
    """D.3's timeline up to the detector report during step 4 (paper's garbling written out)."""
    return [
        HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"]),
        HistoryEntry(
            step="Place the red block on the brown block", constraints=["The red block is on the brown block"]
        ),
        HistoryEntry(
            step="Pick the green block",
            constraints=["The robot is holding green block", "the red block is on the brown block"],
        ),
        HistoryEntry(
            step="Place the green block on the red block",
            constraints=["The red block is on the brown block", "the green block is on the red block"],
            feedback=[Feedback(kind="detector", text="the red block is not on the brown block")],
        ),
    ]
