"""Detector tests: offscreen MuJoCo, one thread, no hub (the root conftest sets the rest)."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
