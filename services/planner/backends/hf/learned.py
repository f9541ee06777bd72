"""Planning and grounding with the fine-tuned planner's short prompt (``short_prompt.py``).

One call:

1. the episode's task line and history come from its KV cache (``episodes.py``);
2. one forward pass runs the newest history entry, the state line with ``Next:`` and the token
   trie of the admissible skills and ``Done`` (``trie.py``): every skill is scored, normalised over
   the trie's choices, and the step is the best; the newest entry stays in the cache;
3. the constraint set is decoded greedily, constrained to the admissible phrases, with a draft
   verified in the same pass (``constrained.decode_drafted``): the set monitored now, changed by
   the chosen skill's own effect (a pick adds holding its object, a place trades it for the
   placement), which is what a step usually writes (paper D, Table 10);
4. the cache is cropped back to the history, ready for the next call of the episode.

``Tokens`` counts what each call ran through the model, so the work per call can be checked
to stay flat as the history grows.
"""

from dataclasses import dataclass

import torch

from language import Predicate, render_constraint
from schemas.planner import PlanRequest
from services.planner.backends.hf.constrained import DecodeLimits, PhraseTrie, decode_drafted
from services.planner.backends.hf.episodes import EpisodeCaches, extend
from services.planner.backends.hf.names import Hidden, Names
from services.planner.backends.hf.scoring import PrefixState
from services.planner.backends.hf.short_prompt import Pieces, grounding_prompt, state_line
from services.planner.backends.hf.trie import TokenTrie, causal_lm, greedy, scores_from, tree_forward
from services.planner.constraint_sets import corrected_constraints, try_parse
from services.planner.grounding import phrase_conflicts
from services.planner.prompt import DONE
from services.planner.skills import try_parse_skill


@dataclass
class Tokens:
    history: int = 0
    state: int = 0
    skills: int = 0
    constraints: int = 0

    @property
    def total(self) -> int:
        return self.history + self.state + self.skills + self.constraints


def draft_constraints(step: str, active: list[str], scene: str) -> list[str]:
    """The set monitored now, changed by the step's own effect (a guess the decoder checks)."""
    skill = try_parse_skill(step)
    facts = [p for p in map(try_parse, active) if p is not None]
    if skill is None or skill.obj is None or skill.verb not in ("pick", "place"):
        return active
    held = Predicate("holding", (skill.obj,))
    if skill.verb == "pick":
        keep = [p for p in facts if p.name != "holding" and not (p.name in ("on", "in") and p.args[0] == skill.obj)]
        return [render_constraint(p) for p in [held, *keep]]
    keep = [p for p in facts if p != held]
    if scene == "tabletop" and skill.target:
        keep.append(Predicate("in" if skill.target == "fixture" else "on", (skill.obj, skill.target)))
    return [render_constraint(p) for p in keep]


class LearnedPlanning:
    def __init__(
        self,
        model,
        tokenizer,
        max_constraints: int,
        max_constraint_tokens: int,
        episodes: int = 8,
        ground_model=None,
    ) -> None:
        self.model = model
        self.ground_model = model if ground_model is None else ground_model  # its own adapter, or the same model
        self.pieces = Pieces(tokenizer)
        self.episodes = EpisodeCaches(episodes)
        self.limits = DecodeLimits(max_constraints, max_constraint_tokens)
        self.last = Tokens()

    def plan(self, request: PlanRequest) -> tuple[str, list[str], list[tuple[str, float]]]:
        """(step, constraint set, each candidate's log-probability), the model reading the
        request with its objects' names behind slots (``names.py``)."""
        hidden = Hidden.of(request)
        step, constraints, scored = self._plan(hidden.request)
        return hidden.skill(step), hidden.constraints(constraints), [(hidden.skill(s), p) for s, p in scored]

    @torch.inference_mode()
    def _plan(self, request: PlanRequest) -> tuple[str, list[str], list[tuple[str, float]]]:
        tokens = Tokens()
        history = self.pieces.history(request)
        cached, done = self.episodes.take(history)
        reused = done
        if cached is None:  # a new episode: its task line (at least one token) starts the cache
            cached, done = extend(self.model, None, history[:1]), 1
        new = history[done:]
        state_ids = list(self.pieces.ids(state_line(request)))
        lead = new + state_ids
        skills = [s for s in dict.fromkeys(request.admissible_skills) if s != DONE] + [DONE]
        trie = TokenTrie([lead + self._candidate(s) for s in skills])
        fed = trie.needed("trie")
        try:
            hidden = tree_forward(self.model, cached, trie, fed, keep=len(lead))
        except BaseException:
            if (extra := cached.cache.get_seq_length() - done) > 0:
                cached.cache.crop(-extra)
            self.episodes.put(history[:done], cached)
            raise
        scores = scores_from(self.model, cached, trie, fed, hidden, "trie")
        after_history = (
            torch.log_softmax(causal_lm(self.model).lm_head(hidden[len(new) - 1]).float(), dim=-1)
            if new
            else cached.next_logprobs
        )
        prompt = PrefixState(cached.cache, after_history, len(history))
        tokens.history, tokens.state, tokens.skills = len(history) - reused, len(state_ids), len(fed) - len(lead)
        try:
            step = skills[max(range(len(skills)), key=scores.__getitem__)]
            constraints: list[str] = []
            if step != DONE:
                state = PrefixState(cached.cache, after_history, len(history) + len(state_ids))
                constraints, tokens.constraints = self._constraints(request, state, step)
        finally:
            grown = prompt.cache.get_seq_length() - len(history)
            if grown:
                prompt.cache.crop(-grown)
            self.episodes.put(history, prompt)
        self.last = tokens
        return step, constraints, list(zip(skills, scores))

    def _candidate(self, skill: str) -> list[int]:
        """A skill's tokens, ended by the list's opening (so "Go forward" is no prefix of "Go forward 15m")."""
        return self.pieces.step(skill) + ([] if skill == DONE else list(self.pieces.open[:1]))

    def _constraints(self, request: PlanRequest, state, step: str) -> tuple[list[str], int]:
        phrases = list(dict.fromkeys(request.admissible_constraints))
        if not phrases or self.limits.max_items == 0:
            return [], 0
        trie = PhraseTrie(phrases, [self.pieces.phrase(p) for p in phrases], phrase_conflicts(phrases))
        index = {p: i for i, p in enumerate(phrases)}
        draft: list[int] = []
        used: set[int] = set()
        active = corrected_constraints(request.instruction, request.history)
        for phrase in draft_constraints(step, active, request.scene)[: self.limits.max_items]:
            i = index.get(phrase)
            if i is None or i in used:
                continue
            draft += (list(self.pieces.separator) if used else []) + self.pieces.phrase(phrase)
            used |= {i} | trie.conflicts[i]
        draft += list(self.pieces.end)
        lead = self.pieces.step(step) + list(self.pieces.open)
        return decode_drafted(
            self.model, state, lead, trie, list(self.pieces.separator), list(self.pieces.end), self.limits, draft
        )

    @torch.inference_mode()
    def ground_instruction(self, instruction: str, candidates: list[str]) -> tuple[str, float]:
        """The candidate canonical instruction a free-form one means, and the model's probability
        of it under decoding constrained to the candidates (low: the caller may refuse)."""
        unique = list(dict.fromkeys(candidates))
        if not unique:
            raise ValueError("no candidate instructions to ground to")
        names = Names.of_candidates(instruction, unique)
        prompt = extend(self.ground_model, None, list(self.pieces.ids(grounding_prompt(names.hide(instruction)))))
        trie = TokenTrie([self.pieces.candidate(names.hide(c)) for c in unique])
        index, probability = greedy(self.ground_model, prompt, trie)
        return unique[index], probability
