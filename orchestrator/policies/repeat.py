"""CLIPort-style repeat (5.1, C.1): the open-loop decomposition, each step repeated until the
success detector (the detector asked about the step's intended effect) says it worked.

CLIPort's primitive is one pick-and-place, so a "pick X" followed by a "place X ..." is one unit:
the unit is repeated as a whole when the place's effect is not seen. It never re-plans, so a
misalignment outside the repeated unit (a collapse below it, Figure 5) is never repaired.
"""

from language import SkillParseError, parse_skill
from orchestrator.engine import Episode, Policy
from orchestrator.policies.feedback import ask_success


def pick_place_units(steps: list[str]) -> list[list[str]]:
    units: list[list[str]] = []
    for step in steps:
        try:
            skill = parse_skill(step)
        except SkillParseError:
            units.append([step])
            continue
        previous = units[-1] if units else None
        if skill.verb == "place" and previous and len(previous) == 1:
            try:
                head = parse_skill(previous[0])
            except SkillParseError:
                head = None
            if head is not None and head.verb == "pick" and head.obj == skill.obj:
                previous.append(step)
                continue
        units.append([step])
    return units


class RepeatUntilSuccess(Policy):
    name = "repeat"

    async def run(self, episode: Episode) -> str:
        plan = await episode.plan_full()
        for unit in pick_place_units([s.step for s in plan.steps]):
            while True:
                for step in unit:
                    await episode.execute(step)
                if await ask_success(episode, unit[-1]) is not False:
                    break
        return "plan_complete"
