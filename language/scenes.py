"""The names the scenes' objects and places go by (paper 5.1, 5.2.1, B.3-B.4).

The sim builds its objects from these names (their colours and shapes are its own); the planner
grounds instructions in them and the orchestrator refuses, before an episode starts, an
instruction that names anything else (docs/design.md "Grounding an instruction").
"""

from dataclasses import dataclass

SEEN_BLOCK_COLOURS = ("red", "green", "blue", "yellow", "purple", "orange", "brown", "cyan", "gray", "pink")
UNSEEN_BLOCK_COLOURS = ("lime", "navy", "olive", "teal", "maroon", "beige", "gold", "magenta")
"""Block colours a detector trained on the seen set never met (the unseen split, B.4)."""
BLOCK_COLOURS = SEEN_BLOCK_COLOURS + UNSEEN_BLOCK_COLOURS
BOX_COLOURS = ("red", "yellow", "orange", "green", "blue", "purple")
TRAINING_FOODS = ("apple", "green apple", "strawberry", "banana", "orange", "lemon")
UNSEEN_FOODS = ("carrot", "chicken", "corn", "fish", "meat", "peach", "pear", "pizza", "pumpkin", "shrimp")
ROOM_DISTRACTORS = ("blue cup", "white cup", "soccer ball", "hammer")
FIXTURE, TABLE, PLATE, PLACE_A, PLACE_B = "fixture", "table", "plate", "place a", "place b"


@dataclass(frozen=True)
class SceneVocabulary:
    """What a session of a scene can contain: its objects and the places things go to."""

    scene: str
    objects: tuple[str, ...]
    places: tuple[str, ...]


def scene_vocabulary(scene: str) -> SceneVocabulary:
    """'tabletop' → every block and the fixture and table; 'room' → boxes, foods, distractors and
    the plate and places A and B."""
    if scene == "tabletop":
        return SceneVocabulary(scene, tuple(f"{c} block" for c in BLOCK_COLOURS), (FIXTURE, TABLE))
    if scene == "room":
        objects = (*(f"{c} box" for c in BOX_COLOURS), *TRAINING_FOODS, *UNSEEN_FOODS, *ROOM_DISTRACTORS)
        return SceneVocabulary(scene, objects, (PLATE, PLACE_A, PLACE_B))
    raise ValueError(f"unknown scene {scene!r}; scenes: tabletop, room")
