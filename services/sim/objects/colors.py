"""The block colours of the tabletop (5.1): the seen palette and the unseen one (B.4)."""

from language.scenes import SEEN_BLOCK_COLOURS, UNSEEN_BLOCK_COLOURS

# Saturated, well separated hues so a VLM tells them apart in a 224×224 frame (the names are the
# scenes' vocabulary, language/scenes.py).
_RGB: dict[str, tuple[float, float, float]] = {
    "red": (0.86, 0.08, 0.08),
    "green": (0.10, 0.66, 0.16),
    "blue": (0.08, 0.25, 0.92),
    "yellow": (0.96, 0.86, 0.08),
    "purple": (0.50, 0.14, 0.72),
    "orange": (1.00, 0.50, 0.00),
    "brown": (0.48, 0.28, 0.10),
    "cyan": (0.00, 0.82, 0.88),
    "gray": (0.52, 0.52, 0.52),
    "pink": (1.00, 0.50, 0.74),
    # colours a detector trained on the seen set never met (the unseen split, B.4)
    "lime": (0.62, 1.00, 0.20),
    "navy": (0.04, 0.06, 0.40),
    "olive": (0.46, 0.46, 0.06),
    "teal": (0.00, 0.45, 0.45),
    "maroon": (0.45, 0.00, 0.10),
    "beige": (0.90, 0.84, 0.64),
    "gold": (0.85, 0.66, 0.12),
    "magenta": (0.90, 0.00, 0.90),
}
SEEN_COLORS = {name: _RGB[name] for name in SEEN_BLOCK_COLOURS}
UNSEEN_COLORS = {name: _RGB[name] for name in UNSEEN_BLOCK_COLOURS}
COLORS = {**SEEN_COLORS, **UNSEEN_COLORS}
