"""The recorded planning states behind the agreement benchmark."""

from collections import Counter

from services.planner import states as recorded
from services.planner.backends.symbolic import SymbolicPlanner
from services.planner.config import PlannerSettings


def test_recorded_states_cover_every_family_and_the_states_after_misalignments():
    states = recorded.load()
    assert len(states) >= 200
    families = Counter(s.family for s in states)
    assert set(families) == {"stack_in_order", "pick_place", "obstacle_avoidance", "move_box", "prepare_food"}
    after = Counter(s.family for s in states if s.after_misalignment)
    assert set(after) == set(families)


async def test_recording_is_reproducible_and_matches_the_file():
    fresh = await recorded.record()
    assert [s.to_json() for s in fresh] == [s.to_json() for s in recorded.load()]


async def test_symbolic_answers_every_recorded_state_as_recorded():
    planner = SymbolicPlanner(PlannerSettings(backend="symbolic"))
    for state in recorded.load():
        assert (await planner.plan(state.request)).step == state.expected_step
