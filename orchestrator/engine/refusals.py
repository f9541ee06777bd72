"""Never the same refusal twice (docs/design.md "One episode"): what the sim refused, or a violation
cancelled, in the world's current state.

The sim refuses a skill deterministically: asked again in the same state it refuses again (an
unreachable block, one already held), so an episode that re-issued it would only run into its step
limit. A step cancelled by a violation, re-issued with the same monitored set in the same state,
meets the same violation. The memory holds both since the world last changed (a grasp, a release,
a drop, a collapse, an obstacle, a step that ran to its end): the episode then offers the planner
no refused skill, runs no barred step, and ends with the reason when nothing else is left.
"""

from dataclasses import dataclass, field

WORLD_EVENTS = frozenset(
    {"grasped", "released", "drop", "pick_failure", "collapse", "collision", "obstacle_appeared", "skill_succeeded"}
)
"""Sim events after which the world is another one (a refused skill may work now)."""


@dataclass(frozen=True)
class Refusal:
    skill: str
    reason: str
    monitor: frozenset[str] | None = None
    """The set monitored when a violation cancelled it; None: the sim refused it (whatever is monitored)."""

    def describe(self) -> str:
        if self.monitor is None:
            return f"'{self.skill}' was refused by the sim in this state ({self.reason})"
        return f"'{self.skill}' was cancelled in this state by a violation ({self.reason})"


@dataclass
class RefusalMemory:
    since_change: list[Refusal] = field(default_factory=list)

    def world_changed(self) -> None:
        self.since_change.clear()

    def refused(self, skill: str, reason: str | None) -> None:
        self.since_change.append(Refusal(skill, reason or "no reason given"))

    def cancelled(self, skill: str, monitor: list[str], constraint: str) -> None:
        self.since_change.append(Refusal(skill, f"constraint violated: {constraint}", frozenset(monitor)))

    def refused_skills(self) -> set[str]:
        """Skills the sim refused in this state: not admissible until the world changes."""
        return {r.skill for r in self.since_change if r.monitor is None}

    def barred(self, skill: str, monitor: list[str]) -> Refusal | None:
        """The refusal that re-issuing ``skill`` monitored by ``monitor`` would repeat, if any."""
        wanted = frozenset(monitor)
        return next(
            (r for r in self.since_change if r.skill == skill and (r.monitor is None or r.monitor == wanted)), None
        )
