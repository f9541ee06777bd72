"""Suction by weld, shared by both robots: one inactive weld equality per graspable body.

Grasping writes a relative pose (link frame → object) into the weld's ``eq_data`` and turns it
on; releasing (or a random drop) turns it off. Each robot decides which relative pose to write.
"""

import mujoco
import numpy as np


class WeldSuction:
    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, welds: dict[str, str]) -> None:
        """``welds``: object name → weld equality name."""
        self.model = model
        self.data = data
        self._weld_of = {obj: model.equality(w).id for obj, w in welds.items()}
        self._body_of = {obj: int(model.eq_obj2id[eq]) for obj, eq in self._weld_of.items()}
        self.held: str | None = None

    def body_id(self, obj: str) -> int:
        return self._body_of[obj]

    def _weld(self, obj: str, rel_pos: np.ndarray, rel_quat: np.ndarray) -> None:
        """Turn on ``obj``'s weld holding it at ``rel_pos``/``rel_quat`` in the link frame."""
        eq = self._weld_of[obj]
        # eq_data of a weld: anchor (0:3), relpose pos (3:6), relpose quat (6:10), torquescale
        # (10), and a flag (11) that, when set, recomputes the relpose from qpos0: cleared.
        self.model.eq_data[eq, 0:3] = 0.0
        self.model.eq_data[eq, 3:6] = rel_pos
        self.model.eq_data[eq, 6:10] = rel_quat
        self.model.eq_data[eq, 10] = 1.0
        self.model.eq_data[eq, 11] = 0.0
        self.data.eq_active[eq] = 1
        self.held = obj

    def release(self) -> str | None:
        obj = self.held
        if obj is not None:
            self.data.eq_active[self._weld_of[obj]] = 0
        self.held = None
        return obj
