"""Admission of realtime episodes: no more at once than the detector's throughput answers every Δt."""

import asyncio

import pytest

from orchestrator.admission import RealtimeAdmission
from orchestrator.config import OrchestratorSettings
from orchestrator.main import create_app
from schemas.orchestrator import TaskCreate
from services.common.testing import running_app
from tests.orchestrator.test_api import STACK, wait_status


async def test_realtime_episodes_beyond_the_capacity_wait_queued_and_fast_ones_do_not(fake_stack, settings):
    stack = fake_stack()
    overrides = {"realtime_capacity": 1, "max_concurrent_episodes": 4}
    app = create_app(settings.model_copy(update=overrides), services=lambda request: stack.services())
    async with running_app(app) as client:
        first = (await client.post("/v1/tasks", json={**STACK, "clock": "realtime"})).json()["id"]
        await wait_status(client, first, {"running"})
        second = (await client.post("/v1/tasks", json={**STACK, "clock": "realtime", "seed": 2})).json()["id"]
        fast = (await client.post("/v1/tasks", json={**STACK, "seed": 3})).json()["id"]
        oracle = {**STACK, "clock": "realtime", "seed": 4, "detector": "oracle"}  # asks no detector: no wait
        unmonitored = (await client.post("/v1/tasks", json=oracle)).json()["id"]
        assert (await wait_status(client, fast, {"succeeded", "failed"}))["status"] == "succeeded"
        await wait_status(client, unmonitored, {"running", "succeeded"})
        assert (await client.get(f"/v1/tasks/{second}")).json()["status"] == "queued"
        assert (await client.get(f"/v1/tasks/{first}")).json()["status"] == "running"
        await client.delete(f"/v1/tasks/{first}")
        assert (await wait_status(client, second, {"running", "succeeded"}))["status"] in ("running", "succeeded")


def realtime(seed: int, period_s: float = 0.2) -> TaskCreate:
    return TaskCreate.model_validate({**STACK, "seed": seed, "clock": "realtime", "detector_period_s": period_s})


async def test_the_measured_capacity_counts_every_replica_and_the_detector_period():
    # 10 frames/s measured on each of 2 replicas, half of it usable: 10 frames/s, two episodes at Δt = 0.2 s
    settings = OrchestratorSettings(db_path=":memory:", detector_url="http://a:1,http://b:2", detector_utilisation=0.5)
    admission = RealtimeAdmission(settings)
    asked = []

    async def frames_per_s():
        asked.append(1)
        return 10.0

    entered = []

    async def episode(task: TaskCreate, hold: asyncio.Event):
        async with admission.slot(task, frames_per_s):
            entered.append(task.seed)
            await hold.wait()

    holds = [asyncio.Event() for _ in range(3)]
    tasks = [asyncio.create_task(episode(realtime(i), holds[i])) for i in range(3)]
    await asyncio.sleep(0.05)
    assert entered == [0, 1] and admission.budget == pytest.approx(10.0)
    holds[0].set()
    await asyncio.sleep(0.05)
    assert entered == [0, 1, 2], "the third starts when one ends"
    # an episode at Δt = 0.1 s asks twice the frames: it waits until two slots' worth is free
    slow_hold = asyncio.Event()
    heavy = asyncio.create_task(episode(realtime(9, period_s=0.1), slow_hold))
    await asyncio.sleep(0.05)
    assert 9 not in entered
    holds[1].set()
    await asyncio.sleep(0.05)
    assert 9 not in entered
    holds[2].set()
    await asyncio.sleep(0.05)
    assert entered[-1] == 9
    slow_hold.set()
    await asyncio.gather(*tasks, heavy)
    assert len(asked) == 1, "measured once"
    assert admission.load == pytest.approx(0.0) and admission.admitted == 0


async def test_one_episode_runs_even_when_it_alone_exceeds_the_budget():
    admission = RealtimeAdmission(OrchestratorSettings(db_path=":memory:", realtime_capacity=1))

    async def unused():
        raise AssertionError("a configured capacity is not measured")

    async with asyncio.timeout(1):
        async with admission.slot(realtime(0, period_s=0.05), unused):
            assert admission.admitted == 1
