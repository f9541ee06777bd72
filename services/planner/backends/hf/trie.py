"""Candidates scored over a token trie: shared prefixes run once, in one batched forward pass.

The candidates (token id sequences) form a trie. Every node whose next-token distribution is
needed is packed into one row after the cached prompt, with a tree attention mask (a node sees
the prompt, its ancestors and itself) and positions by depth, so a prefix shared by many
candidates is computed once. Two normalisations:

- ``"vocab"``: SayCan's score (paper 4.1), the summed log-probability of the candidate's tokens
  over the whole vocabulary; every node but the leaves is fed;
- ``"trie"``: the candidate's probability under decoding constrained to the trie, each choice
  normalised over the tokens the trie allows there; a node with one continuation is a forced
  step (log 1 = 0), so only the nodes that lead to a choice are fed, and the vocabulary is
  projected only onto the allowed tokens.

``greedy`` decodes constrained to the trie instead, one forward pass per choice, for candidate
sets too large for one pass (the goals of a scene).
"""

import math
from dataclasses import dataclass, field

import torch

from services.planner.backends.hf.scoring import PrefixState


@dataclass
class Node:
    token: int
    parent: int
    depth: int
    children: dict[int, int] = field(default_factory=dict)
    ends: list[int] = field(default_factory=list)
    """Indices of the candidates that end here."""


class TokenTrie:
    """Node 0 is the root (the prompt's end); every other node is one token."""

    def __init__(self, candidates: list[list[int]]) -> None:
        if any(not c for c in candidates):
            raise ValueError("every candidate needs at least one token")
        self.candidates = candidates
        self.nodes = [Node(-1, -1, 0)]
        self.paths: list[list[int]] = []
        for index, tokens in enumerate(candidates):
            at, path = 0, []
            for token in tokens:
                nxt = self.nodes[at].children.get(token)
                if nxt is None:
                    nxt = len(self.nodes)
                    self.nodes.append(Node(token, at, self.nodes[at].depth + 1))
                    self.nodes[at].children[token] = nxt
                at = nxt
                path.append(at)
            self.nodes[at].ends.append(index)
            self.paths.append(path)

    def choices(self, node: int) -> int:
        """How many ways decoding can go on from a node (ending here counts as one)."""
        n = self.nodes[node]
        return len(n.children) + (1 if n.ends and n.children else 0)

    def needed(self, normalise: str) -> list[int]:
        """The non-root nodes whose next-token distribution the scores need, with their ancestors."""
        if normalise == "vocab":
            wanted = {i for i, n in enumerate(self.nodes) if i and n.children}
        else:
            wanted = {i for i in range(1, len(self.nodes)) if self.choices(i) > 1}
        closed: set[int] = set()
        for node in wanted:
            while node > 0 and node not in closed:
                closed.add(node)
                node = self.nodes[node].parent
        return sorted(closed)


def causal_lm(model):
    return model.get_base_model() if hasattr(model, "get_base_model") else model


@torch.inference_mode()
def tree_forward(model, prefix: PrefixState, trie: TokenTrie, fed: list[int], keep: int = 0) -> torch.Tensor:
    """Final hidden states of the ``fed`` nodes, run in one pass after the prompt. The cache is
    cropped back to the prompt and the first ``keep`` fed nodes (a chain every candidate starts
    with: tokens the caller wants to stay in the cache)."""
    causal = causal_lm(model)
    device = model.device
    index = {node: row for row, node in enumerate(fed)}
    n = len(fed)
    allowed = torch.zeros(n, prefix.length + n, dtype=torch.bool, device=device)
    allowed[:, : prefix.length] = True
    for row, node in enumerate(fed):
        at = node
        while at > 0:
            allowed[row, prefix.length + index[at]] = True
            at = trie.nodes[at].parent
    ids = torch.tensor([[trie.nodes[node].token for node in fed]], device=device)
    positions = torch.tensor([[prefix.length + trie.nodes[node].depth - 1 for node in fed]], device=device)
    try:
        out = causal.model(
            input_ids=ids,
            cache=prefix.cache,
            attention_mask=allowed[None, None],
            position_ids=positions,
            use_cache=True,
        )
    finally:
        if n > keep:
            prefix.cache.crop(-(n - keep))
    return out.last_hidden_state[0]


def option_logprobs(model, hidden: torch.Tensor, options: list[int] | None) -> torch.Tensor:
    """Log-probabilities after a node: over the vocabulary, or over ``options`` only."""
    head = causal_lm(model).lm_head
    if options is None:
        return torch.log_softmax(head(hidden).float(), dim=-1)
    weight = head.weight[torch.tensor(options, device=hidden.device)]
    logits = hidden @ weight.T + (head.bias[options] if head.bias is not None else 0)
    return torch.log_softmax(logits.float(), dim=-1)


def _option_tokens(trie: TokenTrie, node: int, terminator: int | None) -> list[int]:
    tokens = list(trie.nodes[node].children)
    if trie.nodes[node].ends and tokens:
        if terminator is None:
            raise ValueError("a candidate is a prefix of another: give a terminator token")
        tokens.append(terminator)
    return tokens


@torch.inference_mode()
def score_trie(
    model, prefix: PrefixState, trie: TokenTrie, normalise: str = "trie", terminator: int | None = None
) -> list[float]:
    """Each candidate's log-probability (see the module text). ``terminator`` stands for "the
    candidate ends here" where one candidate is a prefix of another (trie normalisation only)."""
    fed = trie.needed(normalise)
    hidden = tree_forward(model, prefix, trie, fed) if fed else None
    return scores_from(model, prefix, trie, fed, hidden, normalise, terminator)


@torch.inference_mode()
def scores_from(
    model,
    prefix: PrefixState,
    trie: TokenTrie,
    fed: list[int],
    hidden: torch.Tensor | None,
    normalise: str = "trie",
    terminator: int | None = None,
) -> list[float]:
    """``score_trie``'s scores from the hidden states ``tree_forward`` gave for ``fed``."""
    row = {node: i for i, node in enumerate(fed)}

    def after(node: int) -> tuple[list[int] | None, torch.Tensor]:
        if normalise == "vocab":
            lp = prefix.next_logprobs if node == 0 else option_logprobs(model, hidden[row[node]], None)
            return None, lp
        options = _option_tokens(trie, node, terminator)
        if node == 0:
            return options, torch.log_softmax(prefix.next_logprobs[torch.tensor(options)], dim=-1)
        return options, option_logprobs(model, hidden[row[node]], options)

    cache: dict[int, tuple[list[int] | None, torch.Tensor]] = {}
    scores = []
    for path in trie.paths:
        total, parent = 0.0, 0
        for node in path:
            if normalise == "vocab" or trie.choices(parent) > 1:
                options, lp = cache.setdefault(parent, after(parent))
                token = trie.nodes[node].token
                total += float(lp[token] if options is None else lp[options.index(token)])
            parent = node
        if normalise == "trie" and trie.nodes[parent].children:
            options, lp = cache.setdefault(parent, after(parent))
            total += float(lp[options.index(terminator)])
        scores.append(total)
    return scores


@torch.inference_mode()
def greedy(model, prefix: PrefixState, trie: TokenTrie) -> tuple[int, float]:
    """(candidate index, its probability) by greedy decoding constrained to the trie, each choice
    normalised over the allowed tokens. Every candidate must end in a token no other continues
    (an end-of-sequence token). Forced tokens are fed with the next choice's forward pass."""
    causal = causal_lm(model)
    cache, length, node, logprob = prefix.cache, prefix.length, 0, 0.0
    lp_root = prefix.next_logprobs
    pending: list[int] = []
    hidden = None
    fed = 0
    try:
        while trie.nodes[node].children:
            options = list(trie.nodes[node].children)
            if len(options) > 1:
                if node == 0:
                    lp = torch.log_softmax(lp_root[torch.tensor(options)], dim=-1)
                else:
                    ids = torch.tensor([pending], device=model.device)
                    mask = torch.ones(1, length + len(pending), dtype=torch.long, device=model.device)
                    out = causal.model(input_ids=ids, cache=cache, attention_mask=mask, use_cache=True)
                    length, fed = length + len(pending), fed + len(pending)
                    pending = []
                    hidden = out.last_hidden_state[0, -1]
                    lp = option_logprobs(model, hidden, options)
                best = int(torch.argmax(lp))
                logprob += float(lp[best])
                node = trie.nodes[node].children[options[best]]
            else:
                node = trie.nodes[node].children[options[0]]
            pending.append(trie.nodes[node].token)
    finally:
        if fed:
            cache.crop(-fed)
    return trie.nodes[node].ends[0], math.exp(logprob)
