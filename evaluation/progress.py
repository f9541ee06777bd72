"""The progress of a sweep, on stderr: episodes done of the total, elapsed time, the estimated time
left and the failures so far.

On a terminal it is a live bar (rich) naming the last episode; elsewhere (CI logs, a pipe) it is
one line every ``every`` episodes (a tenth of the sweep by default). Both end with a summary line.
"""

import datetime
import math
import sys
import time
from typing import TextIO

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from evaluation.aggregate import EpisodeRecord


def describe(record: EpisodeRecord) -> str:
    """'Pick and place with random drop p: p=0.2, DoReMi, seed 0 episode 1'."""
    where = record.setting if record.level in ("", "-") else f"{record.setting}: {record.level}"
    return f"{where}, {record.variant}, seed {record.seed_index} episode {record.episode_index}"


def clock(seconds: float) -> str:
    return str(datetime.timedelta(seconds=round(seconds)))


class SweepProgress:
    """Use as the runner's ``progress`` callback inside ``with``; it counts the episodes itself, so
    one display spans every group of jobs a sweep runs."""

    def __init__(
        self,
        label: str,
        total: int,
        *,
        stream: TextIO | None = None,
        terminal: bool | None = None,
        every: int | None = None,
        quiet: bool = False,
    ) -> None:
        self.label, self.total, self.quiet = label, total, quiet
        self.stream = stream or sys.stderr
        self.terminal = (self.stream.isatty() if terminal is None else terminal) and not quiet
        self.every = every or max(1, math.ceil(total / 10))
        self.done = self.failed = self.crashed = 0
        self.started = time.monotonic()
        self._bar: Progress | None = None

    def __enter__(self) -> "SweepProgress":
        self.started = time.monotonic()
        if self.terminal:
            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("elapsed"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                TextColumn("{task.fields[failures]}"),
                TextColumn("[dim]{task.fields[last]}"),
                console=Console(file=self.stream, force_terminal=True),
            )
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.total, failures=self.failures(), last="")
        return self

    def __call__(self, done: int, total: int, record: EpisodeRecord) -> None:
        """The runner's callback; its ``done``/``total`` count one group of jobs, so they are not used."""
        self.advance(record)

    def advance(self, record: EpisodeRecord) -> None:
        self.done += 1
        self.crashed += record.error is not None
        self.failed += not record.success
        if self._bar is not None:
            self._bar.update(self._task, advance=1, failures=self.failures(), last=describe(record))
        elif not self.quiet and self.done % self.every == 0 and self.done < self.total:
            print(self.line(), file=self.stream, flush=True)

    def failures(self) -> str:
        return f"{self.failed} failed" + (f" ({self.crashed} crashed)" if self.crashed else "")

    def elapsed_s(self) -> float:
        return time.monotonic() - self.started

    def line(self) -> str:
        """'table1: 20/110 episodes, elapsed 0:01:10, ETA 0:05:15, 3 failed'."""
        elapsed = self.elapsed_s()
        eta = elapsed / self.done * (self.total - self.done) if self.done else math.nan
        eta_text = clock(eta) if self.done else "-"
        return (
            f"{self.label}: {self.done}/{self.total} episodes, elapsed {clock(elapsed)}, ETA {eta_text}, "
            f"{self.failures()}"
        )

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()
        if not self.quiet:
            print(
                f"{self.label}: {self.done}/{self.total} episodes in {clock(self.elapsed_s())}, {self.failures()}",
                file=self.stream,
                flush=True,
            )
