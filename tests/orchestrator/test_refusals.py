"""Never the same refusal twice: a skill the sim refused (or a violation cancelled) is not re-issued
unchanged in the same state, and the episode ends with the reason when no alternative is left."""

from orchestrator.clients import HttpPlannerClient
from orchestrator.engine.refusals import RefusalMemory
from services.common.testing import running_app
from services.planner.config import PlannerSettings
from services.planner.main import create_app
from tests.orchestrator.conftest import FAST_RETRY, run_episode, stack_task
from tests.orchestrator.fakes import FakeSim

REASON = "the red block is out of reach"


async def test_a_refused_skill_is_not_offered_again_and_the_episode_ends_with_the_reason(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(refuse={"Pick the red block": REASON}))
    _, result = await run_episode(stack_task(detector="oracle"), stack.services(), settings)
    picks = [c for c in stack.sim.calls if c == "skill:Pick the red block"]
    assert picks == ["skill:Pick the red block"], "asked of the sim once, never again in the same state"
    assert [s.outcome for s in result.steps] == ["failed"]
    assert result.ended_reason == (
        f"no alternative: 'Pick the red block' was refused by the sim in this state ({REASON}), "
        "and the planner chose it again"
    )
    assert not result.success
    assert "Pick the red block" not in stack.planner.requests[-1].admissible_skills, "not offered after the refusal"
    assert "Pick the red block" in stack.planner.requests[0].admissible_skills


async def test_the_symbolic_planner_finds_no_other_step_and_the_episode_says_so(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(refuse={"Pick the red block": REASON}))
    async with running_app(create_app(PlannerSettings(backend="symbolic"))) as http:
        planner = HttpPlannerClient(http, timeout_s=5.0, retry=FAST_RETRY)
        _, result = await run_episode(stack_task(detector="oracle"), stack.services(planner=planner), settings)
    assert [c for c in stack.sim.calls if c.startswith("skill:")] == ["skill:Pick the red block"]
    assert result.ended_reason.startswith(
        f"no alternative: 'Pick the red block' was refused by the sim in this state ({REASON}), "
        "and the planner has no other step ("
    )
    assert "not an admissible skill" in result.ended_reason


def test_a_refusal_is_forgotten_once_the_world_changes():
    memory = RefusalMemory()
    memory.refused("Pick the red block", REASON)
    assert memory.barred("Pick the red block", ["The robot is holding blue block"]) is not None, "whatever is monitored"
    assert memory.refused_skills() == {"Pick the red block"}
    memory.world_changed()
    assert memory.barred("Pick the red block", []) is None and memory.refused_skills() == set()


def test_a_cancelled_step_is_barred_only_with_the_same_monitored_set():
    memory = RefusalMemory()
    memory.cancelled("Place the red block on the blue block", ["The robot is holding red block"], "holding")
    assert memory.barred("Place the red block on the blue block", ["The robot is holding red block"]) is not None
    assert memory.barred("Place the red block on the blue block", []) is None, "re-planned with another set"
    assert memory.refused_skills() == set(), "a cancelled skill stays admissible"


async def test_a_step_cancelled_by_a_violation_is_not_run_again_unchanged_in_the_same_state(fake_stack, settings):
    from schemas.planner import PlanResponse

    stack = fake_stack()

    @stack.planner.app.post("/v1/plan", include_in_schema=False)
    async def stubborn(body: dict) -> PlanResponse:  # noqa: ARG001
        # monitored by a constraint that does not hold: the monitor cancels the pick before it grasps
        return PlanResponse(
            backend="fake",
            model="fake",
            latency_ms=0,
            step="Pick the green block",
            done=False,
            constraints=[],
            active_constraints=["The robot is holding red block"],
        )

    stack.planner.app.router.routes.insert(0, stack.planner.app.router.routes.pop())
    _, result = await run_episode(stack_task(), stack.services(), settings)
    assert [s.outcome for s in result.steps] == ["aborted_violation"]
    assert result.ended_reason == (
        "no alternative: 'Pick the green block' was cancelled in this state by a violation (constraint violated: "
        "The robot is holding red block), and the planner chose it again"
    )
