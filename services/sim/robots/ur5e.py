"""A UR5e-like 6-DoF arm with a suction tool (paper 5.1: "An UR5e robot equipped with a suction gripper").

The links are capsules placed at the UR5e's published link offsets (shoulder 0.163 m, upper arm
0.425 m, forearm 0.392 m, wrist offsets 0.127/0.100/0.100 m) with the UR5e's joint axes;
position actuators track joint targets, and ``gravcomp`` cancels the links' weight so tracking
does not sag. :class:`Ur5eArm` solves damped-least-squares IK for the tool tip on a
kinematics-only ``MjData`` (the physics state is never touched by IK) and writes joint targets.
Suction is a weld per graspable body, activated with the current relative pose
(:class:`SuctionGripper`).
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from services.sim.robots.suction import WeldSuction

JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
TIP_SITE = "suction_tip"
TOOL_BODY = "suction_tool"
# An elbow-up configuration with the tool pointing down over the table; IK starts from it.
SEED_Q = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
# Tool frame whose z axis points down (a 180° turn about x) before the yaw about world z.
_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])

LINK_RGBA = "0.78 0.80 0.82 1"
JOINT_RGBA = "0.25 0.42 0.62 1"
TOOL_RGBA = "0.15 0.15 0.15 1"


def arm_mjcf(base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[str, str]:
    """(worldbody fragment, actuator fragment) of the arm; the base faces +x."""
    x, y, z = base_pos
    body = f"""
    <body name="ur5e_base" pos="{x} {y} {z}">
      <geom type="cylinder" size="0.075 0.045" pos="0 0 0.045" rgba="{JOINT_RGBA}" class="robot"/>
      <body name="shoulder_link" pos="0 0 0.163" gravcomp="1">
        <inertial mass="3.7" pos="0 0 0" diaginertia="0.0102 0.0102 0.0067"/>
        <joint name="shoulder_pan" axis="0 0 1" range="-6.2832 6.2832" damping="8" armature="0.1"/>
        <geom type="cylinder" size="0.06 0.07" rgba="{JOINT_RGBA}" class="robot"/>
        <body name="upper_arm_link" pos="0 0.138 0" quat="1 0 1 0" gravcomp="1">
          <inertial mass="8.393" pos="0 0 0.2125" diaginertia="0.133 0.133 0.0151"/>
          <joint name="shoulder_lift" axis="0 1 0" range="-6.2832 6.2832" damping="8" armature="0.1"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.425" size="0.05" rgba="{LINK_RGBA}" class="robot"/>
          <body name="forearm_link" pos="0 -0.131 0.425" gravcomp="1">
            <inertial mass="2.275" pos="0 0 0.196" diaginertia="0.0312 0.0312 0.004"/>
            <joint name="elbow" axis="0 1 0" range="-3.1416 3.1416" damping="6" armature="0.1"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.392" size="0.04" rgba="{LINK_RGBA}" class="robot"/>
            <body name="wrist_1_link" pos="0 0 0.392" quat="1 0 1 0" gravcomp="1">
              <inertial mass="1.219" pos="0 0.127 0" diaginertia="0.0026 0.0026 0.0022"/>
              <joint name="wrist_1" axis="0 1 0" range="-6.2832 6.2832" damping="2" armature="0.05"/>
              <geom type="cylinder" size="0.04 0.05" quat="1 1 0 0" rgba="{JOINT_RGBA}" class="robot"/>
              <body name="wrist_2_link" pos="0 0.127 0" gravcomp="1">
                <inertial mass="1.219" pos="0 0 0.1" diaginertia="0.0026 0.0026 0.0022"/>
                <joint name="wrist_2" axis="0 0 1" range="-6.2832 6.2832" damping="2" armature="0.05"/>
                <geom type="cylinder" size="0.04 0.05" pos="0 0 0.07" rgba="{JOINT_RGBA}" class="robot"/>
                <body name="wrist_3_link" pos="0 0 0.1" gravcomp="1">
                  <inertial mass="0.1889" pos="0 0.07 0" diaginertia="0.0001 0.0001 0.0001"/>
                  <joint name="wrist_3" axis="0 1 0" range="-6.2832 6.2832" damping="2" armature="0.05"/>
                  <geom type="cylinder" size="0.038 0.02" pos="0 0.08 0" quat="1 1 0 0" rgba="{LINK_RGBA}" class="robot"/>
                  <body name="{TOOL_BODY}" pos="0 0.1 0" quat="-1 1 0 0" gravcomp="1">
                    <inertial mass="0.2" pos="0 0 0.05" diaginertia="0.0002 0.0002 0.0001"/>
                    <geom type="cylinder" size="0.012 0.045" pos="0 0 0.045" rgba="{TOOL_RGBA}" class="robot"/>
                    <geom type="cylinder" size="0.018 0.006" pos="0 0 0.094" rgba="0.05 0.05 0.05 1" class="robot"/>
                    <site name="{TIP_SITE}" pos="0 0 0.1" size="0.004" rgba="1 1 1 0"/>
                    <camera name="wrist" pos="0.08 0 0.0" xyaxes="0 1 0 0.95 0 0.3" fovy="75"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""
    gains = {"shoulder_pan": 2000, "shoulder_lift": 2000, "elbow": 2000, "wrist_1": 500, "wrist_2": 500, "wrist_3": 500}
    actuators = "\n".join(
        f'    <position name="act_{j}" joint="{j}" kp="{kp}" kv="{kp // 10}" ctrlrange="-6.2832 6.2832" '
        f'forcerange="-{150 if kp > 1000 else 28} {150 if kp > 1000 else 28}"/>'
        for j, kp in gains.items()
    )
    return body, actuators


def tool_down_matrix(yaw: float) -> np.ndarray:
    """Rotation of a tool pointing straight down, turned by ``yaw`` about world z."""
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rz @ _DOWN


def yaw_of(mat: np.ndarray) -> float:
    """Yaw about world z of a frame's x axis."""
    return float(np.arctan2(mat[1, 0], mat[0, 0]))


@dataclass
class IKResult:
    q: np.ndarray
    error: float
    converged: bool


class Ur5eArm:
    """Joint-space access, tool-tip IK and joint targets for the arm in a built model."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        self.data = data
        self.qpos_adr = np.array([model.jnt_qposadr[model.joint(j).id] for j in JOINTS])
        self.dof_adr = np.array([model.jnt_dofadr[model.joint(j).id] for j in JOINTS])
        self.actuator_ids = np.array([model.actuator(f"act_{j}").id for j in JOINTS])
        self.tip_site = model.site(TIP_SITE).id
        kp = model.actuator_gainprm[self.actuator_ids, 0]
        kv = -model.actuator_biasprm[self.actuator_ids, 2]
        # Velocity feed-forward: a position servo lags by (kv + joint damping)/kp times the speed.
        self.velocity_lead = (kv + model.dof_damping[self.dof_adr]) / kp
        self._kin = mujoco.MjData(model)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    # -- state
    def q(self) -> np.ndarray:
        return self.data.qpos[self.qpos_adr].copy()

    def qvel(self) -> np.ndarray:
        return self.data.qvel[self.dof_adr].copy()

    def tip_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.tip_site].copy()

    def tip_mat(self) -> np.ndarray:
        return self.data.site_xmat[self.tip_site].reshape(3, 3).copy()

    # -- commands
    def command(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        """Joint targets; with the desired joint speeds, led so the servo does not trail the path."""
        self.data.ctrl[self.actuator_ids] = q if qdot is None else q + self.velocity_lead * qdot

    def hold(self) -> None:
        """Stop where the arm is: the targets become the measured joint positions."""
        self.command(self.q())

    def set_joints(self, q: np.ndarray) -> None:
        """Teleport (scene reset only): joint positions and targets, zero velocity."""
        self.data.qpos[self.qpos_adr] = q
        self.data.qvel[self.dof_adr] = 0.0
        self.command(q)

    # -- inverse kinematics
    def solve_ik(
        self,
        pos: np.ndarray,
        mat: np.ndarray,
        q_init: np.ndarray | None = None,
        *,
        damping: float = 0.05,
        tol: float = 1e-4,
        max_iter: int = 100,
    ) -> IKResult:
        """Damped least squares, dq = Jᵀ(JJᵀ + λ²I)⁻¹e, on a kinematics-only copy of the state."""
        kin = self._kin
        kin.qpos[:] = self.data.qpos
        q = (self.q() if q_init is None else np.asarray(q_init, dtype=float)).copy()
        target_quat = np.zeros(4)
        mujoco.mju_mat2Quat(target_quat, np.ascontiguousarray(mat).ravel())
        cur_quat, conj, err_quat, rot_err = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(3)
        err = np.zeros(6)
        norm = np.inf
        for _ in range(max_iter):
            kin.qpos[self.qpos_adr] = q
            mujoco.mj_kinematics(self.model, kin)
            mujoco.mj_comPos(self.model, kin)
            err[:3] = pos - kin.site_xpos[self.tip_site]
            mujoco.mju_mat2Quat(cur_quat, kin.site_xmat[self.tip_site])
            mujoco.mju_negQuat(conj, cur_quat)
            mujoco.mju_mulQuat(err_quat, target_quat, conj)
            mujoco.mju_quat2Vel(rot_err, err_quat, 1.0)
            err[3:] = rot_err
            norm = float(np.linalg.norm(err))
            if norm < tol:
                break
            mujoco.mj_jacSite(self.model, kin, self._jacp, self._jacr, self.tip_site)
            jac = np.vstack([self._jacp[:, self.dof_adr], self._jacr[:, self.dof_adr]])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(6), err)
            q = q + dq
        return IKResult(q=q, error=norm, converged=norm < 1e-3)


class SuctionGripper(WeldSuction):
    """Suction by weld (the paper's suction gripper, 5.1): the body stays exactly where the cup met it.

    Grasping writes the current tool→body relative pose into the weld and turns it on.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, welds: dict[str, str]) -> None:
        """``welds``: object name → weld equality name."""
        super().__init__(model, data, welds)
        self.tool_body = model.body(TOOL_BODY).id

    def grasp(self, obj: str) -> None:
        body = self._body_of[obj]
        tool_pos, tool_quat = self.data.xpos[self.tool_body], self.data.xquat[self.tool_body]
        body_pos, body_quat = self.data.xpos[body], self.data.xquat[body]
        inv_tool = np.zeros(4)
        mujoco.mju_negQuat(inv_tool, tool_quat)
        rel_pos = np.zeros(3)
        mujoco.mju_rotVecQuat(rel_pos, body_pos - tool_pos, inv_tool)
        rel_quat = np.zeros(4)
        mujoco.mju_mulQuat(rel_quat, inv_tool, body_quat)
        self._weld(obj, rel_pos, rel_quat)
