"""snoop: automatic blunder detection (data snooping, Fehlersuche) in least-squares
block adjustments: read case -> build model -> adjust -> test -> decide -> report.

The entry points::

    import snoop
    case = snoop.read_case("cases/schneider/completed")
    model, result = snoop.adjust_case(case)          # one adjustment
    sr = snoop.screen(case, snoop.ScreenSettings())  # the data-snooping loop
    print(sr.summary())

A functional model of one's own (a :class:`FunctionalModel`) is adjusted with
``snoop.adjust(model, sigma0, snoop.AdjustOptions(...))`` (an :class:`AdjustmentResult`).

The names are imported on first use (``__getattr__``, from the module ``_API`` names),
so that ``import snoop`` and ``snoop --help`` load neither numpy nor scipy
(tests/test_startup.py); ``__all__`` and ``dir(snoop)`` list them, and type checkers and
IDEs see them through the imports under ``TYPE_CHECKING``. The function ``snoop.adjust``
lives in the module ``snoop.adjustment``.
"""
from typing import TYPE_CHECKING

__version__ = "0.2.0"

__all__ = ["read_case", "adjust_case", "screen", "build_model", "write_case", "ReadOptions",
           "ScreenSettings", "ScreeningResult", "adjust", "AdjustOptions", "AdjustmentResult", "FunctionalModel"]

# name -> the module that defines it
_API = {"read_case": "snoop.registry", "adjust_case": "snoop.registry", "screen": "snoop.registry",
        "build_model": "snoop.registry", "write_case": "snoop.registry", "ReadOptions": "snoop.registry",
        "ScreenSettings": "snoop.screening", "ScreeningResult": "snoop.screening",
        "adjust": "snoop.adjustment", "AdjustOptions": "snoop.adjustment", "AdjustmentResult": "snoop.adjustment",
        "FunctionalModel": "snoop.problem"}

if TYPE_CHECKING:     # not at run time: the names resolve on first use, in __getattr__
    from snoop.adjustment import AdjustmentResult, AdjustOptions, adjust
    from snoop.problem import FunctionalModel
    from snoop.registry import ReadOptions, adjust_case, build_model, read_case, screen, write_case
    from snoop.screening import ScreeningResult, ScreenSettings


def __getattr__(name):
    if name in _API:
        import importlib
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value          # the next lookup does not come here
        return value
    raise AttributeError(f"module 'snoop' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
