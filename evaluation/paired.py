"""Paired analysis: DoReMi against Inner Monologue on the same episodes (docs/results.md).

Every variant of a cell runs the same episode seeds, and the sim draws each disturbance per
object and occurrence (``services/sim/disturbances.py``): the k-th grasp of the red block drops
after the same hold time in both runs. So a level's DoReMi and IM episodes with one seed are a
pair, and their time difference is measured on the same scene and the same drops wherever the
two histories agree, not between two independent samples.

Per disturbed level: over the pairs both solved, the mean of IM's time − DoReMi's (the saving;
> 0: DoReMi faster) with a 95 % interval from the paired t distribution (n − 1 degrees of
freedom), and where each policy's time goes (:func:`breakdown`).
"""

import math
import statistics
from collections.abc import Sequence
from typing import Any

from evaluation.aggregate import EpisodeRecord

MISALIGNMENTS = frozenset({"drop", "pick_failure", "collapse", "obstacle_appeared"})
BREAKDOWN_KEYS = ("motion", "after_misalignment", "detection_delay", "recovery", "needless_recovery", "between_steps")


def disturbed(task: dict[str, Any]) -> bool:
    """A level with a misalignment rate: any disturbance on."""
    return any(float(v or 0.0) > 0.0 for v in (task.get("disturbances") or {}).values())


def t_interval(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float] | None:
    """The paired-t interval of the mean of ``values`` (None below two values)."""
    n = len(values)
    if n < 2:
        return None
    from scipy.stats import t

    mean = statistics.fmean(values)
    half = float(t.ppf(0.5 + confidence / 2, n - 1)) * statistics.stdev(values) / math.sqrt(n)
    return mean - half, mean + half


def breakdown(result: dict[str, Any]) -> dict[str, float]:
    """Where one episode's time goes, in sim seconds (their sum is the execution time):

    - ``motion``: steps of skills not run before, up to a misalignment within them;
    - ``after_misalignment``: from a misalignment to the end of the step it happened in (IM's
      wasted motion of Theorem 1; for DoReMi its detection delay and the abort);
    - ``detection_delay``: of that, misalignment to violation (DoReMi's Δt of eq. 2); shown beside
      ``after_misalignment``, not added to the sum;
    - ``recovery``: steps that run a skill again after a misalignment (the re-pick, the re-place);
    - ``needless_recovery``: of the recovery steps, those that began with the goal already met
      (a block that fell where it belonged, fetched again);
    - ``between_steps``: time outside steps (detector checks with the robot idle, planning in
      the realtime clock).
    """
    gt = result.get("ground_truth") or []
    mis = sorted(e["sim_time_s"] for e in gt if e["kind"] in MISALIGNMENTS)
    starts = [e for e in gt if e["kind"] == "skill_started"]
    out = dict.fromkeys(BREAKDOWN_KEYS, 0.0)
    seen: set[str] = set()
    in_steps = 0.0
    for step in result.get("steps", []):
        start, end = float(step["started_s"]), float(step["ended_s"])
        in_steps += end - start
        within = [t for t in mis if start - 1e-9 <= t < end]
        cut = within[0] if within else end
        recovery = bool(mis) and mis[0] <= start + 1e-9 and step["skill"] in seen
        goal_met = any(
            abs(e["sim_time_s"] - start) < 1e-6 and (e.get("detail") or {}).get("goal_satisfied") for e in starts
        )
        key = ("needless_recovery" if goal_met else "recovery") if recovery else "motion"
        out[key] += cut - start
        out["after_misalignment"] += end - cut
        seen.add(step["skill"])
    out["detection_delay"] = float(sum(result.get("detection_times_s") or []))
    out["between_steps"] = max(0.0, float(result["exec_time_s"]) - in_steps)
    return out


def _mean_breakdown(results: list[dict[str, Any]]) -> dict[str, float]:
    parts = [breakdown(r) for r in results]
    return {k: round(statistics.fmean(p[k] for p in parts), 4) for k in BREAKDOWN_KEYS} if parts else {}


def paired_rows(records: Sequence[EpisodeRecord], doremi: str = "DoReMi", baseline: str = "IM") -> list[dict]:
    """One row per disturbed (setting, level) that has both variants."""
    by_cell: dict[tuple[str, str], dict[str, dict[int, EpisodeRecord]]] = {}
    for r in records:
        if r.variant in (doremi, baseline):
            by_cell.setdefault((r.setting, r.level), {}).setdefault(r.variant, {})[r.seed] = r
    rows = []
    for (setting, level), variants in by_cell.items():
        ours, theirs = variants.get(doremi, {}), variants.get(baseline, {})
        seeds = sorted(set(ours) & set(theirs))
        if not seeds or not disturbed(ours[seeds[0]].task):
            continue
        both = [s for s in seeds if ours[s].success and theirs[s].success]
        savings = [theirs[s].exec_time_s - ours[s].exec_time_s for s in both]
        interval = t_interval(savings)
        rows.append(
            {
                "setting": setting,
                "level": level,
                "pairs": len(seeds),
                "both_solved": len(both),
                "doremi_only": sum(ours[s].success and not theirs[s].success for s in seeds),
                "baseline_only": sum(theirs[s].success and not ours[s].success for s in seeds),
                "mean_saving_s": round(statistics.fmean(savings), 4) if savings else None,
                "ci95_s": [round(v, 4) for v in interval] if interval else None,
                "interval": "paired t, 95 %",
                "breakdown": {
                    doremi: _mean_breakdown([ours[s].result for s in both]),
                    baseline: _mean_breakdown([theirs[s].result for s in both]),
                },
            }
        )
    return rows


def _pair(ours: dict, theirs: dict, key: str) -> str:
    return f"{ours.get(key, 0):.2f} / {theirs.get(key, 0):.2f}" if ours and theirs else "-"


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:+.{digits}f}"


def paired_markdown(rows: Sequence[dict], doremi: str = "DoReMi", baseline: str = "IM") -> str:
    if not rows:
        return ""
    lines = [
        f"Same seeds, same per-object disturbance draws. Saving = {baseline}'s time − {doremi}'s over the pairs "
        "both solved (> 0: DoReMi faster), 95 % paired-t interval. Breakdown: mean s per episode, "
        f"{doremi} / {baseline}.\n",
        "| Task | Level | Pairs (both solved) | Saving s | 95 % CI s | Motion | After misalignment (detection delay) "
        "| Recovery | Needless recovery | Between steps |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        ours, theirs = row["breakdown"].get(doremi, {}), row["breakdown"].get(baseline, {})

        ci = row["ci95_s"]
        head = f"| {row['setting']} | {row['level']} | {row['pairs']} ({row['both_solved']})"
        lines.append(
            f"{head} | {_fmt(row['mean_saving_s'])} "
            f"| {'-' if ci is None else f'[{ci[0]:+.2f}, {ci[1]:+.2f}]'} | {_pair(ours, theirs, 'motion')} "
            f"| {_pair(ours, theirs, 'after_misalignment')} ({ours.get('detection_delay', 0):.2f}) "
            f"| {_pair(ours, theirs, 'recovery')} "
            f"| {_pair(ours, theirs, 'needless_recovery')} | {_pair(ours, theirs, 'between_steps')} |"
        )
    return "\n".join(lines) + "\n"
