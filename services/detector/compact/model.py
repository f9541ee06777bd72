"""CompactNet: a small CNN over the frame, conditioned on the question by FiLM.

The frame is encoded once by a strided stem; each question's sentence embedding (MiniLM, 384-d)
produces per-channel scales and shifts (FiLM: Perez et al., 2018) for a few residual blocks over
the stem's feature map with coordinate channels, so "red block on blue block" can attend to where
each colour is. Every question of a frame shares the stem: the same "image encoded once, questions
batched" shape as the BLIP-2 backend (paper 4.3).

``build_compact`` makes the network a config names (CompactNet or ObjectNet, object_net.py);
``save_compact``/``load_compact`` write and read a weights folder (config.py).
"""

from pathlib import Path

import torch
from torch import nn

from services.detector.compact.config import CONFIG_FILE, WEIGHTS_FILE, CompactConfig
from services.detector.compact.normalisation import register_input_statistics, set_text_statistics
from services.detector.compact.object_net import ObjectNet
from services.detector.compact.relation_net import RelationNet


def _conv_bn(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


class FiLMBlock(nn.Module):
    """1x1 conv over features + coordinates, 3x3 conv, BN, FiLM by the question, ReLU, residual."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.mix = nn.Conv2d(channels + 2, channels, 1)
        self.conv = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.norm = nn.BatchNorm2d(channels, affine=False)

    def forward(self, x: torch.Tensor, coords: torch.Tensor, gamma: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.mix(torch.cat([x, coords], dim=1)))
        out = self.norm(self.conv(h))
        out = torch.relu((1 + gamma[:, :, None, None]) * out + beta[:, :, None, None])
        return h + out


class CompactNet(nn.Module):
    def __init__(self, config: CompactConfig) -> None:
        super().__init__()
        self.config = config
        chans = (3, *config.stem_channels)
        self.stem = nn.Sequential(*[_conv_bn(a, b, 2) for a, b in zip(chans, chans[1:])])
        c = chans[-1]
        self.text = nn.Sequential(nn.Linear(config.text_dim, config.text_hidden), nn.ReLU(inplace=True))
        self.film = nn.Linear(config.text_hidden, config.film_blocks * 2 * c)
        self.blocks = nn.ModuleList(FiLMBlock(c) for _ in range(config.film_blocks))
        self.head = nn.Sequential(
            nn.Linear(2 * c, config.head_hidden), nn.ReLU(inplace=True), nn.Linear(config.head_hidden, 1)
        )
        side = config.image_size // 2 ** len(config.stem_channels)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, side), torch.linspace(-1, 1, side), indexing="ij")
        self.register_buffer("coords", torch.stack([xs, ys])[None], persistent=False)
        register_input_statistics(self, config)

    def set_text_statistics(self, embeddings: torch.Tensor) -> None:
        set_text_statistics(self, embeddings)

    def encode_image(self, images: torch.Tensor) -> torch.Tensor:
        """[b, 3, S, S] floats in [0, 1] → the stem's [b, C, S/8, S/8] map, shared by every question of the frame."""
        return self.stem((images - self.mean) / self.std)

    def answer_logits(
        self,
        features: torch.Tensor,
        text: torch.Tensor,
        colours: torch.Tensor | None = None,
        frame_index: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Features of the frames, [n, 3 × 384] embeddings and the frame of each question (default: all of
        one frame, or one frame per question) → [n] logits of 'yes'. ``colours`` (ObjectNet's) is unused."""
        n = text.shape[0]
        if frame_index is not None:
            x = features[frame_index]
        else:
            x = features.expand(n, -1, -1, -1) if features.shape[0] == 1 else features
        film = self.film(self.text((text - self.text_mean) / self.text_std)).view(n, len(self.blocks), 2, -1)
        coords = self.coords.expand(n, -1, -1, -1)
        for i, block in enumerate(self.blocks):
            x = block(x, coords, film[:, i, 0], film[:, i, 1])
        pooled = torch.cat([x.amax(dim=(2, 3)), x.mean(dim=(2, 3))], dim=1)
        return self.head(pooled).squeeze(1)

    def forward(self, images: torch.Tensor, text: torch.Tensor, colours: torch.Tensor | None = None) -> torch.Tensor:
        return self.answer_logits(self.encode_image(images), text)


def build_compact(config: CompactConfig) -> nn.Module:
    """The network a config names: CompactNet ("film"), ObjectNet ("object") or RelationNet ("relation")."""
    if config.architecture == "object":
        return ObjectNet(config)
    if config.architecture == "relation":
        return RelationNet(config)
    return CompactNet(config)


def save_compact(model: nn.Module, folder: Path) -> None:
    from safetensors.torch import save_file

    folder.mkdir(parents=True, exist_ok=True)
    save_file({k: v.detach().contiguous() for k, v in model.state_dict().items()}, str(folder / WEIGHTS_FILE))
    model.config.save(folder / CONFIG_FILE)


def load_compact(folder: Path) -> nn.Module:
    from safetensors.torch import load_file

    config_path, weights_path = folder / CONFIG_FILE, folder / WEIGHTS_FILE
    if not config_path.is_file() or not weights_path.is_file():
        raise FileNotFoundError(f"no compact detector in {folder}: expected {CONFIG_FILE} and {WEIGHTS_FILE}")
    model = build_compact(CompactConfig.load(config_path))
    model.load_state_dict(load_file(str(weights_path)))
    return model.eval()
