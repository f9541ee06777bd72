"""Runner factory for the DoReMi step-check ablation (docs/notes-paired.md): the in-process stack
with DoReMi's end-of-step and after-violation checks set by DOREMI_CHECKS ("end,effect", "end",
"effect" or "none"). Use: ``DOREMI_CHECKS=none doremi eval ... --runner scripts.doremi_ablation:stack``."""

import functools
import os

from evaluation.engine import InProcessStack


def stack(**kwargs) -> InProcessStack:
    from orchestrator import policies
    from orchestrator.policies.doremi import DoReMi

    checks = {c.strip() for c in os.environ.get("DOREMI_CHECKS", "end,effect").split(",")}
    policies.POLICIES["doremi"] = functools.partial(DoReMi, end_check="end" in checks, effect_check="effect" in checks)
    return InProcessStack(**kwargs)
