"""Live progress on a terminal: one line per run of a long screening, a bar for a batch.

The command line shows these only when stdout is a terminal and ``--quiet`` is not
given; both read records and print nothing else.

:class:`RunLine` takes the records of :mod:`snoop.screening.progress` (the
``progress`` callback of :func:`snoop.screening.screen`): a transient status shows the
phase of the adjustment under way (build, adjust: factorisation and selected inverse,
test), and every decided run stays as one line (n, f, sigma0, the largest test, what
was eliminated). :class:`BatchProgress` is the bar of ``snoop screen`` over several
cases: done / total, failures, elapsed time and ETA.
"""
from __future__ import annotations

from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                           TimeRemainingColumn)

from snoop.screening.progress import ADJUST, BUILD, RETEST, TEST, Eliminated, Phase, RunTested

PHASE_TEXT = {BUILD: "building the model", ADJUST: "adjusting (normal equations, factorisation, selected "
                                                   "inverse)", TEST: "testing", RETEST: "re-testing the "
                                                   "eliminations against the clean solution"}


def run_line(run: RunTested, eliminated: list, prior: float | None = None, plain: bool = True) -> str:
    """The line of one decided run. With the case's a priori sigma0 ``prior``, sigma0
    with sigma0/prior beside it ("sigma0 2.82 (28.2 x a priori)"); a case whose sigma0
    is not a plain number (``plain`` False: a bundle block's, metres of the image plane
    before the model shows it in px or um) only as sigma0/prior."""
    top = "-" if run.largest is None else f"{run.largest} ({run.ratio:.2f})"
    done = ", ".join(f"{e.label} ({e.action})" for e in eliminated) or "-"
    sigma = f"sigma0 {run.sigma0:.4g}"
    if prior is not None and prior > 0:
        ratio = f"{run.sigma0 / prior:.4g} x a priori"
        sigma = f"{sigma} ({ratio})" if plain else f"sigma0 {ratio}"
    return (f"run {run.run}: n {run.n}, f {run.redundancy}, {sigma}, largest {top}, "
            f"{run.significant} significant, eliminated {done}")


class RunLine:
    """``progress`` callback of one screening that shows it live on ``console``; use it
    as a context manager around the screening."""

    def __init__(self, console, title: str, prior: float | None = None, plain: bool = True):
        self.console, self.title = console, title
        self.prior, self.plain = prior, plain         # the case's a priori sigma0 (run_line)
        self.tested: RunTested | None = None
        self.eliminated: list = []
        self.status = console.status(f"{title}: starting")

    def __enter__(self):
        self.status.start()
        return self

    def __exit__(self, *exc):
        self._flush()
        self.status.stop()
        return False

    def __call__(self, event) -> None:
        if isinstance(event, Phase):
            if event.name in (TEST, RETEST):
                self._flush()
            last = 0 if self.tested is None else self.tested.run
            where = "" if event.name == RETEST else f"run {last + 1}: "
            self.status.update(f"{self.title}: {where}{PHASE_TEXT.get(event.name, event.name)}")
        elif isinstance(event, RunTested):
            self._flush()
            self.tested, self.eliminated = event, []
            self.status.update(f"{self.title}: run {event.run}: deciding")
        elif isinstance(event, Eliminated):
            self.eliminated.append(event)

    def _flush(self) -> None:
        if self.tested is not None:
            self.console.print(run_line(self.tested, self.eliminated, self.prior, self.plain), highlight=False,
                               markup=False)
            self.tested, self.eliminated = None, []


class BatchProgress:
    """The bar of a batch; :meth:`done` after every case (``failed``: it did not finish
    with exit code 0 or 1)."""

    def __init__(self, console, total: int, title: str = "screening"):
        self.failed = 0
        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(),
                                 TextColumn("ETA"), TimeRemainingColumn(), console=console)
        self.task = self.progress.add_task(title, total=total, failed=0)

    def __enter__(self):
        self.progress.start()
        return self

    def __exit__(self, *exc):
        self.progress.stop()
        return False

    def done(self, failed: bool = False) -> None:
        self.failed += bool(failed)
        self.progress.update(self.task, advance=1, failed=self.failed)
