"""``Pick up X`` and ``Put X on Y`` for the humanoid's assistant-suction hand (paper 5.2, B.2).

The paper's arm policy is "a linear interpolation controller" plus an assistant pick primitive
that sucks objects close to the end effector (5.2). Here each skill is a short list of arm
waypoints in joint space (found by IK on a kinematic copy), interpolated linearly with min-jerk
timing, together with the pelvis height (squatting for objects low down, B.2's "height switch").
Before reaching, the base turns in place so the object lies straight ahead of the right shoulder.
Open loop as the paper's primitives are: a pick that the disturbance makes fail (p1) still runs
its motion to the end and reports success, and only the detector can tell the object is not held.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from services.sim.robots.humanoid import (
    CARRY_POSE,
    HAND_LENGTH,
    MAX_SQUAT,
    REST_POSE,
    SHOULDER_HEIGHT,
    SHOULDER_Y,
    AssistantSuction,
    Humanoid,
    wrap_angle,
)
from services.sim.skills.base import EmitFn, RestGate, SkillController, StallDetector
from services.sim.skills.mobile import YAW_TOL, yaw_rate_towards

REACH_M = 0.78  # horizontal reach from the right shoulder, hand length included
SUCTION_RADIUS_M = 0.06  # the primitive grips an object whose contact point is this close to the cup
IK_TOL_M = 0.04
APPROACH_CLEARANCE_M = 0.1
PLACE_GAP_M = 0.025
JOINT_TOL = 0.06  # rad: arrival of a waypoint
LOW_OBJECT_Z = 0.55  # below this the robot squats to reach


class ManipulationWorkspace(Protocol):
    robot: Humanoid
    suction: AssistantSuction
    control_dt: float

    def object_pos(self, name: str) -> np.ndarray: ...
    def object_speed(self, name: str) -> float: ...
    def grip_offset(self, name: str) -> float: ...
    def place_point(self, obj: str, receptacle: str) -> np.ndarray: ...
    def draw_pick_failure(self, t: float, obj: str) -> bool: ...


@dataclass
class Waypoint:
    name: str
    goal: Callable[[], tuple[np.ndarray, float]]  # (four right-arm joint targets, squat), resolved on entry
    duration_s: float
    on_arrive: Callable[[float], None] | None = None
    dwell_s: float = 0.0


def min_jerk(s: float) -> float:
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def facing_yaw(robot: Humanoid, point: np.ndarray, base_xy: np.ndarray | None = None) -> float:
    """The base yaw that puts ``point`` straight ahead of the right shoulder, the base at ``base_xy``
    (or where it is)."""
    offset = np.asarray(point[:2], dtype=float) - (robot.xy() if base_xy is None else np.asarray(base_xy, dtype=float))
    distance = float(np.linalg.norm(offset))
    bearing = math.atan2(offset[1], offset[0])
    if distance <= SHOULDER_Y:
        return bearing
    return wrap_angle(bearing + math.asin(SHOULDER_Y / distance))


def shoulder_distance(robot: Humanoid, point: np.ndarray, base_xy: np.ndarray | None = None) -> float:
    """Horizontal distance from the right shoulder to ``point`` once the base faces it."""
    offset = np.asarray(point[:2], dtype=float) - (robot.xy() if base_xy is None else np.asarray(base_xy, dtype=float))
    return math.sqrt(max(float(offset @ offset) - SHOULDER_Y**2, 0.0))


def squat_for(z: float) -> float:
    """Pelvis drop that brings the shoulder within comfortable reach of height ``z``."""
    if z >= LOW_OBJECT_Z:
        return 0.0
    return float(np.clip(SHOULDER_HEIGHT - 0.55 - z, 0.0, MAX_SQUAT))


def pick_arm_goals(
    robot: Humanoid,
    ws: ManipulationWorkspace,
    obj: str,
    base_xy: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(over, contact, squat) of a pick of ``obj``: arm joints above it and on it, and the pelvis drop.

    From the base at ``base_xy`` (default where it stands), turned in place to face ``obj`` the way
    the pick turns; None when the arm cannot get there, even squatting (B.2's height switch).
    """
    pos = ws.object_pos(obj)
    top = pos + np.array([0.0, 0.0, ws.grip_offset(obj)])
    squat = squat_for(float(top[2]))
    base = None if base_xy is None else (np.asarray(base_xy, dtype=float), facing_yaw(robot, pos, base_xy))
    goals = []
    for lift in (APPROACH_CLEARANCE_M, 0.005):
        ik = robot.solve_arm_ik(top + np.array([0.0, 0.0, lift]), squat=squat, base=base, tol=IK_TOL_M)
        if not ik.reachable:
            return None
        goals.append(Humanoid.full_arm(ik.q))
    return goals[0], goals[1], squat


def can_pick_from(robot: Humanoid, ws: ManipulationWorkspace, obj: str, base_xy: np.ndarray) -> bool:
    """Whether ``Pick up obj`` would reach it from a base standing at ``base_xy``: what a go-to must end in."""
    point = ws.object_pos(obj)
    return shoulder_distance(robot, point, base_xy) <= REACH_M and pick_arm_goals(robot, ws, obj, base_xy) is not None


class ManipulationSkill(SkillController):
    def __init__(self, text: str, ws: ManipulationWorkspace, obj: str, *, emit: EmitFn, timeout_s: float) -> None:
        super().__init__(text, emit=emit, timeout_s=timeout_s)
        self.ws = ws
        self.obj = obj
        self._stall = StallDetector(window_s=0.6, min_progress=0.003)
        self._rest = RestGate(lambda: ws.object_speed(obj), obj)

    @property
    def robot(self) -> Humanoid:
        return self.ws.robot

    # -- what subclasses give
    def target_point(self) -> np.ndarray:
        raise NotImplementedError

    def plan(self, t: float) -> list[Waypoint] | str:
        """Waypoints, or why the motion cannot be planned."""
        raise NotImplementedError

    def waits_for_rest(self) -> bool:
        """Whether the skill starts only once its object is at rest (a pick: see ``RestGate``)."""
        return False

    # -- lifecycle
    def on_start(self, t: float) -> None:
        self._phase = "wait"
        self._rest.start(t)
        self._start_when_at_rest(t)

    def _start_when_at_rest(self, t: float) -> None:
        if self.waits_for_rest() and not self._rest.passed(t, self, lambda: self.robot.stop(self.ws.control_dt)):
            return
        point = self.target_point()
        if shoulder_distance(self.robot, point) > REACH_M:
            self.fail(t, f"the {self.describe_target()} is out of reach; go to it first")
            return
        self._yaw_goal = facing_yaw(self.robot, point)
        self._phase = "face"
        self._stall.reset(t)

    def describe_target(self) -> str:
        return self.obj

    def on_stop(self) -> None:
        self.robot.command_arm(self.robot.arm_q())
        self.robot.command_squat(self.robot.squat())

    def on_tick(self, t: float) -> None:
        if self._phase == "wait":
            self._start_when_at_rest(t)
            return
        if self._phase == "face":
            error = wrap_angle(self._yaw_goal - self.robot.yaw())
            self.robot.command_velocity(0.0, 0.0, yaw_rate_towards(error), self.ws.control_dt)
            if abs(error) < YAW_TOL and abs(float(self.robot.world_velocity()[2])) < 0.05:
                self.robot.stop(self.ws.control_dt)
                planned = self.plan(t)
                if isinstance(planned, str):
                    self.fail(t, planned)
                    return
                self._waypoints = planned
                self._phase = "arm"
                self._begin(0, t)
            elif self._stall.update(t, abs(error)):
                self.fail(t, "stalled turning towards the target")
            return
        self.robot.stop(self.ws.control_dt)
        wp = self._waypoints[self._index]
        if self._arrived_at is not None:
            if t - self._arrived_at >= wp.dwell_s:
                self._begin(self._index + 1, t)
            return
        s = min(1.0, (t - self._t0) / wp.duration_s)
        w = min_jerk(s)
        self.robot.command_arm(self._q0 + (self._q1 - self._q0) * w)
        self.robot.command_squat(self._s0 + (self._s1 - self._s0) * w)
        if s < 1.0:
            return
        error = float(np.max(np.abs(self.robot.arm_q() - self._q1))) + abs(self.robot.squat() - self._s1)
        if error < JOINT_TOL:
            self._arrived_at = t
            if wp.on_arrive is not None:
                wp.on_arrive(t)
        elif self._stall.update(t, error):
            self.fail(t, f"stalled during {wp.name}")

    def _begin(self, index: int, t: float) -> None:
        if index >= len(self._waypoints):
            self.succeed(t)
            return
        self._index = index
        wp = self._waypoints[index]
        self._q0 = self.robot.commanded_arm()
        self._s0 = self.robot.commanded_squat()
        self._q1, self._s1 = wp.goal()
        self._t0 = t
        self._arrived_at: float | None = None
        self._stall.reset(t)

    # -- helpers
    def _solve(self, target: np.ndarray, squat: float, local: np.ndarray | None = None) -> np.ndarray | None:
        ik = self.robot.solve_arm_ik(target, local, squat=squat, tol=IK_TOL_M)
        return Humanoid.full_arm(ik.q) if ik.reachable else None


class PickUp(ManipulationSkill):
    """``Pick up X``: face it, reach over it, down onto it, suction, back to the carry pose."""

    verb = "pick"

    def waits_for_rest(self) -> bool:
        return True

    def precondition_failure(self) -> str | None:
        held = self.ws.suction.held
        if held is not None:
            return f"the robot is already holding the {held}"
        return None

    def target_point(self) -> np.ndarray:
        return self.ws.object_pos(self.obj)

    def plan(self, t: float) -> list[Waypoint] | str:
        goals = pick_arm_goals(self.robot, self.ws, self.obj)
        if goals is None:
            return f"the {self.obj} is out of the arm's reach from here"
        over, contact, squat = goals
        carry = (CARRY_POSE, 0.0)
        return [
            Waypoint("reach", lambda: (over, squat), 0.6),
            Waypoint("descend", lambda: (contact, squat), 0.35, on_arrive=self._grip, dwell_s=0.1),
            Waypoint("lift", lambda: (over, squat), 0.25),
            Waypoint("carry", lambda: carry, 0.5),
        ]

    def _grip(self, t: float) -> None:
        if self.ws.suction.held is not None:
            return  # open loop: the cup is already taken, so nothing more is sucked (C.1)
        contact = self.ws.object_pos(self.obj) + np.array([0.0, 0.0, self.ws.grip_offset(self.obj)])
        if float(np.linalg.norm(self.robot.hand_pos() - contact)) > SUCTION_RADIUS_M:
            return
        if self.ws.draw_pick_failure(t, self.obj):
            self.emit("pick_failure", t, obj=self.obj)
            return
        self.ws.suction.grasp(self.obj, self.ws.grip_offset(self.obj))
        self.emit("grasped", t, obj=self.obj)


class PutOn(ManipulationSkill):
    """``Put X on Y``: face Y, bring X over its spot, lower it, release, arm back to rest."""

    verb = "place"

    def __init__(self, text: str, ws: ManipulationWorkspace, obj: str, receptacle: str, **kw) -> None:
        super().__init__(text, ws, obj, **kw)
        self.receptacle = receptacle

    def describe_target(self) -> str:
        return self.receptacle

    def precondition_failure(self) -> str | None:
        held = self.ws.suction.held
        if held != self.obj:
            return f"the robot is not holding the {self.obj}" + (f" (it holds the {held})" if held else "")
        return None

    def target_point(self) -> np.ndarray:
        return self.ws.place_point(self.obj, self.receptacle)

    def plan(self, t: float) -> list[Waypoint] | str:
        point = self.ws.place_point(self.obj, self.receptacle)
        local = np.array([0.0, 0.0, -(HAND_LENGTH + self.ws.grip_offset(self.obj))])
        squat = squat_for(float(point[2]))
        above = self._solve(point + np.array([0.0, 0.0, APPROACH_CLEARANCE_M]), squat, local)
        down = self._solve(point + np.array([0.0, 0.0, PLACE_GAP_M]), squat, local)
        if above is None or down is None:
            return f"the {self.receptacle} is out of the arm's reach from here"
        rest = (REST_POSE, 0.0)
        return [
            Waypoint("reach", lambda: (above, squat), 0.6),
            Waypoint("lower", lambda: (down, squat), 0.35, on_arrive=self._release, dwell_s=0.1),
            Waypoint("retreat", lambda: (above, squat), 0.25),
            Waypoint("rest", lambda: rest, 0.4),
        ]

    def _release(self, t: float) -> None:
        released = self.ws.suction.release()
        if released is not None:
            self.emit("released", t, obj=released, detail={"receptacle": self.receptacle})
