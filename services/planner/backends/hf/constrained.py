"""Constrained greedy decoding of the constraint list (paper 4.2: generation continues after
"Constraint:"), restricted to the scene's admissible constraint phrases.

The grammar is ``"]"`` or ``item ("," item)* "]"`` where each item is one admissible phrase
(tokenised with its leading space), tracked by a trie over token ids. Every token the model may
choose keeps the output inside the grammar, so the result always parses and is grounded; a
phrase is written at most once, and never beside one it contradicts. Tokens the grammar forces
(one viable continuation) are not asked of the model: they are fed together with the next
choice's forward pass.
"""

from dataclasses import dataclass, field

import torch

from services.planner.backends.hf.scoring import PrefixState


@dataclass
class TrieNode:
    children: dict[int, "TrieNode"] = field(default_factory=dict)
    phrase: int | None = None
    """Index of the phrase that ends here, if one does."""
    below: set[int] = field(default_factory=set)
    """Indices of every phrase that ends in this subtree."""


class PhraseTrie:
    """The admissible phrases as token sequences; ``conflicts[i]``: phrases that cannot hold with phrase i."""

    def __init__(self, phrases: list[str], token_ids: list[list[int]], conflicts: list[set[int]] | None = None) -> None:
        self.phrases = phrases
        self.conflicts = conflicts or [set() for _ in phrases]
        self.root = TrieNode()
        for index, ids in enumerate(token_ids):
            node = self.root
            node.below.add(index)
            for token in ids:
                node = node.children.setdefault(token, TrieNode())
                node.below.add(index)
            node.phrase = index


@dataclass
class DecodeLimits:
    max_items: int
    max_tokens: int


def _viable(children: dict[int, TrieNode], used: set[int]) -> list[int]:
    return [token for token, child in children.items() if child.below - used]


def grammar_options(
    trie: PhraseTrie,
    node: TrieNode | None,
    chosen: list[int],
    limits: DecodeLimits,
    separator: list[int],
    end: list[int],
) -> dict[int, str]:
    """The tokens the grammar allows next, each with its kind: "item", "separator" or "end"."""
    used = set(chosen).union(*(trie.conflicts[i] for i in chosen))
    options: dict[int, str] = {}
    if node is None:
        if len(chosen) < limits.max_items:
            options = {token: "item" for token in _viable(trie.root.children, used)}
        if not chosen:
            options.setdefault(end[0], "end")  # "[Constraint:]": no constraint
    else:
        options = {token: "item" for token in _viable(node.children, used)}
        if node.phrase is not None and node.phrase not in used:
            rest = _viable(trie.root.children, used | {node.phrase} | trie.conflicts[node.phrase])
            if rest and len(chosen) + 1 < limits.max_items:
                options.setdefault(separator[0], "separator")
            options.setdefault(end[0], "end")
    return options


@torch.inference_mode()
def decode_constraints(
    model,
    prefix: PrefixState,
    trie: PhraseTrie,
    separator: list[int],
    end: list[int],
    limits: DecodeLimits,
) -> list[str]:
    """Greedy decoding inside the grammar, from a prompt ending in ``[Constraint:``."""
    device = model.device
    cache, logprobs, length = prefix.cache, prefix.next_logprobs, prefix.length
    chosen: list[int] = []
    node: TrieNode | None = None  # None: between items (at the list start or after a separator)
    emitted = 0

    pending: list[int] = []  # tokens chosen without a choice to make, fed in one forward later

    def feed() -> None:
        nonlocal cache, logprobs, length
        ids = torch.tensor([pending], device=device)
        mask = torch.ones(1, length + len(pending), dtype=torch.long, device=device)
        out = model(input_ids=ids, cache=cache, attention_mask=mask, use_cache=True)
        cache, logprobs, length = out.cache, torch.log_softmax(out.logits[0, -1].float(), dim=-1), length + len(pending)
        pending.clear()

    def finish() -> list[str]:
        if node is not None and node.phrase is not None and node.phrase not in chosen:
            chosen.append(node.phrase)
        return [trie.phrases[i] for i in chosen]

    while True:
        options = grammar_options(trie, node, chosen, limits, separator, end)
        if emitted >= limits.max_tokens or not options:
            return finish()
        if len(options) == 1:
            token = next(iter(options))  # forced by the grammar: no need to ask the model
        else:
            if pending:
                feed()
            candidates = torch.tensor(list(options), device=device)
            token = int(candidates[torch.argmax(logprobs[candidates])].item())
        kind = options[token]
        emitted += 1
        if kind == "end":
            return finish()
        if kind == "separator":
            chosen.append(node.phrase)
            node = None
            pending.extend(separator)
        else:
            node = (trie.root if node is None else node).children[token]
            pending.append(token)


@torch.inference_mode()
def decode_drafted(
    model,
    prefix: PrefixState,
    lead: list[int],
    trie: PhraseTrie,
    separator: list[int],
    end: list[int],
    limits: DecodeLimits,
    draft: list[int],
) -> tuple[list[str], int]:
    """``decode_constraints`` after ``lead`` (the step and the list's opening), with a drafted
    answer verified in the same forward pass (speculative decoding): while the model's constrained
    choice equals the draft's token, the draft's next hidden state is already computed; at the first
    difference the rest of the draft is dropped from the cache and decoding goes on token by token.
    The result is exactly greedy constrained decoding's; a good draft only makes it one pass.
    Returns the phrases and the number of tokens run through the model."""
    from services.planner.backends.hf.trie import causal_lm, option_logprobs

    if len(separator) != 1 or len(end) != 1:
        raise ValueError("drafted decoding needs a one-token separator and end")
    device = model.device
    causal = causal_lm(model)
    cache, length = prefix.cache, prefix.length
    tokens = lead + draft
    mask = torch.ones(1, length + len(tokens), dtype=torch.long, device=device)
    hidden = causal.model(
        input_ids=torch.tensor([tokens], device=device), cache=cache, attention_mask=mask, use_cache=True
    )
    states = hidden.last_hidden_state[0]
    length, fed = length + len(tokens), len(tokens)
    position: int | None = 0  # index in the draft of the next token while it is followed
    current = states[len(lead) - 1]
    pending: list[int] = []
    chosen: list[int] = []
    node: TrieNode | None = None
    emitted = 0

    def finish() -> list[str]:
        if node is not None and node.phrase is not None and node.phrase not in chosen:
            chosen.append(node.phrase)
        return [trie.phrases[i] for i in chosen]

    while True:
        options = grammar_options(trie, node, chosen, limits, separator, end)
        if emitted >= limits.max_tokens or not options:
            return finish(), fed
        if len(options) == 1:
            token = next(iter(options))
        else:
            if current is None:
                ids = torch.tensor([pending], device=device)
                mask = torch.ones(1, length + len(pending), dtype=torch.long, device=device)
                out = causal.model(input_ids=ids, cache=cache, attention_mask=mask, use_cache=True)
                current = out.last_hidden_state[0, -1]
                length, fed = length + len(pending), fed + len(pending)
                pending = []
            keys = list(options)
            token = keys[int(torch.argmax(option_logprobs(model, current, keys)))]
        if position is not None and position < len(draft) and token == draft[position]:
            position += 1
            current = states[len(lead) + position - 1]
        else:
            if position is not None:
                dropped = len(draft) - position
                if dropped:
                    cache.crop(-dropped)
                    length -= dropped
                position = None
            current = None
            pending.append(token)
        kind = options[token]
        emitted += 1
        if kind == "end":
            return finish(), fed
        if kind == "separator":
            chosen.append(node.phrase)
            node = None
        else:
            node = (trie.root if node is None else node).children[token]
