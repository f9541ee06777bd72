"""The one registry of policy names (docs/design.md "Baselines"): each name and how to build its
policy for a task. The wire schema's ``PolicyName`` must list the same names, in the same order
(``schemas`` imports nothing of the project, so a test holds the two together)."""

from collections.abc import Callable

from orchestrator.engine import Policy
from orchestrator.policies.doremi import DoReMi
from orchestrator.policies.inner_monologue import InnerMonologue
from orchestrator.policies.periodic import PeriodicReplan
from orchestrator.policies.repeat import RepeatUntilSuccess
from orchestrator.policies.saycan import SayCan
from schemas.orchestrator import TaskCreate

POLICIES: dict[str, Callable[[TaskCreate], Policy]] = {
    "saycan": lambda spec: SayCan(),  # 5.1, 5.2.3: open loop
    "repeat": lambda spec: RepeatUntilSuccess(),  # CLIPort-style, C.1
    "inner_monologue": lambda spec: InnerMonologue(),  # 5.1, 5.2.3
    "im_oracle": lambda spec: InnerMonologue(oracle=True),  # IM's feedback from the ground truth
    "periodic": lambda spec: PeriodicReplan(spec.replan_period_s),  # 5.2.3
    "doremi": lambda spec: DoReMi(),  # Algorithm 1
}

POLICY_NAMES: tuple[str, ...] = tuple(POLICIES)


def make_policy(spec: TaskCreate) -> Policy:
    """The policy ``spec.policy`` names, built for ``spec``."""
    if spec.policy not in POLICIES:
        raise ValueError(f"unknown policy {spec.policy!r}; valid names: {', '.join(sorted(POLICIES))}")
    return POLICIES[spec.policy](spec)
