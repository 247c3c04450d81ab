"""*Test* and *decide*: the data-snooping loop (:func:`screen`), its settings, the
tests of every unit per run, the edits that make an elimination, and the records of
the whole history. Imports only from the layers below (problem, adjust, statistics,
data); the outputs read its results.

The names below are imported on first use (PEP 562): ``snoop adjust`` reads the
settings' defaults (``snoop.screening.settings``) without loading the loop."""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:                       # for IDEs and type checkers; at run time: __getattr__
    from snoop.screening.loop import screen
    from snoop.screening.result import Retest, RunRecord, ScreeningResult
    from snoop.screening.settings import ScreenSettings, Strategy, Unit
    from snoop.screening.testing import RunTests, UnitResult, test_all

_WHERE = {"screen": "loop", "Retest": "result", "RunRecord": "result", "ScreeningResult": "result",
          "ScreenSettings": "settings", "Strategy": "settings", "Unit": "settings", "RunTests": "testing",
          "UnitResult": "testing", "test_all": "testing"}

__all__ = ["screen", "ScreenSettings", "Strategy", "Unit", "ScreeningResult", "RunRecord", "Retest",
           "RunTests", "UnitResult", "test_all"]


def __getattr__(name):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'snoop.screening' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"snoop.screening.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
