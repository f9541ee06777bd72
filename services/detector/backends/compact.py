"""The embedded default detector: the compact net (ObjectNet or CompactNet) with committed weights,
fast on one CPU core."""

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from services.detector.backends.base import DetectorBackend, FrameQuestions, frame_index
from services.detector.compact.grounding import NO_COLOUR, question_colours
from services.detector.compact.image import frame_tensor, split_views
from services.detector.compact.model import load_compact
from services.detector.compact.text import QuestionEncoder
from services.detector.config import DetectorSettings

CompactInputs = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]
"""Frames [b, 3·views, S, S], question embeddings [n, 3 × 384], colours [n, 2], frame of each question [n]."""


class CompactDetector(DetectorBackend):
    name = "compact"

    def __init__(
        self, settings: DetectorSettings, *, model: nn.Module | None = None, encoder: QuestionEncoder | None = None
    ) -> None:
        folder = Path(settings.model_or_default())
        self.model = (model or load_compact(folder)).eval()
        self.model_id = self.model.config.training.get("name", f"compact:{folder.name}")
        data_config = self.model.config.training.get("data", {}).get("config", {})
        self.trained_scene = data_config.get("scene")
        self.camera = data_config.get("camera")
        self.violation_confidence = self.model.config.operating_point.get("violation_confidence")
        self.encoder = encoder or QuestionEncoder()
        self.image_size = self.model.config.image_size
        self.trained_colours = trained_colours(self.model)

    def names_untrained_colour(self, questions: Sequence[str]) -> bool:
        """Whether a question names a colour these weights never saw in training (never, for weights that
        learnt nothing per colour: RelationNet, CompactNet)."""
        if self.trained_colours is None:
            return False
        named = question_colours(questions, self.model.config.object_colours).flatten().tolist()
        return any(c != NO_COLOUR and c not in self.trained_colours for c in named)

    def preprocess(self, frames: Sequence[FrameQuestions]) -> CompactInputs:
        """The frames as one tensor; every question's (cached) embedding, colours and frame."""
        config = self.model.config
        questions = [q for _, qs in frames for q in qs]
        return (
            frame_tensor([image for image, _ in frames], self.image_size, config.crop, config.views),
            self.encoder(questions),
            question_colours(questions, config.object_colours),
            frame_index(frames),
        )

    def check_frame(self, image: np.ndarray) -> None:
        split_views(image, self.model.config.views)

    def forward(self, inputs: CompactInputs) -> torch.Tensor:
        images, text, colours, index = inputs
        with torch.inference_mode():
            return self.model.answer_logits(self.model.encode_image(images), text, colours, index)

    def postprocess(self, outputs: torch.Tensor) -> list[float]:
        return torch.sigmoid(outputs).tolist()


def trained_colours(model: nn.Module) -> frozenset[int] | None:
    """The lexicon colours an ObjectNet's training questions named: those whose learnt correction is not
    zero (it starts at zero, and only a colour a training question named ever gets a gradient); None for
    a network that learns nothing per colour."""
    offset = getattr(model, "colour_offset", None)
    if offset is None:
        return None
    return frozenset(int(i) for i in torch.nonzero(offset.detach().abs().sum(1)).flatten())
