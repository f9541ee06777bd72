"""Per-episode KV caches: an episode's task line and history run once, each call adds only its newest entry.

A request carries no episode id, so an episode is recognised by its tokens: the cached sequence
that is the longest prefix of the new one is taken out, extended in place by the missing tokens
and put back under the longer sequence. Concurrent episodes of different tasks keep their own
entries; the least recently used entry goes when ``capacity`` is reached.
"""

from collections import OrderedDict

import torch

from services.planner.backends.hf.scoring import PrefixState


@torch.inference_mode()
def extend(model, state: PrefixState | None, ids: list[int]) -> PrefixState:
    """Run ``ids`` after ``state`` (whose cache grows in place) or from scratch."""
    device = model.device
    offset = state.length if state is not None else 0
    mask = torch.ones(1, offset + len(ids), dtype=torch.long, device=device)
    out = model(
        input_ids=torch.tensor([ids], device=device),
        cache=state.cache if state is not None else None,
        attention_mask=mask,
        use_cache=True,
        logits_to_keep=1,
    )
    return PrefixState(out.cache, torch.log_softmax(out.logits[0, -1].float(), dim=-1), offset + len(ids))


class EpisodeCaches:
    def __init__(self, capacity: int = 8) -> None:
        self.capacity = capacity
        self._entries: OrderedDict[tuple[int, ...], PrefixState] = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def take(self, ids: list[int]) -> tuple[PrefixState | None, int]:
        """The cached state of the longest prefix of ``ids`` (taken out: the caller extends it and
        puts it back) and that prefix's length."""
        key = tuple(ids)
        best = max((k for k in self._entries if len(k) <= len(key) and key[: len(k)] == k), key=len, default=None)
        return (self._entries.pop(best), len(best)) if best is not None else (None, 0)

    def put(self, ids: list[int], state: PrefixState) -> None:
        self._entries[tuple(ids)] = state
        while len(self._entries) > self.capacity:
            self._entries.popitem(last=False)

    def state_for(self, model, ids: list[int]) -> tuple[PrefixState, int]:
        """The prompt state after ``ids`` and how many tokens had to be run for it."""
        state, done = self.take(ids)
        if done < len(ids) or state is None:
            state = extend(model, state, list(ids[done:]))
        self.put(ids, state)
        return state, len(ids) - done

    def clear(self) -> None:
        self._entries.clear()
