"""A deterministic stand-in for the episode engine, to test the sweep machinery on its own.

Success and time follow from the seed, the policy and the drop rate through a fixed formula,
so the tests can predict every aggregate; the real engine is exercised in test_engine_sweep.
"""

import json
import zlib

from schemas.confusion import Confusion
from schemas.orchestrator import EpisodeResult, StepRecord, TaskCreate, Violation

FAILING_SEED = 999


def toy_outcome(task: TaskCreate) -> tuple[bool, float]:
    draw = zlib.crc32(f"{task.seed}".encode()) % 100 / 100  # same draw for every policy of a seed
    drop = task.disturbances.drop_p
    succeeds = draw >= (drop if task.policy == "doremi" else 2 * drop)
    exec_time = 3.0 + (1.0 if task.policy == "doremi" else 2.0) * 10 * drop + task.seed % 3
    return succeeds, exec_time


class ToyRunner:
    def __init__(self, **backends: str) -> None:
        self.backends = backends
        self.closed = False

    def run(self, task: TaskCreate) -> EpisodeResult:
        if task.seed == FAILING_SEED:
            raise RuntimeError("sim session lost")
        success, exec_time = toy_outcome(task)
        half = exec_time / 2
        steps = [
            StepRecord(
                index=1, skill="pick red block", constraints=[], outcome="succeeded", started_s=0.0, ended_s=half
            ),
            StepRecord(
                index=2,
                skill="place red block in fixture",
                constraints=["robot is holding red block"],
                outcome="succeeded",
                started_s=half,
                ended_s=exec_time,
            ),
        ]
        violations = (
            [
                Violation(
                    constraint="robot is holding red block",
                    step_index=2,
                    raised_at_s=half + 0.4,
                    ground_truth_satisfied=False,
                )
            ]
            if task.disturbances.drop_p > 0 and task.policy == "doremi"
            else []
        )
        return EpisodeResult(
            success=success,
            exec_time_s=exec_time,
            wall_time_s=0.01,
            n_plans=2 + len(violations),
            steps=steps,
            violations=violations,
            detection_times_s=[0.4] * len(violations),
            abort_latencies_s=[],
            detector_confusion=Confusion(tp=10, tn=len(violations), fp=0, fn=1),
            ended_reason="done" if success else "time_limit",
        )

    def close(self) -> None:
        self.closed = True


class BackendEchoRunner(ToyRunner):
    """Says in ``ended_reason`` which detector backend (and detector settings) its stack was built with."""

    def run(self, task: TaskCreate) -> EpisodeResult:
        result = super().run(task)
        reason = f"detector={self.backends.get('detector_backend', 'default')}"
        if "detector_settings" in self.backends:
            reason += f" settings={json.dumps(self.backends['detector_settings'], sort_keys=True)}"
        return result.model_copy(update={"ended_reason": reason})


def engine_on_fakes(**backends: str):
    """The real episode engine and in-process stack over the orchestrator's fake tabletop services."""
    from evaluation.engine import InProcessStack
    from tests.orchestrator.fakes import FakeDetector, FakePlanner, FakeSim

    sim = FakeSim()
    apps = {"planner": FakePlanner().app, "sim": sim.app, "detector": FakeDetector(sim).app}
    return InProcessStack(apps=apps, wait_ready=False, **backends)


def _forgetful_planner_app():
    """The fake planner, but it forgets the constraints of every second step it plans."""
    from fastapi import FastAPI

    from schemas.planner import PlanRequest, PlanResponse
    from tests.orchestrator.fakes import FakePlanner, plan_next

    app = FastAPI()
    calls = {"n": 0}
    honest = FakePlanner()

    @app.post("/v1/plan")
    async def plan(body: PlanRequest) -> PlanResponse:
        answer = plan_next(body)
        calls["n"] += 1
        if calls["n"] % 2 == 0 and not answer.done:
            return answer.model_copy(update={"constraints": [], "added": []})
        return answer

    app.router.routes.extend(r for r in honest.app.router.routes if getattr(r, "path", "") == "/v1/plan/full")
    return app


def consistency_on_fakes(forgetful: bool = False, **backends: str):
    """The consistency stack on the fake services; the reference is the honest fake planner."""
    from evaluation.consistency import ConsistencyStack
    from tests.orchestrator.fakes import FakeDetector, FakePlanner, FakeSim

    sim = FakeSim()
    apps = {
        "planner": _forgetful_planner_app() if forgetful else FakePlanner().app,
        "reference_planner": FakePlanner().app,
        "sim": sim.app,
        "detector": FakeDetector(sim).app,
    }
    return ConsistencyStack(apps=apps, wait_ready=False, **backends)


def forgetful_consistency_on_fakes(**backends: str):
    return consistency_on_fakes(forgetful=True, **backends)
