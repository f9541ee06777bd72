"""Real tabletop frames of stacking episodes, with the constraints a DoReMi monitor asks of them:
the load of the detector benchmarks (``detector_batching.py``, ``episodes_per_core.py``)."""

import os

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")


def stacking_frames(n: int, size: int = 224) -> list[tuple[np.ndarray, list[str]]]:
    """``n`` front-camera frames (RGB, ``size`` px) of ``stack_in_order`` scenes, one seed each, the
    expert part-way through its first pick, each with three constraints of a stacking step."""
    import mujoco

    from schemas.tasks import TaskSpec
    from services.sim.experts.tabletop import next_skill, task_blocks
    from services.sim.scenes import SCENES
    from services.sim.session import Session

    frames = []
    for seed in range(n):
        scene = SCENES.resolve("tabletop")(TaskSpec(task="stack_in_order", seed=seed))
        session = Session(f"bench-{seed}", scene)
        info = session.info()
        session.start_skill(next_skill(info.task, task_blocks(info.task, info.instruction), session.state()))
        session.step(0.4 + 0.1 * (seed % 8))
        with mujoco.Renderer(scene.model, height=size, width=size) as renderer:
            renderer.update_scene(scene.data, camera="front")
            rgb = renderer.render().copy()
        session.close()
        a, b, c = scene.block_names[:3]
        frames.append((rgb, [f"The robot is holding {a}", f"{b} is on {c}", f"{a} is not on {b}"]))
    return frames
