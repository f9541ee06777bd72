"""Obstacles that appear ahead of the robot with density d (paper 5.2.1, B.3), and collisions.

Density ``d`` is the probability that an obstacle appears in each :data:`STRETCH_M` stretch of the
course, counted from :data:`FIRST_AT_M` and ending :data:`CLEAR_BEFORE_FINISH_M` short of the
finish line. Where one does, its trigger point is uniform in the stretch; when the robot's
progress (its x) passes it, a barrier appears :data:`APPEAR_AHEAD_M` ahead along the robot's
current heading, across its path. At walking speed that leaves ~3 s before impact: detected
within 0.2-0.4 s the robot stops with room to turn, detected after 1.5 s or more it does not
(the trend of the paper's Table 7). All draws come from the session's ``obstacle`` stream.
"""

import math

import mujoco
import numpy as np

from services.sim.events import EventLog
from services.sim.robots.humanoid import Humanoid
from services.sim.scenes.room_model import OBSTACLE_HALF, OBSTACLE_POOL, PARKED_Z, obstacle_body

STRETCH_M = 5.0
FIRST_AT_M = 2.0
CLEAR_BEFORE_FINISH_M = 3.0
APPEAR_AHEAD_M = 3.0
LATERAL_JITTER_M = 0.1


def trigger_points(rng: np.random.Generator, density: float, finish_m: float) -> list[float]:
    """Progress values (metres along x) at which an obstacle appears."""
    points: list[float] = []
    if density <= 0.0:
        return points
    start = FIRST_AT_M
    end_of_course = finish_m - CLEAR_BEFORE_FINISH_M
    while start < end_of_course and len(points) < OBSTACLE_POOL:
        end = min(start + STRETCH_M, end_of_course)
        appears, where = rng.random(), rng.uniform(start, end)
        if appears < density:
            points.append(float(where))
        start = end
    return points


class ObstacleCourse:
    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        robot: Humanoid,
        events: EventLog,
        rng: np.random.Generator,
        density: float,
        finish_m: float,
    ) -> None:
        self.model = model
        self.data = data
        self.robot = robot
        self.events = events
        self.rng = rng
        self.finish_m = finish_m
        self.triggers = trigger_points(rng, density, finish_m)
        self._bodies = [model.body(obstacle_body(i)).id for i in range(OBSTACLE_POOL)]
        self._mocap = [int(model.body_mocapid[b]) for b in self._bodies]
        self._geoms = {int(g) for b in self._bodies for g in np.flatnonzero(model.geom_bodyid == b)}
        self.placed = 0
        self.collided_with: set[int] = set()

    def tick(self, t: float) -> None:
        x = float(self.robot.xy()[0])
        while self.placed < len(self.triggers) and x >= self.triggers[self.placed]:
            self._place(t, self.placed)
            self.placed += 1
        for i in self._touching():
            if i not in self.collided_with:
                self.collided_with.add(i)
                self.events.emit("collision", t, obj=f"obstacle {i}")

    def _place(self, t: float, i: int) -> None:
        yaw = self.robot.yaw()
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        left = np.array([-heading[1], heading[0]])
        jitter = float(self.rng.uniform(-LATERAL_JITTER_M, LATERAL_JITTER_M))
        xy = self.robot.xy() + heading * (APPEAR_AHEAD_M + OBSTACLE_HALF[0]) + left * jitter
        quat = np.zeros(4)
        mujoco.mju_axisAngle2Quat(quat, np.array([0.0, 0.0, 1.0]), yaw)
        self.data.mocap_pos[self._mocap[i]] = (xy[0], xy[1], OBSTACLE_HALF[2])
        self.data.mocap_quat[self._mocap[i]] = quat
        self.events.emit("obstacle_appeared", t, obj=f"obstacle {i}", detail={"pos": [round(float(v), 4) for v in xy]})

    def _touching(self) -> set[int]:
        hits = set()
        robot = self.robot.robot_geoms
        for c in self.data.contact[: self.data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if (g1 in robot and g2 in self._geoms) or (g2 in robot and g1 in self._geoms):
                other = g2 if g1 in robot else g1
                hits.add(self._bodies.index(int(self.model.geom_bodyid[other])))
        return hits

    def collided(self) -> bool:
        return bool(self.collided_with)

    def active(self) -> list[int]:
        return [i for i in range(self.placed) if self.data.mocap_pos[self._mocap[i]][2] > PARKED_Z / 2]
