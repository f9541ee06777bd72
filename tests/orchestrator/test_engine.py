"""The episode engine over fake services: Algorithm 1's loop, the monitor, the abort, the clocks."""

import asyncio

from schemas.planner import Feedback
from tests.orchestrator.conftest import run_episode, stack_task
from tests.orchestrator.fakes import FakeSim


def kinds(events, kind):
    return [e for e in events if e[0] == kind]


async def test_noise_free_stack_succeeds_without_violations(fake_stack, settings):
    stack = fake_stack()
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success, result.ended_reason
    assert result.ended_reason == "done"
    assert result.violations == []
    assert result.n_plans == len(result.steps) == 4
    assert result.n_planner_calls == 5  # the fifth answers Done
    assert [s.skill for s in result.steps] == [
        "Pick the red block",
        "Place the red block on the blue block",
        "Pick the green block",
        "Place the green block on the red block",
    ]
    # paper D: the constraints planned with step n are monitored while step n+1 runs
    assert result.steps[0].constraints == []
    assert result.steps[1].constraints == ["The robot is holding red block"]
    assert result.steps[2].constraints == ["The red block is on the blue block"]
    assert result.steps[3].constraints == ["The robot is holding green block", "The red block is on the blue block"]
    c = result.detector_confusion
    assert (c.fp, c.fn, c.tn) == (0, 0, 0) and c.tp > 0
    # pick 1.0 s, place 0.8 s (fake sim), no sim time spent planning in the fast clock
    assert abs(result.exec_time_s - 3.6) < 1e-6


async def test_own_release_is_not_a_violation(fake_stack, settings):
    events = []
    stack = fake_stack()
    _, result = await run_episode(stack_task(), stack.services(), settings, events)
    ended = kinds(events, "constraint_ended_by_skill")
    assert [e[2]["constraint"] for e in ended] == ["The robot is holding red block", "The robot is holding green block"]
    assert result.violations == []


async def test_violation_mid_skill_aborts_within_one_tick_and_recovers(fake_stack, settings):
    # the place of the red block runs 1.0-1.8 s with "holding red" monitored; it drops at 1.1 s
    events = []
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    _, result = await run_episode(stack_task(), stack.services(), settings, events)
    assert result.success, result.ended_reason
    [violation] = result.violations
    assert violation.constraint == "The robot is holding red block"
    assert violation.step_index == 2
    # ticks at 1.2 and 1.4 s answer "no": k = 2 raises at 1.4 s
    assert abs(violation.raised_at_s - 1.4) < 1e-6
    assert violation.ground_truth_satisfied is False
    assert abs(result.detection_times_s[0] - 0.3) < 1e-6
    # the sim received the abort at the violation's tick: the skill task was cancelled at once
    [aborted] = kinds(events, "skill_aborted")
    assert aborted[1] == violation.raised_at_s and aborted[2]["state"] == "aborted"
    assert "abort" in stack.sim.calls
    assert result.steps[1].outcome == "aborted_violation"
    assert len(result.abort_latencies_s) == 1 and result.abort_latencies_s[0] >= 0
    # the re-plan saw the violation in the history (Algorithm 1 line 8) and re-picked the red block
    replan = stack.planner.requests[2]
    assert replan.history[-1].feedback[0].kind == "violation"
    assert replan.history[-1].feedback[0].text == "The robot is not holding red block"
    assert result.steps[2].skill == "Pick the red block"
    # the recovery step runs without the broken constraint
    assert result.steps[2].constraints == []
    assert result.n_plans == len(result.steps) == 6


async def test_collapse_is_detected_and_the_stack_rebuilt(fake_stack, settings):
    # "red on blue" is monitored while the green block is picked (3.6-4.6 s... here 1.8-2.8 s); it collapses at 2.0 s
    stack = fake_stack(sim=FakeSim(collapse_at_s=[2.0]))
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success, result.ended_reason
    assert [v.constraint for v in result.violations] == ["The red block is on the blue block"]
    assert abs(result.detection_times_s[0] - 0.2) < 1e-6


async def test_normal_skill_end_stops_the_monitor(fake_stack, settings):
    events = []
    stack = fake_stack()
    _, result = await run_episode(stack_task(), stack.services(), settings, events)
    for step in result.steps:
        ticks = [e for e in kinds(events, "detector_tick") if e[2]["step"] == step.index]
        assert all(step.started_s - 1e-9 <= t[1] <= step.ended_s + 1e-9 for t in ticks)
    calls = stack.detector.calls
    await asyncio.sleep(0.05)
    assert stack.detector.calls == calls
    assert not [t for t in asyncio.all_tasks() if t.get_name().startswith(("skill-", "monitor-"))]


async def test_ensemble_of_two_ignores_a_single_no(fake_stack, settings):
    lie_once = lambda index, constraint: index == 3  # noqa: E731
    stack = fake_stack(lie=lie_once)
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success and result.violations == []
    assert result.detector_confusion.fn == 1  # the lie is counted: detected violated, truly satisfied

    stack = fake_stack(lie=lie_once)
    _, result = await run_episode(stack_task(ensemble_k=1), stack.services(), settings)
    assert len(result.violations) == 1
    assert result.violations[0].ground_truth_satisfied is True  # a false alarm
    assert result.detection_times_s == []


async def test_oracle_detector_is_exact(fake_stack, settings):
    events = []
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    _, result = await run_episode(stack_task(detector="oracle"), stack.services(), settings, events)
    assert result.success
    assert stack.detector.calls == 0
    assert result.detector_confusion.fp == result.detector_confusion.fn == 0
    # the block dropped at 1.1 s in the place: the two "no" of k = 2 (ticks 1.2, 1.4 s), then the
    # place's effect asked before the re-plan ("red on blue?": no), each a correct "violated"
    assert result.detector_confusion.tn == 3
    checks = [e for e in events if e[0] == "success_check"]
    assert [(e[2]["question"], e[2]["success"], e[2]["truth"]) for e in checks] == [
        ("The red block is on the blue block", False, False)
    ]


async def test_fast_clock_is_deterministic_per_seed(fake_stack, settings):
    results = []
    for _ in range(2):
        stack = fake_stack()
        _, result = await run_episode(stack_task(seed=11, disturbances={"drop_p": 0.5}), stack.services(), settings)
        results.append(result.model_dump(exclude={"wall_time_s", "abort_latencies_s", "violations"}))
    assert results[0] == results[1]


async def test_a_slow_planner_in_the_fast_clock_is_not_ended_by_the_wall_bound(fake_stack, settings):
    """The world waits while the planner thinks in the fast clock: a planner that answers, however
    slowly (a language model on a CPU), does not run the episode into its wall-clock bound."""
    settings = settings.model_copy(update={"episode_wall_margin_s": 0.5})
    stack = fake_stack()
    stack.planner.delay_s = 1.5  # three plan calls, 4.5 s: more than the 3 s limit + 0.5 s margin
    task = stack_task(task="pick_place", instruction="Pick the red block and place it in the fixture")
    episode, result = await run_episode(task.model_copy(update={"time_limit_s": 3.0}), stack.services(), settings)
    assert result.success, result.ended_reason
    assert result.wall_time_s > 3.5 and episode.wall_bound_s > result.wall_time_s


async def test_time_limit_ends_the_episode_as_failed(fake_stack, settings):
    stack = fake_stack()
    _, result = await run_episode(stack_task(time_limit_s=2.5), stack.services(), settings)
    assert not result.success
    assert result.ended_reason == "time_limit"
    assert result.steps[-1].outcome == "aborted_time_limit"
    assert abs(result.exec_time_s - 2.5) < 1e-6
    assert stack.sim.closed


async def test_realtime_clock_runs_the_same_logic(fake_stack, settings):
    settings = settings.model_copy(update={"realtime_rate": 4.0})
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    _, result = await run_episode(stack_task(clock="realtime"), stack.services(), settings)
    assert result.success, result.ended_reason
    assert [v.constraint for v in result.violations] == ["The robot is holding red block"]
    # after the drop: two monitor ticks (k = 2) if the place's monitor finds it, one answer if the
    # pick's step-end check does (k = 1), which one depends on where the load puts the pick's end;
    # the upper end depends on the machine's load too
    assert 0.0 < result.detection_times_s[0] < 2.0
    assert result.wall_time_s >= result.exec_time_s / 4.0 * 0.9


async def test_done_is_accepted_only_when_the_last_constraints_hold(fake_stack, settings):
    # 'Done' inherits "green on red", asked with the robot idle after the last place's end check
    # (the first question, answered right); the detector then misreads it twice, so the check
    # before 'Done' reports it broken on the step that ended and the planner re-plans
    asked = []

    def misread_twice(index: int, constraint: str) -> bool:
        if constraint != "The green block is on the red block":
            return False
        asked.append(index)
        return 2 <= len(asked) <= 3

    stack = fake_stack(lie=misread_twice)
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success, result.ended_reason
    [violation] = result.violations
    assert violation.constraint == "The green block is on the red block"
    assert violation.step_index == 4 and violation.aborted_at_s is None
    done_request = next(r for r in stack.planner.requests if r.history and r.history[-1].feedback)
    assert done_request.history[-1].step == "Place the green block on the red block"
    # the step had ended: an after-step report, as D.3's "[Detector: ...]"
    assert done_request.history[-1].feedback == [
        Feedback(kind="detector", text="The green block is not on the red block")
    ]
    assert [s.skill for s in result.steps[4:]] == ["Pick the green block", "Place the green block on the red block"]


async def test_one_no_at_a_steps_end_is_an_after_step_report(fake_stack, settings):
    # the last place's end check asks its written "green on red" once (k = 1, robot idle, as IM's
    # success question): one misread is reported, and the planner re-does the place
    asked = []

    def misread_once(index: int, constraint: str) -> bool:
        if constraint != "The green block is on the red block":
            return False
        asked.append(index)
        return len(asked) == 1

    stack = fake_stack(lie=misread_once)
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success, result.ended_reason
    [violation] = result.violations
    assert violation.constraint == "The green block is on the red block"
    assert violation.ground_truth_satisfied is True  # the price of k = 1: a false alarm, as IM's wrong "no"
    assert violation.step_index == 4 and violation.aborted_at_s is None
    request = next(r for r in stack.planner.requests if r.history and r.history[-1].feedback)
    assert request.history[-1].feedback == [Feedback(kind="detector", text="The green block is not on the red block")]


async def test_a_failed_skill_goes_into_the_history_with_the_sims_reason(fake_stack, settings):
    # the green block drops just before the last place releases it: the sim fails the place
    stack = fake_stack(sim=FakeSim(drop_at_s=[3.4]))
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success, result.ended_reason
    assert result.steps[3].outcome == "failed"
    after = stack.planner.requests[4]
    assert after.history[-1].feedback == [Feedback(kind="success", text="no, the robot is not holding the green block")]
    assert [s.skill for s in result.steps[4:]] == ["Pick the green block", "Place the green block on the red block"]


async def test_a_planner_that_keeps_choosing_a_refused_skill_is_stopped_with_the_reason(fake_stack, settings):
    # never the same refusal twice: the refused place is not offered again, and choosing it anyway
    # ends the episode with the reason instead of running into the step limit
    from schemas.planner import PlanResponse

    stack = fake_stack()

    @stack.planner.app.post("/v1/plan", include_in_schema=False)
    async def stubborn(body: dict) -> PlanResponse:  # noqa: ARG001
        return PlanResponse(
            backend="fake",
            model="fake",
            latency_ms=0,
            step="Place the red block on the blue block",
            done=False,
            constraints=[],
        )

    stack.planner.app.router.routes.insert(0, stack.planner.app.router.routes.pop())
    _, result = await run_episode(stack_task(), stack.services(), settings.model_copy(update={"max_steps": 5}))
    assert [s.outcome for s in result.steps] == ["failed"]
    assert result.ended_reason.startswith(
        "no alternative: 'Place the red block on the blue block' was refused by the sim in this state ("
    ) and result.ended_reason.endswith("and the planner chose it again")
    assert result.exec_time_s > 0  # the refusal cost a control cycle


async def test_each_step_is_monitored_with_the_active_set_of_the_plan_that_chose_it(fake_stack, settings):
    from schemas.planner import PlanRequest, PlanResponse
    from tests.orchestrator.fakes import plan_next

    stack = fake_stack()
    start_set = ["The blue block is on the table"]

    @stack.planner.app.post("/v1/plan", include_in_schema=False)
    async def with_a_start_set(body: PlanRequest) -> PlanResponse:
        stack.planner.requests.append(body)
        answer = plan_next(body)
        return answer.model_copy(update={"active_constraints": start_set}) if not body.history else answer

    stack.planner.app.router.routes.insert(0, stack.planner.app.router.routes.pop())
    episode, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success, result.ended_reason
    assert result.steps[0].constraints == start_set  # step 1 is monitored ("(0) Start", D.2)
    assert 1 in episode.recorder.tick_steps
    plans = [plan_next(r) for r in stack.planner.requests[1 : len(result.steps)]]
    assert [s.constraints for s in result.steps[1:]] == [p.active_constraints for p in plans]


async def test_a_violation_after_the_skill_grasped_tells_the_planner_the_block_is_held(fake_stack, settings):
    # the stack below collapses while "Pick the green block" lifts it: the sim keeps it held on abort
    stack = fake_stack(sim=FakeSim(collapse_at_s=[2.4]))
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success, result.ended_reason
    assert result.steps[2].outcome == "aborted_violation"
    after = stack.planner.requests[3]
    assert after.history[-1].feedback == [
        Feedback(kind="violation", text="The red block is not on the blue block"),
        Feedback(kind="detector", text="The robot is holding green block"),
    ]
    assert [s.skill for s in result.steps[3:]] == [
        "Place the green block on the table",
        "Pick the red block",
        "Place the red block on the blue block",
        "Pick the green block",
        "Place the green block on the red block",
    ]
