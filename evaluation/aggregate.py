"""From episode records to the numbers of a paper table: per cell (setting × level × variant),
success rate and execution time as mean (± std over seeds), planning counts, detector confusion.

Execution time is averaged over the successful episodes of a seed (the paper measures it "under
high success rates"); a seed without a success contributes no time.
"""

import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from schemas.confusion import Confusion


@dataclass(frozen=True)
class EpisodeRecord:
    """One finished (or crashed) episode of a sweep, as stored in results.json."""

    suite: str
    setting: str
    level: str
    variant: str
    policy: str
    seed_index: int
    episode_index: int
    seed: int
    task: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None = None
    extra: dict[str, Any] | None = None

    @property
    def success(self) -> bool:
        return bool(self.result and self.result["success"])

    @property
    def exec_time_s(self) -> float | None:
        return None if self.result is None else float(self.result["exec_time_s"])


@dataclass(frozen=True)
class MeanStd:
    mean: float | None
    std: float | None
    n: int

    @classmethod
    def of(cls, values: Sequence[float]) -> "MeanStd":
        if not values:
            return cls(None, None, 0)
        std = statistics.pstdev(values) if len(values) > 1 else 0.0
        return cls(statistics.fmean(values), std, len(values))


@dataclass(frozen=True)
class CellSummary:
    setting: str
    level: str
    variant: str
    policy: str
    episodes: int
    errors: int
    service_failures: int
    success_pct: MeanStd
    exec_time_s: MeanStd
    n_plans: MeanStd
    confusion: Confusion
    step_duration_s: MeanStd
    steps_per_episode: float | None
    detection_time_s: MeanStd
    true_violations: int
    false_alarms: int
    extra: dict[str, Any] = field(default_factory=dict)


def _by_seed(records: Iterable[EpisodeRecord]) -> dict[int, list[EpisodeRecord]]:
    groups: dict[int, list[EpisodeRecord]] = defaultdict(list)
    for record in records:
        groups[record.seed_index].append(record)
    return groups


SERVICE_FAILURE_MARKERS = ("failure", "unavailable")


def ended_on_service_failure(record: EpisodeRecord) -> bool:
    """The episode ended because a service failed for good, not because the policy failed the task."""
    return record.result is not None and any(m in record.result["ended_reason"] for m in SERVICE_FAILURE_MARKERS)


def summarize_cell(records: Sequence[EpisodeRecord]) -> CellSummary:
    first = records[0]
    seeds = _by_seed(records)
    success_per_seed = [100.0 * sum(r.success for r in group) / len(group) for group in seeds.values()]
    time_per_seed = [
        statistics.fmean(times)
        for group in seeds.values()
        if (times := [r.exec_time_s for r in group if r.success and r.exec_time_s is not None])
    ]
    plans_per_seed = [
        statistics.fmean(plans)
        for group in seeds.values()
        if (plans := [r.result["n_plans"] for r in group if r.result is not None])
    ]
    finished = [r.result for r in records if r.result is not None]
    confusion = sum((Confusion.model_validate(res["detector_confusion"]) for res in finished), Confusion())
    durations = [s["ended_s"] - s["started_s"] for res in finished for s in res["steps"]]
    violations = [v for res in finished for v in res["violations"]]
    return CellSummary(
        setting=first.setting,
        level=first.level,
        variant=first.variant,
        policy=first.policy,
        episodes=len(records),
        errors=sum(r.result is None for r in records),
        service_failures=sum(ended_on_service_failure(r) for r in records),
        success_pct=MeanStd.of(success_per_seed),
        exec_time_s=MeanStd.of(time_per_seed),
        n_plans=MeanStd.of(plans_per_seed),
        confusion=confusion,
        step_duration_s=MeanStd.of(durations),
        steps_per_episode=(len(durations) / len(finished)) if finished else None,
        detection_time_s=MeanStd.of([t for res in finished for t in res["detection_times_s"]]),
        true_violations=sum(v.get("ground_truth_satisfied") is False for v in violations),
        false_alarms=sum(v.get("ground_truth_satisfied") is True for v in violations),
    )


def summarize(records: Iterable[EpisodeRecord]) -> list[CellSummary]:
    """One summary per (setting, level, variant), in the order the records first appear."""
    cells: dict[tuple[str, str, str], list[EpisodeRecord]] = {}
    for record in records:
        cells.setdefault((record.setting, record.level, record.variant), []).append(record)
    return [summarize_cell(group) for group in cells.values()]


@dataclass(frozen=True)
class AcceptanceCheck:
    """Issue #8's acceptance at one disturbed level: DoReMi vs each baseline."""

    setting: str
    level: str
    baseline: str
    doremi_success_pct: float | None
    baseline_success_pct: float | None
    success_ok: bool
    paired_episodes: int
    doremi_paired_time_s: float | None
    baseline_paired_time_s: float | None
    time_ok: bool | None


def acceptance(
    records: Sequence[EpisodeRecord], doremi: str = "DoReMi", time_baseline: str = "IM"
) -> list[AcceptanceCheck]:
    """Success of DoReMi ≥ every baseline; its time ≤ IM's on the episodes both solved (paired by seed)."""
    cells = {(c.setting, c.level, c.variant): c for c in summarize(records)}
    by_episode = {(r.setting, r.level, r.variant, r.seed): r for r in records}
    checks: list[AcceptanceCheck] = []
    for (setting, level, variant), cell in cells.items():
        ours = cells.get((setting, level, doremi))
        if variant == doremi or variant.startswith(doremi + " ") or ours is None or cell.policy == "im_oracle":
            continue
        if _undisturbed(records, setting, level):
            continue
        pairs = [
            (mine.exec_time_s, theirs.exec_time_s)
            for (s, lv, v, seed), mine in by_episode.items()
            if (s, lv, v) == (setting, level, doremi)
            and (theirs := by_episode.get((setting, level, variant, seed))) is not None
            and mine.success
            and theirs.success
        ]
        ours_pct, theirs_pct = ours.success_pct.mean, cell.success_pct.mean
        timed = variant == time_baseline and bool(pairs)
        mine_t = statistics.fmean(p[0] for p in pairs) if timed else None
        theirs_t = statistics.fmean(p[1] for p in pairs) if timed else None
        checks.append(
            AcceptanceCheck(
                setting,
                level,
                variant,
                ours_pct,
                theirs_pct,
                success_ok=ours_pct is not None and theirs_pct is not None and ours_pct >= theirs_pct,
                paired_episodes=len(pairs),
                doremi_paired_time_s=mine_t,
                baseline_paired_time_s=theirs_t,
                time_ok=None if not timed else bool(mine_t <= theirs_t + 1e-9),
            )
        )
    return checks


def _undisturbed(records: Sequence[EpisodeRecord], setting: str, level: str) -> bool:
    for record in records:
        if record.setting == setting and record.level == level:
            disturbances = record.task.get("disturbances", {})
            return not any(math.fabs(float(v)) > 0 for v in disturbances.values())
    return True
