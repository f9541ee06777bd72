"""The fine-tuned planner reads slots, not names (services/planner/backends/hf/names.py)."""

from language.goals import parse_goal
from schemas.planner import Feedback, HistoryEntry, PlanRequest
from services.planner.backends.hf.names import Names
from services.planner.tasks import vocabulary


def _request(instruction: str, history: list[HistoryEntry] | None = None) -> PlanRequest:
    skills, constraints = vocabulary(parse_goal(instruction))
    return PlanRequest(
        instruction=instruction,
        scene=parse_goal(instruction).scene,
        admissible_skills=skills,
        admissible_constraints=constraints,
        history=history or [],
    )


def test_slots_follow_the_order_the_instruction_names_the_objects_in():
    names = Names.of_request(_request("Stack blocks in the order of teal, red, and gold"))
    hidden = names.hide("Stack blocks in the order of teal, red, and gold")
    assert hidden == "Stack blocks in the order of o1, o2, and o3"
    assert names.hide("Place the Gold block on the red block") == "Place the o3 block on the o2 block"


def test_two_palettes_of_the_same_goal_read_the_same():
    feedback = [Feedback(kind="violation", text="The robot is not holding {} block")]

    def hidden(colours: tuple[str, str, str]) -> PlanRequest:
        entry = HistoryEntry(
            step=f"Pick the {colours[1]} block",
            constraints=[f"The robot is holding {colours[1]} block"],
            feedback=[Feedback(kind=f.kind, text=f.text.format(colours[1])) for f in feedback],
        )
        request = _request(f"Stack blocks in the order of {', '.join(colours[:2])}, and {colours[2]}", [entry])
        return Names.of_request(request).hide_request(request)

    assert hidden(("red", "green", "blue")) == hidden(("navy", "teal", "maroon"))


def test_a_colour_that_is_also_a_food_of_the_request_hides_the_whole_box_name():
    objects = ["orange box", "orange", "green apple", "green box"]
    names = Names.of("Put the orange and the green apple on the plate", objects)
    text = "Go to orange box; Pick up orange; Put green apple on plate; Go to green box; Go to place a"
    hidden = names.hide(text)
    assert hidden == "Go to o3 box; Pick up o1; Put o2 on plate; Go to o4 box; Go to place a"
    assert names.show(hidden) == text


def test_places_distances_and_words_containing_a_colour_stay():
    names = Names.of("Stack blocks in the order of tan, red", ["tan block", "red block"])
    assert names.hide("Stand still; Place the tan block in the fixture; ordered") == (
        "Stand still; Place the o1 block in the fixture; ordered"
    )
    walk = Names.of_request(_request("Reach the finish line which is 12m in front of you"))
    assert walk.hide("Go forward 12m") == "Go forward 12m"


def test_grounding_candidates_are_hidden_with_the_instruction():
    candidates = ["Pick the cyan block and place it in the fixture", "Pick the red block and place it in the fixture"]
    names = Names.of_candidates("grab the cyan one and drop it in the fixture", candidates)
    assert names.hide("grab the cyan one and drop it in the fixture") == "grab the o1 one and drop it in the fixture"
    assert [names.hide(c) for c in candidates] == [
        "Pick the o1 block and place it in the fixture",
        "Pick the o2 block and place it in the fixture",
    ]


def test_grounding_hides_numbers_by_value_in_the_order_the_instruction_names_them():
    candidates = [
        "Reach the finish line which is 9m in front of you",
        "Reach the finish line which is 12m in front of you",
        "Reach the finish line which is 15m in front of you",
    ]
    for instruction in ("Walk 12 m to the finish line", "walk to the finish, 12.0m ahead"):
        names = Names.of_candidates(instruction, candidates)
        assert "n1" in names.hide(instruction) and "12" not in names.hide(instruction)
        assert [names.hide(c) for c in candidates] == [
            "Reach the finish line which is n2m in front of you",
            "Reach the finish line which is n1m in front of you",
            "Reach the finish line which is n3m in front of you",
        ]
        assert names.show(names.hide(candidates[0])) == candidates[0]
    slot_digits = Names.of_candidates(
        "Put red in the fixture, 2 times", ["Pick the red block and place it in the fixture"]
    )
    assert slot_digits.hide("Place the red block on the o2 block, 2 m") == "Place the o1 block on the o2 block, n1 m"


def test_the_model_reads_only_the_objects_its_task_names():
    """The sim's scene has spare blocks; the fine-tuned model learnt on the task's own objects, so
    the skills and constraints naming a spare block are left out of what it reads."""
    from services.planner.backends.hf.names import Hidden

    instruction = "Stack blocks in the order of blue, and red"
    skills, constraints = vocabulary(parse_goal("Stack blocks in the order of blue, red, and pink"))
    request = PlanRequest(
        instruction=instruction, scene="tabletop", admissible_skills=skills, admissible_constraints=constraints
    )
    hidden = Hidden.of(request)
    assert "Pick the pink block" in skills and "Place the red block on the pink block" in skills
    assert hidden.request.admissible_skills == ["Pick the o1 block", "Pick the o2 block"] + [
        s for s in hidden.request.admissible_skills if s.startswith("Place")
    ]
    assert not any("o3" in text for text in hidden.request.admissible_skills + hidden.request.admissible_constraints)
    assert hidden.skill("Place the o2 block on the o1 block") == "Place the red block on the blue block"
    assert "The robot is holding red block" in hidden.constraints(["The robot is holding o2 block"])


def test_renumbered_slots_keep_each_object_behind_one_slot_and_reach_every_number():
    """Training renumbers slots at random (``--renumber``) so no number stands for a place in the
    task: each object still has one slot of its own, the kind stays, and over draws the first-named
    object reads every number up to the span, the fifth food's ``o5`` included."""
    import random

    from services.planner.backends.hf.names import RENUMBER_SPAN

    names = Names.of("Put the orange and the green apple on the plate", ["orange box", "orange", "green apple"])
    rng = random.Random(0)
    firsts = set()
    for _ in range(200):
        renumbered = names.renumbered(rng)
        assert renumbered.slots.keys() == names.slots.keys()
        assert len(set(renumbered.slots.values())) == len(names.slots)
        assert renumbered.slots["orange box"].endswith(" box")
        text = "Go to orange box; Put green apple on plate"
        assert renumbered.show(renumbered.hide(text)) == text
        firsts.add(renumbered.slots["orange"])
    assert firsts == {f"o{n}" for n in range(1, RENUMBER_SPAN + 1)}
