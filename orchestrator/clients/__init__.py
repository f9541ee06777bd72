"""One httpx client per service, each with the retry policy its calls can bear."""

from orchestrator.clients.base import RetryPolicy, ServiceCallError
from orchestrator.clients.detector import DetectorClient
from orchestrator.clients.planner import PlannerClient
from orchestrator.clients.sim import SimClient, SimSession

__all__ = ["DetectorClient", "PlannerClient", "RetryPolicy", "ServiceCallError", "SimClient", "SimSession"]
