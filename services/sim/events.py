"""The session's event log: what happened, at which sim time, drained by each step call."""

from typing import Any

from schemas.sim import SimEvent


class EventLog:
    def __init__(self) -> None:
        self._pending: list[SimEvent] = []
        self.count = 0

    def emit(self, kind: str, t: float, obj: str | None = None, detail: dict[str, Any] | None = None) -> None:
        self._pending.append(SimEvent(kind=kind, sim_time_s=round(t, 9), object=obj, detail=detail or {}))
        self.count += 1

    def drain(self) -> list[SimEvent]:
        events, self._pending = self._pending, []
        return events
