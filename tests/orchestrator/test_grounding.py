"""Instructions are grounded before the episode: REST 422 naming `instruction`, `doremi run` exits 2,
the grounded goal in the task record and the episode result; an old store still opens."""

import argparse
import asyncio
import sqlite3

import pytest

from orchestrator.cli import register
from orchestrator.main import create_app
from orchestrator.store import TaskStore
from services.common.testing import running_app
from tests.orchestrator.test_api import wait_status

PARAPHRASE = "Stack the blocks so that blue is at the bottom, then red, then green on top, please."
CANONICAL = "Stack blocks in the order of blue, red, and green"


@pytest.fixture
def make_app(fake_stack, settings):
    def make():
        stack = fake_stack()
        return create_app(settings, services=lambda request: stack.services()), stack

    return make


async def test_a_paraphrase_runs_on_its_canonical_goal_and_the_record_shows_it(make_app):
    app, stack = make_app()
    async with running_app(app) as client:
        r = await client.post("/v1/tasks", json={"task": "stack_in_order", "instruction": PARAPHRASE, "seed": 1})
        assert r.status_code == 202, r.json()
        record = await wait_status(client, r.json()["id"], {"succeeded", "failed"})
        stored = await app.state.store.get_task(record["id"])
    assert stored.grounding is not None and stored.grounding.instruction == CANONICAL
    assert record["request"]["instruction"] == PARAPHRASE, "the record keeps what was asked"
    assert record["grounding"]["instruction"] == CANONICAL
    assert record["grounding"]["goal"]["objects"] == ["blue block", "red block", "green block"]
    assert record["grounding"]["grounded_by"] == "rules"
    assert record["status"] == "succeeded", record["error"]
    assert record["result"]["goal"] == record["grounding"]["goal"], "the episode judged the grounded goal"
    assert {p.instruction for p in stack.planner.requests} == {CANONICAL}, "the planner only saw the canonical form"


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        ({"task": "stack_in_order", "instruction": "Stack blocks in the order of violet, red, and green"}, "no violet"),
        ({"task": "stack_in_order", "instruction": "Move the red box from place A to place B"}, "asks for move_box"),
        ({"task": "stack_in_order", "instruction": "Stack the red, blue and green blocks in any order"}, "open"),
        ({"task": "pick_place", "instruction": "Stack blue red green"}, "asks for stack_in_order, not pick_place"),
        (
            {"task": "stack_in_order", "instruction": "stack blue red green", "params": {"blocks": ["red", "blue"]}},
            "params.blocks says red block, blue block",
        ),
    ],
)
async def test_an_ungroundable_instruction_is_refused_before_any_episode(make_app, body, reason):
    app, stack = make_app()
    async with running_app(app) as client:
        r = await client.post("/v1/tasks", json=body)
        assert r.status_code == 422
        problem = r.json()
        assert problem["title"] == "Instruction not grounded"
        assert problem["errors"][0]["field"] == "instruction" and reason in problem["errors"][0]["reason"], problem
        assert (await client.get("/v1/tasks")).json()["tasks"] == [], "nothing was queued"
    assert stack.planner.requests == [], "no plan was asked"


async def test_a_task_without_an_instruction_is_not_grounded(make_app):
    app, stack = make_app()
    async with running_app(app) as client:
        r = await client.post("/v1/tasks", json={"task": "stack_in_order", "params": {"blocks": ["red", "blue"]}})
        assert r.status_code == 202
        record = await wait_status(client, r.json()["id"], {"succeeded", "failed"})
    assert stack.planner.grounded == [] and record["grounding"] is None
    assert record["result"]["goal"]["objects"] == ["red block", "blue block"]


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(argv)
    for name in ("planner_url", "detector_url", "sim_url"):
        setattr(args, name, None)
    return args.func(args)


def test_doremi_run_refuses_an_ungroundable_instruction_with_the_reason(capsys):
    argv = ["run", "--task", "stack_in_order", "--detector-mode", "oracle", "--planner-backend", "symbolic"]
    assert run_cli([*argv, "--instruction", "Stack blocks in the order of violet, red, and green"]) == 2
    err = capsys.readouterr().err
    assert "doremi run: instruction not grounded: the tabletop scene has no violet block" in err


def test_an_old_store_without_groundings_still_opens(tmp_path):
    path = tmp_path / "old.sqlite3"
    conn = sqlite3.connect(path)
    conn.execute(
        "CREATE TABLE tasks (id TEXT PRIMARY KEY, status TEXT NOT NULL, created_at TEXT NOT NULL, started_at TEXT, "
        "ended_at TEXT, request TEXT NOT NULL, result TEXT, error TEXT)"
    )
    conn.execute(
        "INSERT INTO tasks VALUES ('a', 'failed', '2026-12-17T11:00:00+00:00', NULL, NULL, "
        "'{\"task\": \"stack_in_order\"}', NULL, 'boom')"
    )
    conn.commit()
    conn.close()

    async def read():
        store = TaskStore(str(path))
        await store.open()
        try:
            return await store.get_task("a")
        finally:
            await store.close()

    record = asyncio.run(read())
    assert record.error == "boom" and record.grounding is None


async def test_a_planner_that_cannot_ground_now_is_a_503_and_nothing_is_queued(fake_stack, settings):
    from fastapi.responses import JSONResponse

    stack = fake_stack()

    @stack.planner.app.post("/v1/ground", include_in_schema=False)
    async def broken(body: dict) -> JSONResponse:  # noqa: ARG001
        return JSONResponse({"title": "Internal error", "status": 500}, status_code=500)

    stack.planner.app.router.routes.insert(0, stack.planner.app.router.routes.pop())
    app = create_app(settings, services=lambda request: stack.services())
    async with running_app(app) as client:
        r = await client.post("/v1/tasks", json={"task": "stack_in_order", "instruction": PARAPHRASE})
        assert r.status_code == 503 and r.json()["title"] == "Planner unavailable"
        assert "could not be grounded" in r.json()["detail"]
        assert (await client.get("/v1/tasks")).json()["tasks"] == []
