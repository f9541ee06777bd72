"""table.md reads on its own (a legend for every column, a ± only where seeds spread) and the plots
keep one colour per policy in every panel, each panel with its legend."""

import re

import matplotlib.colors

from evaluation.aggregate import summarize
from evaluation.report import load_results, markdown_table, plot_setting, records_of, variant_colours
from evaluation.suites import get_suite
from evaluation.sweep import SweepOptions, run_suites

TOY = "tests.evaluation.toy_runner:ToyRunner"


def _header_cells(table: str) -> list[str]:
    return [cell.strip() for cell in table.splitlines()[0].strip("|").split("|")]


def test_every_column_of_every_table_has_a_legend(tmp_path) -> None:
    run_suites("table1", tmp_path, SweepOptions(seeds=2, episodes=2, runner=TOY, max_levels=2, quiet=True))
    report = (tmp_path / "table.md").read_text()
    tables = re.findall(r"((?:^\|.*\|\n)+)", report, flags=re.M)
    assert len(tables) == 4  # ours, beside the paper, DoReMi against IM on paired episodes, the acceptance checks
    legend = " ".join(line for line in report.splitlines() if not line.startswith("|"))
    for table in tables:
        for column in _header_cells(table):
            name = re.sub(r" \(ours / paper\)$", "", column)
            name = re.sub(r"^(SR %|Time s) .*", r"\1 X", name)
            assert f"**{name}**" in legend or f"**{name.split()[0]}" in legend, f"no legend for {column!r}"
    for term in ("SR ok", "Paired", "Time ok", "ours / paper"):
        assert f"**{term}" in legend, term


def test_the_confusion_table_has_its_legend(tmp_path) -> None:
    run_suites("table9", tmp_path, SweepOptions(seeds=1, episodes=1, runner=TOY, max_levels=1, quiet=True))
    report = (tmp_path / "table.md").read_text()
    for term in ("**TP / TN / FP / FN**", "**TPR**", "**NPV**", "**Level**", "**Task**"):
        assert term in report


def test_the_spread_is_shown_only_where_seeds_give_one(tmp_path) -> None:
    suite = get_suite("table1")
    run_suites("table1", tmp_path / "one", SweepOptions(seeds=1, episodes=2, runner=TOY, max_levels=1, quiet=True))
    one = markdown_table(suite, summarize(records_of(load_results(tmp_path / "one"))))
    assert "±" not in one
    run_suites("table1", tmp_path / "two", SweepOptions(seeds=2, episodes=2, runner=TOY, max_levels=1, quiet=True))
    two = markdown_table(suite, summarize(records_of(load_results(tmp_path / "two"))))
    assert re.search(r"\| \d+ \(±\d+\) \|", two)


def test_a_policy_has_one_colour_in_every_panel_and_every_panel_a_legend(tmp_path) -> None:
    suite = get_suite("table1")
    run_suites("table1", tmp_path, SweepOptions(seeds=2, episodes=1, runner=TOY, max_levels=2, quiet=True))
    cells = summarize(records_of(load_results(tmp_path)))
    expected = variant_colours(suite)
    assert len(set(expected.values())) == len(suite.variants)
    seen: dict[str, set[str]] = {}
    for setting in dict.fromkeys(c.setting for c in cells):
        figure = plot_setting(suite, setting, cells)
        panels = figure.axes
        assert len(panels) == 2  # success rate, execution time
        for panel in panels:
            legend = panel.get_legend()
            assert legend is not None, f"{setting}: panel {panel.get_ylabel()!r} has no legend"
            handles, labels = panel.get_legend_handles_labels()
            assert [t.get_text() for t in legend.get_texts()] == labels
            for handle, label in zip(handles, labels):
                colour = matplotlib.colors.to_hex(handle[0].get_color())
                seen.setdefault(label, set()).add(colour)
        time_labels = panels[1].get_legend_handles_labels()[1]
        assert "DoReMi" in time_labels and "CLIPort" not in time_labels  # untimed columns are left out ...
    assert {label: colours for label, colours in seen.items()} == {
        label: {expected[label]} for label in seen
    }  # ... and the others keep their colour
    assert seen["DoReMi"] != seen["CLIPort"]
