"""Policies (docs/design.md "Baselines"): each a small object over the same episode machinery.

A policy imports the engine; the engine never imports a policy: the caller builds one with
:func:`make_policy` and gives it to the ``Episode``.
"""

from orchestrator.engine import Policy
from orchestrator.policies.registry import POLICIES, POLICY_NAMES, make_policy

__all__ = ["POLICIES", "POLICY_NAMES", "Policy", "make_policy"]
