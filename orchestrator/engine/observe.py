"""One look at the scene: the frame, the detector's answers, and the ground truth that labels them.

Every detector answer is labelled with the sim's own check of the same constraint texts at the
same moment (the frame and the check are fetched together; in the fast clock the sim is paused,
so they see the same state). With ``detector="oracle"`` the ground truth is the answer.
"""

import asyncio
from collections.abc import Callable
from dataclasses import dataclass

from language import Predicate, scene_text
from orchestrator.clients import DetectorClient, SimSession
from schemas.detector import DescribeRequest, DetectRequest
from schemas.orchestrator import DetectorMode
from schemas.sim import StateResponse, missing_cameras

AUTO_CAMERA = "auto"


def choose_camera(configured: str, cameras: list[str], wanted: str | None = None) -> str:
    """The camera the detector looks through: ``configured`` ('auto': the detector's ``wanted`` one,
    else 'front') where the scene has all its views, else the scene's first camera."""
    camera = (wanted or "front") if configured == AUTO_CAMERA else configured
    if not cameras or not missing_cameras(camera, cameras):
        return camera
    return cameras[0]


@dataclass(frozen=True)
class Answer:
    constraint: str
    satisfied: bool
    truth: bool
    p_yes: float | None


@dataclass(frozen=True)
class Observation:
    sim_time_s: float
    answers: list[Answer]
    frame: int | None = None
    """The number the frame ring gave the judged frame (``orchestrator/frames.py``), if one keeps them."""
    violation_confidence: float | None = None
    """The detector's operating point: "no" where P(violated) >= this."""


class Observer:
    def __init__(
        self,
        session: SimSession,
        detector: DetectorClient | None,
        mode: DetectorMode,
        *,
        camera: str,
        size: int,
        scene: str,
        on_warnings: Callable[[list[str]], None] | None = None,
        on_detector: Callable[[str], None] | None = None,
        on_frame: Callable[[bytes, str, float | None], int] | None = None,
    ) -> None:
        """``on_warnings`` gets the detector's warnings (e.g. a model trained on another scene),
        ``on_detector`` which model answered ('compact/doremi-compact-tabletop-v3 at violation confidence 0.87'),
        ``on_frame`` each judged frame's bytes as the sim sent them (``FrameRing.put``: returns its number)."""
        self.session = session
        self.on_frame = on_frame
        self.on_warnings = on_warnings
        self.on_detector = on_detector
        self.detector = detector
        self.mode = mode
        self.camera = camera
        self.size = size
        self.scene = scene

    async def observe(self, constraints: list[str], *, mode: DetectorMode | None = None) -> Observation:
        mode = mode or self.mode
        if mode == "oracle":
            truth = await self.session.check(constraints)
            answers = [Answer(r.constraint, r.satisfied, r.satisfied, None) for r in truth.results]
            return Observation(truth.sim_time_s, answers)
        if self.detector is None:
            raise RuntimeError("detector mode 'service' needs a detector client")
        frame, truth = await asyncio.gather(
            self.session.frame(camera=self.camera, size=self.size), self.session.check(constraints)
        )
        detected = await self.detector.detect(
            frame.image, DetectRequest(constraints=constraints, scene=self.scene), media_type=frame.media_type
        )
        self._warn(detected.warnings)
        if self.on_detector is not None:
            self.on_detector(
                f"{detected.backend}/{detected.model} at violation confidence {detected.violation_confidence:g}"
            )
        answers = [
            Answer(c, a.satisfied, t.satisfied, a.p_yes)
            for c, a, t in zip(constraints, detected.answers, truth.results, strict=True)
        ]
        sim_time_s = frame.sim_time_s if frame.sim_time_s is not None else truth.sim_time_s
        kept = self.on_frame(frame.image, frame.media_type, sim_time_s) if self.on_frame is not None else None
        return Observation(sim_time_s, answers, kept, detected.violation_confidence)

    async def describe(self, objects: list[str], *, mode: DetectorMode | None = None) -> str:
        """Inner Monologue's scene descriptor: the VLM's description, or the ground truth (IM-Oracle)."""
        mode = mode or self.mode
        if mode == "oracle":
            return describe_state(await self.session.state())
        if self.detector is None:
            raise RuntimeError("detector mode 'service' needs a detector client")
        frame = await self.session.frame(camera=self.camera, size=self.size)
        answer = await self.detector.describe(
            frame.image, DescribeRequest(objects=objects, scene=self.scene), media_type=frame.media_type
        )
        self._warn(answer.warnings)
        if self.on_detector is not None:
            self.on_detector(f"{answer.backend}/{answer.model} describing")
        return answer.description

    def _warn(self, warnings: list[str]) -> None:
        if warnings and self.on_warnings is not None:
            self.on_warnings(warnings)


def describe_state(state: StateResponse) -> str:
    """Ground-truth scene text from the sim's true predicates, in the constraints' phrasing."""
    facts = [
        Predicate(p.name, tuple(p.args))  # type: ignore[arg-type]
        for p in state.predicates
        if p.value and p.name in ("holding", "on", "in", "near", "obstacle_ahead")
    ]
    if state.held and not any(p.name == "holding" and p.value for p in state.predicates):
        facts.insert(0, Predicate("holding", (state.held,)))
    return scene_text(facts)
