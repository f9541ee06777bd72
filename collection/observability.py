"""Which of a frame's questions the frame itself can answer.

The sim's checker knows the whole world; a camera sees part of it. In the room the first-person
camera looks ahead, so "the apple is on the plate" is often asked while the plate is behind the
robot, and "the robot is near the banana" while the banana is out of view: labels no detector
can learn from the frame, which only teach it the task's prior. B.4 labels frames a person looks
at, so a label there is what the frame shows. Collection asks the camera's segmentation which
named things are in view and keeps a question only where the frame can answer it:

- ``holding(X)``: X in view, or the robot's hand (an empty hand or another object in it says no);
- ``on(X, Y)`` and ``in(X, Y)``: Y seen large enough to make out what lies on it (X on it, or not
  there): a plate seen across the room covers 50-400 pixels of a 224² frame and a food on it a few;
- ``near(X)``: X in view (how big and where it shows says how far);
- a predicate without objects (``obstacle_ahead``: the camera looks where the fan looks): always.

The rule reads only what is in view, never the label, so it keeps as many 'yes' as 'no' to choose
from wherever both are answerable.
"""

from collections import Counter
from collections.abc import Sequence

import mujoco
import numpy as np

from language import Predicate, normalize_name
from services.sim.scenes.base import HAND, Scene

# A thing counts as in view from this share of a frame (16 pixels of 224²): a food seen across the
# room covers 20-40 pixels, one on the plate in front 100-200, the plate in front 1,000-3,500.
MIN_SHARE = 16 / 224**2
# A support (the Y of "X on Y") must cover this share (500 pixels of 224², 125 of the detector's
# 112² input) for what lies on it to be made out.
SUPPORT_MIN_SHARE = 0.01
_HAND = normalize_name(HAND)


def in_view(scene: Scene, renderers: Sequence[tuple[str, mujoco.Renderer]]) -> dict[str, float]:
    """Names (``normalize_name`` form) in view, each with the share of the frame it covers (at least
    MIN_SHARE in one of the cameras).

    ``renderers``: segmentation renderers, one per camera of the frame's views.
    """
    shown = {body: normalize_name(name) for body, name in scene.bodies_showing().items()}
    shares: Counter[str] = Counter()
    for camera, renderer in renderers:
        renderer.update_scene(scene.data, camera=camera)
        seg = renderer.render()
        geoms = seg[..., 0][seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)]
        ids, pixels = np.unique(geoms, return_counts=True)
        seen: Counter[str] = Counter()
        for body, n in zip(scene.model.geom_bodyid[ids], pixels, strict=True):
            name = shown.get(int(body))
            if name is not None:
                seen[name] += int(n)
        for name, n in seen.items():
            shares[name] = max(shares[name], n / (renderer.height * renderer.width))
    return {name: share for name, share in shares.items() if share >= MIN_SHARE}


def answerable(predicate: Predicate, visible: dict[str, float]) -> bool:
    """Whether a frame showing ``visible`` (in_view's shares) can answer the (positive) predicate;
    module docstring."""
    if not predicate.args:
        return True
    if predicate.name == "holding":
        return predicate.args[0] in visible or _HAND in visible
    if predicate.name in ("on", "in"):
        return visible.get(predicate.args[1], 0.0) >= SUPPORT_MIN_SHARE
    return predicate.args[0] in visible
