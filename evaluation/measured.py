"""Theorem 1 against an eval run: μ, σ, λ, p_d measured in results.json, the time saving that
eq. (2) predicts beside the saving measured between Inner Monologue and DoReMi on paired
episodes (docs/theory.md "Measured mode").

Mapping of the model onto an episode:

- t: the duration of one skill as the baseline runs it (Inner Monologue runs every skill to its
  end), so μ, σ are the mean and std of IM's step durations at that level;
- λ: the level's drop rate (``drop_p``, per second, 5.1), the misalignment rate of the model;
- p_d: the fraction of DoReMi's misalignment events (drops, collapses, ... the sim reported) that
  a violation detected; without event counts, its per-tick true-negative rate TNR = TN / (TN + FP)
  (C.3); 1 when neither is defined;
- Δt: DoReMi's detection period;
- predicted saving per episode: IM's steps per episode × eq. (2), as the paper states it;
- corrected saving per episode (:func:`corrected_saving`): eq. (2)'s integral over the time a
  drop can happen and be caught mid-step — only while a block is held, and only in a step that
  began holding it (a drop in a pick's lift is found at the pick's end by both policies: IM's
  success question, DoReMi's step-end check) — with DoReMi's reaction time (k − ½) Δt for Δt;
- recovery term: what the model leaves out, measured — IM's recovery steps minus DoReMi's per
  episode (the re-pick after an abort starts above the fallen block, IM's from the place target);
- measured saving: over the pairs both solved (same seed, same disturbance draws), IM's time −
  DoReMi's, with its 95 % paired-t interval (``evaluation/paired.py``).
"""

import statistics
from typing import Any

from evaluation.aggregate import EpisodeRecord, summarize
from evaluation.paired import breakdown, paired_rows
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
    paired = {(row["setting"], row["level"]): row for row in paired_rows(records, doremi, baseline)}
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
        pair = paired.get((setting, level), {})
        reaction = (int(task.get("ensemble_k", 2)) - 0.5) * model.dt
        im_results = [
            r.result for r in records if (r.setting, r.level, r.variant) == (setting, level, baseline) and r.success
        ]
        corrected = corrected_saving(im_results, model.lam, model.p_d, reaction)
        recovery = _recovery_term(records, setting, level, doremi, baseline)
        with_recovery = None if corrected is None or recovery is None else corrected + recovery
        measured = pair.get("mean_saving_s")
        rows.append(
            {
                "setting": setting,
                "level": level,
                "params": {"mu": model.mu, "sigma": model.sigma, "lam": model.lam, "p_d": model.p_d, "dt": model.dt},
                "steps_per_episode": base.steps_per_episode,
                "predicted_saving_per_skill_s": per_skill,
                "predicted_saving_s": per_skill * base.steps_per_episode,
                "reaction_time_s": reaction,
                "corrected_saving_s": corrected,
                "recovery_term_s": recovery,
                "corrected_with_recovery_s": with_recovery,
                "measured_saving_s": measured,
                "measured_ci95_s": pair.get("ci95_s"),
                "paired_episodes": pair.get("both_solved", 0),
                "gap_to_corrected": (
                    None
                    if measured is None or not with_recovery
                    else round((measured - with_recovery) / abs(with_recovery), 4)
                ),
            }
        )
    return rows


def corrected_saving(results: list[dict[str, Any]], lam: float, p_d: float, reaction_s: float) -> float | None:
    """Eq. (2) over the exposure the model means, per episode of the baseline's ``results``.

    A drop at τ in a step [s, e] that began with a block held (until its release or drop at r)
    wastes e − τ of the baseline's motion and costs DoReMi its reaction time δ; to first order in
    λ the expected saving of the step is p_d λ ∫_s^r max(0, e − τ − δ) dτ. For a step held from
    start to end this is eq. (2)'s p_d λ (t²/2 − t δ) plus p_d λ δ²/2: a drop in the step's last δ
    is found by DoReMi's step-end check as by IM's success question, no loss where eq. (2) counts
    one. None without the sim's ground truth."""
    per_episode = []
    for result in results:
        gt = sorted(result.get("ground_truth") or [], key=lambda e: e["sim_time_s"])
        if not gt:
            continue
        total = 0.0
        for step in result.get("steps", []):
            s, e = float(step["started_s"]), float(step["ended_s"])
            if _held_at(gt, s) is None:
                continue
            ends = [ev["sim_time_s"] for ev in gt if ev["kind"] in ("released", "drop") and s < ev["sim_time_s"] <= e]
            hold = (min(ends) if ends else e) - s
            span = min(hold, e - s - reaction_s)
            if span > 0:
                total += span * (e - s - reaction_s) - span**2 / 2
        per_episode.append(p_d * lam * total)
    return statistics.fmean(per_episode) if per_episode else None


def _held_at(events: list[dict[str, Any]], t: float) -> str | None:
    """The object held at sim time ``t`` by the ground truth's grasps, releases and drops."""
    held = None
    for event in events:
        if event["sim_time_s"] > t + 1e-9:
            break
        if event["kind"] == "grasped":
            held = event.get("object")
        elif event["kind"] in ("released", "drop"):
            held = None
    return held


def _recovery_term(records: list[EpisodeRecord], setting: str, level: str, doremi: str, baseline: str) -> float | None:
    """Mean over the pairs both solved of the baseline's recovery time − DoReMi's (needless included)."""
    cell = [r for r in records if (r.setting, r.level) == (setting, level) and r.success and r.result]
    ours = {r.seed: r.result for r in cell if r.variant == doremi and r.result.get("ground_truth")}
    theirs = {r.seed: r.result for r in cell if r.variant == baseline and r.result.get("ground_truth")}

    def recovery(result: dict[str, Any]) -> float:
        parts = breakdown(result)
        return parts["recovery"] + parts["needless_recovery"]

    terms = [recovery(theirs[s]) - recovery(ours[s]) for s in sorted(set(ours) & set(theirs))]
    return statistics.fmean(terms) if terms else None


def _detection_probability(records: list[EpisodeRecord], setting: str, level: str, doremi: str) -> float:
    results = [r.result for r in records if (r.setting, r.level, r.variant) == (setting, level, doremi) and r.result]
    events = sum(res.get("misalignment_events", 0) for res in results)
    if events:
        return min(1.0, sum(len(res["detection_times_s"]) for res in results) / events)
    tn = sum(res["detector_confusion"]["tn"] for res in results)
    fp = sum(res["detector_confusion"]["fp"] for res in results)
    return tn / (tn + fp) if tn + fp else 1.0
