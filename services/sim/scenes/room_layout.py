"""Where things stand in the room, drawn from the seed (paper 5.2.1, B.3).

The indoor tasks share one room: four table slots along the walls (east, west, north, south),
the robot in the middle facing a random direction. ``move_box`` makes two slots place A and
place B (a table each, with a sign), the box on place A and other-coloured boxes on a side table;
``prepare_food`` puts the plate on one table and scatters the foods and distractors over the
others at random spots near the front edge, where the robot can reach them. ``obstacle_avoidance``
is an open floor with a finish line ahead. ``unseen`` draws random floor, wall and table colours
(the paper's unseen backgrounds, B.4).
"""

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from services.sim.objects.room import BOX_HALF, PLATE, PLATE_RADIUS, kind_of

ROOM_HALF = (2.8, 2.4)  # inner half extents of the walls
WALL_HEIGHT = 1.0
TABLE_HEIGHT = 0.8
TABLE_HALF_LENGTH = 0.9
TABLE_HALF_DEPTH = 0.3
FRONT_MARGIN = (0.07, 0.26)  # how far from the front edge objects lie (reach of the arm)
SPACING_M = 0.04  # free gap between the footprints of neighbouring objects
SLOT_NAMES = ("east", "west", "north", "south")


@dataclass(frozen=True)
class Table:
    """A table against a wall: ``normal`` points from it into the room (its front)."""

    name: str
    center: tuple[float, float]
    normal: tuple[float, float]

    @property
    def tangent(self) -> np.ndarray:
        return np.array([-self.normal[1], self.normal[0]])

    @property
    def yaw(self) -> float:
        """Yaw of the table's long side (its local x axis along the tangent)."""
        t = self.tangent
        return math.atan2(t[1], t[0])

    def surface_point(self, along: float, depth_from_front: float) -> np.ndarray:
        c, n = np.asarray(self.center), np.asarray(self.normal)
        return c + n * (TABLE_HALF_DEPTH - depth_from_front) + self.tangent * along

    def local(self, xy: np.ndarray) -> tuple[float, float]:
        """(along the long side, towards the front) of a world point, from the table's centre."""
        d = np.asarray(xy[:2], dtype=float) - np.asarray(self.center)
        return float(d @ self.tangent), float(d @ np.asarray(self.normal))

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        a, b = self.local(xy)
        return abs(a) <= TABLE_HALF_LENGTH + margin and abs(b) <= TABLE_HALF_DEPTH + margin


@dataclass(frozen=True)
class Appearance:
    floor_rgb: tuple[float, float, float] = (0.55, 0.52, 0.47)
    floor_rgb2: tuple[float, float, float] = (0.48, 0.45, 0.41)
    wall_rgb: tuple[float, float, float] = (0.86, 0.85, 0.80)
    table_rgb: tuple[float, float, float] = (0.55, 0.38, 0.22)
    sky_rgb: tuple[float, float, float] = (0.60, 0.72, 0.85)

    @staticmethod
    def random(rng: np.random.Generator) -> "Appearance":
        def rgb() -> tuple[float, float, float]:
            return tuple(float(v) for v in rng.uniform(0.05, 0.95, 3))  # type: ignore[return-value]

        floor = rgb()
        return Appearance(floor, tuple(0.85 * v for v in floor), rgb(), rgb(), rgb())  # type: ignore[arg-type]


@dataclass
class Placement:
    name: str
    pos: tuple[float, float, float]
    yaw: float
    table: str | None  # the table it starts on; None on the floor


@dataclass
class RoomLayout:
    robot_xy: tuple[float, float]
    robot_yaw: float
    tables: list[Table] = field(default_factory=list)
    places: dict[str, str] = field(default_factory=dict)  # "place a" → table name
    placements: list[Placement] = field(default_factory=list)
    finish_distance_m: float | None = None
    appearance: Appearance = field(default_factory=Appearance)
    indoor: bool = True


def _slots(rng: np.random.Generator) -> dict[str, Table]:
    ex, ey = ROOM_HALF[0] - TABLE_HALF_DEPTH - 0.05, ROOM_HALF[1] - TABLE_HALF_DEPTH - 0.05
    jx = float(rng.uniform(-0.8, 0.8))
    jy = float(rng.uniform(-0.5, 0.5))
    return {
        "east": Table("east table", (ex, jy), (-1.0, 0.0)),
        "west": Table("west table", (-ex, -jy), (1.0, 0.0)),
        "north": Table("north table", (jx, ey), (0.0, -1.0)),
        "south": Table("south table", (-jx, -ey), (0.0, 1.0)),
    }


Taken = list[tuple[tuple[float, float], float]]  # (centre, footprint radius) of what already lies there


def _spot(rng: np.random.Generator, table: Table, radius: float, taken: Taken, tries: int = 200) -> np.ndarray | None:
    """A random spot near the table's front edge clear of what is taken (rejection sampling, then a scan)."""
    along_max = TABLE_HALF_LENGTH - radius - 0.03
    depth_range = (max(FRONT_MARGIN[0], radius * 0.6), FRONT_MARGIN[1])

    def clear(p: np.ndarray) -> bool:
        return all(math.dist(p, q) > radius + r + SPACING_M for q, r in taken)

    candidates = (
        table.surface_point(float(rng.uniform(-along_max, along_max)), float(rng.uniform(*depth_range)))
        for _ in range(tries)
    )
    scan = (
        table.surface_point(float(a), float(d))
        for a in np.linspace(-along_max, along_max, 37)
        for d in np.linspace(*depth_range, 5)
    )
    for p in itertools.chain(candidates, scan):
        if clear(p):
            taken.append(((float(p[0]), float(p[1])), radius))
            return p
    return None


def _robot_start(rng: np.random.Generator) -> tuple[tuple[float, float], float]:
    xy = (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)))
    return xy, float(rng.uniform(-math.pi, math.pi))


def move_box_layout(
    rng: np.random.Generator, box: str, distractor_boxes: list[str], appearance: Appearance
) -> RoomLayout:
    """Place A and place B on two different wall slots; the box on place A (B.3)."""
    slots = _slots(rng)
    order = [SLOT_NAMES[i] for i in rng.permutation(len(SLOT_NAMES))]
    a, b, side = slots[order[0]], slots[order[1]], slots[order[2]]
    robot_xy, robot_yaw = _robot_start(rng)
    layout = RoomLayout(robot_xy, robot_yaw, tables=[a, b, side], appearance=appearance)
    layout.places = {"place a": a.name, "place b": b.name}
    box_xy = a.surface_point(float(rng.uniform(-0.25, 0.25)), 0.17)
    layout.placements.append(Placement(box, (*box_xy, TABLE_HEIGHT + BOX_HALF), float(rng.uniform(-0.3, 0.3)), a.name))
    taken: Taken = []
    for name in distractor_boxes:
        xy = _spot(rng, side, BOX_HALF * 1.42, taken)
        if xy is None:
            raise ValueError(f"{len(distractor_boxes)} boxes do not fit on the {side.name}")
        layout.placements.append(
            Placement(name, (*xy, TABLE_HEIGHT + BOX_HALF), float(rng.uniform(-0.3, 0.3)), side.name)
        )
    return layout


def prepare_food_layout(
    rng: np.random.Generator, foods: list[str], distractors: list[str], appearance: Appearance
) -> RoomLayout:
    """The plate on one table, foods and distractors at random spots on the other three."""
    slots = _slots(rng)
    order = [SLOT_NAMES[i] for i in rng.permutation(len(SLOT_NAMES))]
    serving = slots[order[0]]
    others = [slots[s] for s in order[1:]]
    robot_xy, robot_yaw = _robot_start(rng)
    layout = RoomLayout(robot_xy, robot_yaw, tables=[serving, *others], appearance=appearance)
    plate_xy = serving.surface_point(float(rng.uniform(-0.45, 0.45)), 0.24)
    layout.placements.append(Placement(PLATE, (*plate_xy, TABLE_HEIGHT), 0.0, serving.name))
    names = list(foods) + list(distractors)
    shuffled = [names[i] for i in rng.permutation(len(names))]
    # Largest first, each onto the table with the least taken so far (ties in random order); the
    # serving table beside the plate only when the others are full.
    taken: dict[str, Taken] = {t.name: [] for t in [serving, *others]}
    taken[serving.name].append(((float(plate_xy[0]), float(plate_xy[1])), PLATE_RADIUS))
    for name in sorted(shuffled, key=lambda n: -kind_of(n).footprint):
        kind = kind_of(name)
        order = sorted(others, key=lambda t: sum(r for _, r in taken[t.name])) + [serving]
        for table in order:
            xy = _spot(rng, table, kind.footprint, taken[table.name])
            if xy is not None:
                break
        else:
            raise ValueError(f"{len(names)} objects do not fit on the room's tables")
        layout.placements.append(
            Placement(name, (*xy, TABLE_HEIGHT + kind.half_height), float(rng.uniform(-math.pi, math.pi)), table.name)
        )
    return layout


def obstacle_layout(rng: np.random.Generator, finish_distance_m: float, appearance: Appearance) -> RoomLayout:
    """An open floor: the robot at the origin facing +x, the finish line at x = finish distance."""
    return RoomLayout((0.0, 0.0), 0.0, finish_distance_m=finish_distance_m, appearance=appearance, indoor=False)
