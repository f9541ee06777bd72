"""Detector replicas: requests spread over two real detector processes; one killed mid-episode costs
at most a missed tick, the episode goes on through the other — in the fast clock and in the realtime
clock (ticks every 0.2 s of wall time, as a deployment runs)."""

import time

import httpx
import pytest

from doremi.launcher import free_port, spawn, stop, wait_ready
from orchestrator.clients.base import OVERLOADED
from orchestrator.clients.replicas import ReplicaTransport, split_urls
from orchestrator.clock import make_clock
from orchestrator.config import OrchestratorSettings
from orchestrator.engine import Episode
from orchestrator.policies import make_policy
from orchestrator.stack import open_stack, url_client
from tests.orchestrator.conftest import stack_task


def detect_requests(url: str) -> float:
    """Requests a detector answered on /v1/detect, from its /metrics."""
    text = httpx.get(f"{url}/metrics", timeout=5).text
    rows = [r for r in text.splitlines() if r.startswith("doremi_http_requests_total") and 'route="/v1/detect"' in r]
    return sum(float(r.rsplit(" ", 1)[1]) for r in rows)


@pytest.fixture
def two_detectors(tmp_path):
    replicas = [
        spawn("detector", "127.0.0.1", {"detector": free_port()}, tmp_path / "logs", {"DETECTOR_BATCH_WINDOW_MS": "0"})
        for _ in range(2)
    ]
    try:
        wait_ready(replicas, timeout_s=180)
        yield replicas
    finally:
        stop(replicas)


@pytest.mark.slow
@pytest.mark.parametrize("clock", ["fast", "realtime"])
async def test_a_replica_killed_mid_episode_costs_at_most_a_missed_tick(two_detectors, tmp_path, clock):
    first, second = two_detectors
    settings = OrchestratorSettings(db_path=":memory:", replica_cooldown_s=60.0)
    seen: dict[str, float] = {}
    events: list = []

    def kill_first_after_a_few_ticks(kind, sim_time_s, data):
        events.append((kind, sim_time_s, data))
        ticks = sum(1 for e in events if e[0] == "detector_tick")
        if kind == "detector_tick" and ticks == 6 and first.process.poll() is None:
            seen["first"], seen["second"] = detect_requests(first.url), detect_requests(second.url)
            first.process.kill()
            first.process.wait(10)
            seen["ticks_before_kill"] = ticks

    urls = {"detector": f"{first.url},{second.url}"}
    async with open_stack(settings, urls=urls) as services:
        spec = stack_task(seed=4, disturbances={"drop_p": 0.0})
        episode = Episode(
            spec, services, make_clock(clock), settings, policy=make_policy(spec), emit=kill_first_after_a_few_ticks
        )
        result = await episode.run()
    assert "ticks_before_kill" in seen, "the episode ended before the kill"
    assert seen["first"] >= 2 and seen["second"] >= 2, f"both replicas answered before the kill: {seen}"
    assert result.missed_ticks <= 1, result
    assert not result.ended_reason.startswith("detector unavailable"), result.ended_reason
    assert result.detector_ticks > seen["ticks_before_kill"], "monitoring went on after the kill"
    assert detect_requests(second.url) > seen["second"], "the surviving replica answered the rest"


async def test_a_refused_replica_is_skipped_within_the_call_and_while_it_cools_down():
    dead = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    calls = []

    def answer(request: httpx.Request) -> httpx.Response:
        calls.append(str(request.url))
        return httpx.Response(200, json={"ok": True})

    transport = ReplicaTransport([dead, "http://live:1"], limits=httpx.Limits(), cooldown_s=60.0)
    refusing = _RefusingThen(httpx.MockTransport(answer), refused_host="127.0.0.1")
    transport.transport = refusing
    async with httpx.AsyncClient(base_url="http://detector", transport=transport) as client:
        for _ in range(4):
            assert (await client.get("/v1/x?y=1")).status_code == 200
    assert calls == ["http://live:1/v1/x?y=1"] * 4, "every call answered by the live replica, none lost"
    assert refusing.refused == 1, "the refused replica is not tried again while it cools down"


async def test_an_overloaded_replica_hands_the_call_to_the_next_and_stays_in_turn():
    overloaded = {"type": OVERLOADED, "title": "Detector overloaded", "status": 503}
    calls = []

    def answer(request: httpx.Request) -> httpx.Response:
        calls.append(request.url.host)
        if request.url.host == "busy":
            return httpx.Response(503, headers={"Retry-After": "1"}, json=overloaded)
        return httpx.Response(200, json={"ok": True})

    transport = ReplicaTransport(["http://busy:1", "http://free:1"], limits=httpx.Limits(), cooldown_s=60.0)
    transport.transport = httpx.MockTransport(answer)
    async with httpx.AsyncClient(base_url="http://detector", transport=transport) as client:
        answers = [(await client.post("/v1/detect", content=b"frame")).status_code for _ in range(4)]
    assert answers == [200] * 4
    assert calls == ["busy", "free", "free", "busy", "free", "free"], "busy keeps its turn and hands each call on"
    assert all(r.healthy(time.monotonic()) for r in transport.replicas), "shedding load is not being down"
    # every replica overloaded: the call gets the last one's 503 (the monitor counts a missed tick)
    transport = ReplicaTransport(["http://busy:1", "http://busy:2"], limits=httpx.Limits(), cooldown_s=60.0)
    transport.transport = httpx.MockTransport(answer)
    async with httpx.AsyncClient(base_url="http://detector", transport=transport) as client:
        assert (await client.post("/v1/detect", content=b"frame")).status_code == 503


class _RefusingThen(httpx.AsyncBaseTransport):
    """Refuses connections to one host (as a stopped process does), forwards the rest."""

    def __init__(self, inner: httpx.AsyncBaseTransport, refused_host: str) -> None:
        self.inner, self.refused_host, self.refused = inner, refused_host, 0

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        if request.url.host == self.refused_host:
            self.refused += 1
            raise httpx.ConnectError("connection refused", request=request)
        return await self.inner.handle_async_request(request)


def test_several_urls_only_for_stateless_services():
    settings = OrchestratorSettings(db_path=":memory:")
    assert split_urls(" http://a:1 ,http://b:2") == ["http://a:1", "http://b:2"]
    with pytest.raises(ValueError, match="sim takes one URL"):
        url_client("sim", "http://a:1,http://b:2", settings)
    with pytest.raises(ValueError, match="not an http"):
        split_urls("a:1")
