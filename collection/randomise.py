"""Domain randomisation of training episodes: random backgrounds, lighting and a jittered camera.

A detector trained on one table colour, one light and one fixed camera learns them along with the
constraints; on the unseen split (B.4: random table and floor colours) it then fails where the
background resembles a block. Training episodes are therefore rendered, some of them, with the
background surfaces recoloured at random, the lights scaled and the camera moved by a centimetre
or two and turned by a degree or so. The physics is untouched (only rendering fields of the
MuJoCo model change), so the labels stay the checker's. Val and test are never randomised: they
are the scene as the service sees it.

The draws come from the episode's own seed, so an episode is randomised the same way on every run.
"""

import math
import random

import mujoco
import numpy as np

# Surfaces behind and under the objects, by geom or material name, in every scene that has them.
BACKGROUND_NAMES = ("floor", "table", "wall")
CAMERA_SHIFT_M = 0.015  # at most, per axis
CAMERA_TURN_RAD = math.radians(1.5)  # at most, about a random axis
LIGHT_SCALE = (0.65, 1.35)


def randomise_appearance(model: mujoco.MjModel, cameras: list[str], rng: random.Random) -> dict:
    """Recolour the background, scale the lights, jitter each of ``cameras``; returns what was drawn."""
    drawn: dict = {"background": {}}
    for obj, count, rgba in (
        (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom, model.geom_rgba),
        (mujoco.mjtObj.mjOBJ_MATERIAL, model.nmat, model.mat_rgba),
    ):
        for i in range(count):
            name = mujoco.mj_id2name(model, obj, i)
            if name in BACKGROUND_NAMES:
                rgb = [rng.random() for _ in range(3)]
                rgba[i, :3] = rgb
                drawn["background"][name] = [round(v, 3) for v in rgb]
    light = rng.uniform(*LIGHT_SCALE)
    model.light_diffuse[:] *= light
    model.vis.headlight.ambient[:] *= rng.uniform(*LIGHT_SCALE)
    model.vis.headlight.diffuse[:] *= light
    drawn["light_scale"] = round(light, 3)
    drawn["camera_shift_m"] = {}
    for camera in cameras:
        cam = model.camera(camera).id
        shift = np.array([rng.uniform(-CAMERA_SHIFT_M, CAMERA_SHIFT_M) for _ in range(3)])
        model.cam_pos[cam] += shift
        axis = np.array([rng.gauss(0.0, 1.0) for _ in range(3)])
        turn, quat = np.zeros(4), np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis / np.linalg.norm(axis), rng.uniform(-CAMERA_TURN_RAD, CAMERA_TURN_RAD))
        mujoco.mju_mulQuat(quat, model.cam_quat[cam].copy(), turn)
        model.cam_quat[cam] = quat
        drawn["camera_shift_m"][camera] = [round(float(v), 4) for v in shift]
    return drawn
