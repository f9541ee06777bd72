"""RelationNet: ObjectNet made colour-blind, so that a colour it never saw is grounded as well as one it did.

ObjectNet (object_net.py) reads the RGB frame with its backbone and adds a learnt correction to
the prototype of every colour it saw in training. Both let it memorise the training palette: on
block colours no training frame had (the unseen split, B.4) its `on` answers caught fewer than
half of the violations (docs/benchmarks.md, Detector). RelationNet keeps ObjectNet's grounding
and changes what may depend on a colour:

1. the backbone reads the frame's intensity only (the mean of R, G and B), so its features cannot
   tell one hue from another; the recolouring augmentation's hue rotation (about the grey axis)
   leaves that intensity unchanged and moves the masks' prototypes with the frame, so every
   colour the masks name looks alike to the rest of the network;
2. a colour word reaches the network only as a mask: the distance of every pixel to the word's
   CSS value (compact/grounding.py) under one affine map into the rendered colours that all
   colours share, with no correction per colour;
3. a small relation branch judges geometry and contact between the grounded regions: two
   convolutions (half the backbone's width) over the intensity features with the subject's and
   the object's masks as two more channels, pooled under each mask and over the frame, beside
   ObjectNet's descriptors.

The branch runs once per question, the backbone once per frame as before.
"""

import torch
from torch import nn

from services.detector.compact.config import CompactConfig
from services.detector.compact.object_net import ObjectNet, _conv_bn


class RelationNet(ObjectNet):
    image_channels = 1  # intensity: the hue of a frame reaches the network only through the masks
    per_colour_offsets = False

    def __init__(self, config: CompactConfig) -> None:
        super().__init__(config)  # CompactConfig refuses several views for any architecture but ObjectNet
        c = config.stem_channels[-1]
        self.relation = nn.Sequential(_conv_bn(c + 2, c // 2), _conv_bn(c // 2, c // 2, dilation=2))

    @staticmethod
    def view_width(c: int) -> int:
        return ObjectNet.view_width(c) + 3 * (c // 2)  # the relation branch under each mask, and its max

    def backbone_input(self, views: torch.Tensor) -> torch.Tensor:
        """[b, 3, S, S] frames in [0, 1] → their normalised intensity [b, 1, S, S]."""
        return (views.mean(1, keepdim=True) - self.mean.mean()) / self.std.mean()

    def _describe_view(
        self, features: torch.Tensor, colours: torch.Tensor, frame_index: torch.Tensor, colour_map: torch.Tensor | None
    ) -> torch.Tensor:
        feats, masks = self._ground(features, colours, frame_index, colour_map)
        n, c, hw = feats.shape
        side = int(hw**0.5)
        related = self.relation(torch.cat([feats, masks], dim=1).view(n, c + 2, side, side)).flatten(2)  # [n, c/2, hw]
        attn = masks / (masks.sum(-1, keepdim=True) + 1e-4)
        under = torch.bmm(attn, related.transpose(1, 2)).flatten(1)  # [n, 2 · c/2]
        return torch.cat([self._describe(feats, masks), under, related.amax(-1)], dim=1)


def warm_start(model: RelationNet, source: ObjectNet) -> list[str]:
    """Start ``model`` from an ObjectNet's weights: every tensor of the same name and shape is copied, the
    first convolution summed over its RGB inputs (so it reads intensity as the source read a grey frame),
    and the head's first layer keeps the source's columns (ObjectNet's description comes first in
    RelationNet's), the relation branch's columns starting at zero. The per-colour offsets are left
    behind, and so is the colour table's lexicon (``model``'s config names its own). Returns the names of
    the tensors that were not taken from the source."""
    mine, theirs = model.state_dict(), source.state_dict()
    fresh = []
    with torch.no_grad():
        for name, tensor in mine.items():
            src = theirs.get(name)
            if name == "lexicon":
                continue
            if src is not None and src.shape == tensor.shape:
                tensor.copy_(src)
            elif name == "backbone.0.0.weight" and src is not None:
                tensor.copy_(src.sum(1, keepdim=True))
            elif name == "head.0.weight" and src is not None and src.shape[0] == tensor.shape[0]:
                tensor.zero_()
                tensor[:, : src.shape[1]] = src
            else:
                fresh.append(name)
    return fresh
