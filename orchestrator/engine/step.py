"""One step as structured concurrency (docs/design.md "One episode" and "Concurrency"): a TaskGroup
of the skill task and the monitor task. The first of them to end the step raises — the monitor
:class:`ConstraintViolated`, the skill task the private :class:`_SkillFinished` or
:class:`StepDeadline` — and the TaskGroup cancels the other at once. The sim's skill is aborted
in a ``finally`` under ``asyncio.shield``, so a cancelled episode aborts it too.
"""

import asyncio
from dataclasses import dataclass, field

from language import ConstraintParseError, SkillParseError, ended_by_own_effect, parse_constraint, parse_skill
from orchestrator.clock import SIM_TIME_EPS_S, Pacer
from orchestrator.engine.context import StepContext
from orchestrator.engine.errors import ConstraintViolated, StepDeadline
from orchestrator.engine.monitor import Monitor
from schemas.orchestrator import StepOutcome
from schemas.sim import SkillStatus


class _SkillFinished(Exception):
    def __init__(self, status: SkillStatus) -> None:
        super().__init__(status.state)
        self.status = status


@dataclass
class StepResult:
    outcome: StepOutcome
    skill: SkillStatus | None
    started_s: float
    ended_s: float
    violation: ConstraintViolated | None = None
    reason: str | None = None
    detection_time_s: float | None = None
    own_effects: list[tuple[str, str]] = field(default_factory=list)
    """The running skill's own 'grasped'/'released' events (kind, object) before the step ended."""
    refused_at_start: bool = False
    """The sim refused the skill when asked to start it (nothing ran)."""


class StepRunner:
    """Step ``index`` of an episode: ``skill`` run until it ends, beside the monitor of ``constraints``
    while the policy monitors, cut off at ``deadline_s`` (``deadline_kind``: 'time_limit' or 'replan')."""

    def __init__(
        self, ctx: StepContext, index: int, skill: str, constraints: list[str], deadline_s: float, deadline_kind: str
    ) -> None:
        self.ctx = ctx
        self.index = index
        self.skill_text = skill
        self.deadline_s = deadline_s
        self.deadline_kind = deadline_kind
        self.constraints, self.predicates = self._parse(constraints)
        self.suppressed: set[str] = set()
        self.own_effects: list[tuple[str, str]] = []
        self.detection_time_s: float | None = None
        self._inflight: asyncio.Future | None = None
        try:
            self.skill = parse_skill(skill)
        except SkillParseError:
            self.skill = None

    def _parse(self, constraints: list[str]):
        kept, predicates = [], {}
        for text in dict.fromkeys(constraints):
            try:
                predicates[text] = parse_constraint(text)
            except ConstraintParseError as exc:
                self.ctx.emit(
                    "constraint_unmonitorable", self.ctx.sim_time(), {"constraint": text, "reason": exc.reason}
                )
                continue
            kept.append(text)
        return kept, predicates

    async def run(self) -> StepResult:
        ctx = self.ctx
        started = ctx.sim_time()
        status = await ctx.session.start_skill(self.skill_text)
        ctx.emit(
            "step_started",
            started,
            {"step": self.index, "skill": self.skill_text, "constraints": self.constraints, "state": status.state},
        )
        if status.state in ("failed", "succeeded"):
            # a skill the sim refused at once still costs one control cycle, so no loop of refusals is free
            await ctx.advance(ctx.sim_step_s, None)
            return StepResult(
                "failed" if status.state == "failed" else "succeeded",
                status,
                started,
                ctx.sim_time(),
                reason=status.reason,
                refused_at_start=status.state == "failed",
            )

        monitored = bool(self.constraints) and ctx.monitors
        pacer = ctx.clock.pacer(
            sim_start_s=started, period_s=ctx.detector_period_s, step_s=ctx.sim_step_s, monitored=monitored
        )
        monitor = Monitor(ctx, self.constraints, self.suppressed, self.index) if monitored else None
        violation: ConstraintViolated | None = None
        finished: _SkillFinished | None = None
        deadline: StepDeadline | None = None
        try:
            try:
                async with asyncio.TaskGroup() as group:
                    group.create_task(self._skill_task(pacer), name=f"skill-{self.index}")
                    if monitor is not None:
                        group.create_task(monitor.run(pacer), name=f"monitor-{self.index}")
            except* ConstraintViolated as eg:
                violation = eg.exceptions[0]
                self.detection_time_s = ctx.violation_raised(self.index, violation, feedback_kind="violation")
            except* _SkillFinished as eg:
                finished = eg.exceptions[0]
            except* StepDeadline as eg:
                deadline = eg.exceptions[0]
        except BaseExceptionGroup as eg:
            raise eg.exceptions[0] from None  # a service failure: the episode decides what it means
        finally:
            if finished is None:
                await asyncio.shield(self._stop_skill(violation))

        if violation is not None:
            return StepResult(
                "aborted_violation",
                finished.status if finished else None,
                started,
                ctx.sim_time(),
                violation,
                f"constraint violated: {violation.constraint}",
                self.detection_time_s,
                list(self.own_effects),
            )
        if finished is not None:
            state = finished.status.state
            outcome: StepOutcome = "succeeded" if state == "succeeded" else "failed"
            return StepResult(outcome, finished.status, started, ctx.sim_time(), reason=finished.status.reason)
        assert deadline is not None
        outcome = "aborted_time_limit" if deadline.kind == "time_limit" else "aborted_replan"
        return StepResult(outcome, None, started, ctx.sim_time(), reason=str(deadline))

    async def _skill_task(self, pacer: Pacer) -> None:
        ctx = self.ctx
        while True:
            dt = await pacer.before_step(ctx.sim_time())
            remaining = self.deadline_s - ctx.sim_time()
            if remaining <= SIM_TIME_EPS_S:
                raise StepDeadline(self.deadline_kind, ctx.sim_time())
            # shielded: a cancelled step call still delivers its events (collected in _stop_skill)
            self._inflight = asyncio.ensure_future(ctx.advance(min(dt, remaining), self._own_effect))
            status = await asyncio.shield(self._inflight)
            self._inflight = None
            if status.state in ("succeeded", "failed", "aborted"):
                raise _SkillFinished(status)

    def _own_effect(self, kind: str, obj: str | None) -> None:
        """A 'grasped'/'released' of the running skill ends the constraints it is meant to end."""
        if self.skill is None:
            return
        if obj is not None and obj == self.skill.obj:
            self.own_effects.append((kind, obj))
        for text, predicate in self.predicates.items():
            if text not in self.suppressed and ended_by_own_effect(self.skill, predicate, kind, obj):
                self.suppressed.add(text)
                self.ctx.emit(
                    "constraint_ended_by_skill",
                    self.ctx.sim_time(),
                    {"step": self.index, "constraint": text, "event": kind},
                )

    async def _stop_skill(self, violation: ConstraintViolated | None) -> None:
        ctx = self.ctx
        inflight = self._inflight
        if inflight is not None:
            await asyncio.gather(inflight, return_exceptions=True)
        aborted = await ctx.session.abort()
        latency = None
        if violation is not None:
            latency = ctx.clock.wall.now() - violation.wall_time
            ctx.recorder.abort_latencies_s.append(round(latency, 6))
        ctx.emit(
            "skill_aborted",
            aborted.sim_time_s,
            {
                "step": self.index,
                "skill": aborted.skill.skill,
                "state": aborted.skill.state,
                "abort_latency_s": latency,
            },
        )
