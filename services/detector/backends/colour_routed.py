"""Two compact models as one backend: weights for the colours they learnt, colour-blind ones for the rest.

ObjectNet (v3) learnt a correction for each colour its training questions named, and its backbone
reads RGB: on the colours it saw it is the better tabletop model, on any other it memorised the
wrong palette (unseen TNR 0.586). RelationNet sees colour only through the masks its words ground,
so a colour it never saw is grounded like one it did (unseen TNR 0.825), at some cost on the
trained ones (docs/benchmarks.md, Detector). The question's own words say which case a frame is:
a frame whose questions name a colour outside the first model's training palette (read from its
weights, ``compact.trained_colours``) is answered by the other model, every other frame by the
first. Each model keeps the decisions of its own operating point: the other's P('yes') is mapped
monotonically so that its point lands on the first's (``align``), which ``/v1/detect``,
``doremi detector eval`` and the orchestrator then apply as one.
"""

from collections.abc import Sequence
from typing import Any

import numpy as np

from services.detector.backends.base import DetectorBackend, FrameQuestions
from services.detector.backends.compact import CompactDetector
from services.detector.config import DetectorSettings


def align(p_yes: Sequence[float], point_from: float, point_to: float) -> list[float]:
    """P('yes') of a model run at ``point_from`` rescaled for ``point_to``: piecewise linear through
    (0, 0), (1 − from, 1 − to), (from, to) and (1, 1), so that a constraint is violated at ``point_to``
    after the map exactly when it was at ``point_from`` before (a plain constraint is violated when
    P('no') ≥ the point, a negated one when P('yes') ≥ it; operating_point.py)."""
    if min(point_from, point_to) < 0.5:
        raise ValueError(f"operating points below 0.5 cannot be aligned ({point_from}, {point_to})")
    xs, ys = [0.0, 1 - point_from, point_from, 1.0], [0.0, 1 - point_to, point_to, 1.0]
    return [float(v) for v in np.interp(p_yes, xs, ys)]


class ColourRoutedDetector(DetectorBackend):
    name = "compact"

    def __init__(self, trained: CompactDetector, other: CompactDetector) -> None:
        if trained.trained_colours is None:
            raise ValueError(f"{trained.model_id} learnt nothing per colour: it needs no other model for other colours")
        # weights of before the camera was recorded read the front camera (the collection's default then)
        if (other.trained_scene, other.camera or "front") != (trained.trained_scene, trained.camera or "front"):
            raise ValueError(
                f"other_colours_model: {other.model_id} reads {other.trained_scene} frames of camera {other.camera}, "
                f"{trained.model_id} {trained.trained_scene} frames of camera {trained.camera}"
            )
        self.trained, self.other = trained, other
        self.model_id = f"{trained.model_id}+{other.model_id}"
        self.trained_scene, self.camera = trained.trained_scene, trained.camera
        self.violation_confidence = trained.violation_confidence
        self.image_size = trained.image_size
        align([0.5], self._point(other), self._point(trained))  # refuses points that cannot be aligned, at load

    @staticmethod
    def _point(backend: CompactDetector) -> float:
        return backend.violation_confidence if backend.violation_confidence is not None else 0.5

    def routes(self, frames: Sequence[FrameQuestions]) -> list[bool]:
        """True for each frame the other model answers (its questions name a colour the first never saw)."""
        return [self.trained.names_untrained_colour(questions) for _, questions in frames]

    def preprocess(self, frames: Sequence[FrameQuestions]) -> Any:
        routes = self.routes(frames)
        mine = [f for f, other in zip(frames, routes, strict=True) if not other]
        theirs = [f for f, other in zip(frames, routes, strict=True) if other]
        return (
            routes,
            [len(q) for _, q in frames],
            self.trained.preprocess(mine) if mine else None,
            self.other.preprocess(theirs) if theirs else None,
        )

    def forward(self, inputs: Any) -> Any:
        routes, sizes, mine, theirs = inputs
        return (
            routes,
            sizes,
            None if mine is None else self.trained.forward(mine),
            None if theirs is None else self.other.forward(theirs),
        )

    def postprocess(self, outputs: Any) -> list[float]:
        """Each model's answers, frame by frame in the batch's order, the other's aligned to the first's point."""
        routes, sizes, mine, theirs = outputs
        mine = iter([] if mine is None else self.trained.postprocess(mine))
        theirs = [] if theirs is None else self.other.postprocess(theirs)
        theirs = iter(align(theirs, self._point(self.other), self._point(self.trained)))
        flat: list[float] = []
        for other, size in zip(routes, sizes, strict=True):
            source = theirs if other else mine
            flat += [next(source) for _ in range(size)]
        return flat

    def check_frame(self, image: np.ndarray) -> None:
        self.trained.check_frame(image)

    def check_health(self) -> None:
        self.trained.check_health()
        self.other.check_health()

    def close(self) -> None:
        self.trained.close()
        self.other.close()


def compact_detector(settings: DetectorSettings) -> DetectorBackend:
    """The ``compact`` backend: the weights, and beside them the weights for the colours they never saw
    (``other_colours_model``) when both are set and the first learnt their colours one by one."""
    backend = CompactDetector(settings)
    folder = settings.other_colours_model_or_default()
    if folder is None or backend.trained_colours is None:
        return backend
    other = CompactDetector(settings.model_copy(update={"model": folder}), encoder=backend.encoder)
    return ColourRoutedDetector(backend, other)
