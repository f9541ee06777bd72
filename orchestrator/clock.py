"""Clocks of an episode (docs/design.md "Clocks"). The episode logic is the same for every clock; only
how sim time relates to wall time differs:

- ``realtime``: sim stepping is paced to the wall clock on absolute deadlines, the monitor ticks on
  absolute wall deadlines (a late tick is counted, never made up for by drifting), and the world
  keeps moving while the planner thinks;
- ``fast``: nothing sleeps; the sim is paused at each monitor tick until the detector has answered
  and stays paused while the planner answers, so an episode is deterministic for a seed.

A clock hands out one :class:`Pacer` per step; the skill task and the monitor task of the step
meet only through it. ``ManualWallClock`` is a wall clock under a test's control.
"""

import asyncio
import time
from abc import ABC, abstractmethod
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

SIM_TIME_EPS_S = 1e-3


class WallClock:
    """Monotonic wall time and sleeping until an absolute instant."""

    def now(self) -> float:
        return time.perf_counter()

    async def sleep_until(self, instant: float) -> None:
        delay = instant - self.now()
        if delay > 0:
            await asyncio.sleep(delay)


class ManualWallClock(WallClock):
    """A wall clock that only moves when slept on: each sleep jumps to its instant (tests)."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = start

    def now(self) -> float:
        return self._now

    async def sleep_until(self, instant: float) -> None:
        self._now = max(self._now, instant)
        await asyncio.sleep(0)


@dataclass(frozen=True)
class Tick:
    index: int
    missed: int
    lateness_s: float


class Pacer(ABC):
    """What the skill task and the monitor task of one step share."""

    @abstractmethod
    async def before_step(self, sim_time_s: float) -> float:
        """Called by the skill task before each sim step; returns the dt to step by."""

    @abstractmethod
    async def next_tick(self) -> Tick:
        """Called by the monitor; returns when the next detector tick is due."""

    def tick_done(self) -> None:
        """The monitor has answered the tick (fast: the sim may move on)."""

    def answer_allowance_s(self, ticks: int) -> float | None:
        """Wall seconds ``ticks`` tick periods last, the most one tick's answer may take (realtime); None
        where the world waits for the answer (fast: the episode's wall-clock bound holds it)."""
        return None


class Clock(ABC):
    name: str

    def __init__(self, wall: WallClock | None = None) -> None:
        self.wall = wall or WallClock()

    @abstractmethod
    def pacer(self, *, sim_start_s: float, period_s: float, step_s: float, monitored: bool) -> Pacer:
        """A pacer for one step that starts at ``sim_start_s`` of sim time."""

    @abstractmethod
    async def while_thinking(self, work: Awaitable, advance: Callable[[float], Awaitable[float]], step_s: float):
        """Await ``work`` (a planner or detector call between steps); ``advance(dt)`` steps the sim."""


class _RealtimePacer(Pacer):
    def __init__(self, wall: WallClock, rate: float, sim_start_s: float, period_s: float, step_s: float) -> None:
        self.wall = wall
        self.rate = rate
        self.sim_start_s = sim_start_s
        self.wall_start = wall.now()
        self.period_wall_s = period_s / rate
        self.step_s = step_s
        self.next_index = 0

    async def before_step(self, sim_time_s: float) -> float:
        await self.wall.sleep_until(self.wall_start + (sim_time_s - self.sim_start_s) / self.rate)
        return self.step_s

    def answer_allowance_s(self, ticks: int) -> float | None:
        return ticks * self.period_wall_s

    async def next_tick(self) -> Tick:
        # LeRobot-style fixed-rate loop on absolute deadlines: a late tick skips the deadlines it
        # overran (counted as missed) instead of drifting.
        deadline = self.wall_start + self.next_index * self.period_wall_s
        now = self.wall.now()
        missed = 0
        if now > deadline + self.period_wall_s:
            missed = int((now - deadline) // self.period_wall_s)
            self.next_index += missed
            deadline = self.wall_start + self.next_index * self.period_wall_s
        await self.wall.sleep_until(deadline)
        tick = Tick(self.next_index, missed, max(0.0, self.wall.now() - deadline))
        self.next_index += 1
        return tick


class RealtimeClock(Clock):
    name = "realtime"

    def __init__(self, wall: WallClock | None = None, rate: float = 1.0) -> None:
        super().__init__(wall)
        self.rate = rate

    def pacer(self, *, sim_start_s: float, period_s: float, step_s: float, monitored: bool) -> Pacer:
        return _RealtimePacer(self.wall, self.rate, sim_start_s, period_s, step_s)

    async def while_thinking(self, work: Awaitable, advance: Callable[[float], Awaitable[float]], step_s: float):
        """The world keeps moving while the planner thinks: step the sim on wall deadlines meanwhile."""
        task = asyncio.ensure_future(work)
        stop = asyncio.Event()
        task.add_done_callback(lambda _: stop.set())

        async def keep_moving() -> None:
            wall_start = self.wall.now()
            stepped = 0.0
            while True:
                sleeper = asyncio.ensure_future(self.wall.sleep_until(wall_start + (stepped + step_s) / self.rate))
                stopper = asyncio.ensure_future(stop.wait())
                await asyncio.wait({sleeper, stopper}, return_when=asyncio.FIRST_COMPLETED)
                for pending in (sleeper, stopper):
                    pending.cancel()
                if stop.is_set():
                    # catch up to the wall clock, so thinking costs the sim exactly the time it took
                    behind = (self.wall.now() - wall_start) * self.rate - stepped
                    while behind >= SIM_TIME_EPS_S:
                        await advance(min(step_s, behind))
                        behind -= min(step_s, behind)
                    return
                await advance(step_s)
                stepped += step_s

        mover = asyncio.ensure_future(keep_moving())
        try:
            # the mover ends by itself after its current step once the work is done: no step is cut off
            await asyncio.wait({task, mover}, return_when=asyncio.FIRST_EXCEPTION)
            if mover.done() and mover.exception() is not None:
                task.cancel()
                raise mover.exception()
            return await task
        finally:
            stop.set()
            if not task.done():
                task.cancel()
            await asyncio.shield(asyncio.gather(mover, return_exceptions=True))


class _FastPacer(Pacer):
    def __init__(self, sim_start_s: float, period_s: float, step_s: float, monitored: bool) -> None:
        self.period_s = period_s
        self.step_s = step_s
        self.monitored = monitored
        self.sim_start_s = sim_start_s
        self.next_index = 0
        self._due = asyncio.Event()
        self._done = asyncio.Event()

    def _tick_time(self, index: int) -> float:
        return self.sim_start_s + index * self.period_s

    async def before_step(self, sim_time_s: float) -> float:
        if not self.monitored:
            return self.step_s
        # The sim is paused here while the monitor's tick is answered.
        while sim_time_s >= self._tick_time(self.next_index) - SIM_TIME_EPS_S:
            self._done.clear()
            self._due.set()
            await self._done.wait()
            self.next_index += 1
        return max(SIM_TIME_EPS_S, min(self.step_s, self._tick_time(self.next_index) - sim_time_s))

    async def next_tick(self) -> Tick:
        await self._due.wait()
        self._due.clear()
        return Tick(self.next_index, 0, 0.0)

    def tick_done(self) -> None:
        self._done.set()


class FastClock(Clock):
    name = "fast"

    def pacer(self, *, sim_start_s: float, period_s: float, step_s: float, monitored: bool) -> Pacer:
        return _FastPacer(sim_start_s, period_s, step_s, monitored)

    async def while_thinking(self, work: Awaitable, advance: Callable[[float], Awaitable[float]], step_s: float):
        """The sim is paused while the planner answers: planning takes no sim time."""
        return await work


def make_clock(name: str, *, rate: float = 1.0, wall: WallClock | None = None) -> Clock:
    if name == "realtime":
        return RealtimeClock(wall, rate)
    if name == "fast":
        return FastClock(wall)
    raise ValueError(f"unknown clock {name!r}; valid names: fast, realtime")
