"""A hung (SIGSTOP) or dead (SIGKILL) planner, detector or sim mid-episode, on real service processes
(loopback): the episode ends failed, naming the service, within its time limit plus the documented
wall margin (``ORCH_EPISODE_WALL_MARGIN_S``), in both clocks — with the default call timeouts and
retries, which alone would hold it for minutes."""

import os
import signal
import time

import httpx
import pytest

from doremi.launcher import ServiceGroup
from orchestrator.clock import make_clock
from orchestrator.config import OrchestratorSettings
from orchestrator.engine import Episode
from orchestrator.policies import make_policy
from orchestrator.stack import configured_urls, open_stack
from schemas.orchestrator import TaskCreate

TIME_LIMIT_S = 3.0
MARGIN_S = 2.0
# the service, and the episode event after which it is frozen or killed: the planner once a step has
# ended (the next plan waits on it), the detector and the sim once a monitored step runs
VICTIMS = {"planner": "step_ended", "detector": "step_started", "sim": "step_started"}


def settings_for(urls: dict[str, str]) -> OrchestratorSettings:
    return OrchestratorSettings(
        planner_url=urls["planner"],
        detector_url=urls["detector"],
        sim_url=urls["sim"],
        db_path=":memory:",
        episode_wall_margin_s=MARGIN_S,
    )


@pytest.fixture(scope="module")
def services(tmp_path_factory):
    with ServiceGroup(
        ["planner", "detector", "sim"], log_dir=tmp_path_factory.mktemp("logs"), ready_timeout_s=180
    ) as group:
        yield group


async def run_with_fault(urls: dict[str, str], pid: int, victim: str, sig: signal.Signals, clock: str):
    task = TaskCreate(
        task="stack_in_order",
        instruction="Stack blocks in the order of blue, red, and green",
        detector="service",
        clock=clock,
        time_limit_s=TIME_LIMIT_S,
    )
    settings = settings_for(urls)
    sent = []

    def emit(kind, sim_time_s, data):
        if kind == VICTIMS[victim] and not sent:
            os.killpg(pid, sig)
            sent.append(kind)

    async with open_stack(settings, urls=configured_urls(settings)) as stack:
        episode = Episode(task, stack, make_clock(clock), settings, policy=make_policy(task), emit=emit)
        started = time.monotonic()
        result = await episode.run()
        elapsed = time.monotonic() - started
    assert sent, f"the episode never reached {VICTIMS[victim]}"
    return episode, result, elapsed


@pytest.mark.parametrize("clock", ["realtime", "fast"])
@pytest.mark.parametrize("victim", list(VICTIMS))
async def test_a_frozen_service_ends_the_episode_failed_within_its_bound(services, victim, clock):
    svc = next(s for s in services.running if s.name == victim)
    try:
        episode, result, elapsed = await run_with_fault(services.urls, svc.pid, victim, signal.SIGSTOP, clock)
    finally:
        os.killpg(svc.pid, signal.SIGCONT)
    assert not result.success
    # the time limit plus the margin; in the fast clock the world waits while the planner thinks, so
    # the time inside planner calls is added, each call bounded by the planner's own plan timeout
    extra_s = episode.wall_bound_s - (TIME_LIMIT_S + MARGIN_S)
    if clock == "realtime":
        assert extra_s == 0
    else:
        plan_timeout_s = httpx.get(services.urls["planner"] + "/readyz", timeout=10).json()["plan_timeout_s"]
        assert 0 <= extra_s <= (plan_timeout_s + 1.0 if victim == "planner" else 1.0), extra_s
    assert elapsed <= episode.wall_bound_s, (elapsed, result.ended_reason)
    # the realtime monitor gives up on a frame or answer after max_consecutive_missed_ticks periods; the
    # wall-clock bound ends whatever else waits on a hung service; a frozen planner in the fast clock
    # runs out of its own plan timeout
    assert result.ended_reason.startswith(("wall-clock bound", f"{victim} failure", "detector unavailable"))
    assert victim in result.ended_reason, result.ended_reason
    assert "hung" in result.ended_reason or (victim, clock) == ("planner", "fast"), result.ended_reason


@pytest.mark.parametrize("victim", list(VICTIMS))
async def test_a_killed_service_ends_the_episode_failed_within_its_bound(services, tmp_path, victim):
    with ServiceGroup([victim], log_dir=tmp_path / "logs", ready_timeout_s=180) as own:
        urls = {**services.urls, victim: own.urls[victim]}
        episode, result, elapsed = await run_with_fault(urls, own.running[0].pid, victim, signal.SIGKILL, "realtime")
    assert not result.success
    assert victim in result.ended_reason, result.ended_reason
    assert elapsed <= episode.wall_bound_s, (elapsed, result.ended_reason)
