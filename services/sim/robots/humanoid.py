"""A humanoid body on a planar base with the paper's "assistant suction" hand (paper 5.2, B.1-B.2).

The paper's robot walks on 12 leg motors driven by a DeepMimic policy trained in Isaac Gym and
commanded by (v_x, v_y, yaw rate) (B.2, "Locomotion Policy"). That policy is out of reach here, so
the whole body rides a planar base: slide x, slide y, then hinge yaw (that order, so the slides
move in the world frame), each driven by a velocity actuator. The legs (hip pitch, knee, ankle
pitch) follow the base kinematically: a swing whose rate follows the walking speed, and the
squat of the paper's stand/squat height switch, which lowers the pelvis on a slide joint. The command
interface is the paper's one: a body-frame velocity and a yaw rate, rotated to the world every
control tick and limited in acceleration so that the robot needs a real stopping distance.

Each arm has the paper's four joints (shoulder pitch, shoulder roll, arm yaw, elbow; B.1) under
position actuators with gravity compensation. The right hand carries the assistant pick primitive
of 5.2: a suction that pulls an object lying close to the hand onto the hand (a weld whose relative
pose is set to the hand's contact pose, :class:`AssistantSuction`). Arm motions are linear
interpolations between joint targets found by damped-least-squares IK (B.2, "Arm Manipulation
Policy": "a linear interpolation controller").

Robot geoms sit in geom group :data:`ROBOT_GEOM_GROUP` (so the obstacle ray fan ignores them) and
use collision bits that touch nothing but obstacles (``contype=2, conaffinity=0``): the robot
never rests on or pushes the floor, furniture or objects, but a collision with an obstacle is a
real contact.
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from services.sim.robots.suction import WeldSuction

BASE_BODY = "humanoid"
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
HAND_BODY = "right_hand"
HAND_SITE = "suction"
FIRST_PERSON_CAMERA = "first_person"
THIRD_PERSON_CAMERA = "third_person"
ROBOT_GEOM_GROUP = 2
ROBOT_CONTYPE = 2

ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "arm", "elbow")  # per side, paper B.1
LEG_JOINTS = ("leg_pitch", "knee", "ankle_pitch")  # driven kinematically from the squat height
RIGHT_IK_JOINTS = ("right_shoulder_pitch", "right_shoulder_roll", "right_elbow")

# Geometry (metres): a 1.65 m tall body; the base frame is on the floor under the pelvis.
PELVIS_HEIGHT = 0.93
SHOULDER_HEIGHT = 1.34
HEAD_HEIGHT = 1.55
SHOULDER_Y = 0.23
HIP_Y = 0.1
THIGH = 0.42
SHIN = 0.42
UPPER_ARM = 0.33
FOREARM = 0.31
HAND_LENGTH = 0.12
MAX_SQUAT = 0.55  # how far the pelvis can lower (the paper's stand/squat "height switch", B.2)
STRIDE_M = 1.1  # distance walked per gait cycle (two steps)
GAIT_HIP_AMPLITUDE = 0.35  # rad of leg swing at full speed
GAIT_KNEE_AMPLITUDE = 0.5
HEAD_CAMERA_POS = (0.11, 0.0, 1.56)
HEAD_CAMERA_PITCH_DEG = 32.0  # looks down enough to see its hands, a table top and the floor ahead
BODY_RADIUS = 0.25  # half-width of the swept corridor, used by the obstacle fan and go-to

# Joint-space arm poses (shoulder_pitch, shoulder_roll, arm, elbow), right side; the left mirrors roll.
REST_POSE = np.array([0.0, 0.0, 0.0, -0.15])
CARRY_POSE = np.array([-1.05, 0.22, 0.0, -0.95])

MAX_LINEAR_SPEED = 1.0  # m/s, of the humanoid's order (paper Table 2 timings)
MAX_YAW_RATE = np.deg2rad(120.0)
LINEAR_ACCEL = 2.0  # m/s^2
YAW_ACCEL = np.deg2rad(400.0)

ROBOT_RGBA = "0.82 0.84 0.88 1"
JOINT_RGBA = "0.22 0.24 0.30 1"
VISOR_RGBA = "0.10 0.55 0.85 1"


def _geom(attrs: str) -> str:
    return f'<geom {attrs} group="{ROBOT_GEOM_GROUP}" contype="{ROBOT_CONTYPE}" conaffinity="0"/>'


def _arm(side: str, sign: int) -> str:
    y = sign * SHOULDER_Y
    hand = HAND_BODY if side == "right" else "left_hand"
    site = (
        f'<site name="{HAND_SITE}" pos="0 0 -{HAND_LENGTH}" size="0.015" rgba="0.1 0.9 0.3 0.6"/>'
        if side == "right"
        else ""
    )
    return f"""
      <body name="{side}_upper_arm" pos="0 {y} {SHOULDER_HEIGHT - PELVIS_HEIGHT:.3f}" gravcomp="1">
        <inertial mass="2.0" pos="0 0 -{UPPER_ARM / 2}" diaginertia="0.02 0.02 0.002"/>
        <joint name="{side}_shoulder_pitch" axis="0 1 0" range="-2.6 1.0" damping="3" armature="0.05"/>
        <joint name="{side}_shoulder_roll" axis="1 0 0" range="-1.2 1.2" damping="3" armature="0.05"/>
        <joint name="{side}_arm" axis="0 0 1" range="-1.5 1.5" damping="3" armature="0.05"/>
        {_geom(f'type="sphere" size="0.055" rgba="{JOINT_RGBA}"')}
        {_geom(f'type="capsule" fromto="0 0 0 0 0 -{UPPER_ARM}" size="0.045" rgba="{ROBOT_RGBA}"')}
        <body name="{side}_forearm" pos="0 0 -{UPPER_ARM}" gravcomp="1">
          <inertial mass="1.2" pos="0 0 -{FOREARM / 2}" diaginertia="0.01 0.01 0.001"/>
          <joint name="{side}_elbow" axis="0 1 0" range="-2.4 0.0" damping="2" armature="0.05"/>
          {_geom(f'type="sphere" size="0.045" rgba="{JOINT_RGBA}"')}
          {_geom(f'type="capsule" fromto="0 0 0 0 0 -{FOREARM}" size="0.038" rgba="{ROBOT_RGBA}"')}
          <body name="{hand}" pos="0 0 -{FOREARM}" gravcomp="1">
            <inertial mass="0.4" pos="0 0 -0.05" diaginertia="0.001 0.001 0.001"/>
            {_geom(f'type="box" size="0.035 0.045 0.05" pos="0 0 -0.05" rgba="{JOINT_RGBA}"')}
            {site}
          </body>
        </body>
      </body>"""


def _leg(side: str, sign: int) -> str:
    """A thigh-shin-foot chain whose angles follow the pelvis height, so the feet stay on the floor."""
    return f"""
        <body name="{side}_thigh" pos="0 {sign * HIP_Y} -0.04" gravcomp="1">
          <inertial mass="1" pos="0 0 -{THIGH / 2}" diaginertia="0.01 0.01 0.001"/>
          <joint name="{side}_leg_pitch" axis="0 1 0" range="-1.6 0.6" damping="2" armature="0.05"/>
          {_geom(f'type="capsule" fromto="0 0 0 0 0 -{THIGH}" size="0.065" rgba="{ROBOT_RGBA}"')}
          <body name="{side}_shin" pos="0 0 -{THIGH}" gravcomp="1">
            <inertial mass="1" pos="0 0 -{SHIN / 2}" diaginertia="0.01 0.01 0.001"/>
            <joint name="{side}_knee" axis="0 1 0" range="-0.2 3.0" damping="2" armature="0.05"/>
            {_geom(f'type="sphere" size="0.06" rgba="{JOINT_RGBA}"')}
            {_geom(f'type="capsule" fromto="0 0 0 0 0 -{SHIN}" size="0.055" rgba="{ROBOT_RGBA}"')}
            <body name="{side}_foot" pos="0 0 -{SHIN}" gravcomp="1">
              <inertial mass="0.5" pos="0 0 0" diaginertia="0.001 0.001 0.001"/>
              <joint name="{side}_ankle_pitch" axis="0 1 0" range="-1.6 0.6" damping="2" armature="0.05"/>
              {_geom(f'type="box" size="0.12 0.055 0.03" pos="0.04 0 -0.02" rgba="{JOINT_RGBA}"')}
            </body>
          </body>
        </body>"""


def squat_leg_angles(drop: float) -> tuple[float, float, float]:
    """(leg pitch, knee, ankle pitch) that keep the feet under the hips with the pelvis lowered by ``drop``.

    Thigh and shin of equal length L lean by ±θ: the hips lower by 2L(1 - cos θ) and the foot
    stays straight below the hip.
    """
    cos_theta = np.clip(1.0 - drop / (THIGH + SHIN), -1.0, 1.0)
    theta = float(np.arccos(cos_theta))
    return -theta, 2.0 * theta, -theta


def _look_xyaxes(direction: np.ndarray) -> str:
    """MJCF ``xyaxes`` of a camera looking along ``direction`` with the world z up in its image."""
    forward = direction / np.linalg.norm(direction)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return " ".join(f"{v:.4f}" for v in (*right, *up))


def humanoid_mjcf() -> tuple[str, str]:
    """(worldbody fragment, actuator fragment) of the humanoid at the world origin facing +x.

    The base body itself is never rotated, so the slide joints move along the world axes; the
    start pose is set through the joints (:meth:`Humanoid.set_pose`).
    """
    pitch = np.deg2rad(HEAD_CAMERA_PITCH_DEG)
    fp_axes = f"0 -1 0 {np.sin(pitch):.4f} 0 {np.cos(pitch):.4f}"
    tp_offset = np.array([-2.6, -1.9, 2.7])
    tp_axes = _look_xyaxes(np.array([0.0, 0.0, 1.0]) - tp_offset)
    body = f"""
    <body name="{BASE_BODY}" pos="0 0 0">
      <joint name="base_x" type="slide" axis="1 0 0" damping="0" armature="1"/>
      <joint name="base_y" type="slide" axis="0 1 0" damping="0" armature="1"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1" damping="0" armature="0.5"/>
      <inertial mass="30" pos="0 0 0.5" diaginertia="3 3 0.8"/>
      <camera name="{THIRD_PERSON_CAMERA}" mode="trackcom" pos="{tp_offset[0]} {tp_offset[1]} {tp_offset[2]}" xyaxes="{tp_axes}" fovy="60"/>
      <body name="pelvis" pos="0 0 {PELVIS_HEIGHT}" gravcomp="1">
        <joint name="base_height" type="slide" axis="0 0 1" range="-{MAX_SQUAT} 0" damping="50" armature="1"/>
        <inertial mass="25" pos="0 0 0.25" diaginertia="2 2 0.6"/>
        {_geom(f'type="box" size="0.11 0.17 0.07" pos="0 0 0" rgba="{JOINT_RGBA}"')}
        {_geom(f'type="box" size="0.12 0.18 0.2" pos="0 0 0.26" rgba="{ROBOT_RGBA}"')}
        {_geom(f'type="capsule" fromto="0 0 0.46 0 0 0.52" size="0.04" rgba="{JOINT_RGBA}"')}
        {_geom(f'type="sphere" size="0.1" pos="0 0 {HEAD_HEIGHT - PELVIS_HEIGHT}" rgba="{ROBOT_RGBA}"')}
        {_geom(f'type="box" size="0.02 0.07 0.03" pos="0.085 0 {HEAD_HEIGHT - PELVIS_HEIGHT + 0.02}" rgba="{VISOR_RGBA}"')}
        <camera name="{FIRST_PERSON_CAMERA}" pos="{HEAD_CAMERA_POS[0]} 0 {HEAD_CAMERA_POS[2] - PELVIS_HEIGHT}" xyaxes="{fp_axes}" fovy="80"/>
        {_leg("right", -1)}
        {_leg("left", 1)}
        {_arm("right", -1)}
        {_arm("left", 1)}
      </body>
    </body>"""
    actuators = [
        '<velocity name="act_base_x" joint="base_x" kv="3000" forcerange="-2500 2500"/>',
        '<velocity name="act_base_y" joint="base_y" kv="3000" forcerange="-2500 2500"/>',
        '<velocity name="act_base_yaw" joint="base_yaw" kv="400" forcerange="-600 600"/>',
        '<position name="act_base_height" joint="base_height" kp="4000" kv="400" forcerange="-3000 3000"/>',
    ]
    for side in ("right", "left"):
        for joint in LEG_JOINTS:
            actuators.append(
                f'<position name="act_{side}_{joint}" joint="{side}_{joint}" kp="300" kv="20" forcerange="-200 200"/>'
            )
    for side in ("right", "left"):
        for joint in ARM_JOINTS:
            actuators.append(
                f'<position name="act_{side}_{joint}" joint="{side}_{joint}" kp="400" kv="40" forcerange="-120 120"/>'
            )
    return body, "\n    ".join(actuators)


def wrap_angle(angle: float) -> float:
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


@dataclass
class ArmIKResult:
    q: np.ndarray  # right shoulder pitch, shoulder roll, elbow
    error: float
    reachable: bool


class Humanoid:
    """Named access to the humanoid in a built model: base pose and velocity, arm targets, IK."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        self.data = data
        self.base_body = model.body(BASE_BODY).id
        self.hand_body = model.body(HAND_BODY).id
        self.hand_site = model.site(HAND_SITE).id
        self._base_qpos = np.array([model.jnt_qposadr[model.joint(j).id] for j in BASE_JOINTS])
        self._base_dof = np.array([model.jnt_dofadr[model.joint(j).id] for j in BASE_JOINTS])
        self._base_act = np.array([model.actuator(f"act_{j}").id for j in BASE_JOINTS])
        self._arm_act = {
            side: np.array([model.actuator(f"act_{side}_{j}").id for j in ARM_JOINTS]) for side in ("right", "left")
        }
        self._arm_qpos = {
            side: np.array([model.jnt_qposadr[model.joint(f"{side}_{j}").id] for j in ARM_JOINTS])
            for side in ("right", "left")
        }
        self._height_qpos = model.jnt_qposadr[model.joint("base_height").id]
        self._height_act = model.actuator("act_base_height").id
        self._leg_act = np.array(
            [model.actuator(f"act_{side}_{j}").id for side in ("right", "left") for j in LEG_JOINTS]
        )
        self._leg_qpos = np.array(
            [model.jnt_qposadr[model.joint(f"{side}_{j}").id] for side in ("right", "left") for j in LEG_JOINTS]
        )
        self._ik_qpos = np.array([model.jnt_qposadr[model.joint(j).id] for j in RIGHT_IK_JOINTS])
        self._ik_dof = np.array([model.jnt_dofadr[model.joint(j).id] for j in RIGHT_IK_JOINTS])
        self._ik_range = np.array([model.jnt_range[model.joint(j).id] for j in RIGHT_IK_JOINTS])
        self.robot_geoms = frozenset(int(g) for g in np.flatnonzero(model.geom_group == ROBOT_GEOM_GROUP))
        self._kin = mujoco.MjData(model)
        self._jacp = np.zeros((3, model.nv))
        self._cmd = np.zeros(3)  # the acceleration-limited body-frame command (v_x, v_y, yaw rate)
        self._driven = False  # whether a skill commanded the base since the last brake_if_idle
        self._gait_phase = 0.0

    # -- base state
    def xy(self) -> np.ndarray:
        return self.data.qpos[self._base_qpos[:2]].copy()

    def yaw(self) -> float:
        return wrap_angle(float(self.data.qpos[self._base_qpos[2]]))

    def heading(self) -> np.ndarray:
        yaw = self.yaw()
        return np.array([np.cos(yaw), np.sin(yaw)])

    def world_velocity(self) -> np.ndarray:
        """(v_x, v_y, yaw rate) in the world frame, as measured."""
        return self.data.qvel[self._base_dof].copy()

    def to_body(self, point_xy: np.ndarray) -> np.ndarray:
        """A world (x, y) point in the base frame: x forward, y left."""
        c, s = np.cos(self.yaw()), np.sin(self.yaw())
        d = np.asarray(point_xy[:2], dtype=float) - self.xy()
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])

    # -- base command (the paper's 3-d locomotion command, B.2)
    def command_velocity(self, v_forward: float, v_left: float, yaw_rate: float, dt: float) -> None:
        """Track a body-frame command, limited in speed and acceleration, rotated to the world."""
        target = np.array(
            [
                np.clip(v_forward, -MAX_LINEAR_SPEED, MAX_LINEAR_SPEED),
                np.clip(v_left, -MAX_LINEAR_SPEED, MAX_LINEAR_SPEED),
                np.clip(yaw_rate, -MAX_YAW_RATE, MAX_YAW_RATE),
            ]
        )
        step = np.array([LINEAR_ACCEL * dt, LINEAR_ACCEL * dt, YAW_ACCEL * dt])
        self._cmd = self._cmd + np.clip(target - self._cmd, -step, step)
        c, s = np.cos(self.yaw()), np.sin(self.yaw())
        vx, vy, wz = self._cmd
        self.data.ctrl[self._base_act] = (c * vx - s * vy, s * vx + c * vy, wz)
        self._driven = True

    def brake_if_idle(self, dt: float) -> None:
        """Once per control tick after the skill's tick: a base no skill drives brakes to a stop.

        The legs then swing with the walking speed (a kinematic gait, for the cameras only: the
        legs touch nothing), or hold the squat when the base stands.
        """
        if not self._driven:
            self.stop(dt)
        self._driven = False
        speed = float(np.hypot(self._cmd[0], self._cmd[1])) + abs(float(self._cmd[2])) * HIP_Y
        self._gait_phase = (self._gait_phase + 2.0 * np.pi * speed / STRIDE_M * dt) % (2.0 * np.pi)
        self.data.ctrl[self._leg_act] = self._leg_targets(min(speed / MAX_LINEAR_SPEED, 1.0))

    def _leg_targets(self, gait: float) -> np.ndarray:
        """(right, left) × (leg pitch, knee, ankle): the squat pose plus a swing of amplitude ``gait``."""
        pitch, knee, ankle = squat_leg_angles(self.commanded_squat())
        targets = []
        for side_phase in (self._gait_phase, self._gait_phase + np.pi):
            swing = GAIT_HIP_AMPLITUDE * gait * np.sin(side_phase)
            lift = GAIT_KNEE_AMPLITUDE * gait * max(0.0, np.cos(side_phase))
            targets += [pitch - swing, knee + lift, ankle + swing - lift / 2]
        return np.array(targets)

    def stop(self, dt: float) -> None:
        self.command_velocity(0.0, 0.0, 0.0, dt)

    def commanded_speed(self) -> float:
        return float(np.hypot(self._cmd[0], self._cmd[1]))

    def set_pose(self, xy: tuple[float, float], yaw: float) -> None:
        """Teleport the base (scene reset only)."""
        self.data.qpos[self._base_qpos] = (xy[0], xy[1], yaw)
        self.data.qvel[self._base_dof] = 0.0
        self.halt()

    def halt(self) -> None:
        """Zero command at once (scene reset only)."""
        self._cmd[:] = 0.0
        self.data.ctrl[self._base_act] = 0.0

    # -- height (stand / squat)
    def squat(self) -> float:
        """How far the pelvis is lowered now (0 standing)."""
        return float(-self.data.qpos[self._height_qpos])

    def commanded_squat(self) -> float:
        return float(-self.data.ctrl[self._height_act])

    def command_squat(self, drop: float) -> None:
        drop = float(np.clip(drop, 0.0, MAX_SQUAT))
        self.data.ctrl[self._height_act] = -drop
        self.data.ctrl[self._leg_act] = self._leg_targets(0.0)

    def set_squat(self, drop: float) -> None:
        """Teleport the height (scene reset only)."""
        drop = float(np.clip(drop, 0.0, MAX_SQUAT))
        self.data.qpos[self._height_qpos] = -drop
        self.data.qpos[self._leg_qpos] = np.tile(squat_leg_angles(drop), 2)
        self.command_squat(drop)

    # -- arms
    def arm_q(self, side: str = "right") -> np.ndarray:
        return self.data.qpos[self._arm_qpos[side]].copy()

    def command_arm(self, q_right: np.ndarray) -> None:
        """Right-arm joint targets; the left arm mirrors them (roll and yaw flip sign)."""
        q_right = np.asarray(q_right, dtype=float)
        self.data.ctrl[self._arm_act["right"]] = q_right
        self.data.ctrl[self._arm_act["left"]] = q_right * np.array([1.0, -1.0, -1.0, 1.0])

    def set_arm(self, q_right: np.ndarray) -> None:
        """Teleport both arms (scene reset only)."""
        q_right = np.asarray(q_right, dtype=float)
        self.data.qpos[self._arm_qpos["right"]] = q_right
        self.data.qpos[self._arm_qpos["left"]] = q_right * np.array([1.0, -1.0, -1.0, 1.0])
        self.command_arm(q_right)

    def commanded_arm(self) -> np.ndarray:
        return self.data.ctrl[self._arm_act["right"]].copy()

    def hand_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.hand_site].copy()

    @staticmethod
    def full_arm(q_ik: np.ndarray) -> np.ndarray:
        """(pitch, roll, elbow) → the four right-arm joints with the arm yaw at zero."""
        return np.array([q_ik[0], q_ik[1], 0.0, q_ik[2]])

    def solve_arm_ik(
        self,
        target: np.ndarray,
        local_point: np.ndarray | None = None,
        *,
        squat: float | None = None,
        base: tuple[np.ndarray, float] | None = None,
        q_init: np.ndarray | None = None,
        tol: float = 0.01,
        max_iter: int = 80,
        damping: float = 0.05,
    ) -> ArmIKResult:
        """Damped least squares for a point fixed in the right hand (default: the suction site).

        dq = Jᵀ(JJᵀ + λ²I)⁻¹e on a kinematics-only copy of the state (with the pelvis at
        ``squat`` when given, and the base at ``base`` = (xy, yaw) when given: a pose the robot
        would stand in), joint limits enforced each iteration; ``reachable`` says whether the
        point got within ``tol`` of the target.
        """
        model, kin = self.model, self._kin
        kin.qpos[:] = self.data.qpos
        if base is not None:
            kin.qpos[self._base_qpos] = (float(base[0][0]), float(base[0][1]), float(base[1]))
        if squat is not None:
            kin.qpos[self._height_qpos] = -float(np.clip(squat, 0.0, MAX_SQUAT))
        local = np.array([0.0, 0.0, -HAND_LENGTH]) if local_point is None else np.asarray(local_point, dtype=float)
        q = kin.qpos[self._ik_qpos].copy() if q_init is None else np.asarray(q_init, dtype=float).copy()
        err_norm = np.inf
        for _ in range(max_iter):
            kin.qpos[self._ik_qpos] = q
            mujoco.mj_kinematics(model, kin)
            mujoco.mj_comPos(model, kin)
            point = kin.xpos[self.hand_body] + kin.xmat[self.hand_body].reshape(3, 3) @ local
            err = np.asarray(target, dtype=float) - point
            err_norm = float(np.linalg.norm(err))
            if err_norm < tol * 0.25:
                break
            mujoco.mj_jac(model, kin, self._jacp, None, point, self.hand_body)
            jac = self._jacp[:, self._ik_dof]
            dq = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(3), err)
            q = np.clip(q + dq, self._ik_range[:, 0], self._ik_range[:, 1])
        return ArmIKResult(q=q, error=err_norm, reachable=err_norm < tol)


class AssistantSuction(WeldSuction):
    """The assistant pick primitive of paper 5.2: sucks an object close to the hand onto the hand.

    One inactive weld per graspable body (hand → object). Grasping writes a relative pose that
    puts the object's contact point ``grip_offset`` below the suction site, keeping its current
    orientation relative to the hand, and turns the weld on: the constraint pulls the object in.
    Releasing (or a random drop) turns it off.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, welds: dict[str, str]) -> None:
        super().__init__(model, data, welds)
        self.hand_body = model.body(HAND_BODY).id

    def grasp(self, obj: str, grip_offset: float) -> np.ndarray:
        """Weld ``obj`` onto the hand; returns the object's centre in the hand frame."""
        body = self._body_of[obj]
        hand_quat = self.data.xquat[self.hand_body]
        inv_hand = np.zeros(4)
        mujoco.mju_negQuat(inv_hand, hand_quat)
        rel_quat = np.zeros(4)
        mujoco.mju_mulQuat(rel_quat, inv_hand, self.data.xquat[body])
        rel_pos = np.array([0.0, 0.0, -(HAND_LENGTH + grip_offset)])
        self._weld(obj, rel_pos, rel_quat)
        return rel_pos
