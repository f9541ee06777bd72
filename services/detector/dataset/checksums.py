"""Checksums of a dataset's splits: a figure in the docs is a figure anyone gets.

Collection is deterministic on one machine (same seeds, same frames, byte for byte), but MuJoCo's
floating point differs between CPUs and a change to the sim (a skill that waits for a block to
settle) changes every episode after it; re-collected, a split is then other frames. So the
evaluation splits are committed (``services/detector/splits/<scene>``) with ``checksums.json``:
per split the SHA-256 of its labels file and one over its frames (each frame's name and digest,
in name order). ``doremi detector eval`` and ``calibrate`` verify a split against it before
scoring and refuse one that differs; ``doremi dataset collect`` writes the file for what it
collected, so two collections can be compared file to file.
"""

import hashlib
import json
from pathlib import Path

from services.detector.dataset.format import read_split, split_path

CHECKSUMS_FILE = "checksums.json"
COMMITTED_SPLITS = Path(__file__).resolve().parents[1] / "splits"  # <scene>/: val, test and unseen as committed


class SplitMismatch(ValueError):
    """A split on disk that is not the one its checksums name."""


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def split_checksum(root: Path, split: str) -> dict:
    """{"rows": n, "frames": n, "labels_sha256": ..., "frames_sha256": ...} of ``split`` under ``root``."""
    rows = read_split(root, split)
    frames = sorted({r.frame for r in rows})
    listing = "".join(f"{name} {_sha256(root / name)}\n" for name in frames)
    return {
        "rows": len(rows),
        "frames": len(frames),
        "labels_sha256": _sha256(split_path(root, split)),
        "frames_sha256": hashlib.sha256(listing.encode()).hexdigest(),
    }


def read_checksums(root: Path) -> dict[str, dict]:
    path = root / CHECKSUMS_FILE
    return json.loads(path.read_text())["splits"] if path.is_file() else {}


def write_checksums(root: Path, splits: tuple[str, ...]) -> dict[str, dict]:
    """Record the checksums of ``splits`` (the others already recorded are kept)."""
    recorded = {**read_checksums(root), **{s: split_checksum(root, s) for s in splits}}
    (root / CHECKSUMS_FILE).write_text(json.dumps({"algorithm": "sha256", "splits": recorded}, indent=2) + "\n")
    return recorded


def verify_split(root: Path, split: str) -> bool:
    """True when ``root`` records checksums for ``split`` and the split matches them; False when it records
    none; :class:`SplitMismatch` naming what differs otherwise."""
    expected = read_checksums(root).get(split)
    if expected is None:
        return False
    got = split_checksum(root, split)
    differ = [k for k in expected if got.get(k) != expected[k]]
    if differ:
        detail = ", ".join(f"{k} {got.get(k)} (recorded {expected[k]})" for k in differ)
        raise SplitMismatch(
            f"split {split!r} under {root} is not the one {CHECKSUMS_FILE} records: {detail}; "
            "its figures would not be comparable (restore it from the repository, or collect a new dataset elsewhere)"
        )
    return True
