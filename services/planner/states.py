"""Recorded planning states: the requests an episode sends, with and without misalignments.

Each state is rolled out by the symbolic planner on a task of one of the five families; a
misalignment is injected the way the orchestrator reports one (D.3, Algorithm 1 line 8): the
negation of a constraint monitored while the step ran, in canonical phrasing, or an obstacle
ahead during a forward walk. Used to measure how often a model planner agrees with symbolic.
"""

import asyncio
import json
import random
from dataclasses import dataclass
from pathlib import Path

from language import render_constraint
from language.goals import parse_goal
from schemas.planner import Feedback, HistoryEntry, PlanRequest
from services.planner.backends.symbolic import SymbolicPlanner
from services.planner.config import PlannerSettings
from services.planner.constraint_sets import try_parse
from services.planner.tasks import vocabulary

INSTRUCTIONS = [
    "Stack blocks in the order of blue, red, and green",
    "Stack blocks in the order of brown, red, and green",
    "Stack blocks in the order of green, yellow, and blue",
    "Stack blocks in the order of red, blue, and yellow",
    "Stack blocks in the order of yellow, green, red, and blue",
    "Pick the red block and place it in the fixture",
    "Pick the blue block and place it in the fixture",
    "Pick the green block and place it in the fixture",
    "Reach the finish line which is 15m in front of you",
    "Reach the finish line which is 10m in front of you",
    "Reach the finish line which is 20m in front of you",
    "Reach the finish line which is 8m in front of you",
    "Move the red box from place A to place B",
    "Move the blue box from place A to place B",
    "Put the apple, banana and lemon on the plate",
    "Put the apple and banana on the plate",
    "Put the lemon on the plate",
]

DEFAULT_PATH = Path(__file__).parent / "data" / "planning_states.jsonl"


@dataclass
class RecordedState:
    family: str
    request: PlanRequest
    expected_step: str
    after_misalignment: bool

    def to_json(self) -> str:
        return json.dumps(
            {
                "family": self.family,
                "after_misalignment": self.after_misalignment,
                "expected_step": self.expected_step,
                "request": self.request.model_dump(),
            }
        )

    @classmethod
    def from_json(cls, line: str) -> "RecordedState":
        raw = json.loads(line)
        return cls(
            raw["family"], PlanRequest.model_validate(raw["request"]), raw["expected_step"], raw["after_misalignment"]
        )


def _misalignment(answer_active: list[str], step: str, rng: random.Random) -> str | None:
    if step.lower().startswith("go forward"):
        return "There is an obstacle in the front"
    monitored = [p for p in map(try_parse, answer_active) if p is not None and p.name != "obstacle_ahead"]
    if not monitored:
        return None
    p = rng.choice(monitored)
    return render_constraint(type(p)(p.name, p.args, not p.negated))


async def rollout(
    instruction: str, rng: random.Random, misalignment_p: float, max_steps: int = 30
) -> list[RecordedState]:
    planner = SymbolicPlanner(PlannerSettings(backend="symbolic"))
    task = parse_goal(instruction)
    skills, constraints = vocabulary(task)
    history: list[HistoryEntry] = []
    states: list[RecordedState] = []
    injected = 0
    for _ in range(max_steps):
        request = PlanRequest(
            instruction=instruction,
            scene=task.scene,
            admissible_skills=skills,
            admissible_constraints=constraints,
            history=list(history),
        )
        answer = await planner.plan(request)
        after = bool(history) and any(f.kind in ("violation", "detector") for f in history[-1].feedback)
        states.append(RecordedState(task.family, request, answer.step, after))
        if answer.done:
            break
        entry = HistoryEntry(step=answer.step, constraints=answer.constraints)
        if injected < 3 and rng.random() < misalignment_p:
            text = _misalignment(answer.active_constraints, answer.step, rng)
            if text is not None:
                kind = "detector" if rng.random() < 0.25 else "violation"
                entry.feedback.append(Feedback(kind=kind, text=text))
                injected += 1
        history.append(entry)
    return states


async def record(seed: int = 0, disturbed_rollouts: int = 1) -> list[RecordedState]:
    rng = random.Random(seed)
    states: list[RecordedState] = []
    for instruction in INSTRUCTIONS:
        states += await rollout(instruction, rng, 0.0)
        for _ in range(disturbed_rollouts):
            states += await rollout(instruction, rng, 0.6)
    return states


def save(states: list[RecordedState], path: Path = DEFAULT_PATH) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(s.to_json() + "\n" for s in states))


def load(path: Path = DEFAULT_PATH) -> list[RecordedState]:
    return [RecordedState.from_json(line) for line in path.read_text().splitlines() if line.strip()]


def main() -> None:
    states = asyncio.run(record())
    save(states)
    print(
        f"{len(states)} states ({sum(s.after_misalignment for s in states)} right after a misalignment) "
        f"-> {DEFAULT_PATH}"
    )


if __name__ == "__main__":
    main()
