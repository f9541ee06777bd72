"""Sim service: MuJoCo scenes, skills as controllers, disturbances, ground truth, frames (paper 5, C.1).

Rendering is offscreen on the CPU by default: ``MUJOCO_GL`` must be chosen before MuJoCo is
first imported, so this package picks OSMesa unless the environment already says (``egl`` works
too).
"""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
