"""Sim tests: offscreen MuJoCo on the CPU, helpers that drive a session the way the API does."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import argparse  # noqa: E402

import pytest  # noqa: E402

from schemas.sim import SkillStatus  # noqa: E402
from schemas.tasks import TaskSpec  # noqa: E402
from services.sim.cli import register  # noqa: E402
from services.sim.scenes.tabletop import TabletopScene  # noqa: E402
from services.sim.session import Session  # noqa: E402

STACK = ["blue", "red", "green"]
STACK_SKILLS = [
    "Pick the red block",
    "Place the red block on the blue block",
    "Pick the green block",
    "Place the green block on the red block",
]


def make_session(**spec) -> Session:
    return Session("test", TabletopScene(TaskSpec(**spec)))


def run_to_end(session: Session, skill: str, dt: float, limit_s: float) -> tuple[SkillStatus, list]:
    """Start a skill and step until it ends (or ``limit_s`` passes); returns its final status and the events seen."""
    status = session.start_skill(skill)
    events = []
    deadline = session.sim_time + limit_s
    while status.state == "running" and session.sim_time < deadline:
        step = session.step(dt)
        events += step.events
        status = step.skill
    return status, events


def run_skill(session: Session, skill: str, dt: float = 0.2, limit_s: float = 10.0) -> tuple[str, list]:
    """Start a skill and step until it ends; returns its final state and the events seen."""
    status, events = run_to_end(session, skill, dt, limit_s)
    return status.state, events


def parse_cli(argv: list[str]) -> argparse.Namespace:
    """``argv`` parsed by a ``doremi`` parser holding only the sim's commands."""
    parser = argparse.ArgumentParser(prog="doremi")
    register(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


@pytest.fixture
def stack_session() -> Session:
    return make_session(task="stack_in_order", params={"blocks": STACK}, seed=7)
