"""Small fake planner, detector and sim services, faithful to schemas/ (the contract's truth until
the real services exist; reusable by other tests).

- ``FakeSim``: a kinematic tabletop: blocks on the table, on each other or in the fixture; pick and
  place take fixed sim time and emit grasped/released; scripted drops/collapses (``drop_at_s``,
  ``collapse_at_s``) and a seeded random drop rate (``disturbances.drop_p``).
- ``FakePlanner``: a belief-state stacker over the history (the paper's phrasing, D.2/D.3); it
  grounds instructions with the planner's own paraphrase rules and checks.
- ``FakeDetector``: answers from the fake sim's ground truth (the frame bytes name the session),
  optionally flipped by a ``lie(call_index, constraint)`` hook.
"""

import json
import math
import random
import re
import uuid
from dataclasses import dataclass, field

from fastapi import FastAPI, File, Form, Response
from fastapi.responses import JSONResponse

from language import (
    ConstraintParseError,
    Predicate,
    parse_constraint,
    parse_constraints,
    parse_skill,
    question_for,
    render_constraint,
    satisfied_from_answer,
)
from language.goals import GoalError
from schemas.detector import ConstraintAnswer, DescribeRequest, DescribeResponse, DetectRequest, DetectResponse
from schemas.planner import (
    FullPlanRequest,
    FullPlanResponse,
    GroundRequest,
    GroundResponse,
    PlannedStep,
    PlanRequest,
    PlanResponse,
)
from schemas.sim import (
    AbortResponse,
    BodyPose,
    CheckRequest,
    CheckResponse,
    ConstraintTruth,
    PredicateValue,
    SessionCreate,
    SessionInfo,
    SimEvent,
    SkillRequest,
    SkillStatus,
    StateResponse,
    StepRequest,
    StepResponse,
)
from services.planner.constraint_sets import corrected_constraints, refusal_facts
from services.planner.goal_grounding import ground_response, vocabulary_of
from services.planner.paraphrase import ground_by_rules
from services.sim.tasks.tabletop import TIME_LIMIT_S as TABLETOP_TIME_LIMIT_S

PHYSICS_DT = 0.01
PICK_S = 1.0
PLACE_S = 1.0
COLOURS = ["blue", "red", "green", "yellow"]


def _problem(status: int, title: str, detail: str, errors: list[dict] | None = None) -> JSONResponse:
    body = {"title": title, "status": status, "detail": detail, **({"errors": errors} if errors else {})}
    return JSONResponse(body, status_code=status, media_type="application/problem+json")


# ---------------------------------------------------------------------------------------------- sim


@dataclass
class FakeWorld:
    spec: SessionCreate
    blocks: list[str]
    drop_at_s: list[float]
    collapse_at_s: list[float]
    t: float = 0.0
    support: dict[str, str] = field(default_factory=dict)  # block -> "table" | block | "fixture"; absent while held
    held: str | None = None
    skill: SkillStatus = field(default_factory=SkillStatus)
    progress: float = 0.0
    events: list[SimEvent] = field(default_factory=list)
    steps: int = 0
    aborts: int = 0

    def __post_init__(self) -> None:
        self.support = {b: "table" for b in self.blocks}
        self.rng = random.Random(self.spec.seed)

    def emit(self, kind: str, obj: str | None = None) -> None:
        self.events.append(SimEvent(kind=kind, sim_time_s=round(self.t, 6), object=obj))

    def tick(self) -> None:
        self.t = round(self.t + PHYSICS_DT, 6)
        if self.skill.state == "running":
            self._advance_skill()
        if self.held is not None:
            rate = self.spec.disturbances.drop_p
            scripted = any(abs(self.t - d) < PHYSICS_DT / 2 for d in self.drop_at_s)
            if scripted or (rate > 0 and self.rng.random() < 1 - math.exp(-rate * PHYSICS_DT)):
                block, self.held = self.held, None
                self.support[block] = "table"
                self.emit("drop", block)
        if any(abs(self.t - c) < PHYSICS_DT / 2 for c in self.collapse_at_s):
            for block, below in list(self.support.items()):
                if below in self.blocks:
                    self.support[block] = "table"
                    self.emit("collapse", block)
                    break

    def _advance_skill(self) -> None:
        skill = parse_skill(self.skill.skill)
        self.progress += PHYSICS_DT
        if skill.verb == "pick":
            if self.progress >= PICK_S / 2 - 1e-9 and self.held is None and skill.obj in self.support:
                if any(below == skill.obj for below in self.support.values()):
                    return self._end("failed", f"something is on the {skill.obj}")
                self.held = skill.obj
                del self.support[skill.obj]
                self.emit("grasped", skill.obj)
            if self.progress >= PICK_S - 1e-9:
                self._end(
                    "succeeded" if self.held == skill.obj else "failed",
                    None if self.held == skill.obj else "nothing grasped",
                )
        else:
            if self.progress >= PLACE_S * 0.8 - 1e-9 and self.held != skill.obj:
                return self._end("failed", f"the robot is not holding the {skill.obj}")
            if self.progress >= PLACE_S * 0.8 - 1e-9:
                target = skill.target.replace(" block", "")
                self.support[skill.obj] = target if target in ("table", "fixture") else skill.target
                self.held = None
                self.emit("released", skill.obj)
                self._end("succeeded", None)

    def _end(self, state: str, reason: str | None) -> None:
        self.skill = self.skill.model_copy(update={"state": state, "reason": reason, "ended_at_s": self.t})
        self.emit(f"skill_{state}", self.skill.skill)

    def truth(self, p: Predicate) -> bool:
        if p.name == "holding":
            value = self.held == p.args[0]
        elif p.name in ("on", "in"):
            below = p.args[1]
            value = self.support.get(p.args[0]) == (below if below in ("table", "fixture") else below)
        else:
            value = False
        return value != p.negated

    def goal(self) -> bool:
        if self.spec.task == "pick_place":
            return self.support.get(self.blocks[0]) == "fixture"
        return self.held is None and all(
            self.support.get(f"{a} block") == f"{b} block" for b, a in zip(self._order, self._order[1:])
        )

    @property
    def _order(self) -> list[str]:
        return [b.replace(" block", "") for b in self.blocks]

    def predicates(self) -> list[PredicateValue]:
        out = [PredicateValue(name="holding", args=[b], value=self.held == b) for b in self.blocks]
        for block, below in self.support.items():
            out.append(PredicateValue(name="in" if below == "fixture" else "on", args=[block, below], value=True))
        return out


class FakeSim:
    def __init__(
        self,
        *,
        drop_at_s: list[float] | None = None,
        collapse_at_s: list[float] | None = None,
        refuse: dict[str, str] | None = None,
    ) -> None:
        """``refuse``: skills the sim refuses whenever they are asked to start, with the reason (as
        the real sim refuses a block that no pose reaches)."""
        self.refuse = refuse or {}
        self.drop_at_s = drop_at_s or []
        self.collapse_at_s = collapse_at_s or []
        self.worlds: dict[str, FakeWorld] = {}
        self.closed: list[str] = []
        self.calls: list[str] = []
        self.frame_cameras: list[str] = []
        self.app = self._build()

    def _build(self) -> FastAPI:
        app = FastAPI()

        @app.post("/v1/sessions", status_code=201)
        async def create(body: SessionCreate) -> SessionInfo:
            self.calls.append("create")
            colours = body.params.blocks or (
                ["red"] if body.task == "pick_place" else _order_from(body.instruction) or ["blue", "red", "green"]
            )
            blocks = [f"{c} block" for c in colours]
            sid = uuid.uuid4().hex[:8]
            self.worlds[sid] = FakeWorld(body, blocks, list(self.drop_at_s), list(self.collapse_at_s))
            instruction = body.instruction or (
                f"Pick the {colours[0]} block and place it in the fixture"
                if body.task == "pick_place"
                else "Stack blocks in the order of " + ", ".join(colours[:-1]) + f", and {colours[-1]}"
            )
            skills = [f"Pick the {b}" for b in blocks] + [
                f"Place the {b} on the {o}" for b in blocks for o in blocks if o != b
            ]
            skills += [f"Place the {b} on the table" for b in blocks] + [
                f"Place the {b} in the fixture" for b in blocks
            ]
            constraints = [f"The robot is holding {b}" for b in blocks] + [
                f"The {b} is on the {o}" for b in blocks for o in blocks if o != b
            ]
            return SessionInfo(
                session_id=sid,
                scene="tabletop",
                task=body.task,
                instruction=instruction,
                goal="goal",
                objects=blocks,
                admissible_skills=skills,
                admissible_constraints=constraints,
                cameras=["front", "wrist"],
                physics_dt_s=PHYSICS_DT,
                sim_time_s=0.0,
                time_limit_s=TABLETOP_TIME_LIMIT_S,
            )

        def world(sid: str) -> FakeWorld:
            if sid not in self.worlds:
                from fastapi import HTTPException

                raise HTTPException(404, f"no session {sid}")
            return self.worlds[sid]

        @app.post("/v1/sessions/{sid}/skill")
        async def skill(sid: str, body: SkillRequest) -> SkillStatus:
            w = world(sid)
            self.calls.append(f"skill:{body.skill}")
            if w.skill.state == "running":
                return _problem(409, "Skill running", w.skill.skill)
            if body.skill in self.refuse:
                w.skill = SkillStatus(
                    skill=body.skill, state="failed", started_at_s=w.t, ended_at_s=w.t, reason=self.refuse[body.skill]
                )
                return w.skill
            w.skill = SkillStatus(skill=body.skill, state="running", started_at_s=w.t)
            w.progress = 0.0
            w.emit("skill_started", body.skill)
            return w.skill

        @app.post("/v1/sessions/{sid}/step")
        async def step(sid: str, body: StepRequest) -> StepResponse:
            w = world(sid)
            w.steps += 1
            for _ in range(max(1, round(body.dt_s / PHYSICS_DT))):
                w.tick()
            events, w.events = w.events, []
            return StepResponse(sim_time_s=w.t, skill=w.skill, events=events)

        @app.post("/v1/sessions/{sid}/abort")
        async def abort(sid: str) -> AbortResponse:
            w = world(sid)
            self.calls.append("abort")
            w.aborts += 1
            if w.skill.state == "running":
                w.skill = w.skill.model_copy(update={"state": "aborted", "reason": "aborted", "ended_at_s": w.t})
                w.emit("skill_aborted", w.skill.skill)
                return AbortResponse(skill=w.skill, sim_time_s=w.t)
            return AbortResponse(skill=SkillStatus(), sim_time_s=w.t)

        @app.get("/v1/sessions/{sid}/frame")
        async def frame(
            sid: str, camera: str = "front", width: int = 224, height: int = 224, format: str = "jpeg"
        ) -> Response:
            w = world(sid)
            self.frame_cameras.append(camera)
            return Response(
                b"FAKE" + json.dumps({"session": sid, "t": w.t}).encode(),
                media_type="image/jpeg",
                headers={"X-Sim-Time-S": str(w.t)},
            )

        @app.get("/v1/sessions/{sid}/state")
        async def state(sid: str) -> StateResponse:
            w = world(sid)
            return StateResponse(
                sim_time_s=w.t,
                bodies=[BodyPose(name=b, pos=[0, 0, 0], quat=[1, 0, 0, 0]) for b in w.blocks],
                held=w.held,
                predicates=w.predicates(),
                goal_satisfied=w.goal(),
                skill=w.skill,
            )

        @app.post("/v1/sessions/{sid}/check")
        async def check(sid: str, body: CheckRequest) -> CheckResponse:
            w = world(sid)
            results = []
            for i, text in enumerate(body.constraints):
                try:
                    p = parse_constraint(text)
                except ConstraintParseError as exc:
                    return _problem(422, "Invalid constraint", f"constraints[{i}]: {exc.reason}")
                results.append(ConstraintTruth(constraint=text, satisfied=w.truth(p), predicates=[str(p)]))
            return CheckResponse(sim_time_s=w.t, results=results)

        @app.delete("/v1/sessions/{sid}", status_code=204)
        async def close(sid: str) -> Response:
            world(sid)
            self.closed.append(sid)
            return Response(status_code=204)

        return app


def _order_from(instruction: str | None) -> list[str]:
    if not instruction:
        return []
    return [c for c in re.findall(r"\b(" + "|".join(COLOURS) + r")\b", instruction.lower())]


# ---------------------------------------------------------------------------------------------- planner


def plan_next(request: PlanRequest) -> PlanResponse:
    """A belief-state planner for stacking and pick-place, writing constraints with D.2's semantics."""
    order = [f"{c} block" for c in _order_from(request.instruction)]
    fixture = "fixture" in request.instruction.lower()
    support: dict[str, str] = {b: "table" for b in order}
    held: str | None = None
    for entry in request.history:
        skill = parse_skill(entry.step)
        # mid-skill violations and refusals leave a held block held (the sim keeps it on abort);
        # after-step detector reports come after the step's effect (D.3)
        reports = [parse_constraint(f.text) for f in entry.feedback if f.kind in ("violation", "detector")]
        reports += [
            p
            for f in entry.feedback
            if f.kind == "success" and f.text.startswith("no, ")
            for p in refusal_facts(f.text[4:])
        ]
        stopped = any(f.kind == "violation" for f in entry.feedback) or any(
            f.kind == "success" and f.text.startswith("no") for f in entry.feedback
        )
        if not stopped:
            if skill.verb == "pick":
                held = skill.obj
                support.pop(skill.obj, None)
            elif skill.verb == "place" and held == skill.obj:
                support[skill.obj] = (
                    "fixture" if "fixture" in skill.target else ("table" if skill.target == "table" else skill.target)
                )
                held = None
        for v in reports:  # what the feedback reports is now believed
            if v.name == "holding" and v.negated and held == v.args[0]:
                support[held], held = "table", None
            elif v.name == "holding" and not v.negated:
                held = v.args[0]
                support.pop(held, None)
            elif v.name == "on" and v.negated:
                support[v.args[0]] = "table"
        scenes = [f.text for f in entry.feedback if f.kind == "scene"]
        if scenes:  # Inner Monologue: the scene description replaces the belief
            support, held = {b: "table" for b in order}, None
            for _, p in parse_constraints(scenes[-1]):
                if p.name == "holding" and not p.negated:
                    held = p.args[0]
                    support.pop(held, None)
                elif p.name in ("on", "in") and not p.negated:
                    support[p.args[0]] = p.args[1]

    step = _choose(order, fixture, support, held)
    active = corrected_constraints(request.instruction, request.history)
    if step is None:
        return PlanResponse(
            backend="fake",
            model="fake",
            latency_ms=0.0,
            step="Done",
            done=True,
            constraints=[],
            active_constraints=active,
        )
    parsed = parse_skill(step)
    after_support, after_held = dict(support), held
    if parsed.verb == "pick":
        after_held = parsed.obj
        after_support.pop(parsed.obj, None)
    else:
        after_support[parsed.obj] = "fixture" if "fixture" in parsed.target else parsed.target
        after_held = None
    constraints = []
    if after_held:
        constraints.append(render_constraint(Predicate("holding", (after_held,))))
    for below, above in zip(order, order[1:]):
        if after_support.get(above) == below:
            constraints.append(render_constraint(Predicate("on", (above, below))))
    return PlanResponse(
        backend="fake",
        model="fake",
        latency_ms=0.0,
        step=step,
        done=False,
        constraints=constraints,
        active_constraints=active,
    )


def _choose(order: list[str], fixture: bool, support: dict[str, str], held: str | None) -> str | None:
    if fixture:
        block = order[0] if order else "red block"
        if support.get(block) == "fixture":
            return None
        return f"Place the {block} in the fixture" if held == block else f"Pick the {block}"
    broken = next((i for i in range(1, len(order)) if support.get(order[i]) != order[i - 1]), None)
    if held is not None:
        if broken is not None and held == order[broken]:
            return f"Place the {held} on the {order[broken - 1]}"
        return f"Place the {held} on the table"
    if broken is None:
        return None
    return f"Pick the {order[broken]}"


class FakePlanner:
    def __init__(self, delay_s: float = 0.0) -> None:
        self.requests: list[PlanRequest] = []
        self.grounded: list[GroundRequest] = []
        self.delay_s = delay_s
        self.app = FastAPI()

        @self.app.post("/v1/plan")
        async def plan(body: PlanRequest) -> PlanResponse:
            import asyncio

            self.requests.append(body)
            if self.delay_s:
                await asyncio.sleep(self.delay_s)
            return plan_next(body)

        @self.app.post("/v1/ground", response_model=None)
        async def ground(body: GroundRequest) -> GroundResponse | JSONResponse:
            import time

            self.grounded.append(body)
            try:
                goal = ground_by_rules(body.instruction, vocabulary_of(body))
                return ground_response(
                    body, goal, backend="fake", model="fake", started=time.perf_counter(), grounded_by="rules"
                )
            except GoalError as exc:
                errors = [{"field": "instruction", "reason": exc.reason}]
                return _problem(422, "Instruction not grounded", f"instruction: {exc.reason}", errors)

        @self.app.post("/v1/plan/full")
        async def plan_full(body: FullPlanRequest) -> FullPlanResponse:
            history, steps = [], []
            from schemas.planner import HistoryEntry

            while len(steps) < body.max_steps:
                answer = plan_next(
                    PlanRequest(
                        instruction=body.instruction,
                        scene=body.scene,
                        admissible_skills=body.admissible_skills,
                        history=history,
                    )
                )
                if answer.done:
                    break
                steps.append(PlannedStep(step=answer.step, constraints=answer.constraints))
                history.append(HistoryEntry(step=answer.step, constraints=answer.constraints))
            return FullPlanResponse(backend="fake", model="fake", latency_ms=0.0, steps=steps)


# ---------------------------------------------------------------------------------------------- detector


class FakeDetector:
    def __init__(self, sim: FakeSim, lie=None) -> None:
        self.sim = sim
        self.lie = lie or (lambda index, constraint: False)
        self.calls = 0
        self.warnings: list[str] = []  # returned with every answer, as a mismatched model's would be
        self.camera: str | None = None  # the camera its model reads, on /readyz
        self.app = FastAPI()

        @self.app.get("/readyz")
        async def readyz() -> dict:
            return {"status": "ready", "service": "detector", **({"camera": self.camera} if self.camera else {})}

        @self.app.post("/v1/detect")
        async def detect(frame: bytes = File(...), request: str = Form(...)) -> DetectResponse:
            body = DetectRequest.model_validate_json(request)
            world = self._world(frame)
            answers = []
            for text in body.constraints:
                p = parse_constraint(text)
                truth = world.truth(p)
                satisfied = truth != self.lie(self.calls, text)
                yes = satisfied != p.negated
                answers.append(
                    ConstraintAnswer(
                        constraint=text,
                        question=question_for(p),
                        p_yes=0.9 if yes else 0.1,
                        answer="yes" if yes else "no",
                        negated=p.negated,
                        satisfied=satisfied_from_answer(p, yes),
                    )
                )
            self.calls += 1
            return DetectResponse(backend="fake", model="fake", latency_ms=0.0, answers=answers, warnings=self.warnings)

        @self.app.post("/v1/describe")
        async def describe(frame: bytes = File(...), request: str = Form(...)) -> DescribeResponse:
            DescribeRequest.model_validate_json(request)
            world = self._world(frame)
            facts = [render_constraint(Predicate(p.name, tuple(p.args))) for p in world.predicates() if p.value]
            return DescribeResponse(backend="fake", model="fake", latency_ms=0.0, description=", ".join(facts))

    def _world(self, frame: bytes) -> FakeWorld:
        return self.sim.worlds[json.loads(frame[4:])["session"]]
