"""MJCF of the room scene (paper 5.2, Figure 9): floor, walls, tables, place signs, objects, obstacles.

Geom groups: 0 holds what the obstacle ray fan sees (walls, table tops, obstacles), 1 the
graspable objects and decorations, :data:`ROBOT_GEOM_GROUP` the robot. Collision bits: the world
and objects collide with each other (``contype=conaffinity=1``); obstacles additionally touch the
robot's bit (``conaffinity=3``), so walking into one is a real contact. Obstacles are mocap
bodies parked under the floor until they appear. Shadows and offscreen multisampling are off:
they dominate the cost of CPU rendering and a VLM needs neither. Island sleeping is on: the
foods and boxes resting on the tables cost nothing until the hand (or a falling object) wakes them.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from services.sim.objects.room import kind_of
from services.sim.robots.humanoid import HAND_BODY, humanoid_mjcf
from services.sim.scenes.room_layout import (
    ROOM_HALF,
    TABLE_HALF_DEPTH,
    TABLE_HALF_LENGTH,
    TABLE_HEIGHT,
    WALL_HEIGHT,
    RoomLayout,
    Table,
)

OBSTACLE_POOL = 4
OBSTACLE_HALF = (0.25, 0.4, 0.5)  # depth, width, height halves: a 0.8 m wide, 1 m tall barrier
PARKED_Z = -5.0
FINISH_LINE_HALF_WIDTH = 12.0


def body_name(obj: str) -> str:
    return "obj_" + obj.replace(" ", "_")


def table_body(table: str) -> str:
    return table.replace(" ", "_")


def weld_name(obj: str) -> str:
    return "suction_" + body_name(obj)


def obstacle_body(i: int) -> str:
    return f"obstacle_{i}"


@dataclass(frozen=True)
class BuiltModel:
    xml: str
    assets: dict[str, bytes]


def _rgb(c: tuple[float, float, float]) -> str:
    return " ".join(f"{v:.3f}" for v in c)


def sign_png(letter: str) -> bytes:
    """A white panel with a big black letter: the place sign's texture."""
    img = np.full((128, 128, 3), 245, np.uint8)
    cv2.rectangle(img, (4, 4), (123, 123), (30, 30, 30), 4)
    size, _ = cv2.getTextSize(letter, cv2.FONT_HERSHEY_SIMPLEX, 3.5, 10)
    org = ((128 - size[0]) // 2, (128 + size[1]) // 2)
    cv2.putText(img, letter, org, cv2.FONT_HERSHEY_SIMPLEX, 3.5, (20, 20, 20), 10, cv2.LINE_AA)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise RuntimeError("could not encode a sign texture")
    return buf.tobytes()


def _table_xml(table: Table, sign: str | None) -> str:
    lx, ly = TABLE_HALF_LENGTH - 0.05, TABLE_HALF_DEPTH - 0.05
    legs = "\n".join(
        f'<geom type="box" size="0.03 0.03 {TABLE_HEIGHT / 2 - 0.02:.3f}" pos="{sx * lx:.3f} {sy * ly:.3f} {-(TABLE_HEIGHT / 2):.3f}" '
        f'material="table" contype="0" conaffinity="0" group="1"/>'
        for sx in (-1, 1)
        for sy in (-1, 1)
    )
    sign_xml = ""
    if sign:
        # Behind the table (on its wall side), facing into the room, readable from the front.
        sign_xml = f"""
        <geom type="cylinder" size="0.02 0.45" pos="{TABLE_HALF_LENGTH - 0.1:.3f} {-TABLE_HALF_DEPTH + 0.02:.3f} 0.45" rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0" group="1"/>
        <geom type="box" size="0.17 0.005 0.17" pos="{TABLE_HALF_LENGTH - 0.1:.3f} {-TABLE_HALF_DEPTH + 0.035:.3f} 0.75" material="sign_{sign}" contype="0" conaffinity="0" group="1"/>"""
    return f"""
    <body name="{table_body(table.name)}" pos="{table.center[0]:.4f} {table.center[1]:.4f} {TABLE_HEIGHT - 0.02:.3f}" euler="0 0 {table.yaw:.5f}">
      <geom type="box" size="{TABLE_HALF_LENGTH} {TABLE_HALF_DEPTH} 0.02" material="table" group="0"/>
      {legs}{sign_xml}
    </body>"""


def _object_xml(name: str, pos: tuple[float, float, float], yaw: float) -> str:
    kind = kind_of(name)
    geoms = "\n      ".join(f'<geom {g} class="object"/>' for g in kind.geoms)
    return f"""
    <body name="{body_name(name)}" pos="{pos[0]:.4f} {pos[1]:.4f} {pos[2] + 0.002:.4f}" euler="0 0 {yaw:.4f}">
      <freejoint/>
      <inertial mass="{kind.mass}" pos="0 0 0" diaginertia="{kind.mass * 0.002:.6f} {kind.mass * 0.002:.6f} {kind.mass * 0.002:.6f}"/>
      {geoms}
    </body>"""


def _walls_xml() -> str:
    hx, hy = ROOM_HALF
    t = 0.05
    h = WALL_HEIGHT / 2
    return "\n".join(
        f'<geom type="box" size="{sx} {sy} {h}" pos="{px} {py} {h}" material="wall" group="0"/>'
        for sx, sy, px, py in (
            (hx + 2 * t, t, 0, hy + t),
            (hx + 2 * t, t, 0, -hy - t),
            (t, hy, hx + t, 0),
            (t, hy, -hx - t, 0),
        )
    )


def _obstacles_xml() -> str:
    dx, dy, dz = OBSTACLE_HALF
    bodies = []
    for i in range(OBSTACLE_POOL):
        stripes = "\n".join(
            f'<geom type="box" size="{dx + 0.003} {dy + 0.003} 0.06" pos="0 0 {z:.2f}" rgba="0.97 0.97 0.97 1" contype="0" conaffinity="0" group="1"/>'
            for z in (-0.2, 0.1, 0.4)
        )
        bodies.append(f"""
    <body name="{obstacle_body(i)}" mocap="true" pos="0 {3 * i} {PARKED_Z}">
      <geom type="box" size="{dx} {dy} {dz}" rgba="0.95 0.42 0.05 1" contype="1" conaffinity="3" group="0"/>
      {stripes}
    </body>""")
    return "".join(bodies)


def _finish_line_xml(distance: float) -> str:
    """A chequered strip across the course at x = ``distance`` and a flag pole at each end."""
    flags = "\n    ".join(
        f'<geom type="cylinder" size="0.04 1.0" pos="{distance:.3f} {y} 1.0" rgba="0.9 0.1 0.1 1" contype="0" conaffinity="0" group="1"/>'
        for y in (-FINISH_LINE_HALF_WIDTH, FINISH_LINE_HALF_WIDTH)
    )
    strip = (
        f'<geom type="box" size="0.25 {FINISH_LINE_HALF_WIDTH} 0.002" pos="{distance:.3f} 0 0.002" '
        f'material="finish" contype="0" conaffinity="0" group="1"/>'
    )
    return strip + "\n    " + flags


def build_room(layout: RoomLayout, physics_dt: float) -> BuiltModel:
    look = layout.appearance
    robot_body, robot_actuators = humanoid_mjcf()
    graspable = [p.name for p in layout.placements]
    assets: dict[str, bytes] = {}
    sign_of = {table: name[-1] for name, table in layout.places.items()}
    textures = []
    for letter in sorted(set(sign_of.values())):
        assets[f"sign_{letter}.png"] = sign_png(letter.upper())
        textures.append(f'<texture name="sign_{letter}" type="2d" file="sign_{letter}.png"/>')
        textures.append(f'<material name="sign_{letter}" texture="sign_{letter}"/>')
    world = []
    if layout.indoor:
        world.append(_walls_xml())
        world += [_table_xml(t, sign_of.get(t.name)) for t in layout.tables]
    else:
        world.append(_finish_line_xml(float(layout.finish_distance_m or 0.0)))
        world.append(_obstacles_xml())
    world += [_object_xml(p.name, p.pos, p.yaw) for p in layout.placements]
    welds = "\n    ".join(
        f'<weld name="{weld_name(n)}" body1="{HAND_BODY}" body2="{body_name(n)}" active="false" solref="0.02 1"/>'
        for n in graspable
    )
    floor_half = 6.0 if layout.indoor else 40.0
    nl = "\n    "
    xml = f"""<mujoco model="room">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{physics_dt}" integrator="implicitfast" cone="pyramidal">
    <flag sleep="enable"/>
  </option>
  <size memory="64M"/>
  <!-- A fixed extent: the clip planes above are fractions of it (near 4 cm, far 80 m). -->
  <statistic extent="10" center="0 0 0.8"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
    <map znear="0.004" zfar="8"/>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <default>
    <default class="object">
      <geom group="1" contype="1" conaffinity="1" condim="6" friction="1.0 0.02 0.01" solref="0.01 1"/>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="{_rgb(look.sky_rgb)}" rgb2="0.15 0.15 0.18" width="64" height="64"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="{_rgb(look.floor_rgb)}" rgb2="{_rgb(look.floor_rgb2)}" width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="{floor_half:g} {floor_half:g}" reflectance="0"/>
    <material name="wall" rgba="{_rgb(look.wall_rgb)} 1"/>
    <material name="table" rgba="{_rgb(look.table_rgb)} 1"/>
    <texture name="finish" type="2d" builtin="checker" rgb1="0.97 0.97 0.97" rgb2="0.05 0.05 0.05" width="64" height="64"/>
    <material name="finish" texture="finish" texrepeat="1 {int(2 * FINISH_LINE_HALF_WIDTH / 0.5)}" texuniform="false"/>
    {nl.join(textures)}
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 10" dir="-0.3 -0.2 -1" diffuse="0.55 0.55 0.55" castshadow="false"/>
    <geom name="floor" type="plane" size="{floor_half} {floor_half} 2" pos="{floor_half - 6 if not layout.indoor else 0} 0 0" material="floor" group="0"/>
    {nl.join(world)}
    {robot_body}
  </worldbody>
  <equality>
    {welds}
  </equality>
  <actuator>
    {robot_actuators}
  </actuator>
</mujoco>"""
    return BuiltModel(xml, assets)
