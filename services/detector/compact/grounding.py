"""Colour words → where they are in the frame: the compact detector's grounding of 'the red block'.

A few-MB CNN cannot learn what 'red' looks like from a sentence vector: MiniLM embeds 'red block'
and 'blue block' to nearly the same vector, and trained that way the colour prototypes collapsed
to one grey (docs/benchmarks.md, Detector). So the colour of each object a question names is
read from the words, as any VLM knows it: a lexicon of colour terms with their standard sRGB
values (CSS Color Module Level 4 named colours, or the xkcd colour survey's: ``COLOUR_TABLES``;
the weights name theirs). The model maps those values into the rendered
colour space with one learnt affine transform shared by all colours, plus a small learnt
correction per colour it has seen in training; a colour never seen in training (the unseen
split, B.4) still gets the shared transform of its lexicon value.

The room's objects are named by what they are, not by a colour: 'the apple', 'the plate'. Weights
that ground object words (``CompactConfig.object_colours``, saved with them) look each up in
:data:`OBJECT_COLOURS`, the colour a person names for the thing (an apple is red, a carrot
orange), a lexicon colour as above; a colour word in the phrase wins ('the green apple', 'the
blue cup'). Weights without the table (the tabletop's) read colour words only, as before.
"""

from collections.abc import Sequence
from functools import lru_cache

import torch

from services.detector.compact.text import question_roles

NO_COLOUR = -1

# CSS named colours (sRGB, 0-255) of the colour terms a tabletop instruction uses.
LEXICON: dict[str, tuple[int, int, int]] = {
    "red": (255, 0, 0),
    "green": (0, 128, 0),
    "blue": (0, 0, 255),
    "yellow": (255, 255, 0),
    "purple": (128, 0, 128),
    "orange": (255, 165, 0),
    "brown": (165, 42, 42),
    "cyan": (0, 255, 255),
    "gray": (128, 128, 128),
    "grey": (128, 128, 128),
    "pink": (255, 192, 203),
    "black": (0, 0, 0),
    "white": (255, 255, 255),
    "lime": (0, 255, 0),
    "navy": (0, 0, 128),
    "olive": (128, 128, 0),
    "teal": (0, 128, 128),
    "maroon": (128, 0, 0),
    "beige": (245, 245, 220),
    "gold": (255, 215, 0),
    "magenta": (255, 0, 255),
    "violet": (238, 130, 238),
    "silver": (192, 192, 192),
    "tan": (210, 180, 140),
    "turquoise": (64, 224, 208),
    "indigo": (75, 0, 130),
    "crimson": (220, 20, 60),
}
COLOUR_NAMES = tuple(LEXICON)

# The same terms as the xkcd colour survey named them (Randall Munroe, 2010: 954 names from some
# 222,000 people choosing a name for random colours, public domain; matplotlib.colors.XKCD_COLORS
# has the full table). CSS values are a web designer's definitions (CSS "brown" is a dark red);
# these are what people call a colour. 'gray' is the survey's 'grey'.
XKCD: dict[str, tuple[int, int, int]] = {
    "red": (229, 0, 0),
    "green": (21, 176, 26),
    "blue": (3, 67, 223),
    "yellow": (255, 255, 20),
    "purple": (126, 30, 156),
    "orange": (249, 115, 6),
    "brown": (101, 55, 0),
    "cyan": (0, 255, 255),
    "gray": (146, 149, 145),
    "grey": (146, 149, 145),
    "pink": (255, 129, 192),
    "black": (0, 0, 0),
    "white": (255, 255, 255),
    "lime": (170, 255, 50),
    "navy": (1, 21, 62),
    "olive": (110, 117, 14),
    "teal": (2, 147, 134),
    "maroon": (101, 0, 33),
    "beige": (230, 218, 166),
    "gold": (219, 180, 12),
    "magenta": (194, 0, 120),
    "violet": (154, 14, 234),
    "silver": (197, 201, 199),
    "tan": (209, 178, 111),
    "turquoise": (6, 194, 172),
    "indigo": (56, 2, 130),
    "crimson": (140, 0, 15),
}
COLOUR_TABLES = {"css": LEXICON, "xkcd": XKCD}  # a weights' config names its table (CompactConfig.colour_table)

# The colour a person names for a thing, as a lexicon colour: the room's foods (training and unseen,
# B.4), its distractors and its plate. Chosen from the words, not fitted to the renders.
OBJECT_COLOURS: dict[str, str] = {
    "apple": "red",
    "strawberry": "crimson",
    "banana": "yellow",
    "orange": "orange",
    "lemon": "yellow",
    "carrot": "orange",
    "chicken": "tan",
    "corn": "gold",
    "fish": "silver",
    "meat": "maroon",
    "peach": "pink",
    "pear": "olive",
    "pizza": "orange",
    "pumpkin": "orange",
    "shrimp": "pink",
    "plate": "white",
    "ball": "white",
    "hammer": "brown",
}
COLOUR_INDEX = {name: i for i, name in enumerate(COLOUR_NAMES)}


def lexicon_rgb(table: str = "css") -> torch.Tensor:
    """[len(COLOUR_NAMES), 3] floats in [0, 1], in COLOUR_NAMES order, from the named colour table."""
    if table not in COLOUR_TABLES:
        raise ValueError(f"unknown colour table {table!r}; tables: {', '.join(COLOUR_TABLES)}")
    values = COLOUR_TABLES[table]
    return torch.tensor([values[n] for n in COLOUR_NAMES], dtype=torch.float32) / 255.0


ObjectColours = tuple[tuple[str, str], ...]  # (object word, lexicon colour) pairs, hashable for the cache


def colour_of(phrase: str, object_colours: ObjectColours = ()) -> int:
    """'the red block' → index of 'red'; with ``object_colours``, 'the apple' → its colour's index;
    NO_COLOUR when the phrase names neither ('table', 'place b')."""
    words = phrase.lower().replace("-", " ").split()
    for word in words:
        if word in COLOUR_INDEX:
            return COLOUR_INDEX[word]
    named = dict(object_colours)
    for word in words:
        if word in named:
            return COLOUR_INDEX[named[word]]
    return NO_COLOUR


@lru_cache(maxsize=4096)
def _colours_of_question(question: str, object_colours: ObjectColours) -> tuple[int, int]:
    subject, obj = question_roles(question)
    return colour_of(subject, object_colours), colour_of(obj, object_colours)


def question_colours(questions: Sequence[str], object_colours: dict[str, str] | None = None) -> torch.Tensor:
    """[n, 2] long: the lexicon colour of each question's subject and object (NO_COLOUR where none), object
    words looked up in ``object_colours`` (the weights' table; none: colour words only).

    A monitor asks the same few questions every 0.2 s, so each is parsed once (as its embedding is)."""
    table = tuple(sorted((object_colours or {}).items()))
    return torch.tensor([_colours_of_question(q, table) for q in questions], dtype=torch.long).view(len(questions), 2)
