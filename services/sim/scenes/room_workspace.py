"""What the room's skills ask of their scene: where to stand, where to put things, how far to walk.

A mixin of :class:`services.sim.scenes.room.RoomScene` (the workspace protocols of
``services.sim.skills.mobile`` and ``services.sim.skills.mobile_manipulation``). A go-to ends in
front of the table the target lies on, facing it with the right shoulder (the suction hand's
side) in line with the target, closer in for objects lying deep; an object on the floor is
approached from where the robot stands. Puts go to a free spot on the plate within reach, or
onto the place's table in front of the robot.
"""

import math

import mujoco
import numpy as np

from services.sim.robots.humanoid import SHOULDER_Y, AssistantSuction, Humanoid
from services.sim.scenes.base import SceneError
from services.sim.scenes.room_layout import FRONT_MARGIN, TABLE_HALF_DEPTH, TABLE_HALF_LENGTH, TABLE_HEIGHT, RoomLayout, Table
from services.sim.scenes.room_objects import PLATE, PLATE_TOP, kind_of
from services.sim.scenes.room_obstacles import ObstacleCourse
from services.sim.skills.mobile_manipulation import shoulder_distance

TABLE_STANDOFF_M = 0.3  # base centre to a table's front edge at a go-to's end
MIN_TABLE_STANDOFF_M = 0.16  # the feet just under the table's edge
FLOOR_STANDOFF_M = 0.3  # base centre to an object on the floor, along the approach
PLATE_SPOT_RING_M = 0.12
COMFORTABLE_REACH_M = 0.62  # a put spot this close to the right shoulder (horizontally) is reached with margin
BARE_FORWARD_M = 1.0
FINISH_OVERSHOOT_M = 0.5


class RoomWorkspace:
    """Needs the scene's ``object_pos``, ``_table_under``, ``_on`` and ``_receptacles``."""

    model: mujoco.MjModel
    data: mujoco.MjData
    robot: Humanoid
    suction: AssistantSuction
    layout: RoomLayout
    course: ObstacleCourse | None
    graspables: list[str]
    _body: dict[str, int]
    _tables: dict[str, Table]

    def collided(self) -> bool:
        return self.course is not None and self.course.collided()

    def forward_distance(self) -> float:
        """``Go forward`` without a distance: on the obstacle course, on past the finish line."""
        if self.course is None:
            return BARE_FORWARD_M
        heading_x = math.cos(self.robot.yaw())
        if heading_x < 0.2:
            return BARE_FORWARD_M
        to_go = self.course.finish_m + FINISH_OVERSHOOT_M - float(self.robot.xy()[0])
        return max(to_go / heading_x, BARE_FORWARD_M)

    def approach_pose(self, target: str) -> tuple[np.ndarray, float]:
        """Where ``go to target`` ends: in front of its table, right shoulder in line; or short of it on the floor."""
        if target in self.layout.places:
            table = self._tables[self.layout.places[target]]
            return self._table_approach(table, 0.0)
        table = self._table_under(target)
        if table is not None:
            along, toward_front = table.local(self.object_pos(target)[:2])
            depth = TABLE_HALF_DEPTH - toward_front + (PLATE_SPOT_RING_M / 2 if target == PLATE else 0.0)
            return self._table_approach(table, along, depth)
        pos = self.object_pos(target)[:2]
        offset = pos - self.robot.xy()
        direction = offset / max(float(np.linalg.norm(offset)), 1e-9)
        left = np.array([-direction[1], direction[0]])
        xy = pos - direction * FLOOR_STANDOFF_M + left * SHOULDER_Y
        return xy, math.atan2(direction[1], direction[0])

    def _table_approach(self, table: Table, along: float, depth: float = 0.0) -> tuple[np.ndarray, float]:
        """Facing the table, the right shoulder in line with ``along``; closer in for objects lying deep."""
        along = float(np.clip(along, -TABLE_HALF_LENGTH, TABLE_HALF_LENGTH))
        standoff = float(np.clip(TABLE_STANDOFF_M - max(depth - FRONT_MARGIN[1], 0.0), MIN_TABLE_STANDOFF_M, TABLE_STANDOFF_M))
        normal = np.asarray(table.normal)
        facing = -normal
        left = np.array([-facing[1], facing[0]])
        xy = table.surface_point(along, 0.0) + normal * standoff + left * SHOULDER_Y
        return xy, math.atan2(facing[1], facing[0])

    def place_point(self, obj: str, receptacle: str) -> np.ndarray:
        """Where the centre of ``obj`` goes: a free spot on the plate, or on a place's table in front of the robot."""
        half = kind_of(obj).half_height
        others = [self.data.xpos[self._body[n]][:2] for n in self.graspables if n != obj]
        if receptacle == PLATE:
            plate = self.data.xpos[self._body[PLATE]]
            spot = self._free_plate_spot(obj, plate[:2])
            return np.array([spot[0], spot[1], plate[2] + PLATE_TOP + half])
        if receptacle in self.layout.places:
            table = self._tables[self.layout.places[receptacle]]
            shoulder = self.robot.xy() - SHOULDER_Y * np.array([-math.sin(self.robot.yaw()), math.cos(self.robot.yaw())])
            along_robot, _ = table.local(shoulder)
            footprint = kind_of(obj).footprint
            candidates = sorted(np.linspace(-0.5, 0.5, 11), key=lambda a: abs(a - along_robot))
            for along in candidates:
                spot = table.surface_point(float(along), 0.2)
                if all(np.linalg.norm(spot - o) > footprint * 2 for o in others):
                    return np.array([spot[0], spot[1], TABLE_HEIGHT + half])
            spot = table.surface_point(float(candidates[0]), 0.2)
            return np.array([spot[0], spot[1], TABLE_HEIGHT + half])
        raise SceneError("skill", f"cannot put anything on the {receptacle}; receptacles: {', '.join(self._receptacles())}")

    def _free_plate_spot(self, obj: str, center: np.ndarray) -> np.ndarray:
        """The plate spot (centre, or one of a ring) within reach that is farthest from the foods already on it."""
        on_plate = [self.data.xpos[self._body[n]][:2] for n in self.graspables if n != obj and self._on(n, PLATE)]
        if not on_plate:
            return center.copy()
        ring = [center] + [center + PLATE_SPOT_RING_M * np.array([math.cos(a), math.sin(a)]) for a in np.linspace(0, 2 * math.pi, 9)[:-1]]
        reachable = [s for s in ring if shoulder_distance(self.robot, s) <= COMFORTABLE_REACH_M] or [center]
        return max(reachable, key=lambda s: min(float(np.linalg.norm(s - o)) for o in on_plate)).copy()
