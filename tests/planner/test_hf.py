"""The hf backend end to end on a tiny random causal LM built here (real loading code)."""

import pytest
import torch

from language.goals import parse_goal
from schemas.planner import PlanRequest
from services.common.testing import running_app
from services.planner.backends.hf.loading import packaged_smollm2, resolve_source
from services.planner.backends.hf.scoring import score_without_cache
from services.planner.config import PlannerSettings
from services.planner.main import create_app
from services.planner.prompt import DONE, render_task, static_prefix
from services.planner.tasks import vocabulary
from tests.planner.tiny_lm import INSTRUCTIONS, build_tiny_lm


@pytest.fixture(scope="module")
def tiny_lm_dir(tmp_path_factory):
    return build_tiny_lm(tmp_path_factory.mktemp("tiny-lm"))


@pytest.fixture(scope="module")
def planner(tiny_lm_dir):
    from services.planner.backends.hf import HFPlanner

    return HFPlanner(PlannerSettings(backend="hf", hf_model=str(tiny_lm_dir), hf_candidate_batch=7))


def request_for(instruction: str, history=()) -> PlanRequest:
    task = parse_goal(instruction)
    skills, constraints = vocabulary(task)
    return PlanRequest(
        instruction=instruction,
        scene=task.scene,
        admissible_skills=skills,
        admissible_constraints=constraints,
        history=list(history),
    )


async def test_plan_picks_the_argmax_of_the_scores(planner):
    answer = await planner.plan(request_for(INSTRUCTIONS[0]))
    request = request_for(INSTRUCTIONS[0])
    assert [s.skill for s in answer.scores] == request.admissible_skills + [DONE]
    best = max(answer.scores, key=lambda s: s.logprob)
    assert answer.step == best.skill
    assert all(s.logprob < 0 for s in answer.scores)
    assert answer.backend == "hf" and answer.model == planner.model_id


async def test_scores_are_the_summed_token_logprobs_of_each_skill(planner):
    request = request_for(INSTRUCTIONS[1])
    answer = await planner.plan(request)
    tok, model = planner.tokenizer, planner.model
    prompt_ids = (
        tok(static_prefix(request.scene))["input_ids"]
        + tok(render_task(request.instruction, []), add_special_tokens=False)["input_ids"]
    )
    skill = request.admissible_skills[0]
    cand = tok(planner.candidate_text(skill), add_special_tokens=False)["input_ids"]
    with torch.inference_mode():
        logits = model(input_ids=torch.tensor([prompt_ids + cand])).logits[0].float()
    logprobs = torch.log_softmax(logits, dim=-1)
    expected = sum(logprobs[len(prompt_ids) - 1 + j, t].item() for j, t in enumerate(cand))
    assert answer.scores[0].logprob == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("instruction", INSTRUCTIONS)
def test_reusing_the_prefix_kv_cache_gives_the_same_scores(planner, instruction):
    request = request_for(instruction)
    state = planner.prompt_state(request)
    cached = [score for _, score, _ in planner.score(request, state)]
    tok = planner.tokenizer
    prompt_ids = (
        tok(static_prefix(request.scene))["input_ids"]
        + tok(render_task(request.instruction, []), add_special_tokens=False)["input_ids"]
    )
    candidates = [
        tok(planner.candidate_text(s), add_special_tokens=False)["input_ids"]
        for s in request.admissible_skills + [DONE]
    ]
    uncached = score_without_cache(planner.model, prompt_ids, candidates, planner._pad_id)
    assert cached == pytest.approx(uncached, abs=1e-4)


@pytest.mark.parametrize("seed", range(4))
async def test_constrained_decoding_only_yields_admissible_phrases(tiny_lm_dir, tmp_path, seed):
    from services.planner.backends.hf import HFPlanner

    folder = build_tiny_lm(tmp_path / "lm", seed=seed + 1)
    hf = HFPlanner(PlannerSettings(backend="hf", hf_model=str(folder)))
    for instruction in INSTRUCTIONS:
        request = request_for(instruction)
        step, _, step_ids = max(hf.score(request, hf.prompt_state(request)), key=lambda item: item[1])
        constraints = hf.constraints(request, hf.prompt_state(request), step_ids)
        assert set(constraints) <= set(request.admissible_constraints)
        assert len(constraints) == len(set(constraints)) <= hf.settings.hf_max_constraints


class _Biased(torch.nn.Module):
    """Wraps a model and adds a bias to chosen token logits (to steer the grammar's branches)."""

    def __init__(self, model, bias: dict[int, float]) -> None:
        super().__init__()
        self.inner = model
        self.bias = torch.zeros(model.config.vocab_size)
        for token, value in bias.items():
            self.bias[token] = value

    @property
    def device(self):
        return self.inner.device

    def forward(self, **kwargs):
        out = self.inner(**kwargs)
        out.logits = out.logits + self.bias
        return out


def test_decoding_writes_several_phrases_joined_by_separators(planner):
    from services.planner.backends.hf.constrained import DecodeLimits, PhraseTrie, decode_constraints
    from services.planner.backends.hf.scoring import run_prefix

    request = request_for(INSTRUCTIONS[0])
    phrases = request.admissible_constraints
    trie = PhraseTrie(phrases, [planner._ids(f" {p}") for p in phrases])
    biased = _Biased(planner.model, {planner._separator[0]: 50.0, planner._end[0]: -50.0})
    state = run_prefix(biased, planner._ids("Task: x. (1) Pick the red block, [Constraint:"))
    out = decode_constraints(
        biased, state, trie, planner._separator, planner._end, DecodeLimits(max_items=3, max_tokens=200)
    )
    assert len(out) == 3 and len(set(out)) == 3 and set(out) <= set(phrases)


def test_decoding_an_end_first_gives_no_constraints(planner):
    from services.planner.backends.hf.constrained import DecodeLimits, PhraseTrie, decode_constraints
    from services.planner.backends.hf.scoring import run_prefix

    phrases = ["The robot is holding red block"]
    trie = PhraseTrie(phrases, [planner._ids(f" {p}") for p in phrases])
    biased = _Biased(planner.model, {planner._end[0]: 50.0})
    state = run_prefix(biased, planner._ids("Task: x. (1) Turn right, [Constraint:"))
    assert decode_constraints(biased, state, trie, planner._separator, planner._end, DecodeLimits(4, 50)) == []


async def test_hf_service_end_to_end(tiny_lm_dir):
    settings = PlannerSettings(backend="hf", hf_model=str(tiny_lm_dir))
    async with running_app(create_app(settings)) as client:
        request = request_for(INSTRUCTIONS[3])
        r = await client.post("/v1/plan", json=request.model_dump())
        assert r.status_code == 200
        data = r.json()
        assert data["step"] in request.admissible_skills + [DONE]
        assert set(data["constraints"]) <= set(request.admissible_constraints)
        assert len(data["scores"]) == len(request.admissible_skills) + 1
        ready = (await client.get("/readyz")).json()
        assert ready["backend"] == "hf"
        assert ready["plan_timeout_s"] == 600.0, "a CPU language model asks clients for a long plan budget"


async def test_a_missing_model_leaves_the_service_unready_with_the_reason(tmp_path):
    app = create_app(PlannerSettings(backend="hf", hf_model=str(tmp_path / "no-such-model")))
    async with running_app(app, wait_ready=False) as client:
        await app.state.load_task
        r = await client.get("/readyz")
        assert r.status_code == 503 and "no-such-model" in r.json()["detail"]
        r = await client.post("/v1/plan", json=request_for(INSTRUCTIONS[0]).model_dump())
        assert r.status_code == 503


def test_packaged_smollm2_resolves_to_its_gguf_file():
    source = packaged_smollm2()
    assert source.gguf_file.endswith(".gguf")
    assert resolve_source(PlannerSettings()).gguf_file == source.gguf_file


def test_scoring_leaves_the_prompt_cache_as_it_was(planner):
    request = request_for(INSTRUCTIONS[0])
    state = planner.prompt_state(request)
    first = planner.score(request, state)
    assert state.cache.get_seq_length() == state.length
    assert planner.score(request, state) == first


def test_decoding_never_writes_contradicting_phrases(planner):
    from services.planner.backends.hf.constrained import DecodeLimits, PhraseTrie, decode_constraints
    from services.planner.backends.hf.scoring import run_prefix
    from services.planner.grounding import phrase_conflicts

    phrases = request_for(INSTRUCTIONS[0]).admissible_constraints
    trie = PhraseTrie(phrases, [planner._ids(f" {p}") for p in phrases], phrase_conflicts(phrases))
    biased = _Biased(planner.model, {planner._separator[0]: 50.0, planner._end[0]: -50.0})
    state = run_prefix(biased, planner._ids("Task: x. (1) Pick the red block, [Constraint:"))
    out = decode_constraints(
        biased, state, trie, planner._separator, planner._end, DecodeLimits(max_items=8, max_tokens=400)
    )
    indices = [phrases.index(p) for p in out]
    assert len(out) >= 2
    assert all(j not in trie.conflicts[i] for i in indices for j in indices)


async def test_active_set_is_the_shared_bookkeeping_of_every_backend(planner, d3_history):
    from schemas.planner import Feedback
    from services.planner.backends.symbolic import SymbolicPlanner

    stopped = [
        *d3_history[:3],
        d3_history[3].model_copy(
            update={"feedback": [Feedback(kind="violation", text="the red block is not on the brown block")]}
        ),
    ]
    for history in (d3_history, stopped):
        request = request_for("Stack blocks in the order of brown, red, and green", history)
        hf = await planner.plan(request)
        symbolic = await SymbolicPlanner(PlannerSettings(backend="symbolic")).plan(request)
        assert hf.active_constraints == symbolic.active_constraints
    assert symbolic.active_constraints == ["The robot is holding green block"]
