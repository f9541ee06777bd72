"""Open-loop skills (C.1): no policy hears the sim's precondition reasons.

The sim records an unmet precondition as ground truth (a ``precondition_unmet`` event in the
episode record) and runs the skill anyway; the planner's requests carry only what a policy's own
detector answered. Recorded episodes of every policy are checked for the sim's reasons.
"""

import pytest

from evaluation.engine import NO_DETECTOR, InProcessStack
from orchestrator.engine import EpisodeServices
from schemas.orchestrator import TaskCreate


class RecordingPlanner:
    """The stack's planner client, keeping every request a policy sent."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.requests: list = []

    async def plan(self, request):
        self.requests.append(request)
        return await self.inner.plan(request)

    async def plan_full(self, request):
        self.requests.append(request)
        return await self.inner.plan_full(request)

    def __getattr__(self, name):
        return getattr(self.inner, name)


@pytest.fixture(scope="module")
def stack():
    s = InProcessStack("symbolic", NO_DETECTOR)
    yield s
    s.close()


def _run(stack, policy: str, task: str, seed: int, **disturbances):
    planner = RecordingPlanner(stack.services.planner)
    services = EpisodeServices(planner=planner, detector=stack.services.detector, sim=stack.services.sim)
    spec = TaskCreate(task=task, policy=policy, seed=seed, detector="oracle", disturbances=disturbances)
    result = stack.run(spec, services=services)
    return result, planner.requests


def test_saycan_planner_calls_carry_no_feedback(stack):
    unmet = 0
    for seed in range(4):
        result, requests = _run(stack, "saycan", "pick_place", seed, drop_p=1.5)
        assert len(requests) == 1 and not hasattr(requests[0], "history")
        assert "feedback" not in requests[0].model_dump_json()
        unmet += sum(e.kind == "precondition_unmet" for e in result.ground_truth)
    assert unmet >= 1  # a drop left SayCan placing with nothing held: recorded, never told


@pytest.mark.parametrize("policy", ["doremi", "inner_monologue", "im_oracle", "periodic", "repeat"])
def test_no_policy_receives_a_precondition_reason(stack, policy):
    for task, seed, disturbances in (
        ("pick_place", 1, {"drop_p": 1.5}),
        ("stack_in_order", 2, {"drop_p": 0.5, "place_noise_cm": 3.0}),
    ):
        result, requests = _run(stack, policy, task, seed, **disturbances)
        reasons = {e.detail["reason"].lower() for e in result.ground_truth if e.kind == "precondition_unmet"}
        fragments = ("already holding", "is not holding the", "occupied by", "it holds the")
        for request in requests:
            for entry in getattr(request, "history", []):
                for feedback in entry.feedback:
                    text = feedback.text.lower()
                    assert not any(reason in text for reason in reasons), (policy, feedback)
                    assert not any(f in text for f in fragments), (policy, feedback)
                    if feedback.kind == "success":
                        assert not text.startswith("no,") or "not holding" not in text
