"""Ground truth of "no obstacle in the front" (paper 5.2.1, D Table 10): a horizontal ray fan.

Rays leave the robot's chest at two heights (knee and waist), spread over ±``half_angle``. A hit
counts as "in the front" when it lies inside the corridor the robot would sweep walking straight
on (``|lateral| ≤ corridor_half_width``) and no farther than ``range_m``. Robot geoms live in their
own geom group, which the fan excludes; ``flg_static=1`` so jointless obstacles (mocap bodies,
furniture) are seen.
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from services.sim.robots.humanoid import BODY_RADIUS, ROBOT_GEOM_GROUP, Humanoid

FAN_HEIGHTS = (0.35, 0.85)
FAN_FORWARD_OFFSET = 0.15  # rays start at the chest's front face
DEFAULT_RANGE_M = 3.2
DEFAULT_HALF_ANGLE = np.deg2rad(40.0)
DEFAULT_RAYS = 17


@dataclass(frozen=True)
class FanReading:
    blocked: bool
    nearest_m: float  # forward distance of the nearest in-corridor hit; inf when none
    geom: int  # geom id of that hit, -1 when none


class ObstacleFan:
    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        robot: Humanoid,
        *,
        range_m: float = DEFAULT_RANGE_M,
        half_angle: float = DEFAULT_HALF_ANGLE,
        rays: int = DEFAULT_RAYS,
        corridor_half_width: float = BODY_RADIUS + 0.15,
        geom_groups: tuple[int, ...] = (0, 1),
    ) -> None:
        self.model = model
        self.data = data
        self.robot = robot
        self.range_m = range_m
        self.corridor_half_width = corridor_half_width
        self._angles = np.linspace(-half_angle, half_angle, rays)
        self._group_mask = np.array(
            [1 if g in geom_groups and g != ROBOT_GEOM_GROUP else 0 for g in range(6)], np.uint8
        )
        self._geomid = np.zeros(rays, np.int32)
        self._dist = np.zeros(rays)
        self._cutoff = range_m / np.cos(half_angle) + FAN_FORWARD_OFFSET

    def read(self) -> FanReading:
        yaw = self.robot.yaw()
        base = self.robot.xy()
        heading = np.array([np.cos(yaw), np.sin(yaw)])
        origin_xy = base + FAN_FORWARD_OFFSET * heading
        world_angles = yaw + self._angles
        vec = np.stack([np.cos(world_angles), np.sin(world_angles), np.zeros_like(world_angles)], axis=1)
        nearest, nearest_geom = np.inf, -1
        for height in FAN_HEIGHTS:
            pnt = np.array([origin_xy[0], origin_xy[1], height])
            mujoco.mj_multiRay(
                self.model,
                self.data,
                pnt,
                vec.ravel(),
                self._group_mask,
                1,
                self.robot.base_body,
                self._geomid,
                self._dist,
                None,
                len(self._angles),
                self._cutoff,
            )
            hit = self._geomid >= 0
            forward = self._dist * np.cos(self._angles) + FAN_FORWARD_OFFSET
            lateral = np.abs(self._dist * np.sin(self._angles))
            inside = hit & (forward <= self.range_m) & (lateral <= self.corridor_half_width)
            if inside.any():
                i = int(np.argmin(np.where(inside, forward, np.inf)))
                if forward[i] < nearest:
                    nearest, nearest_geom = float(forward[i]), int(self._geomid[i])
        return FanReading(blocked=nearest_geom >= 0, nearest_m=nearest, geom=nearest_geom)
