"""The episode's service clients: what the engine needs of each service (``protocols``: the
names ``PlannerClient``, ``DetectorClient``, ``SimClient``, ``SimSession`` the engine is typed
with) and the httpx clients that provide it, each call with the retry policy it can bear
(``base``). ``orchestrator/stack.py`` builds them."""

from orchestrator.clients.base import CALLS_IN_FLIGHT, CallsInFlight, RetryPolicy, ServiceCallError
from orchestrator.clients.detector import HttpDetectorClient
from orchestrator.clients.planner import HttpPlannerClient
from orchestrator.clients.protocols import DetectorClient, Frame, PlannerClient, SimClient, SimSession, TrainedScenes
from orchestrator.clients.sim import HttpSimClient, HttpSimSession

__all__ = [
    "CALLS_IN_FLIGHT",
    "CallsInFlight",
    "DetectorClient",
    "Frame",
    "HttpDetectorClient",
    "HttpPlannerClient",
    "HttpSimClient",
    "HttpSimSession",
    "PlannerClient",
    "RetryPolicy",
    "ServiceCallError",
    "SimClient",
    "SimSession",
    "TrainedScenes",
]
