"""A sweep's progress: done/total, elapsed, ETA and failures so far; a live bar on a terminal, a
line per tenth of the sweep and a summary elsewhere (CI)."""

import io
import re

from evaluation.aggregate import EpisodeRecord
from evaluation.progress import SweepProgress, describe
from evaluation.sweep import SweepOptions, run_suites

TOY = "tests.evaluation.toy_runner:ToyRunner"


def record(i: int, *, success: bool = True, error: str | None = None) -> EpisodeRecord:
    return EpisodeRecord(
        suite="table1",
        setting="Pick and place with random drop p",
        level="p=0.2",
        variant="DoReMi",
        policy="doremi",
        seed_index=0,
        episode_index=i,
        seed=i,
        task={},
        result=None if error else {"success": success, "exec_time_s": 3.0},
        error=error,
    )


def test_a_piped_sweep_prints_a_line_per_tenth_and_a_summary() -> None:
    stream = io.StringIO()
    with SweepProgress("table1", 25, stream=stream, terminal=False) as progress:
        for i in range(25):
            progress(i % 5 + 1, 5, record(i, success=i % 4 != 0, error="boom" if i == 3 else None))
    lines = stream.getvalue().splitlines()
    assert [re.match(r"table1: (\d+)/25 episodes", line).group(1) for line in lines] == [
        "3",
        "6",
        "9",
        "12",
        "15",
        "18",
        "21",
        "24",
        "25",
    ]
    assert re.fullmatch(
        r"table1: 12/25 episodes, elapsed \d+:\d\d:\d\d, ETA \d+:\d\d:\d\d, 4 failed \(1 crashed\)", lines[3]
    )
    # i % 4 == 0 fails (7 of 25) and i == 3 crashed
    assert re.fullmatch(r"table1: 25/25 episodes in \d+:\d\d:\d\d, 8 failed \(1 crashed\)", lines[-1])


def test_a_terminal_gets_a_live_bar_naming_the_last_episode(monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "200")
    stream = io.StringIO()
    with SweepProgress("table1", 4, stream=stream, terminal=True) as progress:
        for i in range(4):
            progress(i + 1, 4, record(i, success=i != 2))
    text = stream.getvalue()
    assert "4/4" in text and "elapsed" in text and "ETA" in text and "1 failed" in text
    assert "Pick and place with random drop p: p=0.2, DoReMi, seed 0 episode 3" in text
    assert re.search(r"table1: 4/4 episodes in \d+:\d\d:\d\d, 1 failed$", text.rstrip())


def test_the_label_is_said_once_and_the_episode_index_is_named() -> None:
    text = describe(record(1))
    assert text == "Pick and place with random drop p: p=0.2, DoReMi, seed 0 episode 1"
    assert text.count("drop p") == 1


def test_run_suites_reports_the_whole_sweep_once(tmp_path, capsys) -> None:
    # table5 runs one pool per detector backend and settings: the progress spans all three groups
    run_suites("table5", tmp_path, SweepOptions(seeds=1, episodes=2, runner=TOY, max_levels=1))
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("table5: 24/24 episodes in ")
    counts = [int(re.match(r"table5: (\d+)/24", line).group(1)) for line in err if line.startswith("table5: ")]
    assert counts == sorted(counts) and counts[-1] == 24


def test_quiet_prints_nothing(tmp_path, capsys) -> None:
    run_suites("table8", tmp_path, SweepOptions(seeds=1, episodes=1, runner=TOY, max_levels=1, quiet=True))
    assert capsys.readouterr().err == ""
