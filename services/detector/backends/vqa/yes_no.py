"""Yes/no from next-token logits, shared by BLIP-2, InstructBLIP and BLIP-1 (paper 4.3).

The VLM "only needs to select an answer from {Yes, No}": P('yes') is the softmax over the two
answers, each scored as the log-sum-exp of the logits of its first-token spellings ('yes',
' yes', 'Yes', ...), so the score does not depend on how a tokenizer spells the answer.
"""

from dataclasses import dataclass

import torch

_SPELLINGS = {"yes": ("yes", " yes", "Yes", " Yes", "YES"), "no": ("no", " no", "No", " No", "NO")}


@dataclass(frozen=True)
class AnswerTokens:
    yes: tuple[int, ...]
    no: tuple[int, ...]

    @property
    def yes_target(self) -> int:
        """The token a fine-tuned model is taught to answer 'yes' with."""
        return self.yes[0]

    @property
    def no_target(self) -> int:
        return self.no[0]


def answer_tokens(tokenizer) -> AnswerTokens:
    """First-token ids of each spelling; unknown tokens and ids shared by both answers are dropped."""
    unknown = tokenizer.unk_token_id
    found: dict[str, list[int]] = {}
    for answer, spellings in _SPELLINGS.items():
        ids = []
        for text in spellings:
            encoded = tokenizer(text, add_special_tokens=False)["input_ids"]
            if encoded and encoded[0] != unknown and encoded[0] not in ids:
                ids.append(encoded[0])
        found[answer] = ids
    shared = set(found["yes"]) & set(found["no"])
    yes = tuple(i for i in found["yes"] if i not in shared)
    no = tuple(i for i in found["no"] if i not in shared)
    if not yes or not no:
        raise ValueError(f"the tokenizer has no distinct token for 'yes' or 'no' (yes ids {yes}, no ids {no})")
    return AnswerTokens(yes, no)


def p_yes(logits: torch.Tensor, tokens: AnswerTokens) -> torch.Tensor:
    """[batch, vocab] next-token logits → [batch] P('yes') against 'no'."""
    logits = logits.float()
    yes = torch.logsumexp(logits[:, list(tokens.yes)], dim=-1)
    no = torch.logsumexp(logits[:, list(tokens.no)], dim=-1)
    return torch.sigmoid(yes - no)
