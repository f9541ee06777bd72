"""``doremi eval``: one suite or all of them, from jobs to results.json, table.md and plots.

The ``constraints`` suite (D.1) has its own runner, ``evaluation/consistency.py``; both read the
options of ``evaluation/options.py``."""

import datetime
import json
import time
from pathlib import Path
from typing import Any

from evaluation.aggregate import EpisodeRecord
from evaluation.consistency import run_consistency
from evaluation.options import SweepOptions, machine_description
from evaluation.progress import SweepProgress
from evaluation.report import TABLE_FILE, write_outputs
from evaluation.runner import DEFAULT_FACTORY, run_jobs
from evaluation.suites import ALL_SUITES, EpisodeJob, get_suite, jobs


def _kwargs_for(job: EpisodeJob, base: dict[str, Any]) -> dict[str, Any]:
    """A job that names its own backends or detector settings (Table 5) gets a stack with those loaded."""
    hints = job.task.backends
    kwargs = dict(base)
    if hints.planner:
        kwargs["planner_backend"] = hints.planner
    if hints.detector:
        kwargs["detector_backend"] = hints.detector
    if job.services.get("detector"):
        kwargs["detector_settings"] = job.services["detector"]
    return kwargs


def run_grouped(job_list: list[EpisodeJob], options: SweepOptions, progress) -> list[EpisodeRecord]:
    """Jobs grouped by the stack they need, each group on its own pool; records in job order."""
    groups: dict[str, list[int]] = {}
    for i, job in enumerate(job_list):
        groups.setdefault(json.dumps(_kwargs_for(job, options.factory_kwargs()), sort_keys=True), []).append(i)
    records: list[EpisodeRecord | None] = [None] * len(job_list)
    for key, indices in groups.items():
        done = run_jobs(
            [job_list[i] for i in indices],
            options.workers,
            options.runner or DEFAULT_FACTORY,
            json.loads(key),
            options.ray_address,
            progress,
        )
        for i, record in zip(indices, done, strict=True):
            records[i] = record
    return [r for r in records if r is not None]


def run_suite(name: str, out: Path, options: SweepOptions) -> dict[str, Any]:
    if name == "constraints":
        if options.columns is not None:
            raise ValueError("--columns: the constraints suite has one column (DoReMi); run it without --columns")
        return run_consistency(out, options)
    suite = get_suite(name)
    if options.detector_mode == "oracle" and any("backends" in v.options for v in suite.variants):
        raise ValueError(f"suite {name} compares detector backends; it cannot run with --detector-mode oracle")
    job_list = list(
        jobs(
            suite,
            options.seeds,
            options.episodes,
            options.base_seed,
            options.max_levels,
            options.task_options(),
            options.columns,
        )
    )
    started = time.monotonic()
    with SweepProgress(name, len(job_list), quiet=options.quiet) as progress:
        records = run_grouped(job_list, options, progress)
    meta = {
        "command": options.command,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_description(),
        "seeds": options.seeds,
        "episodes_per_seed": options.episodes,
        "base_seed": options.base_seed,
        "max_levels": options.max_levels,
        "columns": list(options.columns) if options.columns else "all",
        "workers": options.workers,
        "runner": options.runner or DEFAULT_FACTORY,
        "backends": options.factory_kwargs(),
        "detector_mode": options.detector_mode or "per suite (service unless a column says oracle)",
        "wall_s": round(time.monotonic() - started, 3),
    }
    return write_outputs(suite, records, meta, out)


def run_suites(name: str, out: str | Path, options: SweepOptions) -> int:
    if name not in (*ALL_SUITES, "all"):
        raise ValueError(f"unknown suite {name!r}; valid: {', '.join(ALL_SUITES)}, all")
    out = Path(out)
    names = list(ALL_SUITES) if name == "all" else [name]
    for suite_name in names:
        folder = out / suite_name if name == "all" else out
        run_suite(suite_name, folder, options)
        if not options.quiet:
            print((folder / TABLE_FILE).read_text())
    return 0


__all__ = ["SweepOptions", "run_grouped", "run_suite", "run_suites"]
