"""The fault policy: timeouts, error answers and dropped connections of each service (respx in front of the fakes)."""

import httpx

from orchestrator.clients.base import OVERLOADED
from orchestrator.stack import CallPolicy, clients_over
from tests.orchestrator.conftest import FAST_RETRY, FaultyService, run_episode, stack_task
from tests.orchestrator.fakes import FakeSim

FAULT_POLICY = CallPolicy.uniform(0.2, FAST_RETRY)
ERROR_500 = httpx.Response(500, json={"title": "Internal server error", "status": 500, "detail": "boom"})
ERROR_502 = httpx.Response(502, json={"title": "Upstream LLM error", "status": 502, "detail": "unusable reply"})
ERROR_503 = httpx.Response(503, json={"title": "Service not ready", "status": 503, "detail": "backend is loading"})


def faulty_planner(stack):
    svc = FaultyService(stack.planner.app, "planner")
    return svc, {"planner": clients_over({"planner": svc.client}, FAULT_POLICY).planner}


def faulty_detector(stack):
    svc = FaultyService(stack.detector.app, "detector")
    return svc, {"detector": clients_over({"detector": svc.client}, FAULT_POLICY).detector}


def faulty_sim(stack):
    svc = FaultyService(stack.sim.app, "sim")
    return svc, {"sim": clients_over({"sim": svc.client}, FAULT_POLICY).sim}


async def test_planner_503_and_dropped_connection_are_retried(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_planner(stack)
    svc.fail("POST", "/v1/plan$", ERROR_503, httpx.RemoteProtocolError("dropped"))
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert result.success, result.ended_reason
    assert clients["planner"].retries_done == 2


async def test_planner_timeout_is_not_resent(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_planner(stack)
    svc.fail("POST", "/v1/plan$", "hang")
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert not result.success
    assert result.ended_reason.startswith("planner failure") and "timeout 0.2 s" in result.ended_reason
    assert clients["planner"].retries_done == 0
    assert len(stack.planner.requests) == 0, "the generation that timed out was not sent again"


async def test_planner_500_and_502_are_not_retried(fake_stack, settings):
    for error in (ERROR_500, ERROR_502):
        stack = fake_stack()
        svc, clients = faulty_planner(stack)
        svc.fail("POST", "/v1/plan$", error)
        _, result = await run_episode(stack_task(), stack.services(**clients), settings)
        assert f"HTTP {error.status_code}" in result.ended_reason
        assert clients["planner"].retries_done == 0


async def test_planner_failing_for_good_fails_the_episode_with_the_reason(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_planner(stack)
    svc.fail("POST", "/v1/plan$", *[ERROR_503] * 3)
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert not result.success
    assert result.ended_reason.startswith("planner failure") and "after 2 retries" in result.ended_reason
    assert stack.sim.closed  # the session is closed all the same


async def test_planner_4xx_is_not_retried(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_planner(stack)
    svc.fail(
        "POST",
        "/v1/plan$",
        httpx.Response(
            422, json={"title": "Request validation failed", "status": 422, "detail": "history.0.step: too long"}
        ),
    )
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert "HTTP 422" in result.ended_reason and "history.0.step" in result.ended_reason
    assert clients["planner"].retries_done == 0


async def test_detector_blip_is_retried_within_the_tick(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    svc, clients = faulty_detector(stack)
    svc.fail("POST", "/v1/detect", ERROR_503, httpx.ReadError("reset"))
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert result.success and result.missed_ticks == 0
    assert len(result.violations) == 1


async def test_detector_missed_ticks_are_counted_logged_and_never_pass(fake_stack, settings):
    # the drop at 1.1 s; the ticks at 1.2 s and 1.4 s get no answer (3 attempts each), so the
    # violation is raised by the two answered ticks after them, at 1.6 and 1.8 s... the skill ends at 1.8
    events = []
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    svc, clients = faulty_detector(stack)
    svc.fail("POST", "/v1/detect", *[httpx.RemoteProtocolError("dropped")] * 3, *[ERROR_503] * 3)
    _, result = await run_episode(stack_task(), stack.services(**clients), settings, events)
    assert result.missed_ticks == 2
    missed = [e for e in events if e[0] == "detector_tick_missed"]
    assert len(missed) == 2 and "after 2 retries" in missed[0][2]["reason"]
    assert result.success


async def test_an_overloaded_detector_is_not_retried_and_its_tick_is_missed_never_passed(fake_stack, settings):
    # the detector's queue is full at the tick after the drop: that tick is missed at once (a retry
    # would only add to the queue), the streak of "no" is neither reset nor advanced by it
    events = []
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    svc, clients = faulty_detector(stack)
    overloaded = httpx.Response(
        503,
        headers={"Retry-After": "1"},
        json={"type": OVERLOADED, "title": "Detector overloaded", "status": 503, "detail": "64 frames are waiting"},
    )
    svc.fail("POST", "/v1/detect", *["pass"] * 6, overloaded)
    _, result = await run_episode(stack_task(), stack.services(**clients), settings, events)
    assert clients["detector"].retries_done == 0
    assert result.missed_ticks == 1
    missed = [e for e in events if e[0] == "detector_tick_missed"]
    assert len(missed) == 1 and "Detector overloaded" in missed[0][2]["reason"]
    assert len(result.violations) == 1 and result.success


async def test_an_episode_missing_a_third_of_its_ticks_ends_failed_as_monitored_blind(fake_stack, settings):
    # never two misses in a row (far from max_consecutive_missed_ticks), but a third of the ticks unseen
    stack = fake_stack()
    svc, clients = faulty_detector(stack)
    overloaded = httpx.Response(503, headers={"Retry-After": "1"}, json={"type": OVERLOADED, "status": 503})
    svc.fail("POST", "/v1/detect", *(["pass", "pass", overloaded] * 100))
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert not result.success
    assert result.ended_reason.startswith("monitored blind"), result.ended_reason
    assert "max_missed_tick_share=0.1" in result.ended_reason
    assert result.missed_ticks / (result.missed_ticks + result.detector_ticks) > 0.1
    # the same misses under a share that allows them: the episode succeeds
    stack = fake_stack()
    svc, clients = faulty_detector(stack)
    svc.fail("POST", "/v1/detect", *(["pass", "pass", overloaded] * 100))
    lenient = settings.model_copy(update={"max_missed_tick_share": 0.5})
    _, result = await run_episode(stack_task(), stack.services(**clients), lenient)
    assert result.success and result.missed_ticks > 0, result.ended_reason


async def test_detector_down_fails_the_episode(fake_stack, settings):
    # the first call (the pick's end check, robot idle) goes through; the detector then goes down
    # while the place (0.8 s, four ticks) runs monitored: three misses fail the episode and the
    # running place is aborted
    settings = settings.model_copy(update={"max_consecutive_missed_ticks": 3})
    stack = fake_stack()
    svc, clients = faulty_detector(stack)
    svc.fail("POST", "/v1/detect", "pass", *[ERROR_500] * 100)
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert not result.success
    assert result.ended_reason.startswith("detector unavailable")
    assert result.missed_ticks == settings.max_consecutive_missed_ticks
    calls = stack.sim.calls
    assert "abort" in calls and calls.index("abort") > calls.index("skill:Place the red block on the blue block")


async def test_detector_down_with_the_robot_idle_fails_the_episode(fake_stack, settings):
    # down from the first call: the pick's end check (nothing running, nothing to abort) fails it
    stack = fake_stack()
    svc, clients = faulty_detector(stack)
    svc.fail("POST", "/v1/detect", *[ERROR_500] * 100)
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert not result.success
    assert result.ended_reason.startswith("detector unavailable")
    assert result.missed_ticks == settings.max_consecutive_missed_ticks
    assert [s.skill for s in result.steps] == ["Pick the red block"] and "abort" not in stack.sim.calls


async def test_detector_warnings_are_logged_once_and_kept_in_the_result(fake_stack, settings, caplog):
    events = []
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    warning = "model m was trained on room frames only; its answers on tabletop frames are untested"
    stack.detector.warnings = [warning]
    with caplog.at_level("WARNING", logger="doremi.orchestrator.episode"):
        _, result = await run_episode(stack_task(), stack.services(), settings, events)
    assert stack.detector.calls > 5, "the warning came with every answer"
    assert result.detector_warnings == [warning]
    assert [e[2] for e in events if e[0] == "detector_warning"] == [{"warning": warning}]
    assert sum(warning in r.getMessage() for r in caplog.records) == 1
    assert result.success, "a warning alone changes nothing about the episode"
    assert result.detector_models == ["fake/fake at violation confidence 0.5"], "which model answered, once"


async def test_sim_step_500_fails_the_episode_and_is_not_resent(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_sim(stack)
    svc.fail("POST", "/step$", ERROR_500)
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert not result.success
    assert result.ended_reason.startswith("sim failure") and "step" in result.ended_reason
    assert clients["sim"].retries_done == 0
    world = next(iter(stack.sim.worlds.values()))
    assert world.steps == 0  # the failed step never reached the world; nothing was re-sent
    assert stack.sim.closed


async def test_sim_step_timeout_fails_the_episode(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_sim(stack)
    svc.fail("POST", "/step$", "hang")
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert result.ended_reason.startswith("sim failure") and "Timeout" in result.ended_reason


async def test_sim_reads_are_retried_and_a_refused_connection_is_safe_to_resend(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    svc, clients = faulty_sim(stack)
    svc.fail("GET", "/frame$", ERROR_503, httpx.ReadError("reset"))
    svc.fail("POST", "/step$", httpx.ConnectError("refused"))
    svc.fail("POST", "/abort$", httpx.RemoteProtocolError("dropped"))
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert result.success, result.ended_reason
    assert clients["sim"].retries_done == 4


async def test_skill_start_with_a_lost_answer_reads_the_state_back(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_sim(stack)

    async def started_then_lost(request):
        await svc.asgi.handle_async_request(request)  # the sim starts the skill...
        raise httpx.ReadError("connection reset")  # ...and the answer is lost

    svc.router.routes.clear()
    svc.router.post(path__regex="/skill$").mock(
        side_effect=[started_then_lost, svc._handle, svc._handle, svc._handle, svc._handle, svc._handle]
    )
    svc.router.route().mock(side_effect=svc._handle)
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert result.success, result.ended_reason
    assert stack.sim.calls.count("skill:Pick the red block") == 1


async def test_a_sim_that_refuses_the_session_fails_the_episode_with_the_reason(fake_stack, settings):
    stack = fake_stack()
    svc, clients = faulty_sim(stack)
    svc.fail(
        "POST",
        "/v1/sessions$",
        httpx.Response(429, json={"title": "Too many sessions", "status": 429, "detail": "16 sessions are open"}),
    )
    _, result = await run_episode(stack_task(), stack.services(**clients), settings)
    assert not result.success and result.steps == []
    assert result.ended_reason.startswith("sim failure") and "16 sessions are open" in result.ended_reason


async def test_auto_frame_camera_follows_the_detector_model_and_the_scene(fake_stack, settings):
    from orchestrator.engine.observe import choose_camera

    stack = fake_stack()
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success and set(stack.sim.frame_cameras) == {"front"}, (
        "a model that names no camera gets the front one"
    )
    stack = fake_stack()
    stack.detector.camera = "front+wrist"
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert result.success and set(stack.sim.frame_cameras) == {"front+wrist"}
    stack = fake_stack()
    stack.detector.camera = "front+wrist"
    _, result = await run_episode(stack_task(), stack.services(), settings.model_copy(update={"frame_camera": "wrist"}))
    assert set(stack.sim.frame_cameras) == {"wrist"}, "a configured camera wins over the model's"
    room = ["first_person", "third_person"]
    assert choose_camera("auto", room, "front+wrist") == choose_camera("front", room) == "first_person"
    assert choose_camera("auto", ["front", "wrist"], None) == "front"
    assert choose_camera("front+ceiling", ["front", "wrist"]) == "front"
