"""What the room's skills ask of their scene: where to stand, where to put things, how far to walk.

A mixin of :class:`services.sim.scenes.room.RoomScene` (the workspace protocols of
``services.sim.skills.mobile`` and ``services.sim.skills.mobile_manipulation``). A go-to ends in
front of the table the target lies on, facing it with the right shoulder (the suction hand's
side) in line with the target, closer in for objects lying deep; an object on the floor is
approached from where the robot stands. Either way the end pose is one from which ``Pick up``
reaches the object (checked by the arm's IK from that pose, with a margin for where the base
stops), falling back to leaning in over the table, its short ends, or other sides of a floor
object; where none reaches, the go-to fails saying why. Puts go to a free spot on the plate
within reach, or onto the place's table in front of the robot.
"""

import math
from collections.abc import Iterator

import mujoco
import numpy as np

from services.sim.errors import SceneError
from services.sim.objects.room import PLATE, PLATE_TOP, kind_of
from services.sim.robots.humanoid import SHOULDER_Y, AssistantSuction, Humanoid
from services.sim.scenes.room_layout import (
    FRONT_MARGIN,
    ROOM_HALF,
    TABLE_HALF_DEPTH,
    TABLE_HALF_LENGTH,
    TABLE_HEIGHT,
    RoomLayout,
    Table,
)
from services.sim.scenes.room_obstacles import ObstacleCourse
from services.sim.skills.mobile_manipulation import can_pick_from, shoulder_distance

TABLE_STANDOFF_M = 0.3  # base centre to a table's front edge at a go-to's end
MIN_TABLE_STANDOFF_M = 0.16  # the feet just under the table's edge
# Closer still for an object that fell deep onto a table: the pelvis (0.86 m up) and torso lean out
# over the top (0.8 m) while the legs stay in front of its edge.
LEAN_IN_STANDOFFS_M = (0.11, 0.07, 0.04)
FLOOR_STANDOFF_M = 0.3  # base centre to an object on the floor, along the approach
REACH_MARGIN_M = 0.03  # a go-to's pose must also reach from this far back (it stops within its position tolerance)
BODY_CLEARANCE_M = 0.2  # a go-to ends no closer than this to a wall or a table (base centre)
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

    def approach_pose(self, target: str) -> tuple[np.ndarray, float] | str:
        """Where ``go to target`` ends, or why no pose will do.

        A place: in front of its table. An object: the first pose from which ``Pick up`` reaches
        it (the pick turns in place and squats, so this is what "arrived near it" has to mean):
        in front of its table with the right shoulder in line, closer in for objects lying deep,
        else at the table's ends; on the floor, short of it from where the robot stands, else from
        around it.
        """
        if target in self.layout.places:
            table = self._tables[self.layout.places[target]]
            return self._table_approach(table, 0.0)
        under = self._table_over(target)
        if under is not None:
            return f"the {target} lies on the floor under the {under.name}, where the arm cannot lift it out"
        for xy, yaw in self._object_approaches(target):
            backed_off = xy - REACH_MARGIN_M * np.array([math.cos(yaw), math.sin(yaw)])
            if can_pick_from(self.robot, self, target, xy) and can_pick_from(self.robot, self, target, backed_off):
                return xy, yaw
        table = self._table_under(target)
        where = f"on the {table.name}" if table is not None else "on the floor"
        return f"the {target} lies {where} where the arm cannot reach it from anywhere the robot can stand"

    def _table_over(self, target: str) -> Table | None:
        """The table whose top covers ``target`` lying on the floor (a held object would lift into it)."""
        pos = self.object_pos(target)
        if pos[2] > TABLE_HEIGHT - 0.05:
            return None
        return next((t for t in self.layout.tables if t.contains(pos[:2], margin=kind_of(target).footprint)), None)

    def _object_approaches(self, target: str) -> Iterator[tuple[np.ndarray, float]]:
        """Candidate end poses of a go-to an object, the usual one first."""
        pos = self.object_pos(target)[:2]
        table = self._table_under(target)
        if table is not None:
            along, toward_front = table.local(pos)
            depth = TABLE_HALF_DEPTH - toward_front + (PLATE_SPOT_RING_M / 2 if target == PLATE else 0.0)
            yield self._table_approach(table, along, depth)
            for standoff in LEAN_IN_STANDOFFS_M:
                yield self._table_approach(table, along, depth, min_standoff=standoff)
            for end in (-1.0, 1.0):
                xy, yaw = self._table_end_approach(table, end, toward_front)
                if self._free_to_stand(xy):
                    yield xy, yaw
            return
        offset = pos - self.robot.xy()
        bearing = math.atan2(offset[1], offset[0]) if float(np.linalg.norm(offset)) > 1e-9 else self.robot.yaw()
        turns = sorted(np.linspace(-math.pi, math.pi, 12, endpoint=False), key=abs)
        for turn in turns:
            direction = np.array([math.cos(bearing + turn), math.sin(bearing + turn)])
            left = np.array([-direction[1], direction[0]])
            xy = pos - direction * FLOOR_STANDOFF_M + left * SHOULDER_Y
            if turn == 0.0 or self._free_to_stand(xy):
                yield xy, math.atan2(direction[1], direction[0])

    def _table_end_approach(self, table: Table, end: float, toward_front: float) -> tuple[np.ndarray, float]:
        """Beside one short end of the table, facing along it, the right shoulder in line with ``toward_front``."""
        tangent = table.tangent
        facing = -end * tangent
        left = np.array([-facing[1], facing[0]])
        beside_end = tangent * end * (TABLE_HALF_LENGTH + MIN_TABLE_STANDOFF_M)
        xy = np.asarray(table.center) + np.asarray(table.normal) * toward_front + beside_end + left * SHOULDER_Y
        return xy, math.atan2(facing[1], facing[0])

    def _free_to_stand(self, xy: np.ndarray) -> bool:
        """Inside the walls and off the tables, with room for the body."""
        inside = all(abs(float(xy[i])) < ROOM_HALF[i] - BODY_CLEARANCE_M for i in (0, 1))
        return inside and not any(t.contains(xy, margin=BODY_CLEARANCE_M) for t in self.layout.tables)

    def _table_approach(
        self,
        table: Table,
        along: float,
        depth: float = 0.0,
        min_standoff: float = MIN_TABLE_STANDOFF_M,
    ) -> tuple[np.ndarray, float]:
        """Facing the table, the right shoulder in line with ``along``; closer in for objects lying deep."""
        along = float(np.clip(along, -TABLE_HALF_LENGTH, TABLE_HALF_LENGTH))
        standoff = float(np.clip(TABLE_STANDOFF_M - max(depth - FRONT_MARGIN[1], 0.0), min_standoff, TABLE_STANDOFF_M))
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
            shoulder = self.robot.xy() - SHOULDER_Y * np.array(
                [-math.sin(self.robot.yaw()), math.cos(self.robot.yaw())]
            )
            along_robot, _ = table.local(shoulder)
            footprint = kind_of(obj).footprint
            candidates = sorted(np.linspace(-0.5, 0.5, 11), key=lambda a: abs(a - along_robot))
            for along in candidates:
                spot = table.surface_point(float(along), 0.2)
                if all(np.linalg.norm(spot - o) > footprint * 2 for o in others):
                    return np.array([spot[0], spot[1], TABLE_HEIGHT + half])
            spot = table.surface_point(float(candidates[0]), 0.2)
            return np.array([spot[0], spot[1], TABLE_HEIGHT + half])
        raise SceneError(
            "skill", f"cannot put anything on the {receptacle}; receptacles: {', '.join(self._receptacles())}"
        )

    def _free_plate_spot(self, obj: str, center: np.ndarray) -> np.ndarray:
        """The plate spot (centre, or one of a ring) within reach that is farthest from the foods already on it."""
        on_plate = [self.data.xpos[self._body[n]][:2] for n in self.graspables if n != obj and self._on(n, PLATE)]
        if not on_plate:
            return center.copy()
        ring = [center] + [
            center + PLATE_SPOT_RING_M * np.array([math.cos(a), math.sin(a)])
            for a in np.linspace(0, 2 * math.pi, 9)[:-1]
        ]
        reachable = [s for s in ring if shoulder_distance(self.robot, s) <= COMFORTABLE_REACH_M] or [center]
        return max(reachable, key=lambda s: min(float(np.linalg.norm(s - o)) for o in on_plate)).copy()
