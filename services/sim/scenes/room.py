"""The room scene (paper 5.2, B): a humanoid with an assistant-suction hand, and three tasks.

``obstacle_avoidance`` (reach a finish line 8-16 m ahead while barriers appear with density d),
``move_box`` (a coloured box from place A to place B), ``prepare_food`` (2-5 named foods onto the
plate, among other foods and distractors). Skills: go forward [N m], turn left/right, go to X,
pick up X, put X on Y, stand still. Ground truth: holding(X), on(X, Y), near(X) and
obstacle_ahead (the ray fan) — judged by the shared constraint checker. Disturbances: obstacle
density d, drop rate p per second while carrying, pick failure p1 (5.2.1).
"""

import mujoco
import numpy as np

from language import Predicate, Skill, display_name, normalize_name, render_constraint
from language.scenes import ROOM_DISTRACTORS, TRAINING_FOODS, UNSEEN_FOODS
from schemas.sim import BodyPose, PredicateValue
from schemas.tasks import TaskSpec
from services.sim.errors import SceneError
from services.sim.objects.room import (
    BOX_COLORS,
    PLATE,
    PLATE_RADIUS,
    PLATE_TOP,
    kind_of,
)
from services.sim.robots.humanoid import (
    FIRST_PERSON_CAMERA,
    HAND_BODY,
    REST_POSE,
    THIRD_PERSON_CAMERA,
    AssistantSuction,
    Humanoid,
)
from services.sim.robots.humanoid_sensing import ObstacleFan
from services.sim.scenes.base import HAND, Scene
from services.sim.scenes.room_layout import (
    TABLE_HALF_DEPTH,
    TABLE_HEIGHT,
    Appearance,
    RoomLayout,
    Table,
    move_box_layout,
    obstacle_layout,
    prepare_food_layout,
)
from services.sim.scenes.room_model import body_name, build_room, table_body, weld_name
from services.sim.scenes.room_obstacles import ObstacleCourse
from services.sim.scenes.room_workspace import RoomWorkspace
from services.sim.skills.base import SkillController
from services.sim.skills.mobile import GoForward, GoTo, StandStill, Turn
from services.sim.skills.mobile_manipulation import PickUp, PutOn
from services.sim.tasks.room import RoomTask, make_room_task

PLACES = ("place a", "place b")
NEAR_M = 1.0  # near(X): the base within this of X (of a place: of its front edge)
ON_TABLE_DZ = (-0.02, 0.08)  # bottom of an object above a table top
ON_PLATE_DZ = (-0.02, 0.16)  # resting on the plate, or on a food on it
DISTRACTOR_BOXES = 2
SETTLE_STEPS = 100
TIMEOUTS_S = {"go_forward": 40.0, "turn": 6.0, "go_to": 30.0, "pick": 10.0, "place": 10.0, "stand_still": 4.0}


class RoomScene(RoomWorkspace, Scene):
    name = "room"
    cameras = [FIRST_PERSON_CAMERA, THIRD_PERSON_CAMERA]

    layout_salt = 0x2007
    task_def: RoomTask

    def __init__(self, spec: TaskSpec, *, physics_dt: float = 0.002, control_dt: float = 0.01) -> None:
        super().__init__(spec, control_dt=control_dt)
        layout_rng = self.layout_rng
        appearance = Appearance.random(layout_rng) if spec.params.unseen else Appearance()
        try:
            self.layout = self._layout(spec, layout_rng, appearance)
        except ValueError as exc:
            raise SceneError("params", str(exc)) from exc
        built = build_room(self.layout, physics_dt)
        self.model = mujoco.MjModel.from_xml_string(built.xml, built.assets)
        self.data = mujoco.MjData(self.model)
        self.graspables = [p.name for p in self.layout.placements if p.name != PLATE]
        self._movable = [p.name for p in self.layout.placements]
        self._body = {n: self.model.body(body_name(n)).id for n in self._movable}
        self._tables = {t.name: t for t in self.layout.tables}
        self.robot = Humanoid(self.model, self.data)
        self.suction = AssistantSuction(self.model, self.data, {n: weld_name(n) for n in self.graspables})
        self.fan = ObstacleFan(self.model, self.data, self.robot, geom_groups=(0,))
        self.course: ObstacleCourse | None = None
        if self.task == "obstacle_avoidance":
            self.course = ObstacleCourse(
                self.model,
                self.data,
                self.robot,
                self.events,
                self.disturbances.rng("obstacle"),
                spec.disturbances.obstacle_density,
                float(self.task_def.finish_distance_m or 0.0),
            )
        self.crossed_finish = False
        self._reset()

    def make_task(self, spec: TaskSpec, rng: np.random.Generator) -> RoomTask:
        return make_room_task(spec, rng)

    def _layout(self, spec: TaskSpec, rng: np.random.Generator, appearance: Appearance) -> RoomLayout:
        task = self.task_def
        if spec.task == "obstacle_avoidance":
            return obstacle_layout(rng, float(task.finish_distance_m or 0.0), appearance)
        if spec.task == "move_box":
            box_color = (task.box or "").removesuffix(" box")
            others = [c for c in BOX_COLORS if c != box_color]
            distractors = [f"{c} box" for c in rng.choice(others, size=DISTRACTOR_BOXES, replace=False)]
            return move_box_layout(rng, task.box or "", distractors, appearance)
        pool = UNSEEN_FOODS if spec.params.unseen else TRAINING_FOODS
        foods = list(task.foods) + [f for f in pool if f not in task.foods]
        return prepare_food_layout(rng, foods, list(ROOM_DISTRACTORS), appearance)

    def _reset(self) -> None:
        self.robot.set_pose(self.layout.robot_xy, self.layout.robot_yaw)
        self.robot.set_arm(REST_POSE)
        self.robot.set_squat(0.0)
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_step(self.model, self.data, nstep=SETTLE_STEPS)
        self.data.time = 0.0

    # -- objects
    @property
    def objects(self) -> list[str]:
        names = [*self.graspables]
        if PLATE in self._body:
            names.append(PLATE)
        names += [display_name(p) for p in PLACES if p in self.layout.places]
        return names

    def resolve_object(self, name: str, field: str = "object") -> str:
        key = normalize_name(name)
        known = [*self._movable, *self.layout.places]
        if key in known:
            return key
        if self.task_def.box and key in ("box", self.task_def.box.removesuffix(" box")):
            return self.task_def.box
        if key.endswith("s") and key[:-1] in known:
            return key[:-1]
        raise SceneError(field, f"unknown object {name!r}; objects: {', '.join(self.objects) or 'none in this task'}")

    def object_pos(self, name: str) -> np.ndarray:
        if name in self.layout.places:
            table = self._tables[self.layout.places[name]]
            return np.array([*table.surface_point(0.0, TABLE_HALF_DEPTH), TABLE_HEIGHT])
        return self.data.xpos[self._body[name]].copy()

    def grip_offset(self, name: str) -> float:
        return kind_of(name).grip_offset

    def bodies_showing(self) -> dict[int, str]:
        shown = super().bodies_showing()
        for place, table in self.layout.places.items():  # a place is its table, sign included
            shown[self.model.body(table_body(table)).id] = place
        hand = {self.model.body(HAND_BODY).id}
        for body in range(min(hand), self.model.nbody):  # the hand and what hangs from it (the suction cup);
            if int(self.model.body_parentid[body]) in hand:  # MuJoCo numbers a body after its parent
                hand.add(body)
        return shown | dict.fromkeys(hand, HAND)

    def _table_under(self, name: str) -> Table | None:
        pos = self.object_pos(name)
        for table in self.layout.tables:
            if table.contains(pos[:2]) and pos[2] > TABLE_HEIGHT - 0.05:
                return table
        return None

    # -- ground truth
    def _on(self, x: str, y: str) -> bool:
        if x not in self._body or x == y or self.suction.held == x:
            return False
        pos = self.data.xpos[self._body[x]]
        bottom = pos[2] - kind_of(x).half_height
        if y == PLATE and PLATE in self._body:
            plate = self.data.xpos[self._body[PLATE]]
            inside = float(np.hypot(*(pos[:2] - plate[:2]))) < PLATE_RADIUS
            dz = bottom - (plate[2] + PLATE_TOP)
            return bool(inside and ON_PLATE_DZ[0] < dz < ON_PLATE_DZ[1])
        if y in self.layout.places:
            table = self._tables[self.layout.places[y]]
            dz = bottom - TABLE_HEIGHT
            return bool(table.contains(pos[:2]) and ON_TABLE_DZ[0] < dz < ON_TABLE_DZ[1])
        return False

    def _near(self, x: str) -> bool:
        return float(np.linalg.norm(self.object_pos(x)[:2] - self.robot.xy())) < NEAR_M

    def obstacle_ahead(self) -> bool:
        return self.fan.read().blocked

    def validate(self, predicate: Predicate) -> None:
        name, args = predicate.name, predicate.args
        if name == "in":
            raise SceneError("constraint", "the room has no containers; use 'X is on Y'")
        if name == "holding" and args[0] not in self.graspables:
            raise SceneError(
                "constraint", f"the {display_name(args[0])} cannot be held; graspable: {', '.join(self.graspables)}"
            )
        if name == "on":
            if args[0] not in self.graspables:
                raise SceneError("constraint", f"the {display_name(args[0])} is never on anything here")
            if args[1] not in self._receptacles_internal():
                raise SceneError(
                    "constraint",
                    f"nothing is put on the {display_name(args[1])}; receptacles: {', '.join(self._receptacles())}",
                )

    def evaluate(self, predicate: Predicate) -> bool:
        args = predicate.args
        if predicate.name == "holding":
            return self.suction.held == args[0]
        if predicate.name == "on":
            return self._on(args[0], args[1])
        if predicate.name == "near":
            return self._near(args[0])
        if predicate.name == "obstacle_ahead":
            return self.obstacle_ahead()
        raise SceneError(
            "constraint",
            f"the room scene has no {predicate.name!r} predicate; it has holding, on, near, obstacle_ahead",
        )

    def _positive_predicates(self) -> list[Predicate]:
        if self.task == "obstacle_avoidance":
            return [Predicate("obstacle_ahead", ())]
        receptacles = [PLATE] if PLATE in self._body else list(PLACES)
        preds = [Predicate("holding", (g,)) for g in self.graspables]
        preds += [Predicate("on", (g, r)) for g in self.graspables for r in receptacles]
        preds += [Predicate("near", (o,)) for o in [*self._movable, *self.layout.places]]
        return preds

    def predicates(self) -> list[PredicateValue]:
        return [
            PredicateValue(name=p.name, args=[display_name(a) for a in p.args], value=self.evaluate(p))
            for p in self._positive_predicates()
        ]

    def admissible_constraints(self) -> list[str]:
        """Both polarities of every predicate; the paper's usual one first ("no obstacle in the front")."""
        texts = []
        for p in self._positive_predicates():
            negated = render_constraint(Predicate(p.name, p.args, True))
            texts += [negated, render_constraint(p)] if p.name == "obstacle_ahead" else [render_constraint(p), negated]
        return texts

    def goal_satisfied(self) -> bool:
        return self.task_def.satisfied(self.evaluate, self.crossed_finish)

    def held(self) -> str | None:
        return self.suction.held

    def bodies(self) -> list[BodyPose]:
        poses = [
            BodyPose(name=n, pos=self.data.xpos[i].tolist(), quat=self.data.xquat[i].tolist())
            for n, i in self._body.items()
        ]
        base = self.robot.base_body
        poses.append(BodyPose(name="humanoid", pos=self.data.xpos[base].tolist(), quat=self.data.xquat[base].tolist()))
        hand = self.model.body(HAND_BODY).id
        poses.append(
            BodyPose(name="suction hand", pos=self.robot.hand_pos().tolist(), quat=self.data.xquat[hand].tolist())
        )
        if self.course is not None:
            for i in self.course.active():
                body = self.model.body(f"obstacle_{i}").id
                poses.append(
                    BodyPose(
                        name=f"obstacle {i}", pos=self.data.xpos[body].tolist(), quat=self.data.xquat[body].tolist()
                    )
                )
        return poses

    def _receptacles(self) -> list[str]:
        return [PLATE] if PLATE in self._body else [display_name(p) for p in PLACES]

    def draw_pick_failure(self, t: float, obj: str) -> bool:
        return self.disturbances.pick_fails(obj)

    # -- skills
    def admissible_skills(self) -> list[str]:
        if self.task == "obstacle_avoidance":
            distance = self.task_def.finish_distance_m or 0.0
            return ["Go forward", f"Go forward {distance:g}m", "Turn left", "Turn right", "Stand still"]
        skills = [f"Go to {display_name(p)}" for p in PLACES if p in self.layout.places]
        skills += [f"Go to {n}" for n in self._movable]
        skills += [f"Pick up {g}" for g in self.graspables]
        skills += [f"Put {g} on {display_name(r)}" for g in self.graspables for r in self._receptacles_internal()]
        return skills + ["Stand still"]

    def _receptacles_internal(self) -> list[str]:
        return [PLATE] if PLATE in self._body else list(PLACES)

    def make_skill(self, skill: Skill, text: str) -> SkillController:
        kw = {"emit": self.events.emit, "timeout_s": TIMEOUTS_S.get(skill.verb, 10.0)}
        if skill.verb == "go_forward":
            return GoForward(text, self, skill.distance_m, **kw)
        if skill.verb == "turn":
            return Turn(text, self, skill.direction or "left", **kw)
        if skill.verb == "stand_still":
            return StandStill(text, self, **kw)
        if skill.verb == "go_to":
            return GoTo(text, self, self.resolve_object(skill.target or "", "skill"), **kw)
        if skill.verb == "pick":
            obj = self.resolve_object(skill.obj or "", "skill")
            if obj not in self.graspables:
                raise SceneError(
                    "skill", f"the {display_name(obj)} cannot be picked up; objects: {', '.join(self.graspables)}"
                )
            return PickUp(text, self, obj, **kw)
        if skill.verb == "place":
            obj = self.resolve_object(skill.obj or "", "skill")
            receptacle = self.resolve_object(skill.target or "", "skill")
            if receptacle not in self._receptacles_internal():
                raise SceneError(
                    "skill",
                    f"cannot put anything on the {display_name(receptacle)}; "
                    f"receptacles: {', '.join(self._receptacles())}",
                )
            return PutOn(text, self, obj, receptacle, **kw)
        raise SceneError("skill", f"the room scene has no {skill.verb!r} skill")

    # -- per-tick disturbances and monitors
    def control_tick(self, t: float) -> None:
        held = self.suction.held
        if self.disturbances.drops_now(self.control_dt, held):
            self.suction.release()
            self.events.emit("drop", t, obj=held)
        if self.course is not None:
            self.course.tick(t)
            if not self.crossed_finish and not self.course.collided() and self.robot.xy()[0] >= self.course.finish_m:
                self.crossed_finish = True
        self.robot.brake_if_idle(self.control_dt)
