"""The tabletop scene (paper 5.1, C.1): a UR5e-like suction arm, coloured blocks, a fixture.

Layout from the seed: blocks and the fixture are placed by rejection sampling in the workspace
in front of the robot, without overlaps and clear of the fixture. Skills are the arm skills
(``Pick the red block``, ``Place the red block on the blue block | in the fixture | on the
table``); the ground truth is holding(X), on(X, Y) and in(X, fixture).
"""

import math

import mujoco
import numpy as np

from language import Predicate, Skill, normalize_name, render_constraint
from schemas.sim import BodyPose, PredicateValue
from schemas.tasks import TaskSpec
from services.sim.errors import SceneError
from services.sim.objects.colors import COLORS, SEEN_COLORS
from services.sim.robots.ur5e import SEED_Q, TOOL_BODY, SuctionGripper, Ur5eArm, tool_down_matrix
from services.sim.scenes.base import Scene
from services.sim.scenes.tabletop_model import (
    BLOCK_HALF,
    FIXTURE_INNER_HALF,
    FIXTURE_OUTER_HALF,
    Appearance,
    BlockSpec,
    build_xml,
)
from services.sim.skills.arm import PickSkill, PlaceSkill
from services.sim.skills.base import SkillController
from services.sim.tasks.tabletop import TabletopTask, make_task

WORKSPACE_X = (0.32, 0.62)
WORKSPACE_Y = (-0.22, 0.22)
MIN_BLOCK_GAP = 0.075  # centre distance; a 4 cm cube's diagonal is 5.7 cm
MIN_FIXTURE_GAP = 0.105
HOME_TIP = np.array([0.30, 0.0, 0.26])
DISTRACTORS = {"pick_place": 3, "stack_in_order": 2}
SKILL_TIMEOUT_S = 4.0
SETTLE_STEPS = 50

# Ground-truth tolerances of the predicates.
ON_DZ = (0.03, 0.05)  # centre height above the block below (a cube is 4 cm)
ON_DXY = 0.03  # centre offset; beyond ~2 cm a cube topples off a cube anyway
TABLE_Z = 0.03
FIXTURE_Z = 0.035


class TabletopScene(Scene):
    name = "tabletop"
    cameras = ["front", "wrist"]
    table = "table"
    fixture = "fixture"

    layout_salt = 0x7AB1E
    task_def: TabletopTask

    def __init__(self, spec: TaskSpec, *, physics_dt: float = 0.002, control_dt: float = 0.01) -> None:
        super().__init__(spec, control_dt=control_dt)
        layout_rng = self.layout_rng
        palette = _palette(spec)
        others = [c for c in palette if c not in self.task_def.colors]
        n_extra = DISTRACTORS[spec.task]
        distractors = [str(c) for c in layout_rng.choice(others, size=n_extra, replace=False)]
        colors = list(self.task_def.colors) + distractors
        self.fixture_xy, self.fixture_yaw, positions = _sample_layout(layout_rng, len(colors))
        self.block_specs = [
            BlockSpec(c, p, float(layout_rng.uniform(-math.pi / 4, math.pi / 4))) for c, p in zip(colors, positions)
        ]
        appearance = Appearance()
        if spec.params.unseen:  # unseen backgrounds: random colours (B.4)
            appearance = Appearance(
                table_rgb=tuple(float(v) for v in layout_rng.uniform(0.0, 1.0, 3)),
                floor_rgb=tuple(float(v) for v in layout_rng.uniform(0.0, 1.0, 3)),
            )
        self.model = mujoco.MjModel.from_xml_string(
            build_xml(self.block_specs, self.fixture_xy, self.fixture_yaw, appearance, physics_dt)
        )
        self.data = mujoco.MjData(self.model)
        self.block_names = [b.name for b in self.block_specs]
        self._body = {b.name: self.model.body(b.body).id for b in self.block_specs}
        self._block_ids = np.array([self._body[n] for n in self.block_names])
        self._start_xy = {b.name: np.array(b.pos) for b in self.block_specs}
        self.arm = Ur5eArm(self.model, self.data)
        self.suction = SuctionGripper(self.model, self.data, {b.name: f"suction_{b.body}" for b in self.block_specs})
        self._tool_body = self.model.body(TOOL_BODY).id
        self._reset()
        self._supports = self._support_map()

    def make_task(self, spec: TaskSpec, rng: np.random.Generator) -> TabletopTask:
        return make_task(spec, COLORS, rng, list(_palette(spec)))

    def _reset(self) -> None:
        mujoco.mj_forward(self.model, self.data)
        home = self.arm.solve_ik(HOME_TIP, tool_down_matrix(0.0), SEED_Q)
        self.arm.set_joints(home.q)
        mujoco.mj_step(self.model, self.data, nstep=SETTLE_STEPS)
        self.data.time = 0.0

    # -- objects
    @property
    def objects(self) -> list[str]:
        return [*self.block_names, self.fixture, self.table]

    def resolve_object(self, name: str, field: str = "object") -> str:
        key = normalize_name(name)
        if key in self.objects:
            return key
        if f"{key} block" in self.block_names:
            return f"{key} block"
        if key.endswith(" blocks") and key[:-1] in self.block_names:
            return key[:-1]
        raise SceneError(field, f"unknown object {name!r}; objects: {', '.join(self.objects)}")

    def object_pos(self, name: str) -> np.ndarray:
        return self.data.xpos[self._body[name]].copy()

    def object_yaw(self, name: str) -> float:
        mat = self.data.xmat[self._body[name]].reshape(3, 3)
        return float(math.atan2(mat[1, 0], mat[0, 0]))

    def object_half_height(self, name: str) -> float:
        return BLOCK_HALF

    # -- ground truth (vectorised over blocks: it runs every control tick for collapses)
    def _block_positions(self) -> np.ndarray:
        return self.data.xpos[self._block_ids]

    def _on_matrix(self) -> np.ndarray:
        """on[i, j]: block i rests on block j."""
        pos = self._block_positions()
        dz = pos[:, None, 2] - pos[None, :, 2]
        dxy = np.linalg.norm(pos[:, None, :2] - pos[None, :, :2], axis=-1)
        on = (dz > ON_DZ[0]) & (dz < ON_DZ[1]) & (dxy < ON_DXY)
        held = self.suction.held
        if held is not None:
            on[self.block_names.index(held), :] = False
        return on

    def _in_fixture(self) -> np.ndarray:
        pos = self._block_positions()
        c, s = math.cos(self.fixture_yaw), math.sin(self.fixture_yaw)
        rel = pos[:, :2] - np.asarray(self.fixture_xy)
        local_x = c * rel[:, 0] + s * rel[:, 1]
        local_y = -s * rel[:, 0] + c * rel[:, 1]
        inside = (
            (np.abs(local_x) < FIXTURE_INNER_HALF) & (np.abs(local_y) < FIXTURE_INNER_HALF) & (pos[:, 2] < FIXTURE_Z)
        )
        return inside & self._not_held_mask()

    def _on_table(self) -> np.ndarray:
        return (self._block_positions()[:, 2] < TABLE_Z) & ~self._in_fixture() & self._not_held_mask()

    def _not_held_mask(self) -> np.ndarray:
        mask = np.ones(len(self.block_names), dtype=bool)
        if self.suction.held is not None:
            mask[self.block_names.index(self.suction.held)] = False
        return mask

    def _support_map(self) -> dict[str, str | None]:
        on = self._on_matrix()
        return {
            name: (self.block_names[int(np.argmax(on[i]))] if on[i].any() else None)
            for i, name in enumerate(self.block_names)
        }

    def validate(self, predicate: Predicate) -> None:
        if predicate.name not in ("holding", "on", "in"):
            raise SceneError(
                "constraint", f"the tabletop scene has no {predicate.name!r} predicate; it has holding, on, in"
            )
        if predicate.name == "in" and predicate.args[1] != self.fixture:
            raise SceneError("constraint", f"the {predicate.args[1]} is no container; only the fixture holds blocks")

    def evaluate(self, predicate: Predicate) -> bool:
        self.validate(predicate)
        args = predicate.args
        if predicate.name == "holding":
            return self.suction.held == args[0]
        x, y = args
        if x not in self._body:
            return False  # the fixture and the table are never on or in anything
        i = self.block_names.index(x)
        if y == self.fixture:
            return bool(self._in_fixture()[i])
        if y == self.table:
            return bool(self._on_table()[i])
        return bool(self._on_matrix()[i, self.block_names.index(y)])

    def _positive_predicates(self) -> list[Predicate]:
        preds = [Predicate("holding", (b,)) for b in self.block_names]
        for x in self.block_names:
            preds += [Predicate("on", (x, y)) for y in self.block_names if y != x]
            preds += [Predicate("on", (x, self.table)), Predicate("in", (x, self.fixture))]
        return preds

    def predicates(self) -> list[PredicateValue]:
        return [
            PredicateValue(name=p.name, args=list(p.args), value=self.evaluate(p)) for p in self._positive_predicates()
        ]

    def admissible_constraints(self) -> list[str]:
        texts = []
        for p in self._positive_predicates():
            texts += [render_constraint(p), render_constraint(Predicate(p.name, p.args, True))]
        return texts

    def goal_satisfied(self) -> bool:
        return self.task_def.satisfied(self.evaluate)

    def held(self) -> str | None:
        return self.suction.held

    def bodies(self) -> list[BodyPose]:
        poses = [
            BodyPose(name=n, pos=self.data.xpos[i].tolist(), quat=self.data.xquat[i].tolist())
            for n, i in self._body.items()
        ]
        fixture = self.model.body(self.fixture).id
        poses.append(
            BodyPose(name=self.fixture, pos=self.data.xpos[fixture].tolist(), quat=self.data.xquat[fixture].tolist())
        )
        tool = self._tool_body
        poses.append(
            BodyPose(name="suction tool", pos=self.arm.tip_pos().tolist(), quat=self.data.xquat[tool].tolist())
        )
        return poses

    # -- what the arm skills ask of their workspace
    def stacked_on(self, name: str) -> str | None:
        """The block resting on ``name``, if any."""
        if name not in self._body:
            return None
        on = self._on_matrix()[:, self.block_names.index(name)]
        return self.block_names[int(np.argmax(on))] if on.any() else None

    def graspable_under(self, tip: np.ndarray) -> str | None:
        pos = self._block_positions()
        top = pos.copy()
        top[:, 2] += BLOCK_HALF
        dxy = np.linalg.norm(top[:, :2] - tip[:2], axis=1)
        dz = np.abs(top[:, 2] - tip[2])
        ok = (dxy < 0.018) & (dz < 0.012) & self._not_held_mask()
        if not ok.any():
            return None
        return self.block_names[int(np.argmin(np.where(ok, dxy + dz, np.inf)))]

    def place_target(self, obj: str, receptacle: str) -> tuple[np.ndarray, float, float | None]:
        if receptacle == self.fixture:
            return np.asarray(self.fixture_xy, dtype=float), 0.0, self.fixture_yaw
        if receptacle == self.table:
            return self._free_table_spot(obj), 0.0, None
        pos = self.object_pos(receptacle)
        return pos[:2].copy(), float(pos[2] + BLOCK_HALF), self.object_yaw(receptacle)

    def receptacle_blocker(self, obj: str, receptacle: str) -> str | None:
        if receptacle == self.fixture:
            inside = self._in_fixture()
            for i, name in enumerate(self.block_names):
                if inside[i] and name != obj:
                    return name
            return None
        if receptacle == self.table:
            return None
        above = self.stacked_on(receptacle)
        return above if above != obj else None

    def _free_table_spot(self, obj: str) -> np.ndarray:
        """The free spot nearest to where ``obj`` started: clear of other blocks and the fixture."""
        others = np.array([self.object_pos(n)[:2] for n in self.block_names if n != obj])
        xs = np.linspace(*WORKSPACE_X, 13)
        ys = np.linspace(*WORKSPACE_Y, 19)
        grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
        clear = np.linalg.norm(grid - np.asarray(self.fixture_xy), axis=1) > MIN_FIXTURE_GAP
        if len(others):
            clear &= np.min(np.linalg.norm(grid[:, None, :] - others[None], axis=-1), axis=1) > MIN_BLOCK_GAP
        candidates = grid[clear] if clear.any() else grid
        start = self._start_xy[obj]
        return candidates[int(np.argmin(np.linalg.norm(candidates - start, axis=1)))].copy()

    def transit_height(self) -> float:
        pos = self._block_positions()
        mask = self._not_held_mask()
        top = float(pos[mask, 2].max() + BLOCK_HALF) if mask.any() else 0.0
        clearance = 0.06 + (2 * BLOCK_HALF + 0.01 if self.suction.held else 0.0)
        return max(0.16, top + clearance)

    def draw_pick_failure(self, t: float, obj: str) -> bool:
        return self.disturbances.pick_fails(obj)

    def draw_place_offset(self, t: float, obj: str) -> np.ndarray:
        offset = self.disturbances.place_offset(obj)
        if np.any(offset):
            self.events.emit("place_noise", t, obj=obj, detail={"offset_m": [round(float(v), 6) for v in offset]})
        return offset

    # -- skills
    def admissible_skills(self) -> list[str]:
        skills = [f"Pick the {b}" for b in self.block_names]
        for x in self.block_names:
            skills += [f"Place the {x} on the {y}" for y in self.block_names if y != x]
            skills += [f"Place the {x} in the {self.fixture}", f"Place the {x} on the {self.table}"]
        return skills

    def make_skill(self, skill: Skill, text: str) -> SkillController:
        kw = {"emit": self.events.emit, "timeout_s": SKILL_TIMEOUT_S}
        if skill.verb == "pick":
            obj = self._skill_object(skill.obj, "the object to pick")
            return PickSkill(text, self, obj, **kw)
        if skill.verb == "place":
            obj = self._skill_object(skill.obj, "the object to place")
            receptacle = self.resolve_object(skill.target or "", "skill")
            if receptacle == obj:
                raise SceneError("skill", f"cannot place the {obj} on itself")
            return PlaceSkill(text, self, obj, receptacle, **kw)
        raise SceneError("skill", f"the tabletop scene has no {skill.verb!r} skill; skills: pick X, place X on|in Y")

    def _skill_object(self, name: str | None, role: str) -> str:
        obj = self.resolve_object(name or "", "skill")
        if obj not in self._body:
            raise SceneError("skill", f"{role} must be a block, not the {obj}; blocks: {', '.join(self.block_names)}")
        return obj

    # -- per-tick disturbances and monitors
    def control_tick(self, t: float) -> None:
        held = self.suction.held
        if self.disturbances.drops_now(self.control_dt, held):
            self.suction.release()
            self.events.emit("drop", t, obj=held)
        supports = self._support_map()
        for name, below in self._supports.items():
            if below is not None and supports[name] != below and self.suction.held != name:
                self.events.emit("collapse", t, obj=name, detail={"was_on": below})
        self._supports = supports


def _palette(spec: TaskSpec) -> dict[str, tuple[float, float, float]]:
    """The colours a seed draws blocks from: the seen ones, or every colour for unseen (B.4)."""
    return COLORS if spec.params.unseen else SEEN_COLORS


def _sample_layout(
    rng: np.random.Generator, n_blocks: int
) -> tuple[tuple[float, float], float, list[tuple[float, float]]]:
    """Fixture pose and block positions: rejection sampling, no overlaps, clear of the fixture."""
    margin = FIXTURE_OUTER_HALF * math.sqrt(2)
    fixture = (
        float(rng.uniform(WORKSPACE_X[0] + margin, WORKSPACE_X[1] - margin)),
        float(rng.uniform(WORKSPACE_Y[0] + margin, WORKSPACE_Y[1] - margin)),
    )
    fixture_yaw = float(rng.uniform(-math.pi / 4, math.pi / 4))
    positions: list[tuple[float, float]] = []
    while len(positions) < n_blocks:
        p = (float(rng.uniform(*WORKSPACE_X)), float(rng.uniform(*WORKSPACE_Y)))
        if math.dist(p, fixture) < MIN_FIXTURE_GAP:
            continue
        if any(math.dist(p, q) < MIN_BLOCK_GAP for q in positions):
            continue
        positions.append(p)
    return fixture, fixture_yaw, positions
