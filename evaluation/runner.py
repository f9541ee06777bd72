"""Runs the episodes of a sweep in parallel: a local process pool, or Ray when a cluster address
is given (docs/design.md "Where users outgrow one machine": sweeps are embarrassingly parallel, never a
home-made scheduler).

Each worker builds one episode runner from a factory named "module:callable" (by default the
in-process stack of ``evaluation.engine``) and reuses it for all the episodes it gets. A runner
is any object with ``run(task: TaskCreate) -> EpisodeResult`` (or ``(EpisodeResult, extra)``,
``extra`` a JSON-able dict kept in the record) and optionally ``close()``.
An episode that raises is recorded with its error and counted as a failure, never dropped.
"""

import importlib
import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Protocol

from evaluation.aggregate import EpisodeRecord
from evaluation.suites import EpisodeJob
from schemas.orchestrator import EpisodeResult, TaskCreate

log = logging.getLogger(__name__)

DEFAULT_FACTORY = "evaluation.engine:InProcessStack"
Progress = Callable[[int, int, EpisodeRecord], None]


class EpisodeRunner(Protocol):
    def run(self, task: TaskCreate) -> EpisodeResult | tuple[EpisodeResult, dict[str, Any]]: ...


def load_factory(spec: str) -> Callable[..., EpisodeRunner]:
    module_name, sep, attribute = spec.partition(":")
    if not sep or not module_name or not attribute:
        raise ValueError(f"runner factory must read 'module:callable', got {spec!r}")
    return getattr(importlib.import_module(module_name), attribute)


def _record(
    job: EpisodeJob, result: EpisodeResult | None, error: str | None, extra: dict[str, Any] | None = None
) -> EpisodeRecord:
    return EpisodeRecord(
        suite=job.suite,
        setting=job.setting,
        level=job.level,
        variant=job.variant,
        policy=job.task.policy,
        seed_index=job.seed_index,
        episode_index=job.episode_index,
        seed=job.task.seed,
        task=job.task.model_dump(mode="json"),
        result=None if result is None else result.model_dump(mode="json"),
        error=error,
        extra=extra,
    )


def run_one(runner: EpisodeRunner, job: EpisodeJob) -> EpisodeRecord:
    try:
        outcome = runner.run(job.task)
    except Exception as exc:  # one crashed episode must not end the sweep; it is recorded
        log.exception("episode %s/%s/%s seed %d failed", job.setting, job.level, job.variant, job.task.seed)
        return _record(job, None, f"{type(exc).__name__}: {exc}")
    if isinstance(outcome, tuple):  # a runner that measures more than the episode: (result, extra)
        result, extra = outcome
        return _record(job, result, None, extra)
    return _record(job, outcome, None)


_worker_runner: EpisodeRunner | None = None


def _init_worker(factory: str, factory_kwargs: dict[str, Any]) -> None:
    global _worker_runner
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _worker_runner = load_factory(factory)(**factory_kwargs)


def _run_in_worker(job: EpisodeJob) -> EpisodeRecord:
    assert _worker_runner is not None, "worker used before its initializer ran"
    return run_one(_worker_runner, job)


def run_jobs(
    jobs: Iterable[EpisodeJob],
    workers: int = 1,
    factory: str = DEFAULT_FACTORY,
    factory_kwargs: dict[str, Any] | None = None,
    ray_address: str | None = None,
    progress: Progress | None = None,
) -> list[EpisodeRecord]:
    """All jobs' records in the order of ``jobs`` (completion order does not leak into results)."""
    job_list = list(jobs)
    kwargs = factory_kwargs or {}
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if ray_address is not None:
        return _run_ray(job_list, factory, kwargs, ray_address, progress)
    if workers == 1:
        return _run_inline(job_list, factory, kwargs, progress)
    return _run_pool(job_list, workers, factory, kwargs, progress)


def _run_inline(
    jobs: Sequence[EpisodeJob], factory: str, kwargs: dict, progress: Progress | None
) -> list[EpisodeRecord]:
    runner = load_factory(factory)(**kwargs)
    records: list[EpisodeRecord] = []
    try:
        for i, job in enumerate(jobs):
            records.append(run_one(runner, job))
            if progress:
                progress(i + 1, len(jobs), records[-1])
    finally:
        close = getattr(runner, "close", None)
        if close is not None:
            close()
    return records


def _run_pool(
    jobs: Sequence[EpisodeJob], workers: int, factory: str, kwargs: dict, progress: Progress | None
) -> list[EpisodeRecord]:
    records: list[EpisodeRecord | None] = [None] * len(jobs)
    # spawned, not forked: a fork copies the caller's executors without their threads, so a worker of a
    # process that had run threads (a test session, a notebook) could wait forever on one of them
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=spawn, initializer=_init_worker, initargs=(factory, kwargs)
    ) as pool:
        futures = {pool.submit(_run_in_worker, job): i for i, job in enumerate(jobs)}
        for done, future in enumerate(as_completed(futures), start=1):
            records[futures[future]] = future.result()
            if progress:
                progress(done, len(jobs), records[futures[future]])
    return [r for r in records if r is not None]


class RayUnavailable(RuntimeError):
    pass


def _run_ray(
    jobs: Sequence[EpisodeJob], factory: str, kwargs: dict, address: str, progress: Progress | None
) -> list[EpisodeRecord]:
    """The jobs on the Ray cluster at ``address``: an actor pool of up to one actor per CPU of the
    cluster, each actor one worker as in the local pool (``_init_worker``: its own runner, one
    thread), results in the order of the jobs. The project must be importable on every node (the
    same version installed there); the driver passes on only ``MUJOCO_GL``."""
    try:
        import ray
        from ray.util import ActorPool
    except ImportError as exc:
        raise RayUnavailable(
            f"--ray-address {address} needs Ray, which is not installed (pip install -e '.[ray]')"
        ) from exc
    env = {"OMP_NUM_THREADS": "1", **{k: os.environ[k] for k in ("MUJOCO_GL",) if k in os.environ}}
    ray.init(address=address, runtime_env={"env_vars": env}, log_to_driver=False)
    try:

        @ray.remote
        class _Worker:
            def __init__(self) -> None:
                _init_worker(factory, kwargs)

            def run(self, job: EpisodeJob) -> EpisodeRecord:
                return _run_in_worker(job)

        size = max(1, min(len(jobs), int(ray.cluster_resources().get("CPU", 1))))
        pool = ActorPool([_Worker.remote() for _ in range(size)])
        records: list[EpisodeRecord] = []
        started = time.monotonic()
        for i, record in enumerate(pool.map(lambda actor, job: actor.run.remote(job), jobs)):
            records.append(record)
            if progress:
                progress(i + 1, len(jobs), record)
        log.info("ray sweep of %d episodes on %d actors took %.1f s", len(jobs), size, time.monotonic() - started)
        return records
    finally:
        ray.shutdown()
