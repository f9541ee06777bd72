"""``pick <obj>`` and ``place <obj> on <receptacle>`` for a suction arm (paper 5.1, C.1).

Each skill is a list of straight-line tool-tip segments (min-jerk timing, the tool pointing
down), tracked by IK every control tick: lift to a transit height, move over the target,
descend, grip or release, lift. Open-loop as the paper's primitives are: the controller knows its
own tracking (stall), reach and clock (timeout), not whether the block is really held. A pick
targets its block's resting position: it starts once the block is at rest (``RestGate``, as the
room's pick does), so a block still falling from a drop is not grasped at mid-air.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from services.sim.robots.ur5e import SuctionGripper, Ur5eArm, tool_down_matrix, yaw_of
from services.sim.skills.base import EmitFn, RestGate, SkillController, StallDetector

ARRIVE_TOL_M = 0.006  # where the tool meets or leaves a block
TRANSIT_TOL_M = 0.015  # free-space waypoints
RELEASE_GAP_M = 0.004
CUBE_SYMMETRY = np.pi / 2


class ArmWorkspace(Protocol):
    """What the arm skills need from their scene."""

    arm: Ur5eArm
    suction: SuctionGripper
    control_dt: float

    def object_pos(self, name: str) -> np.ndarray: ...
    def object_yaw(self, name: str) -> float: ...
    def object_half_height(self, name: str) -> float: ...
    def object_speed(self, name: str) -> float: ...
    def stacked_on(self, name: str) -> str | None: ...
    def graspable_under(self, tip: np.ndarray) -> str | None: ...
    def place_target(self, obj: str, receptacle: str) -> tuple[np.ndarray, float, float | None]: ...
    def receptacle_blocker(self, obj: str, receptacle: str) -> str | None: ...
    def transit_height(self) -> float: ...
    def draw_pick_failure(self, t: float, obj: str) -> bool: ...
    def draw_place_offset(self, t: float, obj: str) -> np.ndarray: ...


@dataclass
class Segment:
    """A straight tip motion to ``goal()`` (resolved when the segment begins), then an optional hook and dwell."""

    name: str
    goal: Callable[[], tuple[np.ndarray, float]]
    duration_s: float
    on_arrive: Callable[[float], None] | None = None
    dwell_s: float = 0.0
    tolerance_m: float = TRANSIT_TOL_M


def min_jerk(s: float) -> float:
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def nearest_equivalent_yaw(yaw: float, reference: float, period: float = CUBE_SYMMETRY) -> float:
    """The yaw ≡ ``yaw`` (mod ``period``) closest to ``reference``."""
    return reference + (yaw - reference + period / 2) % period - period / 2


class ArmSkill(SkillController):
    """Runs a list of :class:`Segment` s; subclasses build the list in :meth:`plan`."""

    def __init__(self, text: str, ws: ArmWorkspace, *, emit: EmitFn, timeout_s: float, speed: float = 1.0) -> None:
        super().__init__(text, emit=emit, timeout_s=timeout_s)
        self.ws = ws
        self.speed = speed
        self._segments: list[Segment] = []
        self._index = -1
        self._stall = StallDetector()

    def plan(self, t: float) -> list[Segment]:
        raise NotImplementedError

    def on_start(self, t: float) -> None:
        self._q_cmd = self.ws.arm.q()
        self._tip_cmd = self.ws.arm.tip_pos()
        self._yaw_cmd = yaw_of(self.ws.arm.tip_mat())
        self._segments = self.plan(t)
        self._begin(0, t)

    def on_stop(self) -> None:
        self.ws.arm.hold()

    # -- segments
    def _lift_segment(self, height: float) -> Segment:
        def goal() -> tuple[np.ndarray, float]:
            return np.array([self._tip_cmd[0], self._tip_cmd[1], height]), self._yaw_cmd

        return Segment("lift", goal, 0.25 / self.speed)

    def _travel_time(self, distance: float) -> float:
        return float(np.clip(0.25 + distance / 0.7, 0.3, 0.8)) / self.speed

    def _begin(self, index: int, t: float) -> None:
        if index >= len(self._segments):
            self.succeed(t)
            return
        self._index = index
        seg = self._segments[index]
        self._p0, self._y0 = self._tip_cmd.copy(), self._yaw_cmd
        self._p1, self._y1 = seg.goal()
        reach = self.ws.arm.solve_ik(self._p1, tool_down_matrix(self._y1), self._q_cmd)
        if not reach.converged:
            self.fail(t, f"{seg.name}: target {np.round(self._p1, 3).tolist()} is out of reach")
            return
        self._t0 = t
        self._arrived_at: float | None = None
        self._stall.reset(t)

    def on_tick(self, t: float) -> None:
        seg = self._segments[self._index]
        if self._arrived_at is not None:
            if t - self._arrived_at >= seg.dwell_s:
                self._begin(self._index + 1, t)
            return
        s = min(1.0, (t - self._t0) / seg.duration_s)
        w = min_jerk(s)
        self._tip_cmd = self._p0 + (self._p1 - self._p0) * w
        self._yaw_cmd = self._y0 + (self._y1 - self._y0) * w
        ik = self.ws.arm.solve_ik(self._tip_cmd, tool_down_matrix(self._yaw_cmd), self._q_cmd, max_iter=20)
        qdot = (ik.q - self._q_cmd) / self.ws.control_dt if s < 1.0 else None
        self._q_cmd = ik.q
        self.ws.arm.command(ik.q, qdot)
        if s < 1.0:
            return
        distance = float(np.linalg.norm(self.ws.arm.tip_pos() - self._p1))
        if distance < seg.tolerance_m:
            self._arrived_at = t
            if seg.on_arrive is not None:
                seg.on_arrive(t)
        elif self._stall.update(t, distance):
            self.fail(t, f"stalled during {seg.name}: the tool is {distance * 100:.1f} cm from its target")


class PickSkill(ArmSkill):
    """``Pick the red block``: over it, down onto its top face, suction on, up."""

    verb = "pick"

    def __init__(self, text: str, ws: ArmWorkspace, obj: str, **kw) -> None:
        super().__init__(text, ws, **kw)
        self.obj = obj
        self._rest = RestGate(lambda: ws.object_speed(obj), obj)
        self._waiting = False

    def precondition_failure(self) -> str | None:
        if self.ws.suction.held is not None:
            return f"the robot is already holding the {self.ws.suction.held}"
        above = self.ws.stacked_on(self.obj)
        if above is not None:
            return f"the {above} is on the {self.obj}"
        return None

    def on_start(self, t: float) -> None:
        self._rest.start(t)
        self._waiting = True
        self._q_wait = self.ws.arm.q()
        self._start_when_at_rest(t)

    def _start_when_at_rest(self, t: float) -> None:
        if self._rest.passed(t, self, lambda: self.ws.arm.command(self._q_wait)):
            self._waiting = False
            super().on_start(t)

    def on_tick(self, t: float) -> None:
        if self._waiting:
            self._start_when_at_rest(t)
            return
        super().on_tick(t)

    def plan(self, t: float) -> list[Segment]:
        transit = self.ws.transit_height()
        target: dict[str, np.ndarray | float] = {}

        def over() -> tuple[np.ndarray, float]:
            pos = self.ws.object_pos(self.obj)
            top = pos[2] + self.ws.object_half_height(self.obj)
            target["xy"], target["top"] = pos[:2].copy(), top
            target["yaw"] = nearest_equivalent_yaw(self.ws.object_yaw(self.obj), self._yaw_cmd)
            return np.array([pos[0], pos[1], max(transit, top + 0.06)]), float(target["yaw"])

        def down() -> tuple[np.ndarray, float]:
            xy = target["xy"]
            return np.array([xy[0], xy[1], float(target["top"]) + 0.001]), float(target["yaw"])

        def up() -> tuple[np.ndarray, float]:
            return np.array([self._tip_cmd[0], self._tip_cmd[1], transit]), self._yaw_cmd

        distance = float(np.linalg.norm(self.ws.object_pos(self.obj)[:2] - self._tip_cmd[:2]))
        segments = [self._lift_segment(transit)] if self._tip_cmd[2] < transit - 0.01 else []
        return segments + [
            Segment("approach", over, self._travel_time(distance)),
            Segment("descend", down, 0.3 / self.speed, on_arrive=self._grip, dwell_s=0.06, tolerance_m=ARRIVE_TOL_M),
            Segment("lift", up, 0.3 / self.speed),
        ]

    def _grip(self, t: float) -> None:
        if self.ws.suction.held is not None:
            return  # open loop: the cup is already taken, so nothing more is sucked (C.1)
        under = self.ws.graspable_under(self.ws.arm.tip_pos())
        if under is None:
            return
        if self.ws.draw_pick_failure(t, under):
            self.emit("pick_failure", t, obj=under)
            return
        self.ws.suction.grasp(under)
        self.emit("grasped", t, obj=under)


class PlaceSkill(ArmSkill):
    """``Place the red block on the blue block`` / ``in the fixture`` / ``on the table``."""

    verb = "place"

    def __init__(self, text: str, ws: ArmWorkspace, obj: str, receptacle: str, **kw) -> None:
        super().__init__(text, ws, **kw)
        self.obj = obj
        self.receptacle = receptacle

    def precondition_failure(self) -> str | None:
        if self.ws.suction.held != self.obj:
            held = self.ws.suction.held
            return f"the robot is not holding the {self.obj}" + (f" (it holds the {held})" if held else "")
        blocker = self.ws.receptacle_blocker(self.obj, self.receptacle)
        if blocker is not None:
            return f"the {self.receptacle} is occupied by the {blocker}"
        return None

    def on_start(self, t: float) -> None:
        self._offset = self.ws.draw_place_offset(t, self.obj)
        super().on_start(t)

    def plan(self, t: float) -> list[Segment]:
        transit = self.ws.transit_height()
        target: dict[str, np.ndarray | float] = {}

        def over() -> tuple[np.ndarray, float]:
            xy, top, receptacle_yaw = self.ws.place_target(self.obj, self.receptacle)
            xy = xy + self._offset
            yaw = self._yaw_cmd
            if receptacle_yaw is not None and self.ws.suction.held == self.obj:
                held_yaw = self.ws.object_yaw(self.obj)
                yaw = self._yaw_cmd + nearest_equivalent_yaw(receptacle_yaw - held_yaw, 0.0)
            target["xy"], target["top"], target["yaw"] = xy, top, yaw
            return np.array([xy[0], xy[1], max(transit, top + 0.1)]), yaw

        def down() -> tuple[np.ndarray, float]:
            hang = 2 * self.ws.object_half_height(self.obj) + 0.001
            if self.ws.suction.held == self.obj:
                pos = self.ws.object_pos(self.obj)
                hang = self.ws.arm.tip_pos()[2] - (pos[2] - self.ws.object_half_height(self.obj))
            xy = target["xy"]
            return np.array([xy[0], xy[1], float(target["top"]) + RELEASE_GAP_M + hang]), float(target["yaw"])

        def up() -> tuple[np.ndarray, float]:
            return np.array([self._tip_cmd[0], self._tip_cmd[1], transit]), self._yaw_cmd

        xy, _, _ = self.ws.place_target(self.obj, self.receptacle)
        distance = float(np.linalg.norm(xy - self._tip_cmd[:2]))
        segments = [self._lift_segment(transit)] if self._tip_cmd[2] < transit - 0.01 else []
        return segments + [
            Segment("approach", over, self._travel_time(distance)),
            Segment("descend", down, 0.3 / self.speed, on_arrive=self._release, dwell_s=0.1, tolerance_m=ARRIVE_TOL_M),
            Segment("retreat", up, 0.25 / self.speed),
        ]

    def _release(self, t: float) -> None:
        released = self.ws.suction.release()
        if released is not None:
            self.emit("released", t, obj=released, detail={"receptacle": self.receptacle})
