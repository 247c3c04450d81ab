"""How one elimination is made: the action the model allows, the units it cannot be
told apart from (``ambiguous_with``), and the attempt on the engine (refused when the
block would be left undetermined)."""
from __future__ import annotations

import numpy as np

from snoop.errors import AdjustmentError, DatumDefect
from snoop.problem import Elimination
from snoop.screening.settings import ScreenSettings
from snoop.screening.testing import RunTests, UnitResult
from snoop.statistics import correlation_columns


def unit_correlations(result, unit: UnitResult, others: list) -> np.ndarray:
    """max |rho| between the tests of ``unit``'s members and each of ``others``' members."""
    rho = _rho(result, unit)
    return np.array([rho[o.all_members].max() if o.all_members else 0.0 for o in others])


def _rho(result, unit: UnitResult) -> np.ndarray:
    """max |rho| of the tests of ``unit``'s members with the test of every observation."""
    cols = correlation_columns(result, unit.members or unit.all_members)
    return np.max(np.abs(cols), axis=1)


def _ambiguous(result, chosen: UnitResult, tests: RunTests, limit: float) -> list:
    """The active units whose tests cannot be told apart from ``chosen``'s (|rho| >= limit),
    in the canonical order of units (not the order of the input rows)."""
    rho = tests.unit_maxima(_rho(result, chosen))
    sel = np.flatnonzero(tests.active & (rho >= limit) & (np.arange(len(tests)) != chosen.unit))
    return [{**tests.row(k).describe(), "rho": float(rho[k])} for k in sorted(map(int, sel), key=tests.sort_key)]


def _elimination(model, unit: UnitResult, run: int, ambiguous: list, reason: str = "") -> Elimination | None:
    action = model.elimination_action(unit.kind, unit.group, unit.point, unit.component)
    if action is None:
        return None
    return Elimination(kind=unit.kind, group=unit.group,
                       point=unit.point, component=unit.component, action=action, statistic=unit.statistic,
                       critical=unit.critical, ratio=unit.ratio, w=unit.w, tau=unit.tau,
                       redundancy_number=unit.redundancy_number, nabla=unit.nabla, mdb=unit.mdb,
                       dominant_component=unit.dominant, run=run, ambiguous_with=ambiguous, reason=reason)


def try_eliminate(engine, result, tests: RunTests, unit: UnitResult, run: int, settings: ScreenSettings,
                  reason: str = "") -> tuple[Elimination | None, str | None]:
    """Eliminate ``unit`` (tested in ``tests`` of adjustment ``result``) if the model
    allows it and the block stays determined; returns (the elimination as made, None)
    or (None, why it was refused)."""
    amb = _ambiguous(result, unit, tests, settings.ambiguity_limit)
    elim = _elimination(engine.model, unit, run, amb, reason)
    if elim is None:
        return None, "this kind of observation cannot be eliminated"
    try:
        return engine.eliminate(elim), None
    except DatumDefect as exc:
        return None, f"would leave the block undetermined: {exc}"
    except AdjustmentError as exc:
        return None, f"the adjustment fails without it: {exc}"
