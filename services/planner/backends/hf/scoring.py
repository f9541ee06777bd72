"""SayCan scoring of admissible skills by a causal LM (paper 4.1, Algorithm 1 line 3).

The step is argmax over skills of the summed log-probability of the skill's tokens after the
prompt. The prompt is run once; every candidate then reads its keys and values from the one
KV cache, so each candidate costs only its own tokens.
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


def _packed_mask(candidates: list[list[int]], prefix_length: int, device) -> tuple[torch.Tensor, torch.Tensor]:
    """A 4-D mask over candidates packed in one row: each sees the prompt and its own earlier tokens."""
    owner = torch.tensor([i for i, c in enumerate(candidates) for _ in c], device=device)
    n = owner.numel()
    order = torch.arange(n, device=device)
    allowed = torch.zeros(n, prefix_length + n, dtype=torch.bool, device=device)
    allowed[:, :prefix_length] = True
    allowed[:, prefix_length:] = (owner[:, None] == owner[None, :]) & (order[None, :] <= order[:, None])
    positions = torch.tensor([prefix_length + j for c in candidates for j in range(len(c))], device=device)
    return allowed[None, None], positions[None]


@torch.inference_mode()
def score_with_cache(model, prefix: PrefixState, candidates: list[list[int]], batch_size: int) -> list[float]:
    """Summed log-probability of each candidate after the prefix, reusing the prefix's KV cache.

    A batch of candidates is packed into one row after the cached prompt, with a mask that keeps
    candidates from seeing each other, so the prompt's keys and values are neither recomputed
    nor copied per candidate; the cache is cropped back to the prompt afterwards.
    """
    scores: list[float] = []
    for start in range(0, len(candidates), batch_size):
        chunk = candidates[start : start + batch_size]
        mask, positions = _packed_mask(chunk, prefix.length, model.device)
        ids = torch.tensor([[t for c in chunk for t in c]], device=model.device)
        try:
            out = model(input_ids=ids, cache=prefix.cache, attention_mask=mask, position_ids=positions, use_cache=True)
        finally:
            prefix.cache.crop(-ids.shape[1])  # a negative count removes that many tokens
        logprobs = torch.log_softmax(out.logits[0].float(), dim=-1)
        offset = 0
        for cand in chunk:
            total = prefix.next_logprobs[cand[0]]
            if len(cand) > 1:
                rows = torch.arange(offset, offset + len(cand) - 1, device=model.device)
                total = total + logprobs[rows, torch.tensor(cand[1:], device=model.device)].sum()
            scores.append(float(total))
            offset += len(cand)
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
