"""How a violated constraint is phrased (D.2): the constraint negated, in canonical phrasing.

The one piece of the planner's feedback vocabulary the engine needs itself: the ``violation``
event says what the planner will be told. The rest of the vocabulary lives with the policies
(``orchestrator/policies/feedback.py``), which re-export this. It imports nothing of the engine or
the policies, so both can use it without an import cycle.
"""

from language import ConstraintParseError, parse_constraint, render_constraint


def negation_of(constraint: str) -> str:
    """The violation text for the planner: the violated constraint negated, in canonical phrasing (D.2)."""
    try:
        predicate = parse_constraint(constraint)
    except ConstraintParseError:
        return f"not: {constraint}"
    return render_constraint(type(predicate)(predicate.name, predicate.args, not predicate.negated))
