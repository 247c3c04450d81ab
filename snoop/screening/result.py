"""*Decide* and keep: the records of a screening, run by run.

:class:`RunRecord` is one adjustment run with all its unit tests (:class:`RunTests`),
what it eliminated, refused and left waiting; :class:`Retest` is the test of one
eliminated unit against the clean solution; :class:`ScreeningResult` is the whole
history with the clean (final) adjustment. Outputs read these and never re-run the
loop or the tests.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from snoop.problem import Elimination
from snoop.screening.settings import ScreenSettings
from snoop.screening.testing import RunTests, UnitResult


@dataclass
class RunRecord:
    run: int
    n: int
    u: int
    redundancy: int
    sigma0: float
    vtpv: float
    global_test: dict
    alpha: float                  # per-test level of the one-dimensional test
    tested: int
    significant: int
    largest: UnitResult | None
    # every unit's test in this run, kept with ScreenSettings.keep_runs (reports and compare
    # read them; without, a long screening of a large block would keep them all)
    tests: RunTests | None = field(default=None, repr=False)
    eliminated: list = field(default_factory=list)     # Elimination records decided after this run
    refused: list = field(default_factory=list)        # (unit label, reason)
    not_checkable: object = field(default_factory=list)  # units below the minimum redundancy (RunTests)
    waiting: list = field(default_factory=list)        # schneider: significant, left for the next run
    reinstated: list = field(default_factory=list)     # labels put back before this run
    hypotheses: list = field(default_factory=list)     # the systematic errors tested in this run
    parts: list = field(default_factory=list)
    # with ScreenSettings.keep_runs: the run's functional model and adjustment (not in the JSON)
    model: object = field(default=None, repr=False, compare=False)
    result: object = field(default=None, repr=False, compare=False)


@dataclass
class Retest:
    """An eliminated unit tested again in the clean solution (leave one out: its
    discrepancy with the cofactor P^-1 + A Qxx A'); ``unit`` None when the clean
    solution cannot test it."""

    elimination: Elimination
    unit: UnitResult | None
    alpha: float
    reinstated: bool = False
    joint: dict | None = None     # individually passed, but held out with its dependent group (joint test)

    @property
    def significant(self) -> bool | None:
        return None if self.unit is None else bool(self.unit.significant)

    @property
    def nabla(self) -> float | None:
        return None if self.unit is None else self.unit.nabla


@dataclass
class ScreeningResult:
    case_name: str
    model_type: str
    settings: ScreenSettings
    runs: list
    eliminations: list            # Elimination records in order (reinstated ones included, flagged)
    retests: list                 # Retest records of the eliminated units against the clean solution
    final_case: object
    final_model: object
    final_result: object
    initial_case: object
    danish_weights: list | None = None
    warnings: list = field(default_factory=list)
    cleaned_case: object = None   # final_case with the accommodated systematic errors corrected in its data
    variance_components: object = None   # snoop.variance.VarianceComponents of the clean solution, on request

    def __post_init__(self):
        if self.cleaned_case is None:
            self.cleaned_case = self.final_case

    @property
    def kept_out(self) -> list:
        return [e for e in self.eliminations if not e.reinstated]

    @property
    def exit_code(self) -> int:
        return 1 if self.kept_out else 0

    def verdict(self) -> str:
        """One line: what was found, the final sigma0 and the global test."""
        fin = self.runs[-1]
        kept = self.kept_out
        gt = fin.global_test
        head = ("no gross error found" if not kept else
                f"{len(kept)} gross error(s) found and eliminated: " + ", ".join(e.label for e in kept))
        return (f"{head}; final sigma0 {fin.sigma0:.4g} (a priori {self.final_result.sigma0_prior:.4g}), "
                f"global test {'passed' if gt['passed'] else 'REJECTED'} "
                f"({gt['statistic']:.1f} vs {gt['critical']:.1f}, f = {fin.redundancy})")

    def summary(self) -> str:
        """Plain text: one line per run and the verdict (the tables of ``snoop screen`` are
        in :mod:`snoop.output.history`)."""
        lines = [f"{self.case_name}: {len(self.runs)} adjustment run(s), strategy {self.settings.strategy}, "
                 f"test {self.settings.test}, unit {self.settings.unit}"]
        for rec in self.runs:
            top = "-" if rec.largest is None else f"{rec.largest.label()} ({rec.largest.ratio:.2f})"
            done = ", ".join(f"{e.label} {e.action}" for e in rec.eliminated) or "-"
            lines.append(f"  run {rec.run}: n {rec.n}, f {rec.redundancy}, sigma0 {rec.sigma0:.4g}, "
                         f"largest {top}, eliminated {done}")
        lines.append(self.verdict())
        return "\n".join(lines)
