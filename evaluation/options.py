"""The options of a ``doremi eval`` run (its flags) and the machine it ran on, as its results
record them: shared by the suite sweep (``evaluation/sweep.py``) and the constraints suite
(``evaluation/consistency.py``), neither of which imports the other's options from it."""

import os
import platform
from dataclasses import dataclass
from typing import Any

from evaluation.engine import NO_DETECTOR


@dataclass(frozen=True)
class SweepOptions:
    seeds: int = 1
    episodes: int = 1
    workers: int = 1
    ray_address: str | None = None
    base_seed: int = 0
    max_levels: int | None = None
    runner: str | None = None
    planner_backend: str | None = None
    detector_backend: str | None = None
    detector_mode: str | None = None
    columns: tuple[str, ...] | None = None  # only these variants of the suite (None: all)
    command: str = ""
    quiet: bool = False

    def factory_kwargs(self) -> dict[str, Any]:
        detector = self.detector_backend
        if detector is None and self.detector_mode == "oracle":
            detector = NO_DETECTOR
        return {
            k: v
            for k, v in (("planner_backend", self.planner_backend), ("detector_backend", detector))
            if v is not None
        }

    def task_options(self) -> dict[str, Any]:
        return {"detector": self.detector_mode} if self.detector_mode else {}


def machine_description() -> str:
    return f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}"
