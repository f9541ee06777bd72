"""The ``constraints`` suite: D.1's quality of the planner's constraints.

DoReMi episodes run with the planner under test; every planning request is also answered by a
reference planner (the deterministic ``symbolic`` backend, the project's manual specification of
the constraints) on the same request, and every monitor frame is also judged with the reference
constraints. Reported:

- ``constraint_match_rate``: planned steps whose constraint set is the reference set, compared as
  predicates (so "The robot is holding red block" and "robot holding red block" match);
- ``reference_coverage``: reference constraints whose predicate the planner also wrote;
- ``verdict_consistency``: monitor frames on which "all constraints satisfied" has the same answer
  for the planner's constraints as for the reference constraints (D.1's 97%: the detector's answers
  agree under both constraint sets on the same image).

Frames are judged by the episode's detector (``detector="service"``) or the sim's ground truth
(``--detector-mode oracle``).
"""

import datetime
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from evaluation.aggregate import EpisodeRecord
from evaluation.engine import InProcessStack
from evaluation.options import SweepOptions, machine_description
from evaluation.progress import SweepProgress
from evaluation.suites import CONSISTENCY_SETTINGS
from language import ConstraintParseError, parse_constraint
from orchestrator.clients import DetectorClient, PlannerClient, SimClient, SimSession, TrainedScenes
from orchestrator.clients.wrapping import ForwardingSimSession
from orchestrator.engine.episode import EpisodeServices
from schemas.detector import DescribeRequest, DescribeResponse, DetectRequest, DetectResponse
from schemas.orchestrator import EpisodeResult, TaskCreate
from schemas.planner import FullPlanRequest, FullPlanResponse, GroundRequest, GroundResponse, PlanRequest, PlanResponse
from schemas.sim import (
    CheckResponse,
    SessionCreate,
)

REFERENCE_PLANNER = "symbolic"


def predicate_key(text: str) -> str:
    try:
        return str(parse_constraint(text))
    except ConstraintParseError:
        return "unparsed:" + text.strip().lower()


@dataclass
class ConsistencyProbe:
    """What one episode's wrappers saw: plan pairs and frame verdict pairs."""

    plans: int = 0
    plans_matching: int = 0
    reference_constraints: int = 0
    reference_covered: int = 0
    frames: int = 0
    frames_consistent: int = 0
    monitored_tested: list[str] = field(default_factory=list)
    monitored_reference: list[str] = field(default_factory=list)
    _last: tuple[list[str], list[str]] = field(default_factory=lambda: ([], []))

    def record_plan(self, tested: list[str], reference: list[str]) -> None:
        # the set produced when step n is planned is monitored while step n+1 runs (D, docs/design.md "One episode")
        self.monitored_tested, self.monitored_reference = self._last
        self._last = (list(tested), list(reference))
        tested_keys = {predicate_key(c) for c in tested}
        reference_keys = {predicate_key(c) for c in reference}
        self.plans += 1
        self.plans_matching += tested_keys == reference_keys
        self.reference_constraints += len(reference_keys)
        self.reference_covered += len(reference_keys & tested_keys)

    def is_monitor_request(self, constraints: list[str]) -> bool:
        return bool(constraints) and set(constraints) <= set(self.monitored_tested)

    def reference_for(self, asked: list[str]) -> list[str]:
        """The reference set, less what the monitor left out of the planner's set for this frame
        (a violated constraint after a re-plan, one the running skill ends itself)."""
        dropped = {predicate_key(c) for c in self.monitored_tested} - {predicate_key(c) for c in asked}
        return [c for c in self.monitored_reference if predicate_key(c) not in dropped]

    def record_frame(self, tested_all_satisfied: bool, reference_all_satisfied: bool) -> None:
        self.frames += 1
        self.frames_consistent += tested_all_satisfied == reference_all_satisfied

    def summary(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if not k.startswith(("_", "monitored"))}


class _ComparingPlanner:
    """The planner under test (a ``PlannerClient``), each of its plans also asked of the reference."""

    def __init__(self, tested: PlannerClient, reference: PlannerClient, probe: ConsistencyProbe) -> None:
        self.tested, self.reference, self.probe = tested, reference, probe

    async def plan(self, request: PlanRequest) -> PlanResponse:
        answer = await self.tested.plan(request)
        if not answer.done:
            reference = await self.reference.plan(request)
            self.probe.record_plan(answer.constraints, reference.constraints)
        return answer

    async def plan_full(self, request: FullPlanRequest) -> FullPlanResponse:
        return await self.tested.plan_full(request)

    async def ground(self, request: GroundRequest) -> GroundResponse:
        return await self.tested.ground(request)


class _ComparingDetector:
    """The episode's detector (a ``DetectorClient``); a monitor frame is also judged with the reference set."""

    def __init__(self, inner: DetectorClient, probe: ConsistencyProbe) -> None:
        self.inner, self.probe = inner, probe

    async def detect(self, frame: bytes, request: DetectRequest, *, media_type: str = "image/jpeg") -> DetectResponse:
        answer = await self.inner.detect(frame, request, media_type=media_type)
        if self.probe.is_monitor_request(request.constraints):
            tested_ok = all(a.satisfied for a in answer.answers)
            reference = self.probe.reference_for(request.constraints)
            reference_ok = True
            if reference:
                judged = await self.inner.detect(
                    frame, DetectRequest(constraints=reference, scene=request.scene), media_type=media_type
                )
                reference_ok = all(a.satisfied for a in judged.answers)
            self.probe.record_frame(tested_ok, reference_ok)
        return answer

    async def describe(
        self, frame: bytes, request: DescribeRequest, *, media_type: str = "image/jpeg"
    ) -> DescribeResponse:
        return await self.inner.describe(frame, request, media_type=media_type)

    async def camera(self) -> str | None:
        return await self.inner.camera()

    async def frames_per_s(self) -> float | None:
        return await self.inner.frames_per_s()

    async def trained_scenes(self) -> TrainedScenes | None:
        return await self.inner.trained_scenes()


class _ComparingSession(ForwardingSimSession):
    """Ground-truth judging (oracle mode): the sim's check of both constraint sets, same instant.
    Everything else goes to the session it wraps."""

    def __init__(self, inner: SimSession, probe: ConsistencyProbe) -> None:
        super().__init__(inner)
        self._probe = probe

    async def check(self, constraints: list[str]) -> CheckResponse:
        truth = await self.inner.check(constraints)
        if self._probe.is_monitor_request(constraints):
            reference = self._probe.reference_for(constraints)
            reference_ok = True
            if reference:
                reference_ok = all(r.satisfied for r in (await self.inner.check(reference)).results)
            self._probe.record_frame(all(r.satisfied for r in truth.results), reference_ok)
        return truth


class _ComparingSim:
    """A sim (a ``SimClient``) whose sessions judge with both constraint sets."""

    def __init__(self, inner: SimClient, probe: ConsistencyProbe) -> None:
        self.inner, self.probe = inner, probe

    async def create_session(self, spec: SessionCreate) -> SimSession:
        return _ComparingSession(await self.inner.create_session(spec), self.probe)

    async def close_session(self, session_id: str) -> None:
        await self.inner.close_session(session_id)


class ConsistencyStack(InProcessStack):
    """The in-process stack plus a reference planner; ``run`` returns the result and the probe."""

    def __init__(self, planner_backend: str | None = None, detector_backend: str | None = None, **kwargs: Any) -> None:
        super().__init__(planner_backend, detector_backend, **kwargs)
        self._reference = InProcessStack(
            REFERENCE_PLANNER, detector_backend="none", apps=self._reference_apps(), wait_ready=self.wait_ready
        )

    def _reference_apps(self):
        if self.apps is not None:
            return {"planner": self.apps.get("reference_planner", self.apps["planner"])}
        from services.planner.config import PlannerSettings
        from services.planner.main import create_app as planner_app

        return {"planner": planner_app(PlannerSettings(backend=REFERENCE_PLANNER))}

    def run(self, task: TaskCreate, emit=None) -> tuple[EpisodeResult, dict[str, Any]]:
        probe = ConsistencyProbe()
        plain = self.services
        services = EpisodeServices(
            planner=_ComparingPlanner(plain.planner, self._reference.services.planner, probe),
            detector=None if plain.detector is None else _ComparingDetector(plain.detector, probe),
            sim=_ComparingSim(plain.sim, probe) if task.detector == "oracle" else plain.sim,
        )
        return super().run(task, emit, services), probe.summary()

    def close(self) -> None:
        try:
            self._reference.close()
        finally:
            super().close()


def consistency_jobs(
    seeds: int, episodes: int, base_seed: int, task_options: dict[str, Any], max_levels: int | None = None
):
    from evaluation.suites import EpisodeJob, episode_seed

    settings = CONSISTENCY_SETTINGS[:max_levels] if max_levels else CONSISTENCY_SETTINGS
    for name, task, disturbances in settings:
        for seed_index in range(seeds):
            for episode_index in range(episodes):
                spec = TaskCreate(
                    task=task,
                    seed=episode_seed(base_seed, seed_index, episode_index),
                    disturbances=disturbances,
                    policy="doremi",
                    clock="fast",
                    **task_options,
                )
                yield EpisodeJob("constraints", name, "-", "DoReMi", seed_index, episode_index, spec)


def summarize_consistency(records: list[EpisodeRecord]) -> list[dict[str, Any]]:
    rows: dict[str, dict[str, int]] = {}
    for record in records:
        row = rows.setdefault(
            record.setting,
            {
                "episodes": 0,
                "errors": 0,
                "plans": 0,
                "plans_matching": 0,
                "reference_constraints": 0,
                "reference_covered": 0,
                "frames": 0,
                "frames_consistent": 0,
            },
        )
        row["episodes"] += 1
        if record.extra is None:
            row["errors"] += 1
            continue
        for key in (
            "plans",
            "plans_matching",
            "reference_constraints",
            "reference_covered",
            "frames",
            "frames_consistent",
        ):
            row[key] += record.extra[key]
    ratio = lambda num, den: num / den if den else None  # noqa: E731
    return [
        {
            "setting": name,
            **row,
            "constraint_match_rate": ratio(row["plans_matching"], row["plans"]),
            "reference_coverage": ratio(row["reference_covered"], row["reference_constraints"]),
            "verdict_consistency": ratio(row["frames_consistent"], row["frames"]),
        }
        for name, row in rows.items()
    ]


def consistency_table(rows: list[dict[str, Any]]) -> str:
    fmt = lambda v: "-" if v is None else f"{100 * v:.0f}%"  # noqa: E731
    lines = [
        "| Task | Episodes | Planned steps | Constraint match | Reference coverage | Frames | Verdict consistency |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['setting']} | {r['episodes']} | {r['plans']} | {fmt(r['constraint_match_rate'])} | "
            f"{fmt(r['reference_coverage'])} | {r['frames']} | {fmt(r['verdict_consistency'])} |"
        )
    return "\n".join(lines) + "\n"


def run_consistency(out: Path, options: SweepOptions) -> dict[str, Any]:
    from evaluation.runner import run_jobs

    started = time.monotonic()
    job_list = list(
        consistency_jobs(options.seeds, options.episodes, options.base_seed, options.task_options(), options.max_levels)
    )

    with SweepProgress("constraints", len(job_list), quiet=options.quiet) as progress:
        records = run_jobs(
            job_list,
            options.workers,
            options.runner or "evaluation.consistency:ConsistencyStack",
            options.factory_kwargs(),
            options.ray_address,
            progress,
        )
    rows = summarize_consistency(records)
    document = {
        "suite": "constraints",
        "title": "D.1: the planner's constraints against reference constraints",
        "command": options.command,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_description(),
        "seeds": options.seeds,
        "episodes_per_seed": options.episodes,
        "reference_planner": REFERENCE_PLANNER,
        "backends": options.factory_kwargs(),
        "wall_s": round(time.monotonic() - started, 3),
        "rows": rows,
        "episodes": [asdict(r) for r in records],
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(document, indent=1, default=str))
    (out / "table.md").write_text(
        f"# {document['title']}\n\nPaper (D.1): 97% of the VLM's answers agree between LLM-generated and manual "
        f"constraints. Reference planner: `{REFERENCE_PLANNER}`.\n\nCommand: `{options.command}`  \n"
        f"Date: {document['date']}  \nMachine: {document['machine']}\n\n" + consistency_table(rows)
    )
    return document
