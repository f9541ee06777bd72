"""Each baseline is a small policy over the same engine (5.1, 5.2.3)."""

from tests.orchestrator.conftest import run_episode, stack_task
from tests.orchestrator.fakes import FakeSim

PICK_PLACE = {"task": "pick_place", "instruction": "Pick the red block and place it in the fixture"}


async def test_saycan_plans_once_and_runs_open_loop(fake_stack, settings):
    stack = fake_stack()
    _, result = await run_episode(stack_task(policy="saycan"), stack.services(), settings)
    assert result.success and result.ended_reason == "plan_complete"
    assert result.n_planner_calls == 1 and result.n_plans == 4
    assert stack.detector.calls == 0

    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))  # a drop it never notices
    _, result = await run_episode(stack_task(policy="saycan"), stack.services(), settings)
    assert not result.success and result.violations == []
    assert result.steps[1].outcome == "failed"


async def test_repeat_retries_a_pick_place_until_the_success_detector_says_yes(fake_stack, settings):
    events = []
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    _, result = await run_episode(stack_task(**PICK_PLACE, policy="repeat"), stack.services(), settings, events)
    assert result.success, result.ended_reason
    assert result.n_planner_calls == 1
    assert [s.skill for s in result.steps] == ["Pick the red block", "Place the red block in the fixture"] * 2
    assert [e[2]["success"] for e in events if e[0] == "success_check"] == [False, True]


async def test_repeat_cannot_repair_a_collapse_below_the_repeated_unit(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(collapse_at_s=[2.0]))  # red falls off blue while green is picked
    _, result = await run_episode(stack_task(policy="repeat"), stack.services(), settings)
    assert not result.success  # Figure 5: the baseline repeats the last step and fails


async def test_inner_monologue_replans_after_each_step_with_feedback(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    _, result = await run_episode(stack_task(policy="inner_monologue"), stack.services(), settings)
    assert result.success, result.ended_reason
    assert result.violations == []  # no monitor: the drop is seen only after the step ends
    feedback = stack.planner.requests[2].history[-1].feedback
    assert [f.kind for f in feedback] == ["success", "scene"]
    # the place failed in the sim: IM is told the sim's reason, as every policy is, not a detector's guess
    assert feedback[0].text == "no, the robot is not holding the red block"
    assert result.steps[1].outcome == "failed" and result.steps[2].skill == "Pick the red block"
    assert stack.detector.calls > 0
    succeeded = stack.planner.requests[1].history[-1].feedback  # after the pick, which ran: the success detector
    assert succeeded[0].kind == "success" and succeeded[0].text in ("yes", "no")


async def test_im_oracle_takes_its_feedback_from_the_ground_truth(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    _, result = await run_episode(stack_task(policy="im_oracle"), stack.services(), settings)
    assert result.success
    assert stack.detector.calls == 0
    scene = stack.planner.requests[2].history[-1].feedback[1].text
    assert "The red block is on the table" in scene


async def test_periodic_replans_every_period_aborting_the_skill(fake_stack, settings):
    events = []
    stack = fake_stack()
    _, result = await run_episode(
        stack_task(policy="periodic", replan_period_s=1.5), stack.services(), settings, events
    )
    assert result.success, result.ended_reason
    interrupted = [s for s in result.steps if s.outcome == "aborted_replan"]
    assert interrupted and abs(interrupted[0].ended_s - 1.5) < 1e-6
    history = stack.planner.requests[-1].history
    assert all(entry.feedback[-1].kind == "scene" for entry in history)
    cut = history[interrupted[0].index - 1]
    assert cut.feedback[0].kind == "success" and cut.feedback[0].text == "no"


async def test_doremi_beats_the_drop_faster_than_inner_monologue(fake_stack, settings):
    times = {}
    for policy in ("doremi", "inner_monologue"):
        stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
        _, result = await run_episode(stack_task(policy=policy), stack.services(), settings)
        assert result.success
        times[policy] = result.exec_time_s
    assert times["doremi"] < times["inner_monologue"]  # immediate abort instead of a finished, failed place


async def test_doremi_asks_a_violated_place_for_its_effect_once_the_dropped_block_can_have_landed(fake_stack, settings):
    """Asked while the dropped block still falls, "is it in the fixture?" would be "no" for a block
    about to land there: the effect check waits DROP_SETTLE_S after the violation (step_checks)."""
    from orchestrator.policies.step_checks import DROP_SETTLE_S

    events = []
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    spec = stack_task(**PICK_PLACE, policy="doremi")
    _, result = await run_episode(spec, stack.services(), settings, events)
    assert result.success, result.ended_reason
    violation = result.violations[0]
    assert [s.skill for s in result.steps if s.index == violation.step_index] == ["Place the red block in the fixture"]
    asked = [t for kind, t, data in events if kind == "success_check" and data["question"].endswith("in the fixture")]
    first_no_s = violation.raised_at_s - (spec.ensemble_k - 1) * spec.detector_period_s  # the drop first seen
    assert asked and asked[0] >= first_no_s + DROP_SETTLE_S - 1e-6 > violation.raised_at_s


async def test_doremi_believes_a_violated_effect_only_once_the_object_left_the_hand(fake_stack, settings):
    """The room's failure (docs/results.md, "Table 2, learned detector room-v5"): two wrong "not
    holding" answers abort a place with the block still in the hand, and the effect check's
    "yes, it is in the fixture" for the block held above it would send the planner to "Done". The
    effect is believed only when a fresh frame also says the block left the hand (step_checks)."""
    lies = {"holding": 2}
    stack = None

    def lie(index: int, constraint: str) -> bool:
        world = next(iter(stack.sim.worlds.values()))
        placing = world.skill.state == "running" and world.skill.skill.startswith("Place")
        if constraint == "The robot is holding red block" and placing and world.progress > 0.3 and lies["holding"]:
            lies["holding"] -= 1
            return True
        return constraint == "The red block is in the fixture" and world.held == "red block"

    events = []
    stack = fake_stack(lie=lie)
    _, result = await run_episode(stack_task(**PICK_PLACE, policy="doremi"), stack.services(), settings, events)
    assert [v.ground_truth_satisfied for v in result.violations][:1] == [True]  # the wrong violation happened
    checks = [(data["question"], data["success"]) for kind, _, data in events if kind == "success_check"]
    assert ("The red block is in the fixture", True) in checks  # the wrong "yes" was given …
    assert ("The robot is holding red block", True) in checks  # … and the fresh frame contradicted it
    assert result.success, result.ended_reason  # so the block was placed, not left in the hand
