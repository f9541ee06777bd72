"""``doremi plan``: one planning call through the planner service, registered by ``register``.

With no planner URL configured (``--planner-url`` or ``DOREMI_PLANNER_URL``) the service is
started in-process. The scene, admissible skills and constraint phrases default to those a
sim session of the instruction's task family offers.
"""

import argparse
import asyncio
import json
import os
from pathlib import Path

PLANNER_URL_ENV = "DOREMI_PLANNER_URL"


def register(subparsers: argparse._SubParsersAction) -> None:
    plan = subparsers.add_parser("plan", help="plan the next step (or the whole task) with the planner service")
    plan.add_argument("--instruction", required=True, help="e.g. 'Stack blocks in the order of blue, red, and green'")
    plan.add_argument("--history-file", type=Path, help="JSON list of history entries ({step, constraints, feedback})")
    plan.add_argument("--backend", help="planner backend (in-process only; default: PLANNER_BACKEND or symbolic)")
    plan.add_argument("--scene", choices=["tabletop", "room"], help="default: the scene of the instruction's task")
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


def build_body(args: argparse.Namespace) -> dict:
    from schemas.planner import HistoryEntry
    from services.planner.tasks import parse_task, vocabulary

    scene, skills, constraints = args.scene, args.skills, args.constraints
    if scene is None or skills is None or constraints is None:
        task = parse_task(args.instruction)
        default_skills, default_constraints = vocabulary(task)
        scene = scene or task.scene
        skills = skills or default_skills
        constraints = constraints if constraints is not None else default_constraints
    body = {
        "instruction": args.instruction,
        "scene": scene,
        "admissible_skills": skills,
        "admissible_constraints": constraints,
    }
    if args.full:
        return body
    history = []
    if args.history_file is not None:
        raw = json.loads(args.history_file.read_text())
        entries = raw["history"] if isinstance(raw, dict) else raw
        history = [HistoryEntry.model_validate(e).model_dump() for e in entries]
    return {**body, "history": history}


async def _call(args: argparse.Namespace, body: dict) -> tuple[int, dict]:
    import httpx

    path = "/v1/plan/full" if args.full else "/v1/plan"
    if args.planner_url:
        async with httpx.AsyncClient(base_url=args.planner_url, timeout=600) as client:
            response = await client.post(path, json=body)
            return response.status_code, response.json()
    from services.common.testing import running_app
    from services.planner.config import PlannerSettings
    from services.planner.main import create_app

    settings = PlannerSettings(backend=args.backend) if args.backend else PlannerSettings()
    async with running_app(create_app(settings)) as client:
        response = await client.post(path, json=body)
        return response.status_code, response.json()


def _summary(data: dict, full: bool) -> str:
    if full:
        lines = [f"({i}) {s['step']}  [{', '.join(s['constraints'])}]" for i, s in enumerate(data["steps"], start=1)]
    else:
        lines = [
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

    from services.planner.tasks import UnknownTaskError

    try:
        body = build_body(args)
        status, data = asyncio.run(_call(args, body))
    except (UnknownTaskError, ValidationError, OSError, ValueError, RuntimeError) as exc:
        print(f"doremi plan: {exc}")
        return 2
    if status != 200:
        print(
            json.dumps(data, indent=2)
            if args.json
            else f"doremi plan: {status} {data.get('title')}: {data.get('detail')}"
        )
        return 1
    print(json.dumps(data, indent=2) if args.json else _summary(data, args.full))
    return 0
