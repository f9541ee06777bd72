"""One episode (Algorithm 1; docs/design.md "One episode"): open a sim session, let the policy plan and
execute steps through the primitives below, and judge success from the sim's ground truth."""

import asyncio
import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

from language import ConstraintParseError, parse_constraint
from language.goals import GoalError, parse_goal, to_wire
from orchestrator.clients import (
    CALLS_IN_FLIGHT,
    CallsInFlight,
    DetectorClient,
    PlannerClient,
    ServiceCallError,
    SimClient,
    SimSession,
)
from orchestrator.clock import SIM_TIME_EPS_S, Clock
from orchestrator.config import OrchestratorSettings
from orchestrator.engine.context import EventSink, OwnEffect, StepContext
from orchestrator.engine.errors import (
    ConstraintViolated,
    DetectorUnavailable,
    MonitoredBlind,
    NoAlternative,
    StepLimitReached,
    TimeLimitReached,
)
from orchestrator.engine.monitor import Monitor, blind_reason
from orchestrator.engine.observe import AUTO_CAMERA, Observer, choose_camera
from orchestrator.engine.recorder import EpisodeRecorder
from orchestrator.engine.refusals import WORLD_EVENTS, RefusalMemory
from orchestrator.engine.step import StepResult, StepRunner
from orchestrator.frames import FrameRing
from schemas.orchestrator import EpisodeResult, StepRecord, TaskCreate, Violation
from schemas.planner import (
    FullPlanRequest,
    FullPlanResponse,
    GroundedGoal,
    HistoryEntry,
    PlanRequest,
    PlanResponse,
)
from schemas.sim import SessionCreate, SkillStatus

log = logging.getLogger("doremi.orchestrator.episode")

__all__ = ["Episode", "EpisodeServices", "EventSink", "Policy"]


@dataclass
class EpisodeServices:
    planner: PlannerClient
    detector: DetectorClient | None
    sim: SimClient


def _consume(task: asyncio.Future) -> None:
    """Retrieve an abandoned body's outcome, so nothing is logged as never retrieved."""
    if not task.cancelled():
        task.exception()


class Policy(ABC):
    """What an episode runs (docs/design.md "Baselines"): DoReMi or a baseline, written in the
    episode's primitives below. The caller builds it (``orchestrator.policies.make_policy``)."""

    name: str
    monitors: bool = False  # whether steps run beside the constraint monitor

    @abstractmethod
    async def run(self, episode: "Episode") -> str:
        """Plan and execute until the task is over; returns why it ended ('done', 'plan_complete').

        The episode raises TimeLimitReached, service failures and cancellation through this.
        """


class Episode:
    """The state of one running episode and the primitives a policy is written in."""

    def __init__(
        self,
        spec: TaskCreate,
        services: EpisodeServices,
        clock: Clock,
        settings: OrchestratorSettings,
        *,
        policy: Policy,
        emit: EventSink | None = None,
        task_id: str = "local",
        frames: FrameRing | None = None,
    ) -> None:
        """``frames`` keeps the frames the detector judged (the dashboard's; ``orchestrator/frames.py``)."""
        self.spec = spec
        self.frames = frames
        self.services = services
        self.clock = clock
        self.settings = settings
        self.task_id = task_id
        self._emit = emit
        self.policy = policy
        self.recorder = EpisodeRecorder()
        self.history: list[HistoryEntry] = []
        self.refusals = RefusalMemory()  # never the same refusal twice (engine/refusals.py)
        self.n_plans = 0
        self.n_planner_calls = 0
        self.sim_time_s = 0.0
        self.start_sim_s = 0.0
        self.time_limit_s: float | None = None  # set by run() from the spec, the settings, else the session info
        self.session: SimSession | None = None
        self.observer: Observer | None = None
        self.step_context: StepContext | None = None  # what each step sees of the episode, once the session is open
        self.ended_reason = "not started"
        self.goal: GroundedGoal | None = None  # the goal of the session's instruction, once it is open
        self.detector_warnings: list[str] = []
        self.detector_models: list[str] = []
        self.success = False
        self._wall_start = clock.wall.now()
        self.calls = CallsInFlight()
        self.wall_bound_s: float | None = None  # set by run() with the time limit
        self._planning_s = 0.0  # wall seconds spent in finished planner calls (fast clock: not counted)
        self._planning_since: float | None = None  # start of the planner call in flight
        self._ended = False  # after episode_ended nothing more is emitted (an abandoned body's late events)

    # -- events ------------------------------------------------------------------------------

    def emit(self, kind: str, sim_time_s: float | None, data: dict[str, Any] | None = None) -> None:
        if self._emit is not None and not self._ended:
            self._emit(kind, sim_time_s, data or {})

    def _detector_warned(self, warnings: list[str]) -> None:
        """Each distinct detector warning once: logged, an event, and in the result."""
        for warning in warnings:
            if warning not in self.detector_warnings:
                self.detector_warnings.append(warning)
                log.warning("episode %s: detector: %s", self.task_id, warning)
                self.emit("detector_warning", self.sim_time_s, {"warning": warning})

    def _detector_answered(self, model: str) -> None:
        if model not in self.detector_models:
            self.detector_models.append(model)

    # -- the episode -------------------------------------------------------------------------

    async def run(self) -> EpisodeResult:
        """Run to the end, within the wall-clock bound (:meth:`wall_bound`). A cancellation still
        closes the session and leaves :meth:`result` usable."""
        loop = asyncio.get_running_loop()
        started = loop.time()
        self._wall_start = self.clock.wall.now()
        calls_token = CALLS_IN_FLIGHT.set(self.calls)
        try:
            return await self._run(loop, started)
        finally:
            CALLS_IN_FLIGHT.reset(calls_token)

    def wall_bound(self) -> float:
        """Wall seconds the episode may take from its start: its time limit in wall time (sim seconds
        over the realtime rate; the fast clock is held to rate 1) plus ``episode_wall_margin_s``
        (docs/design.md "Failure and resource bounds"). In the fast clock the time inside planner
        calls is added as it is spent (:meth:`_planning_allowance`), each call bounded by the
        planner's own timeout."""
        rate = getattr(self.clock, "rate", 1.0) if self.clock.name == "realtime" else 1.0
        return self.time_limit_s / rate + self.settings.episode_wall_margin_s

    def _planning_allowance(self, now: float) -> float:
        """Wall seconds the bound grows by: in the fast clock the world waits while the planner
        thinks, so time inside plan calls (each bounded by the planner's own ``plan_timeout_s``)
        does not count against the episode's limit; in the realtime clock the world moves on and
        the sim-time limit already covers it."""
        if self.clock.name != "fast":
            return 0.0
        in_flight = now - self._planning_since if self._planning_since is not None else 0.0
        return self._planning_s + in_flight

    async def _planning(self, work):
        """Await a planner call, timing it for :meth:`_planning_allowance`."""
        loop = asyncio.get_running_loop()
        self._planning_since = loop.time()
        try:
            return await work
        finally:
            self._planning_s += loop.time() - self._planning_since
            self._planning_since = None

    async def _run(self, loop: asyncio.AbstractEventLoop, started: float) -> EpisodeResult:
        self.emit(
            "episode_started",
            None,
            {"policy": self.spec.policy, "clock": self.clock.name, "detector": self.spec.detector},
        )
        create = SessionCreate.model_validate(self.spec.model_dump(include=set(SessionCreate.model_fields)))
        try:
            self.session = await self.services.sim.create_session(create)
        except ServiceCallError as exc:
            self.ended_reason = f"sim failure: {exc}"
            self.emit("episode_ended", None, {"success": False, "ended_reason": self.ended_reason})
            self._ended = True
            return self.result()
        info = self.session.info
        try:
            self.goal = to_wire(parse_goal(info.instruction))
        except GoalError:
            self.goal = None  # a sim that wrote its own wording: the record goes without
        self.sim_time_s = self.start_sim_s = info.sim_time_s
        self.time_limit_s = self.spec.time_limit_s or self.settings.time_limit_for(info.scene) or info.time_limit_s
        self.wall_bound_s = self.wall_bound()
        # The bound's last part is kept for ending: a cancelled body unwinds, then the session closes.
        end_at = started + self.wall_bound_s
        reserve = min(2.0, self.settings.episode_wall_margin_s / 2)
        body = asyncio.ensure_future(self._body())
        try:
            while True:  # a planner call in the fast clock moves the end (see _planning_allowance)
                remaining = end_at + self._planning_allowance(loop.time()) - reserve - loop.time()
                done, _ = await asyncio.wait({body}, timeout=max(0.0, remaining))
                if done or end_at + self._planning_allowance(loop.time()) - reserve <= loop.time():
                    break
            end_at += self._planning_allowance(loop.time())
            self.wall_bound_s += self._planning_allowance(loop.time())
            if body in done:
                body.result()
            else:
                reason = self._bound_reason()
                log.warning("episode %s: %s", self.task_id, reason)
                await self._stop_body(body, end_at - reserve / 2 - loop.time())
                self.ended_reason, self.success = reason, False
        except asyncio.CancelledError:
            self.ended_reason = "cancelled"
            await asyncio.shield(self._stop_body(body, end_at - reserve / 2 - loop.time()))
            raise
        finally:
            await asyncio.shield(self._close(end_at - reserve / 4 - loop.time()))
            self.emit("episode_ended", self.sim_time_s, {"success": self.success, "ended_reason": self.ended_reason})
            self._ended = True
        return self.result()

    async def _body(self) -> None:
        """The policy, then the judgement of the ground truth."""
        info = self.session.info
        wanted = None
        if (
            self.services.detector is not None
            and self.spec.detector == "service"
            and self.settings.frame_camera == AUTO_CAMERA
        ):
            wanted = await self.services.detector.camera()
        self.observer = Observer(
            self.session,
            self.services.detector,
            self.spec.detector,
            camera=choose_camera(self.settings.frame_camera, info.cameras, wanted),
            size=self.settings.frame_size,
            scene=info.scene,
            on_warnings=self._detector_warned,
            on_detector=self._detector_answered,
            on_frame=self.frames.put if self.frames is not None else None,
        )
        self.step_context = self._step_context()
        self.emit(
            "session_opened",
            self.sim_time_s,
            {
                "session_id": info.session_id,
                "instruction": info.instruction,
                "goal": info.goal,
                "objects": info.objects,
            },
        )
        try:
            self.ended_reason = await self.policy.run(self)
        except TimeLimitReached:
            self.ended_reason = "time_limit"
        except StepLimitReached as exc:
            self.ended_reason = f"step_limit: {exc}"
        except NoAlternative as exc:
            self.ended_reason = f"no alternative: {exc}"
        except DetectorUnavailable as exc:
            self.ended_reason = f"detector unavailable: {exc}"
        except MonitoredBlind as exc:
            self.ended_reason = f"monitored blind: {exc}"
        except ServiceCallError as exc:
            self.ended_reason = f"{exc.service} failure: {exc}"
        if not self.ended_reason.startswith("sim failure"):
            await self._judge()

    def _bound_reason(self) -> str:
        bound = f"wall-clock bound of {self.wall_bound_s:.1f} s (time limit {self.time_limit_s:g} s + margin "
        bound += f"{self.settings.episode_wall_margin_s:g} s) passed"
        oldest = self.calls.oldest()
        if oldest is None:
            return f"{bound} with no service call in flight"
        service, operation, waited = oldest
        return f"{bound}: the {service} hung ({operation} call unanswered for {waited:.1f} s)"

    async def _stop_body(self, body: asyncio.Future, grace_s: float) -> None:
        """Cancel the body and give it ``grace_s`` to unwind; a body stuck in a hung service's call
        (a skill abort on a frozen sim) is left to end by its own call timeouts, its events dropped."""
        body.cancel()
        await asyncio.wait({body}, timeout=max(0.0, grace_s))
        if not body.done():
            log.warning("episode %s: the episode's calls did not unwind in time; left to their timeouts", self.task_id)
        body.add_done_callback(_consume)

    def _step_context(self) -> StepContext:
        return StepContext(
            session=self.session,
            observer=self.observer,
            recorder=self.recorder,
            clock=self.clock,
            emit=self.emit,
            sim_time=lambda: self.sim_time_s,
            advance=self.advance,
            idle=self.idle,
            monitors=self.policy.monitors,
            sim_step_s=self.settings.sim_step_s,
            detector_period_s=self.spec.detector_period_s,
            ensemble_k=self.spec.ensemble_k,
            max_consecutive_missed_ticks=self.settings.max_consecutive_missed_ticks,
            max_missed_tick_share=self.settings.max_missed_tick_share,
            task_id=self.task_id,
        )

    async def _judge(self) -> None:
        """Success from the sim's ground truth of the goal, never from the detector (docs/design.md "One episode")."""
        try:
            state = await self.session.state()
        except ServiceCallError as exc:
            self.ended_reason = f"sim failure: {exc}"
            return
        completed = self.ended_reason in ("done", "plan_complete")
        blind = blind_reason(self.recorder, self.settings.max_missed_tick_share)
        if completed and blind is not None:  # it ended by itself, but mostly unwatched
            self.ended_reason, completed = f"monitored blind: {blind}", False
        self.success = completed and state.goal_satisfied
        if completed and not state.goal_satisfied:  # the policy's word never stands against the ground truth
            self.ended_reason = (
                f"goal unmet: the policy ended ({self.ended_reason}) with the goal unmet in the ground truth"
            )
        self.emit("goal_checked", state.sim_time_s, {"goal_satisfied": state.goal_satisfied, "success": self.success})

    async def _close(self, within_s: float) -> None:
        """Close the session within ``within_s``; one left open (a hung sim) the sim's lease reaps."""
        if self.session is None:
            return
        try:
            async with asyncio.timeout(max(0.0, within_s)):
                await self.session.close()
        except (ServiceCallError, TimeoutError) as exc:
            log.warning("episode %s: closing sim session %s failed: %r", self.task_id, self.session.id, exc)

    def result(self) -> EpisodeResult:
        r = self.recorder
        return EpisodeResult(
            success=self.success,
            exec_time_s=round(self.sim_time_s - self.start_sim_s, 6),
            wall_time_s=round(self.clock.wall.now() - self._wall_start, 6),
            n_plans=self.n_plans,
            n_planner_calls=self.n_planner_calls,
            steps=list(r.steps),
            violations=list(r.violations),
            detection_times_s=list(r.detection_times_s),
            abort_latencies_s=list(r.abort_latencies_s),
            detector_confusion=r.confusion.model_copy(),
            missed_ticks=r.missed_ticks,
            detector_ticks=r.detector_ticks,
            misalignment_events=len(r.misalignments),
            ended_reason=self.ended_reason,
            goal=self.goal,
            ground_truth=list(r.ground_truth),
            detector_warnings=list(self.detector_warnings),
            detector_models=list(self.detector_models),
        )

    # -- primitives for policies -------------------------------------------------------------

    @property
    def deadline_s(self) -> float:
        return self.start_sim_s + self.time_limit_s

    def _check_time(self) -> None:
        if self.sim_time_s >= self.deadline_s - SIM_TIME_EPS_S:
            raise TimeLimitReached()

    async def think(self, work):
        """Await planner/describe work; the clock decides whether the world moves meanwhile."""
        result = await self.clock.while_thinking(work, self.advance, self.settings.sim_step_s)
        self._check_time()
        return result

    async def plan(self) -> PlanResponse:
        """The next step. Skills the sim refused in this state are not offered (engine/refusals.py);
        when none is left, or the planner finds no step among the rest, :class:`NoAlternative`."""
        self._check_time()
        info = self.session.info
        refused = self.refusals.refused_skills()
        admissible = [s for s in info.admissible_skills if s not in refused]
        if not admissible:
            raise NoAlternative("every admissible skill was refused by the sim in this state")
        request = PlanRequest(
            instruction=info.instruction,
            scene=info.scene,
            admissible_skills=admissible,
            admissible_constraints=info.admissible_constraints,
            history=self.history[-128:],
        )
        try:
            response = await self.think(self._planning(self.services.planner.plan(request)))
        except ServiceCallError as exc:
            reason = exc.field_reason("admissible_skills") if exc.status == 422 and refused else None
            if reason is None:
                raise
            refusals = "; ".join(r.describe() for r in self.refusals.since_change)
            raise NoAlternative(f"{refusals}, and the planner has no other step ({reason})") from None
        self.n_planner_calls += 1
        if not response.done:
            self.n_plans += 1
        self.emit(
            "plan",
            self.sim_time_s,
            {
                "step": response.step,
                "done": response.done,
                "constraints": response.constraints,
                "active_constraints": response.active_constraints,
                "added": response.added,
                "removed": response.removed,
                "latency_ms": response.latency_ms,
                "history_len": len(self.history),
                "after_violation": bool(self.history) and any(f.kind == "violation" for f in self.history[-1].feedback),
            },
        )
        return response

    async def plan_full(self) -> FullPlanResponse:
        self._check_time()
        info = self.session.info
        request = FullPlanRequest(
            instruction=info.instruction,
            scene=info.scene,
            admissible_skills=info.admissible_skills,
            admissible_constraints=info.admissible_constraints,
        )
        response = await self.think(self._planning(self.services.planner.plan_full(request)))
        steps = []
        for planned in response.steps:  # an open-loop plan may spell out its 'Done'
            if planned.step.strip().lower().rstrip(".") == "done":
                break
            steps.append(planned)
        response = response.model_copy(update={"steps": steps})
        self.n_planner_calls += 1
        self.n_plans += len(response.steps)
        self.emit(
            "plan_full", self.sim_time_s, {"steps": [s.step for s in response.steps], "latency_ms": response.latency_ms}
        )
        return response

    async def advance(self, dt_s: float, on_event: OwnEffect | None = None) -> SkillStatus:
        """Step the sim by ``dt_s``; record its events; return the skill status."""
        response = await self.session.step(dt_s)
        self.sim_time_s = response.sim_time_s
        for event in response.events:
            self.recorder.sim_event(event)
            if event.kind in WORLD_EVENTS:
                self.refusals.world_changed()
            if event.kind in ("grasped", "released") and on_event is not None:
                on_event(event.kind, event.object)
            if event.kind not in ("skill_started",):
                self.emit(
                    "sim_event",
                    event.sim_time_s,
                    {"kind": event.kind, "object": event.object, **({"detail": event.detail} if event.detail else {})},
                )
        return response.skill

    async def execute(
        self, skill: str, monitor: list[str] | None = None, *, replan_at_s: float | None = None
    ) -> StepResult:
        """Run one step (the monitor watches ``monitor`` while the policy monitors at all). A step that
        would repeat a refusal of this state is not run: :class:`NoAlternative` (engine/refusals.py)."""
        self._check_time()
        index = len(self.recorder.steps) + 1
        if index > self.settings.max_steps:
            raise StepLimitReached(f"{self.settings.max_steps} steps (max_steps)")
        monitored = list(monitor or []) if self.policy.monitors else []
        if (barred := self.refusals.barred(skill, monitored)) is not None:
            raise NoAlternative(f"{barred.describe()}, and the planner chose it again")
        deadline, kind = self.deadline_s, "time_limit"
        if replan_at_s is not None and replan_at_s < deadline:
            deadline, kind = replan_at_s, "replan"
        runner = StepRunner(self.step_context, index, skill, list(monitor or []), deadline, kind)
        try:
            result = await runner.run()
        except asyncio.CancelledError:
            self._record_step(
                index,
                skill,
                runner.constraints,
                StepResult("cancelled", None, self.sim_time_s, self.sim_time_s, reason="cancelled"),
            )
            raise
        self._record_step(index, skill, runner.constraints, result)
        if result.outcome == "aborted_time_limit":
            raise TimeLimitReached()
        if result.outcome == "succeeded":
            self.refusals.world_changed()
        elif result.outcome == "failed":
            self.refusals.refused(skill, result.reason)
        elif result.outcome == "aborted_violation" and result.violation is not None:
            self.refusals.cancelled(skill, monitored, result.violation.constraint)
        return result

    def _record_step(self, index: int, skill: str, constraints: list[str], result: StepResult) -> None:
        violation = result.violation
        self.recorder.steps.append(
            StepRecord(
                index=index,
                skill=skill,
                constraints=constraints,
                outcome=result.outcome,
                started_s=round(result.started_s, 6),
                ended_s=round(result.ended_s, 6),
                violation=violation.constraint if violation else None,
                reason=result.reason,
            )
        )
        if violation is not None:
            latency = self.recorder.abort_latencies_s[-1] if self.recorder.abort_latencies_s else None
            self.recorder.violations.append(
                Violation(
                    constraint=violation.constraint,
                    step_index=index,
                    raised_at_s=round(violation.sim_time_s, 6),
                    aborted_at_s=round(result.ended_s, 6),
                    abort_latency_s=latency,
                    detection_time_s=result.detection_time_s,
                    ground_truth_satisfied=violation.truth,
                )
            )
        self.emit(
            "step_ended",
            result.ended_s,
            {"step": index, "skill": skill, "outcome": result.outcome, "reason": result.reason},
        )

    async def idle(self, seconds: float) -> None:
        """Let sim time pass with no skill running (fast: at once; realtime: paced)."""
        if self.clock.name == "fast":
            target = self.sim_time_s + seconds
            while self.sim_time_s < target - SIM_TIME_EPS_S:
                await self.advance(min(self.settings.sim_step_s, target - self.sim_time_s))
        else:
            await self.clock.while_thinking(
                asyncio.sleep(seconds / self.clock.rate), self.advance, self.settings.sim_step_s
            )
        self._check_time()

    async def verify_done(self, constraints: list[str], *, k: int | None = None) -> StepResult | None:
        """Before 'Done' is accepted, the constraints that should hold now are checked with the robot
        idle (the step 'Done' is monitored like any other: paper D, the n-th constraints are used for
        the (n+1)-th step). Returns the violation, or None when they hold. ``k``: the "no" answers in
        a row that make a violation, the episode's ensemble k (C.1) unless told."""
        kept = []
        for text in dict.fromkeys(constraints):
            try:
                parse_constraint(text)
            except ConstraintParseError:
                continue
            kept.append(text)
        if not kept:
            return None
        index = len(self.recorder.steps)
        monitor = Monitor(self.step_context, kept, set(), index, k=k)
        try:
            await monitor.verify()
        except ConstraintViolated as violation:
            detection = self.step_context.violation_raised(index, violation, feedback_kind="detector")
            self.recorder.violations.append(
                Violation(
                    constraint=violation.constraint,
                    step_index=index,
                    raised_at_s=round(violation.sim_time_s, 6),
                    detection_time_s=detection,
                    ground_truth_satisfied=violation.truth,
                )
            )
            return StepResult(
                "aborted_violation",
                None,
                self.sim_time_s,
                self.sim_time_s,
                violation,
                f"constraint violated: {violation.constraint}",
                detection,
            )
        return None

    async def check_success(self, skill: str, constraint: str, *, oracle: bool = False) -> bool:
        """The success detector (5.1): ``constraint``, the intended effect of ``skill``, asked of the
        detector (or of the ground truth); the answer is labelled like a monitor's."""
        observation = await self.think(self.observer.observe([constraint], mode="oracle" if oracle else None))
        answer = observation.answers[0]
        self.recorder.label(answer.satisfied, answer.truth)
        data = {"skill": skill, "question": constraint, "success": answer.satisfied, "truth": answer.truth}
        if observation.frame is not None:
            data["frame"] = observation.frame
        self.emit("success_check", observation.sim_time_s, data)
        return answer.satisfied

    async def describe_scene(self, *, oracle: bool = False) -> str:
        text = await self.think(self.observer.describe(self.session.info.objects, mode="oracle" if oracle else None))
        self.emit("scene_description", self.sim_time_s, {"description": text, "oracle": oracle})
        return text
