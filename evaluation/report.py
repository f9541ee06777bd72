"""Sweep outputs: results.json, a Markdown table in the paper's layout, PNG plots."""

import json
import re
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from evaluation.aggregate import (
    AcceptanceCheck,
    CellSummary,
    EpisodeRecord,
    MeanStd,
    acceptance,
    ended_on_service_failure,
    summarize,
)
from evaluation.paired import paired_markdown, paired_rows
from evaluation.suites import Suite

RESULTS_FILE = "results.json"
TABLE_FILE = "table.md"
PLOTS_DIR = "plots"


def results_document(suite: Suite, records: Sequence[EpisodeRecord], meta: dict[str, Any]) -> dict[str, Any]:
    cells = summarize(records)
    return {
        "suite": suite.name,
        "title": suite.title,
        **meta,
        "cells": [asdict(cell) for cell in cells],
        "acceptance": [asdict(check) for check in acceptance(records)] if "success" in suite.metrics else [],
        "paired": paired_rows(records),
        "episodes": [asdict(record) for record in records],
    }


def load_results(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_FILE
    return json.loads(path.read_text())


def records_of(document: dict[str, Any]) -> list[EpisodeRecord]:
    return [EpisodeRecord(**row) for row in document["episodes"]]


def _mean_spread(value: MeanStd, digits: int) -> str:
    """The mean, with its ± std over seeds only where there is a spread (seeds that differ)."""
    if value.mean is None:
        return "-"
    return _with_spread(value.mean, value.std if value.n > 1 else 0.0, digits)


def _with_spread(mean: float, std: float, digits: int) -> str:
    if round(std, digits) == 0:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} (±{std:.{digits}f})"


def _pct(value: MeanStd) -> str:
    return _mean_spread(value, 0)


def _seconds(value: MeanStd) -> str:
    return _mean_spread(value, 1)


def _rate(value: float | None) -> str:
    return "N/A" if value is None else f"{value:.2f}"


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def markdown_table(suite: Suite, cells: Sequence[CellSummary]) -> str:
    """The suite's table: rows = setting × level, columns = variants per metric (paper layout)."""
    index = {(c.setting, c.level, c.variant): c for c in cells}
    levels = list(dict.fromkeys((c.setting, c.level) for c in cells))
    variants = [v for v in suite.variants if any(c.variant == v.name for c in cells)]
    if suite.metrics == ("confusion",):
        header = ["Task", "Level", "TP", "TN", "FP", "FN", "TPR", "TNR", "PPV", "NPV"]
        lines = [_row(header), _row(["---"] * len(header))]
        for setting, level in levels:
            for variant in variants:
                cell = index[(setting, level, variant.name)]
                k = cell.confusion
                lines.append(
                    _row(
                        [
                            setting,
                            level,
                            str(k.tp),
                            str(k.tn),
                            str(k.fp),
                            str(k.fn),
                            _rate(k.tpr),
                            _rate(k.tnr),
                            _rate(k.ppv),
                            _rate(k.npv),
                        ]
                    )
                )
        return "\n".join(lines) + "\n"
    columns: list[tuple[str, str]] = []
    for metric in suite.metrics:
        for variant in variants:
            if metric == "exec_time" and not variant.timed:
                continue
            columns.append((metric, variant.name))
    label = {"success": "SR % ", "exec_time": "Time s ", "n_plans": "Plans "}
    header = ["Task", "Level"] + [f"{label[m]}{v}" for m, v in columns]
    lines = [_row(header), _row(["---"] * len(header))]
    for setting, level in levels:
        row = [setting, level]
        for metric, variant_name in columns:
            cell = index.get((setting, level, variant_name))
            if cell is None:
                row.append("")
            elif metric == "success":
                row.append(_pct(cell.success_pct))
            elif metric == "exec_time":
                row.append(_seconds(cell.exec_time_s))
            else:
                row.append(_seconds(cell.n_plans))
        lines.append(_row(row))
    return "\n".join(lines) + "\n"


LEVEL_LEGEND = (
    "**Level**: the disturbance: p a random drop rate (1/s, while an object is held), n the place noise radius "
    "(cm), d the density of obstacles that appear, p1 the probability that a pick fails."
)
METRIC_LEGEND = {
    "success": "**SR % X**: success rate of X in %",
    "exec_time": "**Time s X**: execution time of X in sim seconds, over its successful episodes",
    "n_plans": "**Plans X**: planning calls per episode of X",
}
SPREAD_LEGEND = (
    "Each cell is the mean over seeds, with (± the standard deviation over seeds) where the seeds differ "
    "(none: one seed, or every seed gave the same value); '-': no value (no successful episode to time)."
)
CONFUSION_LEGEND = (
    "**TP / TN / FP / FN**: detector answers against the sim's ground truth, positive = the constraint is "
    "satisfied (FN: a satisfied constraint answered 'no', a false alarm; FP: a violated one answered 'yes', a miss). "
    "**TPR** = TP / (TP + FN), **TNR** = TN / (TN + FP), **PPV** = TP / (TP + FP), **NPV** = TN / (TN + FN); "
    "N/A where the denominator is 0."
)
ACCEPTANCE_LEGEND = (
    "**Baseline**: the policy DoReMi is compared with at this level. **SR DoReMi / SR baseline**: their success "
    "rates (%). **SR ok**: yes when DoReMi's success rate is at least the baseline's. **Paired**: episodes of the "
    "same seed that both DoReMi and the baseline solved. **Time DoReMi / Time baseline**: their mean execution "
    "times (s) over those paired episodes, for IM only (the paper's timed comparison). **Time ok**: yes when "
    "DoReMi's paired time is at most IM's; '-' for the other baselines or without a paired episode."
)


PAIRED_LEGEND = (
    "**Task**, **Level**: as above. **Pairs**: seeds on which both DoReMi and IM ran (in brackets: both "
    "solved). **Saving**: IM's time − DoReMi's over the pairs both solved (> 0: DoReMi faster), s. **95**: the "
    "paired-t 95 % interval of the saving. Breakdown, mean sim s per episode, DoReMi / IM (the parts add up to "
    "the execution time): **Motion**: steps of skills not run before, up to a misalignment in them; **After**: "
    "from a misalignment to the end of its step (IM's wasted motion of Theorem 1; in brackets DoReMi's "
    "detection delay); **Recovery**: steps that run a skill again after a misalignment; **Needless**: recovery "
    "steps that began with the goal already met; **Between**: time outside steps (idle checks, planning)."
)


def _legend(*entries: str) -> str:
    return "\n" + "  \n".join(entries) + "\n"


def table_legend(suite: Suite) -> str:
    """What every column of :func:`markdown_table` means."""
    if suite.metrics == ("confusion",):
        return _legend(
            "**Task**: the setting (a task under one family of disturbances).", LEVEL_LEGEND, CONFUSION_LEGEND
        )
    metrics = [METRIC_LEGEND[m] for m in suite.metrics if m in METRIC_LEGEND]
    return _legend(
        "**Task**: the setting (a task under one family of disturbances).",
        LEVEL_LEGEND,
        "; ".join(metrics) + " (X: the column's policy; a column the paper does not time has no Time column).",
        SPREAD_LEGEND,
    )


def _paper(cell, metric: str) -> str:
    if cell is None:
        return "-"
    return _with_spread(cell[0], cell[1], 0 if metric == "success" else 1)


def paper_comparison_table(suite: Suite, cells: Sequence[CellSummary]) -> str:
    """Ours beside the paper's numbers, cell by cell: "ours / paper"."""
    from evaluation.paper import paper_cells

    paper = paper_cells(suite.name)
    index = {(c.setting, c.level, c.variant): c for c in cells}
    levels = list(dict.fromkeys((c.setting, c.level) for c in cells))
    variants = [v for v in suite.variants if any(c.variant == v.name for c in cells)]
    columns = [("success", v.name) for v in variants] + [("exec_time", v.name) for v in variants if v.timed]
    header = ["Task", "Level"] + [
        ("SR % " if m == "success" else "Time s ") + v + " (ours / paper)" for m, v in columns
    ]
    lines = [_row(header), _row(["---"] * len(header))]
    for setting, level in levels:
        row = [setting, level]
        for metric, variant in columns:
            cell = index.get((setting, level, variant))
            ours = (
                "" if cell is None else (_pct(cell.success_pct) if metric == "success" else _seconds(cell.exec_time_s))
            )
            theirs = paper.get((setting, level), {}).get(variant, {}).get(metric)
            row.append(f"{ours} / {_paper(theirs, metric)}")
        lines.append(_row(row))
    return "\n".join(lines) + "\n"


def acceptance_table(checks: Sequence[AcceptanceCheck]) -> str:
    if not checks:
        return ""
    header = [
        "Task",
        "Level",
        "Baseline",
        "SR DoReMi",
        "SR baseline",
        "SR ok",
        "Paired",
        "Time DoReMi",
        "Time baseline",
        "Time ok",
    ]
    lines = [_row(header), _row(["---"] * len(header))]
    for c in checks:
        lines.append(
            _row(
                [
                    c.setting,
                    c.level,
                    c.baseline,
                    _num(c.doremi_success_pct, 0),
                    _num(c.baseline_success_pct, 0),
                    "yes" if c.success_ok else "NO",
                    str(c.paired_episodes),
                    _num(c.doremi_paired_time_s, 1),
                    _num(c.baseline_paired_time_s, 1),
                    "-" if c.time_ok is None else ("yes" if c.time_ok else "NO"),
                ]
            )
        )
    return "\n".join(lines) + "\n"


def _num(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown_report(suite: Suite, document: dict[str, Any]) -> str:
    records = records_of(document)
    cells = summarize(records)
    errors = sum(c.errors for c in cells)
    service_failures = sum(c.service_failures for c in cells)
    parts = [
        f"# {suite.title}\n",
        f"Seeds × episodes per cell: {document['seeds']} × {document['episodes_per_seed']} "
        f"({'paper' if suite.paper_table else 'full size'}: {suite.paper_seeds} × {suite.paper_episodes}). "
        "Mean over seeds (± std over seeds where they "
        "differ); execution time over successful episodes.\n",
        f"Command: `{document.get('command', '')}`  \nDate: {document.get('date', '')}  \n"
        f"Machine: {document.get('machine', '')}\n",
    ]
    if errors:
        parts.append(f"Episodes that crashed (counted as failures): {errors}\n")
    if service_failures:
        reasons = sorted({r.result["ended_reason"][:160] for r in records if ended_on_service_failure(r)})
        parts.append(
            f"Episodes ended by a service failure (counted as failures): {service_failures}; "
            "reasons: " + "; ".join(f"`{reason}`" for reason in reasons[:5]) + "\n"
        )
    models = sorted({m for r in records if r.result is not None for m in r.result.get("detector_models", [])})
    if models:
        parts.append("Detector: " + "; ".join(f"`{m}`" for m in models) + "\n")
    warnings = sorted({w for r in records if r.result is not None for w in r.result.get("detector_warnings", [])})
    if warnings:
        parts.append(
            "**Detector warnings** (these cells' detector answers may not be trusted): "
            + "; ".join(f"`{w}`" for w in warnings)
            + "\n"
        )
    parts.append(markdown_table(suite, cells))
    parts.append(table_legend(suite))
    from evaluation.paper import has_paper_numbers

    if has_paper_numbers(suite.name):
        parts.append("\n## Beside the paper's numbers\n")
        parts.append(paper_comparison_table(suite, cells))
        parts.append(
            _legend(
                "Each cell reads **ours / paper**: ours as in the table above, the paper's mean "
                "(± its std where it is not 0) from its table; '-': the paper has no number for it."
            )
        )
    paired = paired_markdown(paired_rows(records))
    if paired:
        parts.append("\n## DoReMi against IM on paired episodes\n")
        parts.append(paired)
        parts.append(_legend(PAIRED_LEGEND))
    checks = [AcceptanceCheck(**row) for row in document.get("acceptance", [])]
    if checks:
        parts.append("\n## DoReMi against each baseline at disturbed levels\n")
        parts.append(acceptance_table(checks))
        parts.append(_legend(ACCEPTANCE_LEGEND))
    return "\n".join(parts)


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


METRIC_AXIS = {"success": "success rate (%)", "exec_time": "execution time (s)", "n_plans": "planning calls"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    return plt


def variant_colours(suite: Suite) -> dict[str, str]:
    """One colour per column (policy and options), by its place in the suite: the same in every
    panel and every plot of the suite, whichever columns a panel leaves out."""
    from matplotlib import colormaps

    palette = [colormaps["tab10"](i) for i in range(10)]
    return {variant.name: _hex(palette[i % len(palette)]) for i, variant in enumerate(suite.variants)}


def _hex(rgba: tuple[float, ...]) -> str:
    return "#" + "".join(f"{round(255 * c):02x}" for c in rgba[:3])


def plot_setting(suite: Suite, setting: str, cells: Sequence[CellSummary]):
    """One figure for a setting: a panel per metric against the disturbance level, a line per
    column in its own colour, and a legend on every panel."""
    plt = _pyplot()
    metrics = [m for m in suite.metrics if m in METRIC_AXIS]
    colours = variant_colours(suite)
    untimed = {v.name for v in suite.variants if not v.timed}
    rows = [c for c in cells if c.setting == setting]
    levels = list(dict.fromkeys(c.level for c in rows))
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 3.6), squeeze=False)
    for axis, metric in zip(axes[0], metrics):
        for variant in dict.fromkeys(c.variant for c in rows):
            if metric == "exec_time" and variant in untimed:
                continue
            points = [(levels.index(c.level), _metric(c, metric)) for c in rows if c.variant == variant]
            points = [(x, v) for x, v in points if v.mean is not None]
            if points:
                axis.errorbar(
                    [p[0] for p in points],
                    [p[1].mean for p in points],
                    yerr=[p[1].std if p[1].n > 1 else 0.0 for p in points],
                    marker="o",
                    capsize=3,
                    label=variant,
                    color=colours[variant],
                )
        axis.set_xticks(range(len(levels)), levels)
        axis.set_ylabel(METRIC_AXIS[metric])
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize=7)
    fig.suptitle(setting, fontsize=10)
    fig.tight_layout()
    return fig


def write_plots(suite: Suite, cells: Sequence[CellSummary], folder: Path) -> list[Path]:
    """Per setting: success rate (and execution time) against the disturbance level, one line per variant."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if not any(m in METRIC_AXIS for m in suite.metrics):
        return written
    for setting in dict.fromkeys(c.setting for c in cells):
        fig = plot_setting(suite, setting, cells)
        path = folder / f"{suite.name}_{_slug(setting)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def _metric(cell: CellSummary, metric: str) -> MeanStd:
    return {"success": cell.success_pct, "exec_time": cell.exec_time_s, "n_plans": cell.n_plans}[metric]


def write_outputs(suite: Suite, records: Sequence[EpisodeRecord], meta: dict[str, Any], out: Path) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    document = results_document(suite, records, meta)
    (out / RESULTS_FILE).write_text(json.dumps(document, indent=1, default=str))
    (out / TABLE_FILE).write_text(markdown_report(suite, document))
    write_plots(suite, summarize(records), out / PLOTS_DIR)
    return document


def regenerate(suite: Suite, out: Path) -> dict[str, Any]:
    """Rewrite table.md and the plots of a finished run from its results.json (no episode reruns)."""
    document = load_results(out)
    if document.get("suite") != suite.name:
        raise ValueError(f"{out} holds suite {document.get('suite')!r}, not {suite.name!r}")
    (out / TABLE_FILE).write_text(markdown_report(suite, document))
    write_plots(suite, summarize(records_of(document)), out / PLOTS_DIR)
    return document
