"""SayCan scoring of admissible skills by a causal LM (paper 4.1, Algorithm 1 line 3).

The step is argmax over skills of the summed log-probability of the skill's tokens after the
prompt. The prompt is run once; its KV cache is copied across a batch of candidates, so each
candidate costs only its own tokens.
"""

import copy
from dataclasses import dataclass

import torch


@dataclass
class PrefixState:
    """A prompt already run through the model: its KV cache and next-token log-probabilities."""

    cache: object
    next_logprobs: torch.Tensor
    length: int


@torch.inference_mode()
def run_prefix(model, input_ids: list[int], state: PrefixState | None = None) -> PrefixState:
    """Run ``input_ids`` after ``state`` (copied, so ``state`` stays reusable) or from scratch."""
    device = model.device
    ids = torch.tensor([input_ids], device=device)
    past = copy.deepcopy(state.cache) if state is not None else None
    offset = state.length if state is not None else 0
    mask = torch.ones(1, offset + len(input_ids), dtype=torch.long, device=device)
    out = model(input_ids=ids, cache=past, attention_mask=mask, use_cache=True)
    return PrefixState(out.cache, torch.log_softmax(out.logits[0, -1].float(), dim=-1), offset + len(input_ids))


def _padded(candidates: list[list[int]], pad_id: int, device) -> tuple[torch.Tensor, torch.Tensor]:
    width = max(len(c) for c in candidates)
    ids = torch.full((len(candidates), width), pad_id, dtype=torch.long, device=device)
    mask = torch.zeros((len(candidates), width), dtype=torch.long, device=device)
    for row, cand in enumerate(candidates):
        ids[row, : len(cand)] = torch.tensor(cand, device=device)
        mask[row, : len(cand)] = 1
    return ids, mask


def _sum_logprobs(logits: torch.Tensor, first: torch.Tensor, ids: torch.Tensor, mask: torch.Tensor) -> list[float]:
    """``logits[:, j]`` predicts token j+1; ``first`` (the prompt's last logits) predicts token 0."""
    logprobs = torch.log_softmax(logits.float(), dim=-1)
    token_lp = torch.empty(ids.shape, dtype=torch.float32, device=ids.device)
    token_lp[:, 0] = first[ids[:, 0]]
    if ids.shape[1] > 1:
        token_lp[:, 1:] = logprobs[:, :-1].gather(-1, ids[:, 1:, None]).squeeze(-1)
    return (token_lp * mask).sum(dim=1).tolist()


@torch.inference_mode()
def score_with_cache(model, prefix: PrefixState, candidates: list[list[int]], pad_id: int, batch_size: int) -> list[float]:
    """Summed log-probability of each candidate after the prefix, reusing the prefix's KV cache."""
    scores: list[float] = []
    for start in range(0, len(candidates), batch_size):
        chunk = candidates[start : start + batch_size]
        ids, mask = _padded(chunk, pad_id, model.device)
        past = copy.deepcopy(prefix.cache)
        past.batch_repeat_interleave(len(chunk))
        full_mask = torch.cat([torch.ones(len(chunk), prefix.length, dtype=torch.long, device=model.device), mask], dim=1)
        out = model(input_ids=ids, cache=past, attention_mask=full_mask, use_cache=True)
        scores += _sum_logprobs(out.logits, prefix.next_logprobs, ids, mask)
    return scores


@torch.inference_mode()
def score_without_cache(model, prompt_ids: list[int], candidates: list[list[int]], pad_id: int) -> list[float]:
    """The same scores from whole sequences (prompt + candidate), for checking the cached path."""
    sequences = [prompt_ids + c for c in candidates]
    ids, mask = _padded(sequences, pad_id, model.device)
    logits = model(input_ids=ids, attention_mask=mask).logits.float()
    logprobs = torch.log_softmax(logits, dim=-1)
    p = len(prompt_ids)
    out = []
    for row, cand in enumerate(candidates):
        positions = torch.arange(p - 1, p - 1 + len(cand), device=model.device)
        targets = torch.tensor(cand, device=model.device)
        out.append(logprobs[row, positions, targets].sum().item())
    return out
