"""The constraint checker: constraint texts → predicates → ground truth (the oracle, and every label).

Texts are parsed by the shared language (``language.parse_constraint``), so the sim,
planner, detector and orchestrator agree on what a constraint means; the scene resolves the
object names and evaluates the positive predicate, and a negated predicate holds when its
positive does not. A comma-joined text is a list (D.2) and holds when all of its parts hold.
"""

from dataclasses import dataclass

from language import ConstraintParseError, Predicate, parse_constraint, split_constraints
from schemas.sim import ConstraintTruth
from services.sim.errors import SceneError
from services.sim.scenes.base import Scene


class ConstraintCheckError(ValueError):
    """A constraint the checker cannot judge; ``index`` is its position in the request."""

    def __init__(self, index: int, text: str, reason: str) -> None:
        super().__init__(f"cannot check constraint {text!r}: {reason}")
        self.index = index
        self.text = text
        self.reason = reason


@dataclass(frozen=True)
class ParsedConstraint:
    text: str
    predicates: tuple[Predicate, ...]


def resolve(scene: Scene, predicate: Predicate) -> Predicate:
    """Map the object names of a parsed predicate onto the scene's objects; the scene vets it."""
    resolved = Predicate(predicate.name, tuple(scene.resolve_object(a) for a in predicate.args), predicate.negated)
    scene.validate(resolved)
    return resolved


def parse_for_scene(scene: Scene, texts: list[str]) -> list[ParsedConstraint]:
    """Parse and resolve every text; raises :class:`ConstraintCheckError` naming the first bad one."""
    parsed = []
    for index, text in enumerate(texts):
        parts = split_constraints(text)
        if not parts:
            raise ConstraintCheckError(index, text, "empty constraint")
        try:
            predicates = tuple(resolve(scene, parse_constraint(part)) for part in parts)
        except ConstraintParseError as exc:
            raise ConstraintCheckError(index, text, exc.reason) from exc
        except SceneError as exc:
            raise ConstraintCheckError(index, text, exc.reason) from exc
        parsed.append(ParsedConstraint(text, predicates))
    return parsed


def holds(scene: Scene, predicate: Predicate) -> bool:
    return scene.evaluate(predicate.positive()) != predicate.negated


def check(scene: Scene, texts: list[str]) -> list[ConstraintTruth]:
    """Ground truth of each constraint text."""
    return [
        ConstraintTruth(
            constraint=c.text,
            satisfied=all(holds(scene, p) for p in c.predicates),
            predicates=[str(p) for p in c.predicates],
        )
        for c in parse_for_scene(scene, texts)
    ]
