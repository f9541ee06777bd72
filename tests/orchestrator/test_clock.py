"""The clocks: absolute deadlines and missed ticks (realtime), the tick handshake (fast)."""

import asyncio

from orchestrator.clock import FastClock, ManualWallClock, RealtimeClock
from tests.orchestrator.conftest import run_episode, stack_task


async def test_realtime_ticks_on_absolute_deadlines_and_counts_overruns():
    wall = ManualWallClock(100.0)
    pacer = RealtimeClock(wall).pacer(sim_start_s=0.0, period_s=0.2, step_s=0.05, monitored=True)
    first = await pacer.next_tick()
    assert (first.index, first.missed, wall.now()) == (0, 0, 100.0)
    second = await pacer.next_tick()
    assert (second.index, second.missed) == (1, 0) and abs(wall.now() - 100.2) < 1e-9
    wall._now += 0.55  # the tick's work overran: deadlines 100.4 and 100.6 passed meanwhile
    late = await pacer.next_tick()
    # 100.4 is skipped (missed), 100.6 runs at once, late, and the schedule keeps its deadlines
    assert (late.index, late.missed) == (3, 1) and abs(late.lateness_s - 0.15) < 1e-9
    assert abs(wall.now() - 100.75) < 1e-9
    on_time = await pacer.next_tick()
    assert (on_time.index, on_time.missed) == (4, 0) and abs(wall.now() - 100.8) < 1e-9
    assert abs((await pacer.before_step(0.5)) - 0.05) < 1e-9


async def test_realtime_rate_scales_the_deadlines():
    wall = ManualWallClock(0.0)
    pacer = RealtimeClock(wall, rate=4.0).pacer(sim_start_s=10.0, period_s=0.2, step_s=0.05, monitored=True)
    await pacer.before_step(11.0)
    assert abs(wall.now() - 0.25) < 1e-9


async def test_fast_pacer_pauses_the_sim_at_each_tick_until_answered():
    pacer = FastClock().pacer(sim_start_s=1.0, period_s=0.2, step_s=0.15, monitored=True)
    log = []

    async def monitor():
        for _ in range(2):
            tick = await pacer.next_tick()
            log.append(("tick", tick.index))
            await asyncio.sleep(0.01)  # the detector thinks; the sim must not move meanwhile
            pacer.tick_done()

    async def stepper():
        t = 1.0
        while t < 1.39:
            dt = await pacer.before_step(t)
            log.append(("step", round(t, 3), round(dt, 3)))
            t += dt

    async with asyncio.timeout(5):
        await asyncio.gather(monitor(), stepper())
    assert log == [
        ("tick", 0),
        ("step", 1.0, 0.15),
        ("step", 1.15, 0.05),
        ("tick", 1),
        ("step", 1.2, 0.15),
        ("step", 1.35, 0.05),
    ]


async def test_realtime_world_moves_while_the_planner_thinks_and_fast_does_not(fake_stack, settings):
    for clock, moves in (("fast", False), ("realtime", True)):
        stack = fake_stack()
        stack.planner.delay_s = 0.15
        settings = settings.model_copy(update={"realtime_rate": 2.0})
        _, result = await run_episode(
            stack_task(clock=clock, task="pick_place", instruction="Pick the red block and place it in the fixture"),
            stack.services(),
            settings,
        )
        assert result.success
        thinking = result.exec_time_s - 1.8  # pick 1.0 s + place 0.8 s of skill time
        if moves:  # three planner calls of at least 0.15 s at rate 2: at least 0.9 s of sim time
            assert thinking >= 0.9 - 0.02, result.exec_time_s
        else:
            assert abs(thinking) < 1e-6
