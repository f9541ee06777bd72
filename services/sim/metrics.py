"""Sim-specific Prometheus metrics, beside the HTTP metrics every service exports."""

from schemas.sim import SimEvent
from services.common.metrics import ServiceMetrics


class SimMetrics:
    def __init__(self, metrics: ServiceMetrics) -> None:
        self.service = metrics.service
        self.sessions = metrics.counter("doremi_sim_sessions_total", "Sessions opened and closed.", ("action",))
        self.sim_seconds = metrics.counter("doremi_sim_seconds_total", "Sim time advanced by step calls, in seconds.")
        self.events = metrics.counter(
            "doremi_sim_events_total", "Sim events by kind (drops, collapses, skill ends).", ("kind",)
        )

    def opened(self) -> None:
        self.sessions.labels(self.service, "opened").inc()

    def closed(self, n: int = 1) -> None:
        if n:
            self.sessions.labels(self.service, "closed").inc(n)

    def stepped(self, sim_seconds: float, events: list[SimEvent]) -> None:
        self.sim_seconds.labels(self.service).inc(sim_seconds)
        for event in events:
            self.events.labels(self.service, event.kind).inc()
