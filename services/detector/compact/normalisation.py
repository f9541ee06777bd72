"""Input statistics both compact networks register: the frame's normalisation and the question
embeddings' standardisation (buffers saved with the weights)."""

import torch
from torch import nn

from services.detector.compact.config import CompactConfig


def register_input_statistics(module: nn.Module, config: CompactConfig) -> None:
    """The frame's normalisation (from the config) and the question embeddings' standardisation.

    Questions differ by a word or two, so their MiniLM vectors are close; standardising each
    dimension over the training questions (set by the trainer, saved with the weights) lets the
    small projection see the differences.
    """
    module.register_buffer("text_mean", torch.zeros(config.text_dim))
    module.register_buffer("text_std", torch.ones(config.text_dim))
    module.register_buffer("mean", torch.tensor(config.mean).view(1, 3, 1, 1), persistent=False)
    module.register_buffer("std", torch.tensor(config.std).view(1, 3, 1, 1), persistent=False)


def set_text_statistics(module: nn.Module, embeddings: torch.Tensor) -> None:
    """Standardise by the training questions' embeddings [n, text_dim]."""
    module.text_mean.copy_(embeddings.mean(0))
    module.text_std.copy_(
        embeddings.std(0).clamp(min=1e-3) if len(embeddings) > 1 else torch.ones_like(module.text_std)
    )
