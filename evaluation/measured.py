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
- settle-wait term (:func:`settle_wait_term`, modelled): after each drop caught mid-step DoReMi
  waits until the block can have landed before it asks the step's effect
  (``DROP_SETTLE_S`` − (k − 1) Δt after the violation), a cost eq. (2) does not have;
- recovery term (measured): over the pairs with a drop, IM's time in the steps after it minus
  DoReMi's — the re-pick and the next block's pick start where DoReMi stopped, above the fallen
  block, and where IM's place ended;
- other-misalignments term (measured): the saving of the pairs without a drop (place-noise
  collapses, which λ does not count);
- conditional saving (:func:`conditional_saving`): the corrected integrand, settle wait included,
  at the drops that happened in IM's episodes instead of its expectation over λ — the model with
  the Poisson count of drops taken out, which dominates the paired saving's variance;
- measured saving: over the pairs both solved (same seed, same disturbance draws), IM's time −
  DoReMi's, with its 95 % paired-t interval (``evaluation/paired.py``).
"""

import statistics
from typing import Any

from evaluation.aggregate import EpisodeRecord, summarize
from evaluation.paired import breakdown, paired_rows, t_interval
from evaluation.report import records_of
from evaluation.theory import SkillModel, closed_form_time_saving
from language import parse_skill
from orchestrator.policies.step_checks import DROP_SETTLE_S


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
            p_d=overrides.get("p_d", detection_probability(_results(records, setting, level, doremi))),
            dt=overrides.get("dt", float(task.get("detector_period_s", 0.2))),
        )
        per_skill = closed_form_time_saving(model)
        pair = paired.get((setting, level), {})
        k = int(task.get("ensemble_k", 2))
        reaction, wait = (k - 0.5) * model.dt, max(0.0, DROP_SETTLE_S - (k - 1) * model.dt)
        im_results = [
            r.result for r in records if (r.setting, r.level, r.variant) == (setting, level, baseline) and r.success
        ]
        pairs = _solved_pairs(records, setting, level, doremi, baseline)
        corrected = corrected_saving(im_results, model.lam, model.p_d, reaction)
        settle = settle_wait_term(im_results, model.lam, model.p_d, reaction, wait)
        conditional = conditional_saving([theirs for theirs, _ in pairs], model.p_d, reaction, wait)
        recovery, other = recovery_term(pairs), other_misalignments_term(pairs)
        measured = pair.get("mean_saving_s")
        corrected_total = _total(corrected, settle, recovery, other)
        conditional_total = _total(conditional, recovery, other)
        residuals = conditional_residuals(pairs, model.p_d, reaction, wait)
        residual_ci = t_interval(residuals)
        rows.append(
            {
                "setting": setting,
                "level": level,
                "params": {"mu": model.mu, "sigma": model.sigma, "lam": model.lam, "p_d": model.p_d, "dt": model.dt},
                "steps_per_episode": base.steps_per_episode,
                "predicted_saving_per_skill_s": per_skill,
                "predicted_saving_s": per_skill * base.steps_per_episode,
                "reaction_time_s": reaction,
                "settle_wait_s": wait,
                "corrected_saving_s": corrected,
                "settle_wait_term_s": settle,
                "recovery_term_s": recovery,
                "other_misalignments_term_s": other,
                "corrected_total_s": corrected_total,
                "conditional_saving_s": conditional,
                "conditional_total_s": conditional_total,
                "measured_saving_s": measured,
                "measured_ci95_s": pair.get("ci95_s"),
                "paired_episodes": pair.get("both_solved", 0),
                "gap_to_corrected": _gap(measured, corrected_total),
                "gap_to_conditional": _gap(measured, conditional_total),
                "conditional_residual_s": round(statistics.fmean(residuals), 4) if residuals else None,
                "conditional_residual_ci95_s": [round(v, 4) for v in residual_ci] if residual_ci else None,
            }
        )
    return rows


def _total(*terms: float | None) -> float | None:
    return None if any(t is None for t in terms) else sum(terms)


def _gap(measured: float | None, predicted: float | None) -> float | None:
    return None if measured is None or not predicted else round((measured - predicted) / abs(predicted), 4)


def _held_steps(result: dict[str, Any], reaction_s: float) -> list[tuple[dict[str, Any], float, float]]:
    """The steps of ``result`` that began with a block held, each with its catchable span — the
    part of the hold (to its release or drop) more than the reaction before the step's end — and
    the step's length less the reaction."""
    gt = sorted(result.get("ground_truth") or [], key=lambda e: e["sim_time_s"])
    held = []
    for step in result.get("steps", []):
        s, e = float(step["started_s"]), float(step["ended_s"])
        if _held_at(gt, s) is None:
            continue
        ends = [ev["sim_time_s"] for ev in gt if ev["kind"] in ("released", "drop") and s < ev["sim_time_s"] <= e]
        span = min((min(ends) if ends else e) - s, e - s - reaction_s)
        if span > 0:
            held.append((step, span, e - s - reaction_s))
    return held


def corrected_saving(results: list[dict[str, Any]], lam: float, p_d: float, reaction_s: float) -> float | None:
    """Eq. (2) over the exposure the model means, per episode of the baseline's ``results``.

    A drop at τ in a step [s, e] that began with a block held (until its release or drop at r)
    wastes e − τ of the baseline's motion and costs DoReMi its reaction time δ; to first order in
    λ the expected saving of the step is p_d λ ∫_s^r max(0, e − τ − δ) dτ. For a step held from
    start to end this is eq. (2)'s p_d λ (t²/2 − t δ) plus p_d λ δ²/2: a drop in the step's last δ
    is found by DoReMi's step-end check as by IM's success question, no loss where eq. (2) counts
    one. None without the sim's ground truth."""
    per_episode = [
        p_d * lam * sum(span * rest - span**2 / 2 for _, span, rest in _held_steps(result, reaction_s))
        for result in results
        if result.get("ground_truth")
    ]
    return statistics.fmean(per_episode) if per_episode else None


def settle_wait_term(
    results: list[dict[str, Any]], lam: float, p_d: float, reaction_s: float, wait_s: float
) -> float | None:
    """DoReMi's wait for a dropped block to land, per episode of the baseline's ``results`` (≤ 0):
    each drop caught mid-step — p_d λ times the catchable span of :func:`corrected_saving` —
    costs ``wait_s`` before the effect check, in a step whose effect is asked after a violation
    (not a pick's: its question is the violated "holding"). None without the ground truth."""
    per_episode = [
        -p_d * lam * wait_s * sum(span for step, span, _ in _held_steps(result, reaction_s) if _effect_asked(step))
        for result in results
        if result.get("ground_truth")
    ]
    return statistics.fmean(per_episode) if per_episode else None


def conditional_saving(results: list[dict[str, Any]], p_d: float, reaction_s: float, wait_s: float) -> float | None:
    """The corrected integrand at the drops that happened, per episode of the baseline's
    ``results``: a drop at τ in a step [s, e] that began holding its block saves
    p_d (e − τ − δ − w) when e − τ > δ (w: the settle wait, where the effect is asked), else
    nothing. None without the ground truth."""
    per_episode = []
    for result in results:
        if not result.get("ground_truth"):
            continue
        drops = [ev["sim_time_s"] for ev in result["ground_truth"] if ev["kind"] == "drop"]
        total = 0.0
        for step, _, _ in _held_steps(result, reaction_s):
            s, e = float(step["started_s"]), float(step["ended_s"])
            wait = wait_s if _effect_asked(step) else 0.0
            total += sum(e - t - reaction_s - wait for t in drops if s < t <= e and e - t > reaction_s)
        per_episode.append(p_d * total)
    return statistics.fmean(per_episode) if per_episode else None


def conditional_residuals(
    pairs: list[tuple[dict[str, Any], dict[str, Any]]], p_d: float, reaction_s: float, wait_s: float
) -> list[float]:
    """Per pair (baseline's result, DoReMi's): the measured saving minus the prediction at the drops
    that happened with the pair's own measured terms — what the model gets wrong once the drops are
    given. Its spread is the paired saving's less the Poisson count of drops, so its interval
    tests the model where the saving's own interval cannot."""
    out = []
    for theirs, ours in pairs:
        pair = [(theirs, ours)]
        predicted = conditional_saving([theirs], p_d, reaction_s, wait_s) or 0.0
        predicted += (recovery_term(pair) or 0.0) + (other_misalignments_term(pair) or 0.0)
        out.append(float(theirs["exec_time_s"]) - float(ours["exec_time_s"]) - predicted)
    return out


def _effect_asked(step: dict[str, Any]) -> bool:
    """Whether DoReMi asks this step's effect after a violation (``step_checks.py``): every step
    but a pick, whose success question is the violated "holding" itself."""
    try:
        return parse_skill(step["skill"]).verb != "pick"
    except ValueError:
        return False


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


def _solved_pairs(
    records: list[EpisodeRecord], setting: str, level: str, doremi: str, baseline: str
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """(baseline's result, DoReMi's) per seed both solved, with the sim's ground truth."""
    cell = [r for r in records if (r.setting, r.level) == (setting, level) and r.success and r.result]
    ours = {r.seed: r.result for r in cell if r.variant == doremi and r.result.get("ground_truth")}
    theirs = {r.seed: r.result for r in cell if r.variant == baseline and r.result.get("ground_truth")}
    return [(theirs[s], ours[s]) for s in sorted(set(ours) & set(theirs))]


def _has_drop(result: dict[str, Any]) -> bool:
    return any(e["kind"] == "drop" for e in result["ground_truth"])


def recovery_term(pairs: list[tuple[dict[str, Any], dict[str, Any]]]) -> float | None:
    """Per pair both solved: over the pairs with a drop, the baseline's time in steps (up to a
    misalignment in them: ``motion``, ``recovery``, ``needless_recovery`` of the breakdown) minus
    DoReMi's — what the steps after an abort cost from where DoReMi stopped."""
    if not pairs:
        return None

    def in_steps(result: dict[str, Any]) -> float:
        parts = breakdown(result)
        return parts["motion"] + parts["recovery"] + parts["needless_recovery"]

    terms = [in_steps(theirs) - in_steps(ours) for theirs, ours in pairs if _has_drop(theirs) or _has_drop(ours)]
    return sum(terms) / len(pairs)


def other_misalignments_term(pairs: list[tuple[dict[str, Any], dict[str, Any]]]) -> float | None:
    """Per pair both solved: the saving of the pairs where no drop happened (collapses of place
    noise, which λ does not count)."""
    if not pairs:
        return None
    savings = [
        float(theirs["exec_time_s"]) - float(ours["exec_time_s"])
        for theirs, ours in pairs
        if not (_has_drop(theirs) or _has_drop(ours))
    ]
    return sum(savings) / len(pairs)


def _results(records: list[EpisodeRecord], setting: str, level: str, variant: str) -> list[dict[str, Any]]:
    return [r.result for r in records if (r.setting, r.level, r.variant) == (setting, level, variant) and r.result]


def detection_probability(results: list[dict[str, Any]]) -> float:
    """p_d of the misalignments λ counts, over DoReMi's ``results``: the share of its drops that a
    violation detected (one raised ``detection_time_s`` after the drop) — collapses of place noise
    are no part of λ; without drops, the share of all its misalignment events detected; without
    events, the per-tick TNR (C.3); 1 when none is defined."""
    drops = [(res, ev["sim_time_s"]) for res in results for ev in res.get("ground_truth") or [] if ev["kind"] == "drop"]
    if drops:
        return sum(_detected(res, t) for res, t in drops) / len(drops)
    events = sum(res.get("misalignment_events", 0) for res in results)
    if events:
        return min(1.0, sum(len(res["detection_times_s"]) for res in results) / events)
    tn = sum(res["detector_confusion"]["tn"] for res in results)
    fp = sum(res["detector_confusion"]["fp"] for res in results)
    return tn / (tn + fp) if tn + fp else 1.0


def _detected(result: dict[str, Any], event_s: float) -> bool:
    return any(
        v.get("detection_time_s") is not None and abs(v["raised_at_s"] - v["detection_time_s"] - event_s) < 1e-4
        for v in result.get("violations") or []
    )
