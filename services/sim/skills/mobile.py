"""Locomotion skills of the humanoid (paper 5.2, B.2): go forward [N m], turn left/right, go to X, stand still.

They command the planar base the way the paper's locomotion policy is commanded: a body-frame
velocity and a yaw rate (B.2, "conditioned on 3-dimensional commands"), with speed profiles that
brake in time (v = √(2·a·remaining)). ``go forward`` never avoids anything: it walks straight on
until its distance is covered, and an obstacle in the way is a collision (paper 5.2.1: avoiding
it is the planner's job, through "turn left/right"). ``turn left/right`` rotates in place by
:data:`TURN_ANGLE_DEG`, which puts an obstacle that stopped the robot 2-3 m ahead outside the
corridor it sweeps, so a following ``go forward`` walks past it diagonally.
"""

import math
from typing import Protocol

import numpy as np

from services.sim.robots.humanoid import LINEAR_ACCEL, MAX_LINEAR_SPEED, MAX_YAW_RATE, YAW_ACCEL, Humanoid, wrap_angle
from services.sim.skills.base import EmitFn, RestGate, SkillController, StallDetector

TURN_ANGLE_DEG = 45.0
POSITION_TOL_M = 0.02
YAW_TOL = math.radians(1.0)
SETTLED_SPEED = 0.03  # m/s (and rad/s) below which the base counts as stopped
STAND_STILL_S = 1.0
HEADING_GAIN = 4.0
WALK_HEADING_LIMIT = math.radians(50.0)  # beyond this heading error the base turns before it walks
SIDESTEP_M = 0.5  # closer than this a go-to moves straight onto its point instead of turning to walk


class MobileWorkspace(Protocol):
    """What the locomotion skills need from their scene."""

    robot: Humanoid
    control_dt: float

    def forward_distance(self) -> float: ...
    def approach_pose(self, target: str) -> tuple[np.ndarray, float] | str: ...
    def object_speed(self, name: str) -> float: ...
    def collided(self) -> bool: ...


def braking_speed(remaining: float, max_speed: float, accel: float) -> float:
    """The highest speed from which the base can still stop within ``remaining``."""
    return float(min(max_speed, math.sqrt(2.0 * accel * max(remaining, 0.0))))


def yaw_rate_towards(error: float) -> float:
    return math.copysign(braking_speed(abs(error), MAX_YAW_RATE, YAW_ACCEL * 0.8), error) if abs(error) > 1e-4 else 0.0


class MobileSkill(SkillController):
    def __init__(self, text: str, ws: MobileWorkspace, *, emit: EmitFn, timeout_s: float) -> None:
        super().__init__(text, emit=emit, timeout_s=timeout_s)
        self.ws = ws
        self._stall = StallDetector(window_s=1.0, min_progress=0.005)

    @property
    def robot(self) -> Humanoid:
        return self.ws.robot

    def on_stop(self) -> None:
        # The base brakes at its acceleration limit from here on: the scene keeps commanding zero.
        self.robot.stop(self.ws.control_dt)

    def _settled(self) -> bool:
        v = self.robot.world_velocity()
        return float(np.hypot(v[0], v[1])) < SETTLED_SPEED and abs(float(v[2])) < SETTLED_SPEED

    def _check_collision(self, t: float) -> bool:
        if self.ws.collided():
            self.fail(t, "collided with an obstacle")
            return True
        return False


class GoForward(MobileSkill):
    """``Go forward [N m]``: straight on along the heading at the start; N from the scene when left out."""

    verb = "go_forward"

    def __init__(self, text: str, ws: MobileWorkspace, distance_m: float | None, **kw) -> None:
        super().__init__(text, ws, **kw)
        self.distance_m = distance_m

    def on_start(self, t: float) -> None:
        self._origin = self.robot.xy()
        self._yaw = self.robot.yaw()
        self._heading = np.array([math.cos(self._yaw), math.sin(self._yaw)])
        self._goal = self.distance_m if self.distance_m is not None else self.ws.forward_distance()
        self._stall.reset(t)

    def remaining(self) -> float:
        return float(self._goal - (self.robot.xy() - self._origin) @ self._heading)

    def on_tick(self, t: float) -> None:
        if self._check_collision(t):
            return
        remaining = self.remaining()
        yaw_rate = HEADING_GAIN * wrap_angle(self._yaw - self.robot.yaw())
        speed = braking_speed(remaining - POSITION_TOL_M / 2, MAX_LINEAR_SPEED, LINEAR_ACCEL * 0.9)
        self.robot.command_velocity(speed, 0.0, yaw_rate, self.ws.control_dt)
        if remaining < POSITION_TOL_M:
            if self._settled():
                self.succeed(t)
            return
        if self._stall.update(t, remaining):
            self.fail(t, f"stalled with {remaining:.2f} m still to go")


class Turn(MobileSkill):
    """``Turn left`` / ``Turn right``: rotate in place by :data:`TURN_ANGLE_DEG`."""

    verb = "turn"

    def __init__(self, text: str, ws: MobileWorkspace, direction: str, **kw) -> None:
        super().__init__(text, ws, **kw)
        self.sign = 1.0 if direction == "left" else -1.0

    def on_start(self, t: float) -> None:
        self._target = wrap_angle(self.robot.yaw() + self.sign * math.radians(TURN_ANGLE_DEG))
        self._stall.reset(t)

    def on_tick(self, t: float) -> None:
        if self._check_collision(t):
            return
        error = wrap_angle(self._target - self.robot.yaw())
        self.robot.command_velocity(0.0, 0.0, yaw_rate_towards(error), self.ws.control_dt)
        if abs(error) < YAW_TOL:
            if self._settled():
                self.succeed(t)
            return
        if self._stall.update(t, abs(error)):
            self.fail(t, f"stalled {math.degrees(abs(error)):.0f}° short of the turn")


class GoTo(MobileSkill):
    """``Go to X``: face the approach point, walk to it with heading correction, turn to face X.

    The approach pose comes from the scene (in front of the table an object lies on, with the
    right shoulder in line with it; or short of an object on the floor), and is one from which
    ``Pick up X`` reaches X; where there is none the go-to fails at once with the scene's reason.
    An object still falling or rolling (just dropped) is waited for, standing, until it is at
    rest (``RestGate``): the pose is chosen for where it lies, not where it was bouncing.
    """

    verb = "go_to"

    def __init__(self, text: str, ws: MobileWorkspace, target: str, **kw) -> None:
        super().__init__(text, ws, **kw)
        self.target = target
        self._rest = RestGate(lambda: ws.object_speed(target), target)

    def on_start(self, t: float) -> None:
        self._phase = "wait"
        self._rest.start(t)
        self._start_when_at_rest(t)

    def _start_when_at_rest(self, t: float) -> None:
        if not self._rest.passed(t, self, lambda: self.robot.stop(self.ws.control_dt)):
            return
        approach = self.ws.approach_pose(self.target)
        if isinstance(approach, str):
            self.fail(t, approach)
            return
        self._goal_xy, self._goal_yaw = approach
        self._phase = "walk"
        self._stall.reset(t)

    def _set_phase(self, phase: str, t: float) -> None:
        """walk (turn towards the point, walk to it) → step (onto it, turning to the goal yaw) → align."""
        if phase != self._phase:
            self._phase = phase
            self._stall.reset(t)

    def on_tick(self, t: float) -> None:
        if self._check_collision(t):
            return
        if self._phase == "wait":
            self._start_when_at_rest(t)
            return
        dt = self.ws.control_dt
        offset = self._goal_xy - self.robot.xy()
        distance = float(np.linalg.norm(offset))
        goal_yaw_error = wrap_angle(self._goal_yaw - self.robot.yaw())
        if self._phase == "walk" and distance < SIDESTEP_M:
            self._set_phase("step", t)
        if self._phase == "step" and distance < POSITION_TOL_M:
            self._set_phase("align", t)
        progress = distance + 0.3 * abs(goal_yaw_error)  # what the step and align phases reduce
        if self._phase in ("walk", "step"):
            if self._phase == "step":  # close: step onto the point (the base moves sideways too) and turn
                local = self.robot.to_body(self._goal_xy)
                speed = braking_speed(distance, MAX_LINEAR_SPEED, LINEAR_ACCEL * 0.9)
                v = local / max(distance, 1e-9) * min(speed, 4.0 * distance)
                yaw_rate = yaw_rate_towards(goal_yaw_error)
                self.robot.command_velocity(float(v[0]), float(v[1]), yaw_rate, dt)
            else:
                bearing = math.atan2(offset[1], offset[0])
                error = wrap_angle(bearing - self.robot.yaw())
                alignment = max(0.0, math.cos(error)) ** 2 if abs(error) < WALK_HEADING_LIMIT else 0.0
                speed = braking_speed(distance, MAX_LINEAR_SPEED, LINEAR_ACCEL * 0.9) * alignment
                self.robot.command_velocity(speed, 0.0, yaw_rate_towards(error), dt)
                progress = distance + 0.3 * abs(error)  # walking: heading towards the point, then closing in
        else:
            local = self.robot.to_body(self._goal_xy)
            self.robot.command_velocity(
                float(local[0]) * 2.0, float(local[1]) * 2.0, yaw_rate_towards(goal_yaw_error), dt
            )
            if abs(goal_yaw_error) < YAW_TOL * 2 and self._settled():
                self.succeed(t)
                return
        if self._stall.update(t, progress):
            self.fail(t, f"stalled {distance:.2f} m from the {self.target}")


class StandStill(MobileSkill):
    """``Stand still``: brake and hold the pose for :data:`STAND_STILL_S`."""

    verb = "stand_still"

    def on_start(self, t: float) -> None:
        self._t0 = t

    def on_tick(self, t: float) -> None:
        self.robot.stop(self.ws.control_dt)
        if t - self._t0 >= STAND_STILL_S and self._settled():
            self.succeed(t)
