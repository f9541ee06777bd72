"""The scripted experts: each scene's next skill from ground truth, recovering from disturbances.

``tabletop.py`` (pick_place, stack_in_order: a dropped block is picked again, a collapsed stack
rebuilt) and ``room.py`` (the room tasks, with the constraints the paper's LLM would attach to
each skill, D.2). One interface (:class:`Expert`), so the in-process runner
(``services.sim.runner``), the HTTP demo (``services.sim.demo``) and data collection drive
either scene the same way.
"""

from schemas.sim import SessionInfo
from services.sim.experts.base import Expert, Step
from services.sim.experts.room import RoomExpert, task_objects
from services.sim.experts.tabletop import TabletopExpert, task_blocks

__all__ = ["Expert", "Step", "expert_for"]


def expert_for(info: SessionInfo) -> Expert:
    """The expert of a session's scene and task, its arguments read from the session's instruction."""
    if info.scene == "room":
        return RoomExpert(info.task, **task_objects(info.task, info.instruction))
    if info.scene == "tabletop":
        return TabletopExpert(info.task, task_blocks(info.task, info.instruction))
    raise ValueError(f"no scripted expert for scene {info.scene!r}")
