"""The monitor task: every Δt of sim time, ask the detector about the active constraints
(Algorithm 1 lines 5-9) and raise :class:`ConstraintViolated` after k consecutive "no" (C.1).

Missed ticks (the detector failed after its retries, or a realtime tick overran its deadline) are
neither a "yes" nor a "no": the streaks stay as they are, the miss is logged as an event and
counted, and after ``max_consecutive_missed_ticks`` misses in a row the episode fails with
:class:`DetectorUnavailable`. A miss never passes as a satisfied constraint. Ticks overrun while
the previous tick got no answer are unanswered too; in the realtime clock a tick whose frame or
answer is still outstanding after that many tick periods fails the episode at once, naming the
service waited on (a hung detector or sim: docs/design.md "Failure and resource bounds").
Once :data:`SHARE_MIN_TICKS` ticks have been counted, missed ticks beyond
``max_missed_tick_share`` of them end the episode failed (:class:`MonitoredBlind`) instead of
letting it go on unmonitored; the episode checks the share once more when it ends.

Monitoring a running step (:meth:`Monitor.run`, paced by the step's clock, docs/design.md
"Clocks") and checking "Done" with the robot idle (:meth:`Monitor.verify`) share one tick,
:meth:`Monitor._tick`: observe, count, emit ``detector_tick``, raise on a violation.
"""

import asyncio
import logging

from orchestrator.clients import CALLS_IN_FLIGHT, ServiceCallError
from orchestrator.clock import Pacer
from orchestrator.engine.context import StepContext
from orchestrator.engine.errors import ConstraintViolated, DetectorUnavailable, MonitoredBlind
from orchestrator.engine.observe import Answer, Observation

log = logging.getLogger("doremi.orchestrator.monitor")

SHARE_MIN_TICKS = 20
"""Ticks (4 s at Δt = 0.2 s) counted before the missed share can end an episode mid-way: one early
miss is not yet a share."""


def blind_reason(recorder, max_share: float) -> str | None:
    """Why the episode counts as monitored blind, or None while its missed share is within ``max_share``."""
    share = recorder.missed_share()
    if share <= max_share:
        return None
    total = recorder.missed_ticks + recorder.detector_ticks
    return (
        f"{recorder.missed_ticks} of {total} detector ticks missed ({share:.0%}), more than "
        f"max_missed_tick_share={max_share:g}: the detector could not keep up"
    )


class Monitor:
    def __init__(
        self, ctx: StepContext, constraints: list[str], suppressed: set[str], step_index: int, k: int | None = None
    ) -> None:
        self.ctx = ctx
        self.k = ctx.ensemble_k if k is None else k
        """Consecutive "no" answers that make a violation: the episode's k (C.1) unless told."""
        self.constraints = constraints
        self.suppressed = suppressed  # ended by the running skill's own effect (docs/design.md "One episode")
        self.step_index = step_index
        self.streaks = {c: 0 for c in constraints}
        self.last_unsatisfied: set[str] = set()

    def active(self) -> list[str]:
        return [c for c in self.constraints if c not in self.suppressed]

    async def run(self, pacer: Pacer) -> None:
        """Tick on the pacer's schedule until a violation is raised (the step's TaskGroup ends it otherwise)."""
        recorder = self.ctx.recorder
        while True:
            tick = await pacer.next_tick()
            recorder.tick_lateness_s.append(tick.lateness_s)
            recorder.tick_steps.append(self.step_index)
            if tick.missed:
                # overrun by a slow answer, or unanswered after a tick the detector did not answer
                answered = recorder.consecutive_missed == 0
                self._missed(
                    tick.missed, f"realtime tick overran {tick.missed} deadline(s)", tick.index, answered=answered
                )
            active = self.active()
            if active:
                await self._bounded_tick(
                    active,
                    tick.index,
                    pacer.answer_allowance_s(self.ctx.max_consecutive_missed_ticks),
                    lateness_s=tick.lateness_s,
                )
            pacer.tick_done()

    async def _bounded_tick(
        self, active: list[str], tick_index: int, allowance_s: float | None, *, lateness_s: float | None = None
    ) -> None:
        """A tick that may wait ``allowance_s`` at most (None: as long as the call policy allows)."""
        if allowance_s is None:
            await self._tick(active, tick_index, lateness_s=lateness_s)
            return
        pending = asyncio.ensure_future(self._tick(active, tick_index, lateness_s=lateness_s))
        try:
            await asyncio.wait({pending}, timeout=allowance_s)
        except asyncio.CancelledError:
            pending.cancel()
            await asyncio.gather(pending, return_exceptions=True)
            raise
        if pending.done():
            pending.result()
            return
        calls = CALLS_IN_FLIGHT.get()
        oldest = calls.oldest() if calls is not None else None  # read while the tick still waits
        pending.cancel()
        await asyncio.gather(pending, return_exceptions=True)
        service, operation = oldest[:2] if oldest else ("detector", "detect")
        detail = (
            f"no answer for {self.ctx.max_consecutive_missed_ticks} tick periods ({allowance_s:.2f} s, "
            "max_consecutive_missed_ticks): it hung"
        )
        if service != "detector":
            raise ServiceCallError(service, operation, detail)
        raise DetectorUnavailable(f"the detector hung: {detail}")

    async def verify(self) -> None:
        """Check the constraints with the robot idle, Δt apart, until a tick finds them all satisfied
        (returns) or one of them is answered "no" k times in a row (raises ConstraintViolated)."""
        tick = 0
        while True:
            if tick:
                await self.ctx.idle(self.ctx.detector_period_s)
            active = self.active()
            if not active:
                return
            observation = await self._tick(active, tick, verify=True)
            if observation is not None and not self.last_unsatisfied:
                return
            tick += 1

    async def _tick(
        self, active: list[str], tick_index: int, *, verify: bool = False, lateness_s: float | None = None
    ) -> Observation | None:
        """One detector tick: observe ``active``, count it, emit ``detector_tick`` and raise
        :class:`ConstraintViolated` on the k-th consecutive "no". None: the tick was missed (counted).
        ``lateness_s``: how late the pacer started the tick (realtime), reported with it."""
        ctx = self.ctx
        try:
            observation = await ctx.observer.observe(active)
        except ServiceCallError as exc:
            if exc.service != "detector":
                raise
            self._missed(1, str(exc), tick_index)
            return None
        ctx.recorder.consecutive_missed = 0
        ctx.recorder.detector_ticks += 1
        violated = self._update(observation.answers)
        data = {"step": self.step_index, "tick": tick_index}
        if verify:
            data["verify"] = True
        if lateness_s is not None:
            data["lateness_s"] = round(lateness_s, 6)
        if observation.frame is not None:
            data["frame"] = observation.frame
        if observation.violation_confidence is not None:
            data["violation_confidence"] = observation.violation_confidence
        data["answers"] = [
            {"constraint": a.constraint, "satisfied": a.satisfied, "truth": a.truth, "p_yes": a.p_yes}
            for a in observation.answers
        ]
        ctx.emit("detector_tick", observation.sim_time_s, data)
        if violated is not None:
            truth = next(a.truth for a in observation.answers if a.constraint == violated)
            raise ConstraintViolated(
                violated, observation.sim_time_s, ctx.clock.wall.now(), sorted(self.last_unsatisfied), truth
            )
        return observation

    def _update(self, answers: list[Answer]) -> str | None:
        """Label each answer and update the streaks; the first constraint to reach k "no" in a row, if any."""
        k = self.k
        violated = None
        self.last_unsatisfied = set()
        for answer in answers:
            self.ctx.recorder.label(answer.satisfied, answer.truth)
            if answer.constraint in self.suppressed:
                # the skill ended it itself between the frame and now
                self.streaks[answer.constraint] = 0
                continue
            if answer.satisfied:
                self.streaks[answer.constraint] = 0
                continue
            self.last_unsatisfied.add(answer.constraint)
            self.streaks[answer.constraint] += 1
            if self.streaks[answer.constraint] >= k and violated is None:
                violated = answer.constraint
        return violated

    def _missed(self, n: int, reason: str, tick_index: int, *, answered: bool = False) -> None:
        """Count and log ``n`` missed ticks; ``answered``: the detector answers, only too late for them."""
        ctx = self.ctx
        recorder = ctx.recorder
        recorder.missed_ticks += n
        if not answered:
            recorder.consecutive_missed += n
        log.warning("episode %s: detector tick %d missed (%s)", ctx.task_id, tick_index, reason)
        ctx.emit(
            "detector_tick_missed",
            ctx.sim_time(),
            {"step": self.step_index, "tick": tick_index, "missed": n, "reason": reason},
        )
        if recorder.consecutive_missed >= ctx.max_consecutive_missed_ticks:
            raise DetectorUnavailable(
                f"{recorder.consecutive_missed} detector ticks in a row got no answer; last: {reason}"
            )
        if recorder.missed_ticks + recorder.detector_ticks >= SHARE_MIN_TICKS:
            blind = blind_reason(recorder, ctx.max_missed_tick_share)
            if blind is not None:
                raise MonitoredBlind(blind)
