"""LoRA fine-tuning of a blip-family detector on labelled frames (paper 5.2.2, B.4).

The paper fine-tunes BLIP-2 ViT-g Flan-T5-XL on 128 image-question pairs from 5 demonstrations;
only the LoRA matrices train, and the saved adapter is loaded by the service with
``DETECTOR_LORA_ADAPTER``.
"""

import logging
import random
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from services.detector.backends.vqa import VqaDetector
from services.detector.backends.vqa.lora import add_lora
from services.detector.dataset.format import LabelledRow

log = logging.getLogger("doremi.detector.finetune")


@dataclass(frozen=True)
class LabelledQuestion:
    image: np.ndarray  # H×W×3 uint8 RGB
    question: str  # "Question: Is the robot holding the red block? Answer:"
    answer_yes: bool


@dataclass(frozen=True)
class LoraRecipe:
    rank: int = 8
    alpha: int = 16
    dropout: float = 0.05
    lr: float = 1e-4
    epochs: int = 5
    batch_size: int = 8
    seed: int = 0


def select_demo_pairs(
    rows: Sequence[LabelledRow], *, demos: int = 5, pairs: int = 128, seed: int = 0
) -> list[LabelledRow]:
    """The paper's fine-tuning set (B.4): ``pairs`` image-question pairs from the first ``demos`` episodes,
    spread evenly over their frames, half 'yes' and half 'no' where the episodes allow."""
    episodes = list(dict.fromkeys(r.episode for r in rows))[:demos]
    pool = [r for r in rows if r.episode in set(episodes)]
    rng = random.Random(seed)
    yes = [r for r in pool if r.answer_yes]
    no = [r for r in pool if not r.answer_yes]
    rng.shuffle(yes)
    rng.shuffle(no)
    k = min(pairs // 2, len(yes), len(no))
    picked = yes[:k] + no[:k]
    rest = [r for r in yes[k:] + no[k:]]
    picked += rest[: max(0, pairs - len(picked))]
    rng.shuffle(picked)
    return picked


def attach_lora(backend: VqaDetector, recipe: LoraRecipe):
    """Wrap the backend's model in trainable LoRA layers; the backend's forwards then use them."""
    peft_model = add_lora(backend.model, backend.family, rank=recipe.rank, alpha=recipe.alpha, dropout=recipe.dropout)
    backend.model = peft_model.get_base_model()
    return peft_model


def train_step(backend: VqaDetector, optimizer: torch.optim.Optimizer, batch: Sequence[LabelledQuestion]) -> float:
    pixel_values = backend.pixel_values([s.image for s in batch])
    loss = backend.training_loss(pixel_values, [s.question for s in batch], [s.answer_yes for s in batch])
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return float(loss.detach())


def finetune(
    backend: VqaDetector, samples: Sequence[LabelledQuestion], out_dir: Path, recipe: LoraRecipe = LoraRecipe()
) -> Path:
    """Train LoRA on ``samples`` and save the adapter to ``out_dir``; returns ``out_dir``."""
    if not samples:
        raise ValueError("no samples to fine-tune on")
    torch.manual_seed(recipe.seed)
    rng = random.Random(recipe.seed)
    peft_model = attach_lora(backend, recipe)
    peft_model.train()
    optimizer = torch.optim.AdamW([p for p in peft_model.parameters() if p.requires_grad], lr=recipe.lr)
    order = list(samples)
    for epoch in range(recipe.epochs):
        rng.shuffle(order)
        losses = [
            train_step(backend, optimizer, order[i : i + recipe.batch_size])
            for i in range(0, len(order), recipe.batch_size)
        ]
        log.info("epoch %d: loss %.4f", epoch + 1, sum(losses) / len(losses))
    peft_model.eval()
    out_dir.mkdir(parents=True, exist_ok=True)
    peft_model.save_pretrained(str(out_dir))
    return out_dir
