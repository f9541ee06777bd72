"""The detector's request flow: decode the frame, pose the questions, one batched forward, answers.

Frames are decoded and forwards run off the event loop (``/healthz`` and the other requests are
answered meanwhile); forwards one at a time: the backend's thread pool is sized by ``threads``,
and two concurrent forwards on it would only slow each other down. The frames of requests that
arrive together share one forward (``batching.py``). A frame whose header declares more than
``max_frame_pixels`` is refused before it is decoded.
"""

import asyncio
import logging
import time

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
        self, backend: DetectorBackend, settings: DetectorSettings, metrics: BatchMetrics | None = None
    ) -> None:
        self.backend = backend
        self.settings = settings
        self._lock = asyncio.Lock()
        self.batcher = DetectionBatcher(
            backend,
            window_s=settings.batch_window_ms / 1000.0,
            max_batch=settings.max_batch,
            max_queue=settings.max_queue,
            lock=self._lock,
            metrics=metrics,
        )
        self._warned_scenes: set[str] = set()

    @property
    def violation_confidence(self) -> float:
        """The settings' value, else the model's own operating point, else the symmetric rule."""
        return effective(self.settings.violation_confidence, self.backend.violation_confidence)

    def _scene_warnings(self, scene: str | None) -> list[str]:
        """A model trained on one scene's frames has no evidence it can answer another's: such a request is
        refused (422 naming 'scene'), or, with ``allow_untrained_scene``, answered with a warning."""
        trained = self.backend.trained_scene
        if scene is None or trained is None or scene == trained:
            return []
        warning = (
            f"model {self.backend.model_id} was trained on {trained} frames only; "
            f"its answers on {scene} frames are untested"
        )
        if not self.settings.allow_untrained_scene:
            raise ServiceError.bad_field(
                "scene", f"{warning}: refused (DETECTOR_ALLOW_UNTRAINED_SCENE=true answers them anyway)"
            )
        if scene not in self._warned_scenes:
            self._warned_scenes.add(scene)
            log.warning("%s", warning)
        return [warning]

    def _decode(self, frame: bytes):
        image = decode_frame(frame, max_bytes=self.settings.max_frame_bytes, max_pixels=self.settings.max_frame_pixels)
        try:
            self.backend.check_frame(image)
        except FrameShapeError as exc:
            raise ServiceError.bad_field("frame", str(exc)) from None
        return image

    async def detect(self, frame: bytes, request: DetectRequest) -> DetectResponse:
        posed = pose_questions(
            request.constraints,
            max_constraints=self.settings.max_constraints,
            max_chars=self.settings.max_constraint_chars,
        )
        warnings = self._scene_warnings(request.scene)
        start = time.perf_counter()
        image = await asyncio.to_thread(self._decode, frame)
        p_yes = await self.batcher.answer(image, [q.question for q in posed])
        latency_ms = (time.perf_counter() - start) * 1000.0
        answers = []
        confidence = self.violation_confidence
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
            backend=self.backend.name,
            model=self.backend.model_id,
            latency_ms=latency_ms,
            answers=answers,
            violation_confidence=confidence,
            warnings=warnings,
        )

    async def describe(self, frame: bytes, request: DescribeRequest) -> DescribeResponse:
        warnings = self._scene_warnings(request.scene)
        start = time.perf_counter()
        image = await asyncio.to_thread(self._decode, frame)
        async with self._lock:
            text = await asyncio.to_thread(
                self.backend.describe, image, request.objects, self.settings.describe_threshold
            )
        latency_ms = (time.perf_counter() - start) * 1000.0
        return DescribeResponse(
            backend=self.backend.name,
            model=self.backend.model_id,
            latency_ms=latency_ms,
            description=text,
            warnings=warnings,
        )
