"""The four services of a deployment: where each app factory lives, its env prefix, its port."""

from dataclasses import dataclass


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    factory: str  # "module:function" for ``uvicorn --factory``
    env_prefix: str
    default_port: int


SERVICES: dict[str, ServiceSpec] = {
    spec.name: spec
    for spec in (
        ServiceSpec("planner", "services.planner.main:app_factory", "PLANNER_", 8101),
        ServiceSpec("detector", "services.detector.main:app_factory", "DETECTOR_", 8102),
        ServiceSpec("sim", "services.sim.main:app_factory", "SIM_", 8103),
        ServiceSpec("orchestrator", "orchestrator.main:app_factory", "ORCH_", 8100),
    )
}

# Start order: the orchestrator needs the other three.
START_ORDER = ("planner", "detector", "sim", "orchestrator")
