"""The skill controller every scene's skills derive from: lifecycle, timeout, stall, abort.

A skill is a controller ticked at the control rate while the physics runs (paper 5.1: "pick obj"
and "place obj on receptacle" are low-level primitives). Its state moves
idle → running → succeeded | failed | aborted, and each end carries a reason where there is one.
Skills are open-loop primitives (C.1: pre-trained pick/place primitives that run whatever the
world is): a skill runs its motion even when its precondition does not hold — a place with
nothing held goes to its target and releases nothing, a pick while something is held goes down
with the cup already taken. The precondition is still checked against ground truth when the
skill starts, and a failed one is recorded as a ``precondition_unmet`` event with its reason: it
is ground truth for the episode record (and the sim's own tests), never a skill failure, so no
policy hears of it unless its own detector finds it out (docs/results.md "Open-loop skills").
The one exception is a skill that cannot start at all — an object or receptacle the scene does
not have — which the scene refuses with a 422 before any motion.
The controllers are open loop beyond what a controller knows of itself (its own joint tracking,
reach and clock): whether a block is really held is for the detector to find out.
"""

from abc import ABC, abstractmethod
from collections.abc import Callable

from schemas.sim import SkillState, SkillStatus

EmitFn = Callable[..., None]

AT_REST_SPEED_M_S = 0.02  # an object slower than this has come to rest
REST_WAIT_S = 3.0  # how long a skill waits for its moving target before it gives up


class RestGate:
    """Holds a skill's start while the object it goes for still moves (falls, rolls, topples).

    A dropped object is judged where it comes to rest, not from one frame of its fall: a reach
    planned at a falling apple misses it, and "no pose reaches it" said of an apple bouncing off a
    table edge is not true a second later. The gate opens the tick the object is at rest; the
    skill brakes meanwhile. An object still moving after :data:`REST_WAIT_S` fails the skill with
    "the X is still moving", which a planner may retry.
    """

    def __init__(self, speed_of: Callable[[], float], what: str) -> None:
        self.speed_of = speed_of
        self.what = what
        self._deadline = 0.0

    def start(self, t: float) -> None:
        self._deadline = t + REST_WAIT_S

    def state(self, t: float) -> str:
        """``open`` (at rest), ``wait`` or, past the deadline, the failure reason."""
        if self.speed_of() <= AT_REST_SPEED_M_S:
            return "open"
        if t >= self._deadline:
            return f"the {self.what} is still moving"
        return "wait"

    def passed(self, t: float, skill: "SkillController", brake: Callable[[], None]) -> bool:
        """True once the object is at rest; until then ``brake()``, and past the deadline fail ``skill``."""
        gate = self.state(t)
        if gate == "open":
            return True
        if gate == "wait":
            brake()
        else:
            skill.fail(t, gate)
        return False


class StallDetector:
    """Fails a motion whose distance to its goal stops shrinking.

    Stalled = not arrived, and over the last ``window_s`` the best distance seen did not improve
    by ``min_progress``. Scene-agnostic: an arm feeds tip-to-target metres, a base feeds metres
    to its waypoint.
    """

    def __init__(self, window_s: float = 0.4, min_progress: float = 0.002) -> None:
        self.window_s = window_s
        self.min_progress = min_progress
        self.reset(0.0)

    def reset(self, t: float) -> None:
        self._best = float("inf")
        self._best_at = t

    def update(self, t: float, distance: float) -> bool:
        if distance < self._best - self.min_progress:
            self._best = distance
            self._best_at = t
            return False
        return t - self._best_at > self.window_s


class SkillController(ABC):
    """Lifecycle of one skill; subclasses implement the motion in :meth:`on_start` / :meth:`on_tick`."""

    verb: str = "skill"

    def __init__(self, text: str, *, emit: EmitFn, timeout_s: float) -> None:
        self.text = text
        self.emit = emit
        self.timeout_s = timeout_s
        self.state: SkillState = "idle"
        self.reason: str | None = None
        self.started_at: float | None = None
        self.ended_at: float | None = None
        self.start_detail: dict = {}
        """Ground truth the session adds to ``skill_started`` (whether the goal held): for the record."""

    # -- what subclasses implement
    def precondition_failure(self) -> str | None:
        """Why the skill's intended effect cannot happen now (ground truth, recorded), or None."""
        return None

    @abstractmethod
    def on_start(self, t: float) -> None:
        """Plan the motion; may call :meth:`fail`."""

    @abstractmethod
    def on_tick(self, t: float) -> None:
        """Advance the motion one control tick; calls :meth:`succeed` or :meth:`fail` at its end."""

    @abstractmethod
    def on_stop(self) -> None:
        """Bring the robot to a safe stop where it is (abort); whatever is held stays held."""

    # -- lifecycle
    @property
    def running(self) -> bool:
        return self.state == "running"

    def start(self, t: float) -> None:
        self.state = "running"
        self.started_at = t
        self.emit("skill_started", t, detail={"skill": self.text, **self.start_detail})
        reason = self.precondition_failure()
        if reason is not None:
            # ground truth for the record only: the motion runs open loop all the same (C.1)
            self.emit("precondition_unmet", t, detail={"skill": self.text, "reason": reason})
        self.on_start(t)

    def tick(self, t: float) -> None:
        if not self.running:
            return
        if self.started_at is not None and t - self.started_at > self.timeout_s:
            self.fail(t, f"timed out after {self.timeout_s:g} s")
            return
        self.on_tick(t)

    def abort(self, t: float, reason: str = "aborted by request") -> None:
        if not self.running:
            return
        self.on_stop()
        self._end("aborted", t, reason)

    def succeed(self, t: float) -> None:
        self._end("succeeded", t, None)

    def fail(self, t: float, reason: str) -> None:
        if self.running:
            self.on_stop()
        self._end("failed", t, reason)

    def _end(self, state: SkillState, t: float, reason: str | None) -> None:
        if not self.running:
            return
        self.state = state
        self.reason = reason
        self.ended_at = t
        detail = {"skill": self.text}
        if reason:
            detail["reason"] = reason
        self.emit(f"skill_{state}", t, detail=detail)

    def status(self) -> SkillStatus:
        return SkillStatus(
            skill=self.text,
            state=self.state,
            reason=self.reason,
            started_at_s=self.started_at,
            ended_at_s=self.ended_at,
        )
