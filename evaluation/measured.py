"""Theorem 1 against an eval run: μ, σ, λ, p_d measured in results.json, the time saving that
eq. (2) predicts beside the saving measured between Inner Monologue and DoReMi.

Mapping of the model onto an episode (a coarse check, stated in docs/theory.md):

- t: the duration of one skill as the baseline runs it (Inner Monologue runs every skill to its
  end), so μ, σ are the mean and std of IM's step durations at that level;
- λ: the level's drop rate (``drop_p``, per second, 5.1), the misalignment rate of the model;
- p_d: the fraction of DoReMi's misalignment events (drops, collapses, ... the sim reported) that
  a violation detected; without event counts, its per-tick true-negative rate TNR = TN / (TN + FP)
  (C.3); 1 when neither is defined;
- Δt: DoReMi's detection period;
- predicted saving per episode: IM's steps per episode × eq. (2);
- measured saving: mean over the episodes both solved (same seed) of IM's time − DoReMi's.
"""

import statistics
from typing import Any

from evaluation.aggregate import EpisodeRecord, summarize
from evaluation.report import records_of
from evaluation.theory import SkillModel, closed_form_time_saving


def compare_measured(
    document: dict[str, Any],
    doremi: str = "DoReMi",
    baseline: str = "IM",
    overrides: dict[str, float] | None = None,
) -> list[dict[str, Any]]:
    records = records_of(document)
    cells = {(c.setting, c.level, c.variant): c for c in summarize(records)}
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    rows: list[dict[str, Any]] = []
    for (setting, level, variant), base in cells.items():
        ours = cells.get((setting, level, doremi))
        if variant != baseline or ours is None:
            continue
        task = next(r.task for r in records if (r.setting, r.level, r.variant) == (setting, level, doremi))
        lam = overrides.get("lam", float(task["disturbances"].get("drop_p", 0.0)))
        if lam <= 0 or base.step_duration_s.mean is None or base.steps_per_episode is None:
            continue
        model = SkillModel(
            mu=overrides.get("mu", base.step_duration_s.mean),
            sigma=overrides.get("sigma", base.step_duration_s.std or 0.0),
            lam=lam,
            p_d=overrides.get("p_d", _detection_probability(records, setting, level, doremi)),
            dt=overrides.get("dt", float(task.get("detector_period_s", 0.2))),
        )
        per_skill = closed_form_time_saving(model)
        measured, pairs = _paired_saving(records, setting, level, doremi, baseline)
        rows.append(
            {
                "setting": setting,
                "level": level,
                "params": {"mu": model.mu, "sigma": model.sigma, "lam": model.lam, "p_d": model.p_d, "dt": model.dt},
                "steps_per_episode": base.steps_per_episode,
                "predicted_saving_per_skill_s": per_skill,
                "predicted_saving_s": per_skill * base.steps_per_episode,
                "measured_saving_s": measured,
                "paired_episodes": pairs,
            }
        )
    return rows


def _detection_probability(records: list[EpisodeRecord], setting: str, level: str, doremi: str) -> float:
    results = [r.result for r in records if (r.setting, r.level, r.variant) == (setting, level, doremi) and r.result]
    events = sum(res.get("misalignment_events", 0) for res in results)
    if events:
        return min(1.0, sum(len(res["detection_times_s"]) for res in results) / events)
    tn = sum(res["detector_confusion"]["tn"] for res in results)
    fp = sum(res["detector_confusion"]["fp"] for res in results)
    return tn / (tn + fp) if tn + fp else 1.0


def _paired_saving(
    records: list[EpisodeRecord], setting: str, level: str, doremi: str, baseline: str
) -> tuple[float | None, int]:
    ours = {r.seed: r for r in records if (r.setting, r.level, r.variant) == (setting, level, doremi)}
    savings = [
        theirs.exec_time_s - ours[theirs.seed].exec_time_s
        for theirs in records
        if (theirs.setting, theirs.level, theirs.variant) == (setting, level, baseline)
        and theirs.seed in ours
        and theirs.success
        and ours[theirs.seed].success
    ]
    return (statistics.fmean(savings) if savings else None), len(savings)
