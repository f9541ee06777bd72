"""``doremi plan``: one planning call through the planner service, registered by ``register``.

With no planner URL configured (``--planner-url`` or ``DOREMI_PLANNER_URL``) the service is
started in-process. The instruction is grounded first (``POST /v1/ground``, in ``--scene`` or else
each scene in turn): one that states no goal of a scene exits 2 with the planner's reason, and the
plan is asked with the goal's canonical instruction. The admissible skills and constraint phrases
default to those a sim session of the grounded goal offers.
"""

import argparse
import asyncio
import json
import os
from contextlib import asynccontextmanager
from pathlib import Path

PLANNER_URL_ENV = "DOREMI_PLANNER_URL"


def register(subparsers: argparse._SubParsersAction) -> None:
    plan = subparsers.add_parser("plan", help="plan the next step (or the whole task) with the planner service")
    plan.add_argument("--instruction", required=True, help="e.g. 'Stack blocks in the order of blue, red, and green'")
    plan.add_argument("--history-file", type=Path, help="JSON list of history entries ({step, constraints, feedback})")
    plan.add_argument("--backend", help="planner backend (in-process only; default: PLANNER_BACKEND or hf)")
    add_openai_arguments(plan)
    plan.add_argument("--scene", choices=["tabletop", "room"], help="default: the scene the instruction grounds in")
    plan.add_argument(
        "--skill", action="append", dest="skills", help="an admissible skill (repeat); default: the task's"
    )
    plan.add_argument(
        "--constraint", action="append", dest="constraints", help="an admissible constraint phrase (repeat)"
    )
    plan.add_argument("--full", action="store_true", help="plan the whole task open loop (POST /v1/plan/full)")
    plan.add_argument(
        "--planner-url",
        default=os.environ.get(PLANNER_URL_ENV),
        help=f"planner URL (env {PLANNER_URL_ENV}); in process when unset",
    )
    plan.add_argument("--json", action="store_true", help="print the response as JSON")
    plan.set_defaults(func=plan_command)
    from services.planner.learned.cli import register as register_learned

    register_learned(subparsers)


def add_openai_arguments(parser) -> None:
    """The openai backend's endpoint and model, for a planner started in-process (``doremi plan``, ``doremi run``)."""
    parser.add_argument(
        "--openai-base-url", help="OpenAI-compatible API root of the openai backend (default: PLANNER_OPENAI_BASE_URL)"
    )
    parser.add_argument("--openai-model", help="model the openai backend asks for (default: PLANNER_OPENAI_MODEL)")


def planner_overrides(args: argparse.Namespace, backend: str | None) -> dict:
    """The ``PlannerSettings`` fields the flags set (the rest come from ``PLANNER_*``)."""
    fields = {"backend": backend, "openai_base_url": args.openai_base_url, "openai_model": args.openai_model}
    return {name: value for name, value in fields.items() if value is not None}


class NotGrounded(Exception):
    """The planner grounded the instruction in no scene's goal; the message says why."""


def ground_request(instruction: str, scene: str) -> dict:
    from language.scenes import scene_vocabulary

    vocabulary = scene_vocabulary(scene)
    return {
        "instruction": instruction,
        "scene": scene,
        "objects": list(vocabulary.objects),
        "places": list(vocabulary.places),
    }


async def ground(client, instruction: str, scene: str | None) -> dict:
    """``POST /v1/ground`` in ``scene`` (else each scene in turn): the grounded goal and its
    canonical instruction, or :class:`NotGrounded` with the planner's reasons."""
    reasons = []
    for candidate in [scene] if scene else ["tabletop", "room"]:
        response = await client.post("/v1/ground", json=ground_request(instruction, candidate))
        data = response.json()
        if response.status_code == 200:
            return data
        if response.status_code != 422:
            raise NotGrounded(f"{response.status_code} {data.get('title')}: {data.get('detail')}")
        reason = data["errors"][0]["reason"] if data.get("errors") else data.get("detail")
        reasons.append(reason if scene else f"{candidate}: {reason}")
    raise NotGrounded(f"instruction not grounded: {'; '.join(reasons)}")


def build_body(args: argparse.Namespace, grounded: dict) -> dict:
    from language.goals import from_wire
    from schemas.planner import GroundedGoal, HistoryEntry
    from services.planner.tasks import vocabulary

    goal = from_wire(GroundedGoal.model_validate(grounded["goal"]))
    default_skills, default_constraints = vocabulary(goal)
    body = {
        "instruction": grounded["instruction"],
        "scene": goal.scene,
        "admissible_skills": args.skills or default_skills,
        "admissible_constraints": args.constraints if args.constraints is not None else default_constraints,
    }
    if args.full:
        return body
    history = []
    if args.history_file is not None:
        raw = json.loads(args.history_file.read_text())
        entries = raw["history"] if isinstance(raw, dict) else raw
        history = [HistoryEntry.model_validate(e).model_dump() for e in entries]
    return {**body, "history": history}


@asynccontextmanager
async def _client(args: argparse.Namespace):
    import httpx

    if args.planner_url:
        from services.common.auth import client_headers

        async with httpx.AsyncClient(base_url=args.planner_url, timeout=600, headers=client_headers()) as client:
            yield client
        return
    from services.common.testing import running_app
    from services.planner.config import PlannerSettings
    from services.planner.main import create_app

    async with running_app(create_app(PlannerSettings(**planner_overrides(args, args.backend)))) as client:
        yield client


async def _call(args: argparse.Namespace) -> tuple[dict, int, dict]:
    """Ground the instruction, then plan with its canonical wording: (grounded, status, plan)."""
    async with _client(args) as client:
        grounded = await ground(client, args.instruction, args.scene)
        response = await client.post("/v1/plan/full" if args.full else "/v1/plan", json=build_body(args, grounded))
        return grounded, response.status_code, response.json()


def _summary(grounded: dict, data: dict, full: bool) -> str:
    lines = [f"goal: {grounded['instruction']}"]
    if full:
        lines += [f"({i}) {s['step']}  [{', '.join(s['constraints'])}]" for i, s in enumerate(data["steps"], start=1)]
    else:
        lines += [
            f"step: {data['step']}",
            f"constraints: {data['constraints']}",
            f"added: {data['added']}  removed: {data['removed']}",
        ]
        if data.get("scores"):
            best = sorted(data["scores"], key=lambda s: -s["logprob"])[:5]
            lines.append("top scores: " + ", ".join(f"{s['skill']} {s['logprob']:.2f}" for s in best))
    lines.append(f"{data['backend']} / {data['model']}: {data['latency_ms']:.1f} ms")
    return "\n".join(lines)


def plan_command(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    try:
        grounded, status, data = asyncio.run(_call(args))
    except (NotGrounded, ValidationError, OSError, ValueError, RuntimeError) as exc:
        print(f"doremi plan: {exc}")
        return 2
    if status != 200:
        print(
            json.dumps(data, indent=2)
            if args.json
            else f"doremi plan: {status} {data.get('title')}: {data.get('detail')}"
        )
        return 1
    print(json.dumps({**data, "grounded": grounded}, indent=2) if args.json else _summary(grounded, data, args.full))
    return 0
