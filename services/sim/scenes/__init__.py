"""Scenes by name; each is imported only when a session asks for it (a name → lazy factory map).

A new scene plugs in as one more entry: ``"room": "services.sim.scenes.room:RoomScene"``; the
factory is called as ``factory(spec, physics_dt=..., control_dt=...)`` and returns a
:class:`services.sim.scenes.base.Scene`.
"""

from services.common.registry import BackendRegistry

SCENES = BackendRegistry(
    "sim scene",
    {
        "tabletop": "services.sim.scenes.tabletop:TabletopScene",
        "room": "services.sim.scenes.room:RoomScene",
    },
)
