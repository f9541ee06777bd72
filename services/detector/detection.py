"""The detector's request flow: decode the frame, pose the questions, one batched forward, answers.

Frames are decoded and forwards run off the event loop (``/healthz`` and the other requests are
answered meanwhile); forwards one at a time: the backend's thread pool is sized by ``threads``,
and two concurrent forwards on it would only slow each other down. The frames of requests that
arrive together share one forward (``batching.py``). A frame whose header declares more than
``max_frame_pixels`` is refused before it is decoded.

Compact weights are trained on one scene's frames. The service may load several (the tabletop's
default and the room's, ``DETECTOR_SCENE_MODELS``): a request's ``scene`` picks the weights trained
on it, each with its own batcher (frames of two scenes never share a forward) and operating point.
A scene no loaded weights were trained on is refused (422 naming ``scene``), or, with
``allow_untrained_scene``, answered by the default weights with a warning.
"""

import asyncio
import logging
import time
from collections.abc import Sequence

from schemas.detector import ConstraintAnswer, DescribeRequest, DescribeResponse, DetectRequest, DetectResponse
from services.common.errors import ServiceError
from services.detector.backends.base import DetectorBackend
from services.detector.batching import BatchMetrics, DetectionBatcher
from services.detector.compact.image import FrameShapeError
from services.detector.config import DetectorSettings
from services.detector.frames import decode_frame
from services.detector.operating_point import answer_is_yes, effective, is_violated
from services.detector.questions import pose_questions

log = logging.getLogger("doremi.detector")


class Detector:
    def __init__(
        self,
        backend: DetectorBackend,
        settings: DetectorSettings,
        metrics: BatchMetrics | None = None,
        *,
        scene_backends: Sequence[DetectorBackend] = (),
    ) -> None:
        """``backend``: the default (answers a request that names no scene); ``scene_backends``: more
        weights, each answering the scene it was trained on."""
        self.backend = backend
        self.settings = settings
        self._lock = asyncio.Lock()  # one forward at a time on the threads every backend shares
        self.batchers = {
            id(b): DetectionBatcher(
                b,
                window_s=settings.batch_window_ms / 1000.0,
                max_batch=settings.max_batch,
                max_queue=settings.max_queue,
                lock=self._lock,
                metrics=metrics,
            )
            for b in (backend, *scene_backends)
        }
        self.batcher = self.batchers[id(backend)]
        self.by_scene: dict[str, DetectorBackend] = {}  # the first loaded for a scene answers it: the default first
        for b in (backend, *scene_backends):
            if b.trained_scene:
                self.by_scene.setdefault(b.trained_scene, b)
        self._warned_scenes: set[str] = set()

    @property
    def trained_scenes(self) -> list[str]:
        """The scenes some loaded weights were trained on (empty: a general VLM, any scene)."""
        return list(self.by_scene)

    @property
    def violation_confidence(self) -> float:
        """The default backend's point: the settings' value, else its own, else the symmetric rule."""
        return self.confidence_of(self.backend)

    def confidence_of(self, backend: DetectorBackend) -> float:
        return effective(self.settings.violation_confidence, backend.violation_confidence)

    def _route(self, scene: str | None) -> tuple[DetectorBackend, list[str]]:
        """The backend for ``scene`` and the warnings of its answers. A model trained on one scene's frames
        has no evidence it can answer another's: a scene no loaded weights were trained on is refused (422
        naming 'scene'), or, with ``allow_untrained_scene``, answered by the default with a warning."""
        if scene is None or self.backend.trained_scene is None:
            return self.backend, []
        if scene in self.by_scene:
            return self.by_scene[scene], []
        trained = " and ".join(self.trained_scenes)
        models = ", ".join(b.model_id for b in self.by_scene.values())
        warning = f"model {models} was trained on {trained} frames only; its answers on {scene} frames are untested"
        if not self.settings.allow_untrained_scene:
            raise ServiceError.bad_field(
                "scene", f"{warning}: refused (DETECTOR_ALLOW_UNTRAINED_SCENE=true answers them anyway)"
            )
        if scene not in self._warned_scenes:
            self._warned_scenes.add(scene)
            log.warning("%s", warning)
        return self.backend, [warning]

    def _decode(self, frame: bytes, backend: DetectorBackend):
        image = decode_frame(frame, max_bytes=self.settings.max_frame_bytes, max_pixels=self.settings.max_frame_pixels)
        try:
            backend.check_frame(image)
        except FrameShapeError as exc:
            raise ServiceError.bad_field("frame", str(exc)) from None
        return image

    async def detect(self, frame: bytes, request: DetectRequest) -> DetectResponse:
        posed = pose_questions(
            request.constraints,
            max_constraints=self.settings.max_constraints,
            max_chars=self.settings.max_constraint_chars,
        )
        backend, warnings = self._route(request.scene)
        start = time.perf_counter()
        image = await asyncio.to_thread(self._decode, frame, backend)
        p_yes = await self.batchers[id(backend)].answer(image, [q.question for q in posed])
        latency_ms = (time.perf_counter() - start) * 1000.0
        answers = []
        confidence = self.confidence_of(backend)
        for q, p in zip(posed, p_yes, strict=True):
            negated = q.predicate.negated
            answers.append(
                ConstraintAnswer(
                    constraint=q.constraint,
                    question=q.question,
                    p_yes=min(max(float(p), 0.0), 1.0),
                    answer="yes" if answer_is_yes(p, negated, confidence) else "no",
                    negated=negated,
                    satisfied=not is_violated(p, negated, confidence),  # a negated constraint holds on 'no'
                )
            )
        return DetectResponse(
            backend=backend.name,
            model=backend.model_id,
            latency_ms=latency_ms,
            answers=answers,
            violation_confidence=confidence,
            warnings=warnings,
        )

    async def describe(self, frame: bytes, request: DescribeRequest) -> DescribeResponse:
        backend, warnings = self._route(request.scene)
        start = time.perf_counter()
        image = await asyncio.to_thread(self._decode, frame, backend)
        async with self._lock:
            text = await asyncio.to_thread(backend.describe, image, request.objects, self.settings.describe_threshold)
        latency_ms = (time.perf_counter() - start) * 1000.0
        return DescribeResponse(
            backend=backend.name,
            model=backend.model_id,
            latency_ms=latency_ms,
            description=text,
            warnings=warnings,
        )
