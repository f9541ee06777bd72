"""Policies (docs/design.md "Baselines"): each a small object over the same episode machinery."""

from orchestrator.policies.base import Policy
from orchestrator.policies.doremi import DoReMi
from orchestrator.policies.inner_monologue import InnerMonologue
from orchestrator.policies.periodic import PeriodicReplan
from orchestrator.policies.repeat import RepeatUntilSuccess
from orchestrator.policies.saycan import SayCan
from schemas.orchestrator import TaskCreate

POLICIES: dict[str, type[Policy]] = {
    "saycan": SayCan,
    "repeat": RepeatUntilSuccess,
    "inner_monologue": InnerMonologue,
    "im_oracle": InnerMonologue,
    "periodic": PeriodicReplan,
    "doremi": DoReMi,
}


def make_policy(name: str, spec: TaskCreate) -> Policy:
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid names: {', '.join(sorted(POLICIES))}")
    if name == "im_oracle":
        return InnerMonologue(oracle=True)
    if name == "periodic":
        return PeriodicReplan(spec.replan_period_s)
    return POLICIES[name]()


__all__ = ["POLICIES", "Policy", "make_policy"]
