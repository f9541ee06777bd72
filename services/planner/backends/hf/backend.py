"""``hf``: any transformers causal LM plans by SayCan scoring and writes constraints by
constrained decoding (paper 4.1, 4.2; Vicuna-13B in the paper, SmolLM2-135M offline here).

With a LoRA adapter (the committed one by default for SmolLM2, ``hf_adapter``) the fine-tuned
model reads the short prompt and plans from its per-episode KV cache (``learned.py``). Without
one, the base model plans zero-shot from the paper's prompt:

1. The prompt (D.2 header + few-shot examples + the task's history) runs once. The header and
   examples are the same for every call of a scene, so their KV cache is kept across calls.
2. Every admissible skill (and "Done") is scored by the summed log-probability of its tokens
   after the prompt, in batches that share the prompt's KV cache; the step is the argmax.
3. The constraints continue "<step>, [Constraint:" by greedy decoding restricted to the scene's
   admissible constraint phrases (``constrained.py``), ended by "]", never writing two phrases
   that contradict each other (one gripper, one support per object).
"""

import asyncio
import threading
import time

from language.goals import GoalError, canonical_instruction, check_grounding, parse_goal
from schemas.planner import CandidateScore, GroundRequest, GroundResponse, PlanRequest, PlanResponse
from services.planner.backends.base import PlannerBackend
from services.planner.backends.hf.names import Hidden
from services.planner.backends.hf.short_prompt import prompt_text
from services.planner.config import PlannerSettings
from services.planner.goal_grounding import ground_response, model_candidates, vocabulary_of
from services.planner.grounding import phrase_conflicts
from services.planner.paraphrase import ground_by_rules
from services.planner.prompt import DONE, render_task, static_prefix
from services.planner.responses import plan_response

# One plan's budget: SmolLM2-135M plans in 9-20 s on one CPU core as the history grows, a 13B
# model on a GPU in seconds; plans of concurrent episodes queue behind one model lock.
CPU_PLAN_TIMEOUT_S = 600.0
ACCELERATOR_PLAN_TIMEOUT_S = 120.0
# The fine-tuned planner's calls run a few tens of tokens whatever the history (docs/benchmarks.md).
FINE_TUNED_PLAN_TIMEOUT_S = 30.0


class HFPlanner(PlannerBackend):
    name = "hf"

    def __init__(self, settings: PlannerSettings) -> None:
        from services.planner.backends.hf.learned import LearnedPlanning
        from services.planner.backends.hf.loading import (
            adapter_folder,
            ground_adapter_folder,
            load_adapters,
            load_model,
        )

        self.settings = settings
        self.model, self.tokenizer, self.model_id = load_model(settings)
        self.plan_timeout_s = CPU_PLAN_TIMEOUT_S if settings.hf_device == "cpu" else ACCELERATOR_PLAN_TIMEOUT_S
        folder = adapter_folder(settings)
        ground_folder = ground_adapter_folder(settings, folder)
        self.fine_tuned = folder is not None
        self.ground_model_id = self.model_id
        ground_model = self.model
        if folder is not None:
            self.model, ground_model = load_adapters(self.model, folder, ground_folder)
            self.ground_model_id = f"{self.model_id}+{(ground_folder or folder).name}"
            self.model_id = f"{self.model_id}+{folder.name}"
            self.plan_timeout_s = FINE_TUNED_PLAN_TIMEOUT_S
        self.learned = LearnedPlanning(
            self.model,
            self.tokenizer,
            settings.hf_max_constraints,
            settings.hf_max_constraint_tokens,
            ground_model=ground_model,
        )
        self._lock = threading.Lock()
        self._static: dict[str, object] = {}
        self._separator = self._ids(",")
        self._end = self._ids("]")
        self._open_constraints = self._ids(" [Constraint:")
        pad = self.tokenizer.pad_token_id
        self._pad_id = pad if pad is not None else (self.tokenizer.eos_token_id or 0)

    def _ids(self, text: str) -> list[int]:
        return self.tokenizer(text, add_special_tokens=False)["input_ids"]

    def _static_state(self, scene: str):
        from services.planner.backends.hf.scoring import run_prefix

        if scene not in self._static:
            ids = self.tokenizer(static_prefix(scene))["input_ids"]
            self._static[scene] = run_prefix(self.model, ids)
        return self._static[scene]

    @staticmethod
    def candidate_text(skill: str) -> str:
        """How a skill continues the prompt's "(n+1)": " Pick the red block," / " Done."."""
        return f" {DONE}." if skill == DONE else f" {skill},"

    def prompt_state(self, request: PlanRequest):
        from services.planner.backends.hf.scoring import run_prefix

        task_ids = self._ids(render_task(request.instruction, request.history))
        return run_prefix(self.model, task_ids, self._static_state(request.scene))

    def score(self, request: PlanRequest, prompt_state) -> list[tuple[str, float, list[int]]]:
        from services.planner.backends.hf.scoring import score_with_cache

        skills = [s for s in request.admissible_skills if s != DONE] + [DONE]
        ids = [self._ids(self.candidate_text(s)) for s in skills]
        scores = score_with_cache(self.model, prompt_state, ids, self.settings.hf_candidate_batch)
        return list(zip(skills, scores, ids))

    def constraints(self, request: PlanRequest, prompt_state, step_ids: list[int]) -> list[str]:
        from services.planner.backends.hf.constrained import DecodeLimits, PhraseTrie, decode_constraints
        from services.planner.backends.hf.scoring import run_prefix

        phrases = list(dict.fromkeys(request.admissible_constraints))
        if not phrases or self.settings.hf_max_constraints == 0:
            return []
        trie = PhraseTrie(phrases, [self._ids(f" {p}") for p in phrases], phrase_conflicts(phrases))
        state = run_prefix(self.model, step_ids + self._open_constraints, prompt_state)
        limits = DecodeLimits(self.settings.hf_max_constraints, self.settings.hf_max_constraint_tokens)
        return decode_constraints(self.model, state, trie, self._separator, self._end, limits)

    async def ground(self, request: GroundRequest) -> GroundResponse:
        """With the fine-tuned adapter, the model grounds: it names one of the scene's candidate
        canonical instructions (``goal_grounding.model_candidates``) by decoding constrained to them,
        with the objects' names and the numbers behind slots (``names.py``). The paraphrase rules
        read the instruction too and are its check: what they refuse (an object the scene lacks, an
        ambiguous order, another task) is refused with their reason, and a goal they read otherwise
        is refused as read two ways, so no episode starts on a goal one reading disputes.
        ``hf_ground=rules`` (or no adapter): the rules alone, as for every backend."""
        if not self.fine_tuned or self.settings.hf_ground == "rules":
            return await super().ground(request)
        start = time.perf_counter()
        vocabulary = vocabulary_of(request)
        by_rules = ground_by_rules(request.instruction, vocabulary)
        check_grounding(request.instruction, by_rules, vocabulary, request.task)
        text, _ = await asyncio.to_thread(self.ground_instruction, request.instruction, model_candidates(request))
        goal = parse_goal(text)
        if goal != by_rules:
            raise GoalError(
                f"the instruction reads two ways: {text!r} to the planner's model and "
                f"{canonical_instruction(by_rules)!r} to the paraphrase rules; say it more plainly"
            )
        return ground_response(
            request, goal, backend=self.name, model=self.ground_model_id, started=start, grounded_by="model"
        )

    def ground_instruction(self, instruction: str, candidates: list[str]) -> tuple[str, float]:
        """The candidate canonical instruction a free-form one means, with the model's probability of it."""
        with self._lock:
            return self.learned.ground_instruction(instruction, candidates)

    def _plan_sync(self, request: PlanRequest) -> PlanResponse:
        start = time.perf_counter()
        with self._lock:
            if self.fine_tuned:  # the short prompt on the episode's KV cache (backends/hf/learned.py)
                step, constraints, scored = self.learned.plan(request)
            else:  # zero-shot: the paper's D.2 prompt
                state = self.prompt_state(request)
                scored_ids = self.score(request, state)
                step, _, step_ids = max(scored_ids, key=lambda item: item[1])
                constraints = [] if step == DONE else self.constraints(request, state, step_ids)
                scored = [(s, lp) for s, lp, _ in scored_ids]
        return plan_response(
            request,
            step,
            constraints,
            backend=self.name,
            model=self.model_id,
            started=start,
            scores=[CandidateScore(skill=s, logprob=lp) for s, lp in scored],
            prompt=self._shown_prompt(request),
            include_prompt=self.settings.include_prompt,
        )

    def _shown_prompt(self, request: PlanRequest) -> str | None:
        """The short prompt as the fine-tuned model read it (names behind slots), if asked for."""
        if not (self.fine_tuned and self.settings.include_prompt):
            return None
        return prompt_text(Hidden.of(request).request)

    async def plan(self, request: PlanRequest) -> PlanResponse:
        return await asyncio.to_thread(self._plan_sync, request)

    async def close(self) -> None:
        self._static.clear()
        self.learned.episodes.clear()
