"""What the record claims is the ground truth's: a false alarm has no detection time, and an episode
whose goal is unmet never ends as 'done' or a success."""

from orchestrator.engine.context import StepContext
from orchestrator.engine.errors import ConstraintViolated
from orchestrator.engine.recorder import EpisodeRecorder
from orchestrator.main import create_app
from schemas.planner import PlanResponse
from schemas.sim import SimEvent
from services.common.testing import running_app
from tests.orchestrator.conftest import run_episode, stack_task
from tests.orchestrator.test_api import wait_status

HOLDING_RED = "The robot is holding red block"


def context(recorder: EpisodeRecorder, events: list) -> StepContext:
    return StepContext(
        session=None,
        observer=None,
        recorder=recorder,
        clock=None,
        emit=lambda kind, t, data: events.append((kind, data)),
        sim_time=lambda: 1.2,
        advance=None,
        idle=None,
        monitors=True,
        sim_step_s=0.01,
        detector_period_s=0.2,
        ensemble_k=2,
        max_consecutive_missed_ticks=3,
        max_missed_tick_share=1.0,
        task_id="t",
    )


def test_a_false_alarm_has_no_detection_time_and_leaves_the_misalignment_to_its_detection():
    recorder, events = EpisodeRecorder(), []
    recorder.sim_event(SimEvent(kind="drop", sim_time_s=1.0, object="red block"))
    ctx = context(recorder, events)
    # the ground truth has the constraint holding: a false alarm, though a drop is pending
    false_alarm = ConstraintViolated(HOLDING_RED, 1.2, 0.0, truth=True)
    assert ctx.violation_raised(1, false_alarm, feedback_kind="violation") is None
    assert events[-1][1]["detection_time_s"] is None and recorder.detection_times_s == []
    # the drop is still there for the violation that does detect it
    detection = ctx.violation_raised(
        1, ConstraintViolated(HOLDING_RED, 1.4, 0.0, truth=False), feedback_kind="violation"
    )
    assert abs(detection - 0.4) < 1e-9 and recorder.detection_times_s == [0.4]


def test_a_misalignment_handled_by_a_re_pick_is_not_what_a_later_violation_detects():
    # a collapse at 2.43 s that the plan repaired by picking the red block again without a
    # violation; the red block's second collapse at 7.20 s is detected at 7.70 s: 0.5 s, not 5.27 s
    recorder, events = EpisodeRecorder(), []
    recorder.sim_event(SimEvent(kind="collapse", sim_time_s=2.43, object="red block"))
    recorder.sim_event(SimEvent(kind="grasped", sim_time_s=3.0, object="red block"))
    recorder.sim_event(SimEvent(kind="collapse", sim_time_s=7.2, object="red block"))
    detection = context(recorder, events).violation_raised(
        5, ConstraintViolated("The red block is on the orange block", 7.7, 0.0, truth=False), feedback_kind="detector"
    )
    assert abs(detection - 0.5) < 1e-9 and recorder.detection_times_s == [0.5]
    assert len(recorder.misalignments) == 2 and recorder.pending_misalignments == []


def _says_done_at_once(stack) -> None:
    @stack.planner.app.post("/v1/plan", include_in_schema=False)
    async def done(body: dict) -> PlanResponse:  # noqa: ARG001
        return PlanResponse(backend="fake", model="fake", latency_ms=0, step="Done", done=True, constraints=[])

    stack.planner.app.router.routes.insert(0, stack.planner.app.router.routes.pop())


async def test_done_with_the_goal_unmet_is_no_success_and_not_reported_done(fake_stack, settings):
    stack = fake_stack()
    _says_done_at_once(stack)
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert not result.success
    assert result.ended_reason == "goal unmet: the policy ended (done) with the goal unmet in the ground truth"


async def test_a_task_whose_goal_is_unmet_is_failed_with_the_reason(fake_stack, settings):
    stack = fake_stack()
    _says_done_at_once(stack)
    app = create_app(settings, services=lambda request: stack.services())
    async with running_app(app) as client:
        r = await client.post("/v1/tasks", json={"task": "stack_in_order", "seed": 1})
        record = await wait_status(client, r.json()["id"], {"succeeded", "failed"})
    assert record["status"] == "failed" and record["error"].startswith("goal unmet")
