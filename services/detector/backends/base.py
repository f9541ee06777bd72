"""The interface every detector backend implements.

A detection is three steps, as in transformers pipelines, over a batch of frames each with its
own questions (one frame for a lone request; several when the service batches requests that
arrived together, ``batching.py``): ``preprocess`` (the frames stacked, each prepared once, and
every question with the index of its frame), ``forward`` (one batched forward over all the
questions of all the frames) and ``postprocess`` (raw outputs → one P('yes') per question, frame
by frame in order).
"""

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from language import Predicate, question_for

FrameQuestions = tuple[np.ndarray, Sequence[str]]
"""A frame (H×W×3 uint8 RGB) and the questions asked of it ('Question: ... Answer:', paper 4.3)."""


class DetectorBackend(ABC):
    name: str
    model_id: str
    # The one scene whose frames the model was trained on (compact weights record it); None for a
    # general-purpose VLM. A request for another scene is refused unless allowed (detection.py).
    trained_scene: str | None = None
    # The sim camera (or '+'-joined views) whose frames the model reads; None: any single view.
    # /readyz reports it and the orchestrator's frame_camera 'auto' follows it.
    camera: str | None = None
    # The operating point measured on the model's validation split (operating_point.py); None: the
    # symmetric 0.5. DETECTOR_VIOLATION_CONFIDENCE overrides it.
    violation_confidence: float | None = None

    @abstractmethod
    def preprocess(self, frames: Sequence[FrameQuestions]) -> Any:
        """The frames stacked (each image prepared once) and their questions, each kept with its frame."""

    @abstractmethod
    def forward(self, inputs: Any) -> Any:
        """One batched forward over all questions of all the frames."""

    @abstractmethod
    def postprocess(self, outputs: Any) -> list[float]:
        """P('yes') per question: the first frame's questions in order, then the next frame's."""

    def check_frame(self, image: np.ndarray) -> None:
        """Raise FrameShapeError (compact/image.py) for a frame this model cannot read; any frame by default."""

    def answer_frames(self, frames: Sequence[FrameQuestions]) -> list[list[float]]:
        """P('yes') per question of each frame, in one forward; blocking, so the service calls it off
        the event loop."""
        flat = self.postprocess(self.forward(self.preprocess(frames)))
        answers, start = [], 0
        for _, questions in frames:
            answers.append(flat[start : start + len(questions)])
            start += len(questions)
        return answers

    def answer(self, image: np.ndarray, questions: Sequence[str]) -> list[float]:
        """P('yes') per question of one frame."""
        return self.answer_frames([(image, questions)])[0]

    def describe(self, image: np.ndarray, objects: Sequence[str], threshold: float) -> str:
        """An open-ended scene description for the Inner Monologue baseline (paper 5.1).

        The default asks a bank of yes/no questions over the scene's objects and writes the
        positive answers; captioning backends override it.
        """
        bank = question_bank(objects)
        if not bank:
            return "No objects to describe."
        p_yes = self.answer(image, [question_for(p) for p in bank])
        facts = [describe_fact(pred) for pred, p in zip(bank, p_yes) if p >= threshold]
        return " ".join(facts) if facts else "No object is held, stacked or in a container."

    def check_health(self) -> None:
        """Raise if the backend cannot serve."""

    def close(self) -> None:
        """Release what the backend holds."""


MAX_BANK_OBJECTS = 8
SURFACES = {"table", "plate"}  # things objects rest on, never held
CONTAINERS = {"fixture", "basket", "bowl"}  # things objects go in


def question_bank(objects: Sequence[str]) -> list[Predicate]:
    """holding(x) for every movable object, on(x, y) and in(x, y) over the first few of them."""
    names = list(dict.fromkeys(o.strip().lower() for o in objects if o.strip()))
    movable = [n for n in names if n not in SURFACES | CONTAINERS]
    bank = [Predicate("holding", (x,)) for x in movable]
    head = movable[:MAX_BANK_OBJECTS]
    supports = head + [n for n in names if n in SURFACES]
    bank += [Predicate("on", (x, y)) for x in head for y in supports if x != y]
    bank += [Predicate("in", (x, y)) for x in head for y in names if y in CONTAINERS]
    return bank


def describe_fact(p: Predicate) -> str:
    if p.name == "holding":
        return f"The robot is holding the {p.args[0]}."
    return f"The {p.args[0]} is {p.name} the {p.args[1]}."


def frame_index(frames: Sequence[FrameQuestions]) -> torch.Tensor:
    """[n] long: for each question of the batch, the index of its frame."""
    return torch.tensor([i for i, (_, questions) in enumerate(frames) for _ in questions], dtype=torch.long)
