"""Grounding a step in the scene's admissible skills (SayCan's affordance set, paper 4.1)."""

from language import Skill, SkillParseError, normalize_name, parse_skill
from services.planner.prompt import DONE


def try_parse_skill(text: str) -> Skill | None:
    try:
        return parse_skill(text)
    except SkillParseError:
        return None


def is_done(text: str) -> bool:
    return normalize_name(text) in ("done", "finish", "finished")


def find_admissible(wanted: Skill, admissible: list[str]) -> str | None:
    """The admissible string that means ``wanted`` (matched as parsed skills, so phrasing may differ)."""
    for text in admissible:
        if try_parse_skill(text) == wanted:
            return text
    return None


def ground_step(text: str, admissible: list[str]) -> str | None:
    """A model's step text → the admissible skill it names, ``Done``, or None."""
    cleaned = text.strip().rstrip(".,").strip()
    if is_done(cleaned):
        return DONE
    for candidate in admissible:
        if normalize_name(candidate) == normalize_name(cleaned):
            return candidate
    wanted = try_parse_skill(cleaned)
    return find_admissible(wanted, admissible) if wanted is not None else None


def forward_skills(admissible: list[str]) -> list[tuple[float | None, str]]:
    """The 'go forward' skills with their distances (None: the default step)."""
    out = []
    for text in admissible:
        skill = try_parse_skill(text)
        if skill is not None and skill.verb == "go_forward":
            out.append((skill.distance_m, text))
    return out
