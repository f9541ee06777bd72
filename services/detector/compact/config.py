"""The compact detector's config: both networks' shape, input and provenance, saved with the weights.

A weights folder holds ``compact.json`` (this config: architecture, input crop and views, how the
weights were made, the operating point chosen on validation) and ``compact.safetensors``;
``model.py`` builds, saves and loads them.
"""

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

WEIGHTS_FILE = "compact.safetensors"
CONFIG_FILE = "compact.json"
ARCHITECTURES = ("film", "object", "relation")
COLOUR_MASKS = ("similarity", "naming")
GROUNDED_ARCHITECTURES = ("object", "relation")  # masks from the question's colour words (compact/grounding.py)


@dataclass(frozen=True)
class CompactConfig:
    image_size: int = 128
    stem_channels: tuple[int, ...] = (16, 32, 48)
    film_blocks: int = 2
    text_dim: int = 3 * 384  # question, subject, object (compact/text.py)
    text_hidden: int = 128
    head_hidden: int = 64
    # "film": CompactNet (model.py); "object": ObjectNet (object_net.py), grounded on colour words;
    # "relation": RelationNet (relation_net.py), ObjectNet made colour-blind but for the masks
    architecture: str = "film"
    mean: tuple[float, float, float] = (0.5, 0.5, 0.5)
    std: tuple[float, float, float] = (0.25, 0.25, 0.25)
    crop: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)  # top, left, bottom, right (compact/image.py)
    views: int = 1  # camera views side by side in each frame (sim camera 'front+wrist': 2); the crop is the first's
    text_model: str = "sentence-transformers/all-MiniLM-L6-v2"
    # ObjectNet: object words grounded by the colour a person names for them ('apple' → red,
    # compact/grounding.py OBJECT_COLOURS); empty: colour words only (the tabletop's blocks)
    object_colours: dict = field(default_factory=dict)
    # The values of the colour words (compact/grounding.py COLOUR_TABLES): "css" (v3, the room's) or "xkcd"
    colour_table: str = "css"
    # How a colour word's mask reads a pixel (object_net.py ObjectNet._colour_masks): "similarity", its
    # closeness to the word's colour; "naming", the share of the pixel that the word names against every
    # other colour of the table (a yellow pixel is not gold, however the light shifts both)
    colour_masks: str = "similarity"
    training: dict = field(default_factory=dict)  # how the weights were made: command, data, metrics
    # When an answer counts as a violation, chosen on the validation split (operating_point.py):
    # {"violation_confidence": c, "rule": ..., "split": "val", "at_choice": {...}, ...}; empty: 0.5.
    operating_point: dict = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path) -> "CompactConfig":
        raw = json.loads(path.read_text())
        raw["stem_channels"] = tuple(raw["stem_channels"])
        raw["mean"], raw["std"] = tuple(raw["mean"]), tuple(raw["std"])
        raw["crop"] = tuple(raw.get("crop", (0.0, 0.0, 1.0, 1.0)))
        if raw.get("architecture", "film") not in ARCHITECTURES:
            raise ValueError(
                f"{path}: unknown architecture {raw['architecture']!r}; expected one of {', '.join(ARCHITECTURES)}"
            )
        return cls(**raw)

    def __post_init__(self) -> None:
        if self.views < 1 or (self.views > 1 and self.architecture != "object"):
            raise ValueError(f"views={self.views}: one view, or several with the 'object' architecture")
        from services.detector.compact.grounding import COLOUR_INDEX, COLOUR_TABLES

        if self.colour_table not in COLOUR_TABLES:
            raise ValueError(f"colour_table {self.colour_table!r}: expected one of {', '.join(COLOUR_TABLES)}")

        if self.colour_masks not in COLOUR_MASKS:
            raise ValueError(f"colour_masks {self.colour_masks!r}: expected one of {', '.join(COLOUR_MASKS)}")
        unknown = sorted(c for c in self.object_colours.values() if c not in COLOUR_INDEX)
        if unknown:
            raise ValueError(f"object_colours: {', '.join(unknown)} not in the colour lexicon (compact/grounding.py)")

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(asdict(self), indent=2) + "\n")
