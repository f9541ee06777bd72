"""The short prompt the fine-tuned planner reads (tens of tokens, not the D.2 few-shot prompt).

    Task: <canonical instruction>.
    (1) <step> [V: <violation>] [D: <detector report>] [S: <success answer>]
    ...
    State: <what the history says holds now: towers bottom first, the other relations, free objects>
    Next: <step> [<constraint>, <constraint>]

The task line and the history entries only ever grow, so a planner keeps them as a KV cache and
runs only the newest entry each call; the state and ``Next:`` lines are recomputed per call. The
state is the belief replayed from the history by the planner's shared reading of feedback
(``backends/symbolic/belief.py``): what the robot holds, what stands on what, where it is, which
way it faces. Every piece is tokenised on its own and the pieces are concatenated, so the tokens a
model was trained on are exactly those the planner feeds it.

Grounding examples read ``Instruction: <free-form text, in lower case>`` then ``Goal:`` and the
canonical instruction, ended by the end-of-sequence token. Lower case because case carries no goal:
"COULD YOU PUT o1 IN THE FIXTURE" grounded to a stack before it (val 75.7 % of phrasings against
98.7 % read in lower case, the same adapter).
"""

from functools import lru_cache

from language.scenes import TABLE
from schemas.planner import Feedback, HistoryEntry, PlanRequest
from services.planner.backends.hf.names import request_objects
from services.planner.backends.symbolic.belief import Belief, replay
from services.planner.constraint_sets import failed_check
from services.planner.prompt import DONE

LABELS = {"violation": "V", "detector": "D", "success": "S"}  # scene descriptions: read_feedback


def task_line(instruction: str) -> str:
    return f"Task: {instruction.strip().rstrip('.')}."


def read_feedback(entry: HistoryEntry) -> list[Feedback]:
    """The feedback the model reads: violations, detector reports and the success answers that say
    no, as ``learned/world.py`` reports them in training. Not Inner Monologue's scene descriptions
    (given them, the model read "The brown block is on the table" as a stack finished and "near the
    strawberry" as a food still to fetch) nor its success answers that say yes (a step that ran to
    its end is believed done anyway; given a "yes" after every step, it fetched a food already on
    the plate). So the history lines ground Inner Monologue in its failed success checks; what its
    scene descriptions report reaches the model through the state line (``state_line``)."""
    return [f for f in entry.feedback if f.kind not in ("scene", "success") or failed_check(f)]


def entry_line(number: int, entry: HistoryEntry) -> str:
    feedback = "".join(f" [{LABELS[f.kind]}: {f.text}]" for f in read_feedback(entry))
    return f"\n({number}) {entry.step}{feedback}"


def towers(relations: list[tuple[str, str, str]]) -> list[list[str]]:
    """The blocks standing on blocks, as towers listed bottom first (the order a stacking task
    names them in), so the prompt shows how far a stack has come instead of scattered pairs."""
    above = {y: x for rel, x, y in relations if rel == "on" and y.endswith(" block")}
    resting = {x for x in above.values()}
    out = []
    for bottom in sorted(y for y in above if y not in resting):
        tower, seen = [bottom], {bottom}
        while tower[-1] in above and above[tower[-1]] not in seen:
            tower.append(above[tower[-1]])
            seen.add(tower[-1])
        out.append(tower)
    return out


def describe(belief: Belief, obstacle_course: bool, objects: list[str] = ()) -> str:
    """The belief as one line; ``objects`` (the request's pickable objects) that are neither held
    nor believed anywhere are listed as free, so the line names every object, not only the moved.
    An object on the table stands nowhere the task asks for, so it is free too: one word for a
    block never moved, one put down and one an Inner Monologue scene reports knocked off."""
    parts = [f"holding {belief.holding}" if belief.holding else "hand empty"]
    held = [key for key, value in sorted(belief.relations.items()) if value and key[2] != TABLE]
    parts += [f"tower {', '.join(tower)}" for tower in towers(held)]
    parts += [f"{x} {rel} {y}" for rel, x, y in held if not (rel == "on" and y.endswith(" block"))]
    placed = {x for _, x, _ in held} | {y for _, _, y in held} | {belief.holding}
    parts += [f"free {obj}" for obj in dict.fromkeys(objects) if obj not in placed]
    if belief.near:
        parts.append(f"near {belief.near}")
    parts += [f"unreachable {obj}" for obj in sorted(belief.unreachable)]
    if obstacle_course:
        parts.append(f"heading {belief.heading:+d}")
        if belief.last_step is not None:
            parts.append(f"last {belief.last_step.verb}" + (" blocked" if belief.last_interrupted else ""))
    return "; ".join(parts)


def state_line(request: PlanRequest) -> str:
    """The belief replayed from the whole history, as the rule planner replays it: the history
    lines leave Inner Monologue's scene descriptions out (``read_feedback``), the state line keeps
    what they report (a block knocked off its tower stands free), so the model reads IM's scene in
    the one form it learnt, the state."""
    obstacle_course = any(s.lower().startswith("go forward") for s in request.admissible_skills)
    objects = request_objects(request)
    return f"\nState: {describe(replay(request.history), obstacle_course, objects)}\nNext:"


def step_text(step: str) -> str:
    return f" {step}"


def grounding_prompt(instruction: str) -> str:
    return f"Instruction: {' '.join(instruction.lower().split())}\nGoal:"


class Pieces:
    """Token ids of every piece, each tokenised on its own (cached: the same texts recur)."""

    def __init__(self, tokenizer) -> None:
        self.tokenizer = tokenizer
        self.ids = lru_cache(maxsize=65536)(self._ids)
        self.open = self.ids(" [")
        self.separator = self.ids(",")
        self.end = self.ids("]")
        eos = tokenizer.eos_token_id
        self.eos = [eos if eos is not None else 0]

    def _ids(self, text: str) -> tuple[int, ...]:
        return tuple(self.tokenizer(text, add_special_tokens=False)["input_ids"])

    def history(self, request: PlanRequest) -> list[int]:
        out = list(self.ids(task_line(request.instruction)))
        for n, entry in enumerate(request.history, start=1):
            out += self.ids(entry_line(n, entry))
        return out

    def step(self, step: str) -> list[int]:
        return list(self.ids(step_text(step)))

    def phrase(self, phrase: str) -> list[int]:
        return list(self.ids(f" {phrase}"))

    def constraints(self, constraints: list[str]) -> list[int]:
        out = list(self.open)
        for i, phrase in enumerate(constraints):
            out += (list(self.separator) if i else []) + self.phrase(phrase)
        return out + list(self.end)

    def answer(self, step: str, constraints: list[str]) -> list[int]:
        return self.step(step) + ([] if step == DONE else self.constraints(constraints))

    def plan_example(self, request: PlanRequest, step: str, constraints: list[str]) -> tuple[list[int], list[int]]:
        """(prompt ids, answer ids) of one planning state."""
        return self.history(request) + list(self.ids(state_line(request))), self.answer(step, constraints)

    def grounding_example(self, instruction: str, canonical: str) -> tuple[list[int], list[int]]:
        return list(self.ids(grounding_prompt(instruction))), self.candidate(canonical)

    def candidate(self, canonical: str) -> list[int]:
        return list(self.ids(f" {canonical}")) + self.eos


def prompt_text(request: PlanRequest) -> str:
    """The whole short prompt as text (what ``include_prompt`` shows)."""
    lines = [task_line(request.instruction)]
    lines += [entry_line(n, e) for n, e in enumerate(request.history, start=1)]
    return "".join(lines) + state_line(request)
