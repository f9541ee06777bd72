"""MJCF of the tabletop scene (paper 5.1, adapted from Ravens): table, UR5e-like arm, blocks, fixture.

A black tabletop, 4 cm coloured cubes, a square fixture a block fits into, a fixed third-person
camera in front of the table looking back at the robot (as Ravens' front camera) and the wrist
camera on the suction tool. Shadows are off and offscreen multisampling is 0: they dominate
CPU rendering cost and a VLM needs neither.
"""

from dataclasses import dataclass

import numpy as np

from services.sim.objects.colors import COLORS
from services.sim.robots.ur5e import arm_mjcf

BLOCK_HALF = 0.02
BLOCK_MASS = 0.05
TABLE_RGBA = (0.06, 0.06, 0.06)
FLOOR_RGBA = (0.42, 0.40, 0.37)
FIXTURE_RGBA = (0.93, 0.93, 0.90)
FIXTURE_OUTER_HALF = 0.0375
FIXTURE_WALL = 0.008
FIXTURE_INNER_HALF = FIXTURE_OUTER_HALF - FIXTURE_WALL
FIXTURE_HEIGHT = 0.012


FRONT_CAMERA_POS = np.array([1.0, 0.0, 0.62])
FRONT_CAMERA_TARGET = np.array([0.44, 0.0, 0.05])


@dataclass(frozen=True)
class BlockSpec:
    color: str
    pos: tuple[float, float]
    yaw: float

    @property
    def name(self) -> str:
        return f"{self.color} block"

    @property
    def body(self) -> str:
        return f"block_{self.color}"


@dataclass(frozen=True)
class Appearance:
    table_rgb: tuple[float, float, float] = TABLE_RGBA
    floor_rgb: tuple[float, float, float] = FLOOR_RGBA


def _rgba(rgb: tuple[float, float, float]) -> str:
    return " ".join(f"{c:.3f}" for c in rgb) + " 1"


def _yaw_quat(yaw: float) -> str:
    return f"{np.cos(yaw / 2):.6f} 0 0 {np.sin(yaw / 2):.6f}"


def _look_at_xyaxes(pos: np.ndarray, target: np.ndarray) -> str:
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return " ".join(f"{v:.5f}" for v in (*right, *up))


def _block_xml(b: BlockSpec) -> str:
    x, y = b.pos
    return f"""
    <body name="{b.body}" pos="{x:.5f} {y:.5f} {BLOCK_HALF + 1e-4:.5f}" quat="{_yaw_quat(b.yaw)}">
      <freejoint name="{b.body}_free"/>
      <geom name="{b.body}_geom" type="box" size="{BLOCK_HALF} {BLOCK_HALF} {BLOCK_HALF}" mass="{BLOCK_MASS}"
            rgba="{_rgba(COLORS[b.color])}" class="block"/>
    </body>"""


def _fixture_xml(pos: tuple[float, float], yaw: float) -> str:
    h = FIXTURE_HEIGHT / 2
    mid = FIXTURE_OUTER_HALF - FIXTURE_WALL / 2
    walls = []
    for i, (px, py, sx, sy) in enumerate(
        [
            (mid, 0.0, FIXTURE_WALL / 2, FIXTURE_OUTER_HALF),
            (-mid, 0.0, FIXTURE_WALL / 2, FIXTURE_OUTER_HALF),
            (0.0, mid, FIXTURE_INNER_HALF, FIXTURE_WALL / 2),
            (0.0, -mid, FIXTURE_INNER_HALF, FIXTURE_WALL / 2),
        ]
    ):
        walls.append(
            f'<geom name="fixture_wall{i}" type="box" pos="{px:.5f} {py:.5f} {h:.5f}" size="{sx:.5f} {sy:.5f} {h:.5f}" '
            f'rgba="{_rgba(FIXTURE_RGBA)}" class="block"/>'
        )
    return f"""
    <body name="fixture" pos="{pos[0]:.5f} {pos[1]:.5f} 0" quat="{_yaw_quat(yaw)}">
      {"".join(walls)}
    </body>"""


def build_xml(
    blocks: list[BlockSpec],
    fixture_pos: tuple[float, float],
    fixture_yaw: float,
    appearance: Appearance = Appearance(),
    physics_dt: float = 0.002,
) -> str:
    arm_body, arm_actuators = arm_mjcf()
    welds = "\n".join(
        f'    <weld name="suction_{b.body}" body1="suction_tool" body2="{b.body}" active="false" solref="0.004 1"/>'
        for b in blocks
    )
    return f"""<mujoco model="tabletop">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{physics_dt}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="6"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0.05 0.05 0.05"/>
    <global offwidth="1024" offheight="1024"/>
  </visual>
  <default>
    <default class="robot">
      <geom contype="2" conaffinity="1" group="1"/>
    </default>
    <default class="block">
      <geom condim="4" friction="0.8 0.005 0.0001" contype="1" conaffinity="3" solref="0.004 1"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="0.6 0.0 2.0" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.45 0.45 0.45"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="4 4 0.1" rgba="{_rgba(appearance.floor_rgb)}" contype="0" conaffinity="0"/>
    <geom name="table" type="box" pos="0.38 0 -0.02" size="0.5 0.6 0.02" rgba="{_rgba(appearance.table_rgb)}"
          contype="1" conaffinity="1" condim="4" friction="0.8 0.005 0.0001"/>
    <camera name="front" pos="{" ".join(f"{v:.4f}" for v in FRONT_CAMERA_POS)}"
            xyaxes="{_look_at_xyaxes(FRONT_CAMERA_POS, FRONT_CAMERA_TARGET)}" fovy="44"/>
{arm_body}
{_fixture_xml(fixture_pos, fixture_yaw)}
{"".join(_block_xml(b) for b in blocks)}
  </worldbody>
  <equality>
{welds}
  </equality>
  <actuator>
{arm_actuators}
  </actuator>
</mujoco>"""
