"""The room's objects (paper 5.2.1, B.3-B.4): boxes, training and unseen foods, distractors, a plate.

Each object is one free body made of primitive geoms, coloured so that a 224×224 first-person
frame tells them apart. ``half_height`` is the body origin's height above the surface it rests
on; ``grip_offset`` is the distance from the body origin to where the suction cup meets it.
"""

import math
from dataclasses import dataclass

from language.scenes import BOX_COLOURS, PLATE
from services.sim.objects.colors import SEEN_COLORS

# The tabletop's hues: a colour name looks the same in both scenes.
BOX_COLORS: dict[str, tuple[float, float, float]] = {name: SEEN_COLORS[name] for name in BOX_COLOURS}
BOX_HALF = 0.13

PLATE_RADIUS = 0.2
PLATE_TOP = 0.008  # height of the plate's upper face above the table
PLATE_RIM_SEGMENTS = 16


@dataclass(frozen=True)
class ObjectKind:
    name: str
    geoms: tuple[str, ...]  # geom attribute strings, positions relative to the body origin
    half_height: float
    grip_offset: float
    mass: float
    footprint: float  # radius of the object's footprint, for spacing on a surface


def _rgba(rgb: tuple[float, float, float], a: float = 1.0) -> str:
    return f"{rgb[0]:.3f} {rgb[1]:.3f} {rgb[2]:.3f} {a:g}"


def _sphere(r: float, rgb, mass: float, name: str, extra: tuple[str, ...] = ()) -> ObjectKind:
    return ObjectKind(name, (f'type="sphere" size="{r}" rgba="{_rgba(rgb)}"', *extra), r, r, mass, r)


def _food_kinds() -> dict[str, ObjectKind]:
    stem = 'type="capsule" fromto="0 0 {z0} 0 0 {z1}" size="0.006" rgba="0.35 0.22 0.08 1" contype="0" conaffinity="0"'
    leaf = 'type="ellipsoid" size="0.018 0.008 0.004" pos="0.012 0 {z}" rgba="0.15 0.55 0.12 1" contype="0" conaffinity="0"'
    kinds = [
        _sphere(0.042, (0.80, 0.06, 0.08), 0.2, "apple", (stem.format(z0=0.035, z1=0.055), leaf.format(z=0.05))),
        _sphere(0.042, (0.45, 0.80, 0.18), 0.2, "green apple", (stem.format(z0=0.035, z1=0.055),)),
        ObjectKind(
            "strawberry",
            (
                'type="ellipsoid" size="0.026 0.026 0.032" rgba="0.90 0.10 0.20 1"',
                'type="cylinder" size="0.02 0.004" pos="0 0 0.03" rgba="0.15 0.60 0.12 1" contype="0" conaffinity="0"',
            ),
            0.032,
            0.034,
            0.05,
            0.03,
        ),
        ObjectKind(
            "banana",
            (
                'type="capsule" fromto="-0.07 0 0.01 0.0 0 0" size="0.02" rgba="0.98 0.85 0.15 1"',
                'type="capsule" fromto="0.0 0 0 0.07 0 0.015" size="0.02" rgba="0.98 0.85 0.15 1"',
            ),
            0.02,
            0.02,
            0.15,
            0.09,
        ),
        _sphere(0.045, (1.00, 0.55, 0.05), 0.2, "orange"),
        ObjectKind(
            "lemon", ('type="ellipsoid" size="0.045 0.033 0.033" rgba="0.98 0.95 0.25 1"',), 0.033, 0.033, 0.12, 0.045
        ),
        ObjectKind(
            "carrot",
            (
                'type="capsule" fromto="-0.07 0 0 0.06 0 0" size="0.018" rgba="0.95 0.45 0.05 1"',
                'type="ellipsoid" size="0.025 0.012 0.012" pos="-0.1 0 0" rgba="0.20 0.60 0.15 1" contype="0" conaffinity="0"',
            ),
            0.018,
            0.018,
            0.1,
            0.09,
        ),
        ObjectKind(
            "chicken",
            (
                'type="ellipsoid" size="0.06 0.045 0.035" rgba="0.85 0.62 0.35 1"',
                'type="capsule" fromto="0.05 0 0 0.1 0 0.01" size="0.012" rgba="0.95 0.90 0.80 1"',
            ),
            0.035,
            0.035,
            0.3,
            0.08,
        ),
        ObjectKind(
            "corn",
            (
                'type="capsule" fromto="-0.065 0 0 0.065 0 0" size="0.028" rgba="0.98 0.82 0.20 1"',
                'type="ellipsoid" size="0.05 0.03 0.012" pos="-0.03 0 0.02" rgba="0.40 0.70 0.25 1" contype="0" conaffinity="0"',
            ),
            0.028,
            0.028,
            0.2,
            0.08,
        ),
        ObjectKind(
            "fish",
            (
                'type="ellipsoid" size="0.08 0.022 0.03" rgba="0.60 0.66 0.72 1"',
                'type="box" size="0.012 0.004 0.025" pos="-0.09 0 0" rgba="0.45 0.50 0.58 1"',
            ),
            0.03,
            0.03,
            0.25,
            0.1,
        ),
        ObjectKind(
            "meat",
            (
                'type="box" size="0.06 0.045 0.02" rgba="0.62 0.10 0.12 1"',
                'type="box" size="0.062 0.012 0.021" pos="0 0.02 0" rgba="0.95 0.85 0.80 1"',
            ),
            0.02,
            0.021,
            0.25,
            0.075,
        ),
        _sphere(0.04, (0.98, 0.62, 0.50), 0.18, "peach"),
        ObjectKind(
            "pear",
            (
                'type="sphere" size="0.04" rgba="0.78 0.82 0.25 1"',
                'type="sphere" size="0.028" pos="0 0 0.045" rgba="0.78 0.82 0.25 1"',
            ),
            0.04,
            0.075,
            0.18,
            0.045,
        ),
        ObjectKind(
            "pizza",
            (
                'type="cylinder" size="0.09 0.008" rgba="0.90 0.70 0.35 1"',
                'type="cylinder" size="0.078 0.002" pos="0 0 0.008" rgba="0.85 0.20 0.10 1" contype="0" conaffinity="0"',
            ),
            0.008,
            0.01,
            0.15,
            0.09,
        ),
        _sphere(
            0.07,
            (0.95, 0.48, 0.05),
            0.8,
            "pumpkin",
            ('type="cylinder" size="0.01 0.015" pos="0 0 0.075" rgba="0.30 0.45 0.10 1" contype="0" conaffinity="0"',),
        ),
        ObjectKind(
            "shrimp",
            (
                'type="capsule" fromto="-0.04 0 0 0.03 0 0.01" size="0.014" rgba="1.00 0.55 0.45 1"',
                'type="capsule" fromto="0.03 0 0.01 0.05 0 -0.005" size="0.009" rgba="1.00 0.45 0.35 1"',
            ),
            0.014,
            0.014,
            0.05,
            0.06,
        ),
    ]
    return {k.name: k for k in kinds}


def _distractor_kinds() -> dict[str, ObjectKind]:
    def cup(name: str, rgb) -> ObjectKind:
        return ObjectKind(
            name,
            (
                f'type="cylinder" size="0.038 0.05" rgba="{_rgba(rgb)}"',
                f'type="capsule" fromto="0.045 0 -0.02 0.045 0 0.02" size="0.008" rgba="{_rgba(rgb)}" contype="0" conaffinity="0"',
            ),
            0.05,
            0.05,
            0.15,
            0.05,
        )

    kinds = [
        cup("blue cup", (0.15, 0.35, 0.85)),
        cup("white cup", (0.93, 0.93, 0.93)),
        ObjectKind(
            "soccer ball",
            (
                'type="sphere" size="0.11" rgba="0.96 0.96 0.96 1"',
                'type="sphere" size="0.03" pos="0 0 0.09" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"',
                'type="sphere" size="0.03" pos="0.08 0.04 0.03" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"',
                'type="sphere" size="0.03" pos="-0.05 -0.07 0.04" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"',
            ),
            0.11,
            0.11,
            0.43,
            0.11,
        ),
        ObjectKind(
            "hammer",
            (
                'type="capsule" fromto="-0.12 0 0 0.08 0 0" size="0.014" rgba="0.55 0.35 0.15 1"',
                'type="box" size="0.02 0.05 0.02" pos="0.1 0 0.006" rgba="0.30 0.30 0.32 1"',
            ),
            0.026,
            0.026,
            0.5,
            0.12,
        ),
    ]
    return {k.name: k for k in kinds}


def box_kind(color: str) -> ObjectKind:
    geom = f'type="box" size="{BOX_HALF} {BOX_HALF} {BOX_HALF}" rgba="{_rgba(BOX_COLORS[color])}"'
    return ObjectKind(f"{color} box", (geom,), BOX_HALF, BOX_HALF, 1.0, BOX_HALF * 1.42)


def plate_kind() -> ObjectKind:
    """A round platter with a low rim, so round foods do not roll off it."""
    rim = tuple(
        f'type="box" size="0.012 {PLATE_RADIUS * math.tan(math.pi / PLATE_RIM_SEGMENTS) + 0.002:.4f} 0.012" '
        f'pos="{PLATE_RADIUS * math.cos(a):.4f} {PLATE_RADIUS * math.sin(a):.4f} 0.014" euler="0 0 {a:.4f}" rgba="0.97 0.97 0.97 1"'
        for a in (2 * math.pi * i / PLATE_RIM_SEGMENTS for i in range(PLATE_RIM_SEGMENTS))
    )
    return ObjectKind(
        PLATE,
        (
            f'type="cylinder" size="{PLATE_RADIUS} 0.004" pos="0 0 0.004" rgba="0.97 0.97 0.97 1"',
            f'type="cylinder" size="{PLATE_RADIUS - 0.04} 0.002" pos="0 0 0.01" rgba="0.90 0.90 0.88 1" contype="0" conaffinity="0"',
            *rim,
        ),
        0.0,
        0.01,
        0.6,
        PLATE_RADIUS + 0.012,
    )


FOOD_KINDS = _food_kinds()
DISTRACTOR_KINDS = _distractor_kinds()


def kind_of(name: str) -> ObjectKind:
    if name in FOOD_KINDS:
        return FOOD_KINDS[name]
    if name in DISTRACTOR_KINDS:
        return DISTRACTOR_KINDS[name]
    if name == PLATE:
        return plate_kind()
    if name.endswith(" box") and name[:-4] in BOX_COLORS:
        return box_kind(name[:-4])
    raise KeyError(name)
