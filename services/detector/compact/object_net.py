"""ObjectNet: the compact detector that looks where the question's objects are.

The constraints of the tabletop (paper 4.3, Table 10) are relations between named objects and
the robot: "the robot is holding the red block", "the blue block is on the red block", "the
green block is in the fixture". A CNN trained end to end on a few hundred episodes learns the
question's prior instead of such relations (docs/benchmarks.md, Detector). ObjectNet makes the
objects explicit:

1. a small dilated CNN encodes the frame once (every question of the frame shares it);
2. each object the question names gets a soft mask: the similarity of every pixel to the
   object's colour (compact/grounding.py), gated by a learnt per-pixel objectness, so the blue
   arm does not count as the blue block. Training may recolour whole frames at random (a hue
   rotation and a gain, ``colour_map``) and moves the prototypes with them, so the rest of the
   network learns to follow the mask, not the palette;
3. per object: the CNN features under its mask (the dilated receptive field sees what is around
   it: the suction tool above it, a block under it, the fixture's frame), its centroid, spread
   and visible area;
4. an MLP over the question's embedding, both objects' descriptors, their offset and the
   frame's pooled features gives the logit of "yes".

A question that names no colour ("Is there any obstacle in the front?", "the table") gets
empty descriptors and is answered from the frame's pooled features and the question.

With several camera views per frame (``config.views``, e.g. front and wrist) the same CNN
encodes each view, steps 2-3 run per view, and the MLP sees every view's descriptors.
"""

import math

import torch
from torch import nn

from services.detector.compact.config import CompactConfig
from services.detector.compact.grounding import COLOUR_NAMES, lexicon_rgb
from services.detector.compact.normalisation import register_input_statistics, set_text_statistics

_EPS = 1e-4


def _square_distance(protos: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
    """[m, k, 3] colours and [m, 3, P] pixels → [m, k, P] squared distances (never negative)."""
    dist = pixels.square().sum(1, keepdim=True) - 2 * torch.bmm(protos, pixels) + protos.square().sum(-1, keepdim=True)
    return dist.clamp(min=0)


def _recolour(protos: torch.Tensor, colour_map: torch.Tensor) -> torch.Tensor:
    """[m, k, 3] colours under [m, 3, 4] affine maps (train_compact.augment's recolouring), kept in [0, 1]."""
    return (protos @ colour_map[:, :, :3].transpose(1, 2) + colour_map[:, None, :, 3]).clamp(0.0, 1.0)


def _conv_bn(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class ObjectNet(nn.Module):
    downsample = 4  # the feature map is at 1/4 of the input size
    image_channels = 3  # what the backbone reads of a frame: RGB
    per_colour_offsets = True  # a learnt correction of the lexicon → render map per colour seen in training

    def __init__(self, config: CompactConfig) -> None:
        super().__init__()
        self.config = config
        c0, c1, c = config.stem_channels
        # Two strided convolutions, then dilated ones: at 128 px the receptive field is ~63 px, enough
        # to see the tool above a block or the block under it, at 1/4 resolution so 4 cm blocks keep a few cells.
        self.backbone = nn.Sequential(
            _conv_bn(self.image_channels, c0, stride=2),
            _conv_bn(c0, c1, stride=2),
            _conv_bn(c1, c),
            _conv_bn(c, c, dilation=2),
            _conv_bn(c, c, dilation=4),
        )
        self.objectness = nn.Conv2d(c, 1, 1)
        self.register_buffer("lexicon", lexicon_rgb(config.colour_table))
        # each distinct colour of the table once ('gray' and 'grey' are one), for the naming masks' sum
        distinct = sorted({tuple(v): i for i, v in reversed(list(enumerate(self.lexicon.tolist())))}.values())
        self.register_buffer("distinct_colours", torch.tensor(distinct, dtype=torch.long), persistent=False)
        self.colour_transform = nn.Linear(3, 3)  # lexicon sRGB → rendered colour, shared by every colour
        nn.init.eye_(self.colour_transform.weight)
        nn.init.zeros_(self.colour_transform.bias)
        if self.per_colour_offsets:  # learnt only for colours seen in training
            self.colour_offset = nn.Parameter(torch.zeros(len(COLOUR_NAMES), 3))
        self.log_width = nn.Parameter(torch.tensor(math.log(0.3)))
        self.text = nn.Sequential(nn.Linear(config.text_dim, config.text_hidden), nn.ReLU(inplace=True))
        self.head = nn.Sequential(
            nn.Linear(config.text_hidden + config.views * self.view_width(c), 4 * config.head_hidden),
            nn.ReLU(inplace=True),
            nn.Linear(4 * config.head_hidden, config.head_hidden),
            nn.ReLU(inplace=True),
            nn.Linear(config.head_hidden, 1),
        )
        side = config.image_size // self.downsample
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, side), torch.linspace(-1, 1, side), indexing="ij")
        self.register_buffer(
            "grid", torch.stack([xs, ys], dim=-1).view(side * side, 2), persistent=False
        )  # cell centres in [-1, 1]
        register_input_statistics(self, config)

    @staticmethod
    def view_width(c: int) -> int:
        """Width of one view's description (``_describe_view``) for C backbone channels."""
        descriptor = c + 5  # features under the object, centroid (2), spread (2), log area
        return 2 * descriptor + 2 + 2 * c  # both objects, their offset, the view's pooled features

    def set_text_statistics(self, embeddings: torch.Tensor) -> None:
        set_text_statistics(self, embeddings)

    def backbone_input(self, views: torch.Tensor) -> torch.Tensor:
        """[b, 3, S, S] frames in [0, 1] → what the backbone reads: the normalised RGB."""
        return (views - self.mean) / self.std

    def encode_image(self, images: torch.Tensor) -> torch.Tensor:
        """[b, 3·V, S, S] floats in [0, 1] (V views) → each view (its colour masks are taken at full
        resolution) and its features, packed as one tensor [b, V·(3·16 + C), S/4, S/4]: per view the
        frame space-to-depth, then the features.

        Packing keeps the backend/trainer interface of CompactNet (encode once, index rows by frame).
        """
        b, _, s, _ = images.shape
        views = images.reshape(b * self.config.views, 3, s, s)
        features = self.backbone(self.backbone_input(views))
        packed = torch.cat([nn.functional.pixel_unshuffle(views, self.downsample), features], dim=1)
        return packed.reshape(b, -1, *packed.shape[2:])

    def colour_prototypes(self, colours: torch.Tensor, colour_map: torch.Tensor | None = None) -> torch.Tensor:
        """[n, 2] lexicon indices (NO_COLOUR = -1 for none) → [n, 2, 3] rendered-colour prototypes; with
        ``colour_map`` ([n, 3, 4], the affine recolouring of each question's frame), recoloured the same way."""
        protos = self._rendered(colours.clamp(min=0))
        return protos if colour_map is None else _recolour(protos, colour_map)

    def _rendered(self, idx: torch.Tensor) -> torch.Tensor:
        """Lexicon indices (any shape) → the rendered colours the network expects of them (shape + [3])."""
        protos = self.colour_transform(self.lexicon[idx])
        return protos + self.colour_offset[idx] if self.per_colour_offsets else protos

    def answer_logits(
        self,
        features: torch.Tensor,
        text: torch.Tensor,
        colours: torch.Tensor | None = None,
        frame_index: torch.Tensor | None = None,
        colour_map: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Packed features of the frames (encode_image), [n, 3 × 384] question embeddings, [n, 2] colour
        indices of subject and object (compact/grounding.py) and the frame of each question (default:
        all of one frame, or one frame per question) → [n] logits of 'yes'. ``colour_map`` ([frames, 3, 4]):
        how training recoloured each frame (train_compact.augment), applied to the prototypes too."""
        if colours is None:
            raise ValueError("ObjectNet needs each question's colours (compact.grounding.question_colours)")
        n = text.shape[0]
        if frame_index is None:
            frame_index = torch.zeros(n, dtype=torch.long) if features.shape[0] == 1 else torch.arange(n)
        per_view = features.chunk(self.config.views, dim=1)
        question = self.text((text - self.text_mean) / self.text_std)
        question_map = colour_map[frame_index] if colour_map is not None else None
        described = [self._describe_view(view, colours, frame_index, question_map) for view in per_view]
        return self.head(torch.cat([question, *described], dim=1)).squeeze(1)

    def _describe_view(
        self, features: torch.Tensor, colours: torch.Tensor, frame_index: torch.Tensor, colour_map: torch.Tensor | None
    ) -> torch.Tensor:
        """One view's packed features → per question [n, view_width(C)]: both objects' descriptors,
        their offset and the view's pooled features."""
        return self._describe(*self._ground(features, colours, frame_index, colour_map))

    def _ground(
        self, features: torch.Tensor, colours: torch.Tensor, frame_index: torch.Tensor, colour_map: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One view's packed features → per question its frame's features [n, C, h·w] and the masks of
        its subject and object [n, 2, h·w], gated by objectness (empty where the phrase names no colour)."""
        k = 3 * self.downsample**2
        per_frame = features[:, k:]
        _, c, h, w = per_frame.shape
        objectness = torch.sigmoid(self.objectness(per_frame)).view(-1, 1, h * w)[frame_index]  # [n, 1, hw]
        feats = per_frame.reshape(-1, c, h * w)[frame_index]  # [n, c, hw]
        masks = self._colour_masks(features[:, :k], colours, frame_index, colour_map)  # [n, 2, hw]
        return feats, masks * objectness * (colours >= 0).to(feats.dtype)[:, :, None]

    def _describe(self, feats: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
        """Features [n, C, h·w] and masks [n, 2, h·w] → [n, view_width(C)]."""
        area = masks.sum(-1, keepdim=True)  # [n, 2, 1]
        attn = masks / (area + _EPS)
        under = torch.bmm(attn, feats.transpose(1, 2))  # [n, 2, c]: features under each object
        centroid = attn @ self.grid  # [n, 2, 2]
        spread = (attn @ self.grid.square() - centroid.square()).clamp(min=0).add(_EPS).sqrt()
        log_area = torch.log(area / feats.shape[-1] + _EPS)
        objects = torch.cat([under, centroid, spread, log_area], dim=-1)  # [n, 2, c + 5]
        offset = centroid[:, 0] - centroid[:, 1]
        pooled = torch.cat([feats.amax(-1), feats.mean(-1)], dim=1)
        return torch.cat([objects.flatten(1), offset, pooled], dim=1)

    def _colour_masks(
        self,
        packed_frames: torch.Tensor,
        colours: torch.Tensor,
        frame_index: torch.Tensor,
        colour_map: torch.Tensor | None,
    ) -> torch.Tensor:
        """Similarity of every full-resolution pixel to each object's colour, area-averaged to the feature grid."""
        frames = nn.functional.pixel_shuffle(packed_frames, self.downsample)  # [b, 3, S, S]
        b, _, s, _ = frames.shape
        pixels = frames.reshape(b, 3, s * s)[frame_index]  # [n, 3, S²]
        protos = self.colour_prototypes(colours, colour_map)  # [n, 2, 3]
        log_sim = -_square_distance(protos, pixels) / (2 * torch.exp(self.log_width) ** 2)  # [n, 2, S²]
        if self.config.colour_masks == "naming":
            log_sim = log_sim - self._log_naming_norm(frames, frame_index, colour_map)
        sim = torch.exp(log_sim).view(-1, 2, s, s)
        return nn.functional.avg_pool2d(sim, self.downsample).flatten(2)

    def _log_naming_norm(
        self, frames: torch.Tensor, frame_index: torch.Tensor, colour_map: torch.Tensor | None
    ) -> torch.Tensor:
        """[n, 1, S²]: per pixel of each question's frame, log Σ over the colour table's distinct colours of
        their similarity to it, so that a mask divided by it is the share of the pixel that the word names
        (``CompactConfig.colour_masks == "naming"``). Computed once per frame."""
        b, _, s, _ = frames.shape
        protos = self._rendered(self.distinct_colours).expand(b, -1, -1)  # [b, L, 3]
        if colour_map is not None:  # the frames' recolouring, one map per frame (every question of a frame shares it)
            frame_map = colour_map.new_zeros(b, 3, 4)
            frame_map[frame_index] = colour_map
            protos = _recolour(protos, frame_map)
        width = 2 * torch.exp(self.log_width) ** 2
        log_norm = torch.logsumexp(-_square_distance(protos, frames.reshape(b, 3, s * s)) / width, dim=1)  # [b, S²]
        return log_norm[frame_index].unsqueeze(1)

    def forward(self, images: torch.Tensor, text: torch.Tensor, colours: torch.Tensor | None = None) -> torch.Tensor:
        return self.answer_logits(self.encode_image(images), text, colours)
