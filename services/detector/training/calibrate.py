"""``doremi detector calibrate``: choose compact weights' operating point on a validation split and save it.

The weights are scored through the service's own backend (the same preprocessing and batching as
``/v1/detect``), the point is chosen by ``operating_point.choose`` and written into the weights'
``compact.json`` under ``operating_point``, which the service then runs at. ``doremi detector
train`` ends with this on its data's val split.
"""

from dataclasses import replace
from pathlib import Path

from services.detector.backends.compact import CompactDetector
from services.detector.compact.config import CONFIG_FILE, CompactConfig
from services.detector.compact.text import QuestionEncoder
from services.detector.config import DetectorSettings
from services.detector.dataset.checksums import COMMITTED_SPLITS
from services.detector.operating_point import TARGET_TNR, TARGET_TPR, choose
from services.detector.training.evaluate import labelled, score_split

REPOSITORY = COMMITTED_SPLITS.parents[2]


def recorded_path(data: Path) -> str:
    """``data`` as the weights record it: relative to the repository when it lies inside, so that
    committed weights name no machine's folders (the committed splits: services/detector/splits/…)."""
    resolved = data.resolve()
    return str(resolved.relative_to(REPOSITORY)) if resolved.is_relative_to(REPOSITORY) else str(data)


def calibrate(
    model_dir: Path,
    data: Path,
    split: str = "val",
    target_tpr: float = TARGET_TPR,
    target_tnr: float = TARGET_TNR,
    encoder: QuestionEncoder | None = None,
) -> dict:
    """Score ``split`` of ``data`` with the weights in ``model_dir``, save the chosen point there and return it."""
    if split == "test":
        raise ValueError("the test split is what gets reported; choose the operating point on val")
    backend = CompactDetector(DetectorSettings(backend="compact", model=str(model_dir)), encoder=encoder)
    scored, _, _ = score_split(backend, data, split)
    point = {**choose(labelled(scored), target_tpr, target_tnr), "split": split, "data": recorded_path(data)}
    config_path = model_dir / CONFIG_FILE
    config = CompactConfig.load(config_path)
    replace(config, operating_point=point).save(config_path)
    return point
