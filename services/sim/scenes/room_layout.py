"""Where things stand in the room, drawn from the seed (paper 5.2.1, B.3).

The indoor tasks share one room: four table slots along the walls (east, west, north, south),
the robot in the middle facing a random direction. ``move_box`` makes two slots place A and
place B (a table each, with a sign), the box on place A and other-coloured boxes on a side table;
``prepare_food`` puts the plate on one table and scatters the foods and distractors over the
others at random spots near the front edge, where the robot can reach them. ``obstacle_avoidance``
is an open floor with a finish line ahead. ``unseen`` draws random floor, wall and table colours
(the paper's unseen backgrounds, B.4).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from services.sim.scenes.room_objects import BOX_HALF, PLATE, kind_of

ROOM_HALF = (2.8, 2.4)  # inner half extents of the walls
WALL_HEIGHT = 1.0
TABLE_HEIGHT = 0.8
TABLE_HALF_LENGTH = 0.9
TABLE_HALF_DEPTH = 0.3
FRONT_MARGIN = (0.07, 0.26)  # how far from the front edge objects lie (reach of the arm)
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


def _spots(rng: np.random.Generator, table: Table, footprints: list[float], taken: list[tuple[float, float]]) -> list[np.ndarray]:
    """Random spots near the table's front edge, clear of each other (rejection sampling)."""
    spots: list[np.ndarray] = []
    for radius in footprints:
        for _ in range(500):
            along = float(rng.uniform(-TABLE_HALF_LENGTH + radius + 0.03, TABLE_HALF_LENGTH - radius - 0.03))
            depth = float(rng.uniform(max(FRONT_MARGIN[0], radius * 0.6), FRONT_MARGIN[1]))
            p = table.surface_point(along, depth)
            if all(math.dist(p, q) > radius + r + 0.04 for q, r in taken):
                taken.append((tuple(p), radius))  # type: ignore[arg-type]
                spots.append(p)
                break
        else:
            raise RuntimeError(f"no room left on the {table.name}")
    return spots


def _robot_start(rng: np.random.Generator) -> tuple[tuple[float, float], float]:
    xy = (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)))
    return xy, float(rng.uniform(-math.pi, math.pi))


def move_box_layout(rng: np.random.Generator, box: str, distractor_boxes: list[str], appearance: Appearance) -> RoomLayout:
    """Place A and place B on two different wall slots; the box on place A (B.3)."""
    slots = _slots(rng)
    order = [SLOT_NAMES[i] for i in rng.permutation(len(SLOT_NAMES))]
    a, b, side = slots[order[0]], slots[order[1]], slots[order[2]]
    robot_xy, robot_yaw = _robot_start(rng)
    layout = RoomLayout(robot_xy, robot_yaw, tables=[a, b, side], appearance=appearance)
    layout.places = {"place a": a.name, "place b": b.name}
    box_xy = a.surface_point(float(rng.uniform(-0.25, 0.25)), 0.17)
    layout.placements.append(Placement(box, (*box_xy, TABLE_HEIGHT + BOX_HALF), float(rng.uniform(-0.3, 0.3)), a.name))
    taken: list[tuple[tuple[float, float], float]] = []
    for name, xy in zip(distractor_boxes, _spots(rng, side, [BOX_HALF * 1.42] * len(distractor_boxes), taken)):
        layout.placements.append(Placement(name, (*xy, TABLE_HEIGHT + BOX_HALF), float(rng.uniform(-0.3, 0.3)), side.name))
    return layout


def prepare_food_layout(rng: np.random.Generator, foods: list[str], distractors: list[str], appearance: Appearance) -> RoomLayout:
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
    names = [names[i] for i in rng.permutation(len(names))]
    table_of = [others[i % len(others)] for i in range(len(names))]
    taken: dict[str, list] = {t.name: [] for t in others}
    for name, table in zip(names, table_of):
        kind = kind_of(name)
        (xy,) = _spots(rng, table, [kind.footprint], taken[table.name])
        layout.placements.append(
            Placement(name, (*xy, TABLE_HEIGHT + kind.half_height), float(rng.uniform(-math.pi, math.pi)), table.name)
        )
    return layout


def obstacle_layout(rng: np.random.Generator, finish_distance_m: float, appearance: Appearance) -> RoomLayout:
    """An open floor: the robot at the origin facing +x, the finish line at x = finish distance."""
    return RoomLayout((0.0, 0.0), 0.0, finish_distance_m=finish_distance_m, appearance=appearance, indoor=False)
