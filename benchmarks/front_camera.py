"""What the tabletop front camera shows of the blocks: how often the arm hides them, how many the crop cuts.

Two measures for choosing the detector's view (docs/benchmarks.md, Detector):

- occlusion by the arm: scripted expert episodes are rendered every 0.2 s of sim time as a
  segmentation image with and without the robot's geoms (MJCF group 1); a block's visible fraction
  is its pixel count with the robot over its count without. Held blocks are counted apart (the
  suction tool always covers their top).
- the crop: block placements of many layouts are projected into the frame; a block is cut when
  some corner of its cube falls outside the crop the compact detector takes of the frame.

    .venv/bin/python benchmarks/front_camera.py [--pos 1.0,0,0.62 --target 0.44,0,0.05 --fovy 44]
                                                [--crop 0.14,0.06,0.80,0.90] [--episodes 6] [--layouts 2000]

Defaults: the scene's camera and the committed detector's crop.
"""

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402

from schemas.tasks import TaskSpec  # noqa: E402
from services.detector.cli import TABLETOP_CROP  # noqa: E402
from services.sim.experts.tabletop import next_skill, task_blocks  # noqa: E402
from services.sim.scenes import SCENES  # noqa: E402
from services.sim.scenes.tabletop import _sample_layout  # noqa: E402
from services.sim.scenes.tabletop_model import BLOCK_HALF, FRONT_CAMERA_POS, FRONT_CAMERA_TARGET, _look_at_xyaxes  # noqa: E402
from services.sim.session import Session  # noqa: E402

ROBOT_GROUP = 1  # services/sim/scenes/tabletop_model.py: default class "robot"


def _floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split(",")])


def place_camera(model: mujoco.MjModel, pos: np.ndarray, target: np.ndarray, fovy: float) -> None:
    cam = model.camera("front").id
    axes = np.array([float(v) for v in _look_at_xyaxes(pos, target).split()])
    x, y = axes[:3], axes[3:]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.stack([x, y, np.cross(x, y)], axis=1).flatten())
    model.cam_pos[cam], model.cam_quat[cam], model.cam_fovy[cam] = pos, quat, fovy


def block_pixels(renderer: mujoco.Renderer, scene, option: mujoco.MjvOption, bodies: dict[str, int]) -> dict[str, int]:
    renderer.update_scene(scene.data, camera="front", scene_option=option)
    seg = renderer.render()
    geom_ids, kinds = seg[..., 0], seg[..., 1]
    is_geom = (kinds == mujoco.mjtObj.mjOBJ_GEOM) & (geom_ids >= 0)
    body = np.where(is_geom, scene.model.geom_bodyid[np.clip(geom_ids, 0, None)], -1)
    return {name: int((body == b).sum()) for name, b in bodies.items()}


def occlusion(pos: np.ndarray, target: np.ndarray, fovy: float, episodes: int, size: int) -> dict:
    free, held = [], []
    with_robot, without_robot = mujoco.MjvOption(), mujoco.MjvOption()
    without_robot.geomgroup[ROBOT_GROUP] = 0
    for seed in range(episodes):
        spec = TaskSpec(task="stack_in_order" if seed % 2 else "pick_place", seed=seed)
        scene = SCENES.resolve("tabletop")(spec)
        place_camera(scene.model, pos, target, fovy)
        session = Session("camera-benchmark", scene)
        info = session.info()
        bodies = {b.name: scene.model.body(b.body).id for b in scene.block_specs}
        with mujoco.Renderer(scene.model, height=size, width=size) as renderer:
            renderer.enable_segmentation_rendering()
            while session.sim_time < 40.0:
                skill = next_skill(info.task, task_blocks(info.task, info.instruction), session.state())
                if skill is None:
                    break
                session.start_skill(skill)
                for _ in range(15):
                    session.step(0.2)
                    holding = session.state().held
                    seen = block_pixels(renderer, scene, with_robot, bodies)
                    alone = block_pixels(renderer, scene, without_robot, bodies)
                    for name, count in alone.items():
                        if count:
                            (held if name == holding else free).append(seen[name] / count)
        session.close()
    free_a, held_a = np.array(free), np.array(held)
    return {
        "block_views": len(free_a),
        "under_half_visible": round(float((free_a < 0.5).mean()), 4),
        "under_80pct_visible": round(float((free_a < 0.8).mean()), 4),
        "held_views": len(held_a),
        "held_under_half_visible": round(float((held_a < 0.5).mean()), 4),
    }


def crop_cut(pos: np.ndarray, target: np.ndarray, fovy: float, crop: np.ndarray, layouts: int) -> dict:
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    half = np.tan(np.radians(fovy) / 2)
    top, left, bottom, right_edge = crop
    cut = outside = n = 0
    for seed in range(layouts):
        _, _, positions = _sample_layout(np.random.default_rng(seed), 5)
        for x, y in positions:
            corners = (
                np.array(
                    [
                        (x + dx, y + dy, dz)
                        for dx in (-BLOCK_HALF, BLOCK_HALF)
                        for dy in (-BLOCK_HALF, BLOCK_HALF)
                        for dz in (0.0, 2 * BLOCK_HALF)
                    ]
                )
                - pos
            )
            depth = corners @ forward
            u = 0.5 + 0.5 * (corners @ right) / depth / half
            v = 0.5 - 0.5 * (corners @ up) / depth / half
            inside = (u >= left) & (u <= right_edge) & (v >= top) & (v <= bottom)
            n += 1
            outside += not inside.any()
            cut += inside.any() and not inside.all()
    return {"blocks": n, "cut_by_crop": round(cut / n, 4), "outside_crop": round(outside / n, 4)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pos", type=_floats, default=FRONT_CAMERA_POS)
    ap.add_argument("--target", type=_floats, default=FRONT_CAMERA_TARGET)
    ap.add_argument("--fovy", type=float, default=None, help="degrees (default: the scene's)")
    ap.add_argument("--crop", type=_floats, default=_floats(TABLETOP_CROP), help="TOP,LEFT,BOTTOM,RIGHT fractions")
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--layouts", type=int, default=2000)
    ap.add_argument("--size", type=int, default=224)
    args = ap.parse_args()
    if args.fovy is None:
        args.fovy = float(SCENES.resolve("tabletop")(TaskSpec(task="pick_place", seed=0)).model.camera("front").fovy[0])
    elevation = float(
        np.degrees(np.arctan2(args.pos[2] - args.target[2], np.linalg.norm(args.pos[:2] - args.target[:2])))
    )
    report = {
        "camera": {
            "pos": args.pos.tolist(),
            "target": args.target.tolist(),
            "fovy": args.fovy,
            "elevation_deg": round(elevation, 1),
        },
        "crop": args.crop.tolist(),
        "occlusion_by_arm": occlusion(args.pos, args.target, args.fovy, args.episodes, args.size),
        "initial_blocks": crop_cut(args.pos, args.target, args.fovy, args.crop, args.layouts),
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
