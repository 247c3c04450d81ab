"""*Decide* and keep: the records of a screening, run by run.

:class:`RunRecord` is one adjustment run with all its unit tests (:class:`RunTests`),
what it eliminated, refused and left waiting; :class:`Retest` is the test of one
eliminated unit against the clean solution; :class:`ScreeningResult` is the whole
history with the clean (final) adjustment. Outputs read these and never re-run the
loop or the tests.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from snoop.errors import EXIT_FOUND, EXIT_OK
from snoop.numbers import sigma0_ratio, sigma0_text
from snoop.problem import Elimination
from snoop.screening.settings import ScreenSettings
from snoop.screening.testing import RunTests, UnitResult


class Explanation(StrEnum):
    """What the verdict of a screening means (``verdict`` in the JSON: ``explanation``)."""

    CONSISTENT = "consistent"                      # nothing found, the global test passed
    GROSS_ERRORS = "gross-errors"                  # gross errors kept out, the clean solution passes
    # gross errors kept out, but the clean solution still fails the global test
    GROSS_ERRORS_REMAINING_MISFIT = "gross-errors-remaining-misfit"
    # nothing found and no single test significant, but the global test rejects
    SIGMAS_OR_UNDETECTABLE = "sigmas-too-optimistic-or-undetectable"
    # the global test rejects and single tests of the last run are still significant (a
    # limit, --max-eliminations or --max-runs, or a refused elimination stopped the loop)
    SIGNIFICANT_LEFT = "significant-not-eliminated"
    NO_REDUNDANCY = "no-redundancy"                # f = 0: there is no global test


def sigma_factor(global_test: dict) -> float:
    """sqrt(T / f) = sigma0 a posteriori / a priori: how much the a priori sigmas would
    have to grow for the residuals (nan without redundancy)."""
    vf = global_test.get("variance_factor")
    if vf is None:
        f = global_test.get("redundancy") or 0
        vf = global_test["statistic"] / f if f > 0 else math.nan
    return math.sqrt(vf) if vf is not None and vf >= 0 else math.nan


def format_factor(factor: float) -> str:
    """The factor as the verdicts print it."""
    return f"{factor:.3g}"


def misfit_hint(factor: float, after_eliminations: bool = False,
                options=("--test tau", "--variance-components")) -> str:
    """The explanation of a rejected global test that no single test accounts for."""
    tried = " or ".join(options)
    if after_eliminations:
        text = (f"the remaining misfit means the a priori sigmas look too optimistic by a factor of "
                f"{format_factor(factor)} (sigma0 a posteriori / a priori), or errors remain that the single "
                f"tests cannot see (systematic, or in poorly controlled observations)")
    else:
        text = (f"the a priori sigmas look too optimistic by a factor of {format_factor(factor)} "
                f"(sigma0 a posteriori / a priori), or the error is one the single tests cannot see "
                f"(systematic, or in poorly controlled observations)")
    return text + (f"; try {tried}" if tried else "")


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




LISTED_LABELS = 10    # labels a verdict line or a batch summary names; the rest are counted


def listed(labels) -> str:
    """``labels`` joined by ", ": the first LISTED_LABELS of them and how many more ("...,
    image 12 point 7 xy and 349 more"); the JSON's ``eliminated`` and the elimination
    history name them all."""
    labels = list(labels)
    text = ", ".join(labels[:LISTED_LABELS])
    return text + (f" and {len(labels) - LISTED_LABELS} more" if len(labels) > LISTED_LABELS else "")


def final_sigma0_text(sigma0: float, prior: float, model) -> str:
    """The final sigma0 of a verdict in the unit of the case's sigma0 (the model's
    ``sigma0_scale``): "1.064 px (a priori 1 px; sigma0/prior 1.064)" for a bundle block
    of a pixel project, "1.062 (a priori 1)" where sigma0 is a plain number."""
    scale = tuple(getattr(model, "sigma0_scale", (1.0, "")))
    if not scale[1]:
        return f"{sigma0:.4g} (a priori {prior:.4g})"
    ratio = sigma0_ratio(sigma0, prior)
    return (f"{sigma0_text(sigma0, scale)} (a priori {sigma0_text(prior, scale)}"
            + (f"; sigma0/prior {ratio:.4g})" if ratio is not None else ")"))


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
    judgements: list = field(default_factory=list)   # reinstate.Judgement: untestable units put back tentatively

    def __post_init__(self):
        if self.cleaned_case is None:
            self.cleaned_case = self.final_case

    @property
    def kept_out(self) -> list:
        return [e for e in self.eliminations if not e.reinstated]

    @property
    def exit_code(self) -> int:
        return EXIT_FOUND if self.kept_out else EXIT_OK

    def verdict(self) -> str:
        """One line: what was found, the final sigma0 and the global test; when the global
        test rejects, what that means (:meth:`verdict_record`)."""
        return self.verdict_record()["text"]

    def verdict_record(self) -> dict:
        """The verdict as a record (``verdict`` in the JSON, ``docs/result-json.md``):
        ``gross_errors`` (how many kept out), ``eliminated`` (their labels),
        ``global_test_passed`` (the final run's), ``explanation`` (an :class:`Explanation`),
        ``sigma_factor`` (sigma0 a posteriori / a priori when the global test rejects, else
        None), ``hint`` (what a rejected global test means, else None) and ``text`` (the
        verdict line)."""
        fin = self.runs[-1]
        kept = self.kept_out
        gt = fin.global_test
        passed = bool(gt["passed"])
        head = ("no gross error found" if not kept else
                f"{len(kept)} gross error(s) found and eliminated: " + listed([e.label for e in kept]))
        text = (f"{head}; final sigma0 {final_sigma0_text(fin.sigma0, self.final_result.sigma0_prior, self.final_model)}, "
                f"global test {'passed' if passed else 'REJECTED'} "
                f"({gt['statistic']:.1f} vs {gt['critical']:.1f}, f = {fin.redundancy})")
        factor, hint = None, None
        if passed:
            explanation = Explanation.GROSS_ERRORS if kept else Explanation.CONSISTENT
        elif fin.redundancy <= 0:
            explanation = Explanation.NO_REDUNDANCY
        else:
            factor = sigma_factor(gt)
            if fin.significant:
                explanation = Explanation.SIGNIFICANT_LEFT
                hint = (f"{fin.significant} single test(s) of the last run still significant but not "
                        f"eliminated (a limit or a refusal stopped the loop: see the warnings)")
            else:
                explanation = (Explanation.GROSS_ERRORS_REMAINING_MISFIT if kept
                               else Explanation.SIGMAS_OR_UNDETECTABLE)
                hint = misfit_hint(factor, after_eliminations=bool(kept), options=self._untried_options())
            text += ": " + hint
        return {"gross_errors": len(kept), "eliminated": [e.label for e in kept],
                "global_test_passed": passed, "explanation": str(explanation),
                "sigma_factor": factor, "hint": hint, "text": text}

    def _untried_options(self) -> tuple:
        """The options a rejected global test points to, less those this screening used."""
        out = []
        if self.settings.test != "tau":
            out.append("--test tau")
        if not self.settings.variance_components:
            out.append("--variance-components")
        return tuple(out)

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
