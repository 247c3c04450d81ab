"""*Test* and *decide*: the data-snooping loop (:func:`screen`), its settings, the
tests of every unit per run, the edits that make an elimination, and the records of
the whole history. Imports only from the layers below (problem, adjust, statistics,
data); the outputs read its results."""
from snoop.screening.loop import screen
from snoop.screening.result import Retest, RunRecord, ScreeningResult
from snoop.screening.settings import ScreenSettings, Strategy, Unit
from snoop.screening.testing import RunTests, UnitResult, test_all

__all__ = ["screen", "ScreenSettings", "Strategy", "Unit", "ScreeningResult", "RunRecord", "Retest",
           "RunTests", "UnitResult", "test_all"]
