"""snoop: automatic blunder detection (data snooping, Fehlersuche) in least-squares
block adjustments: read case -> build model -> adjust -> test -> decide -> report.

The entry points (resolved on first use, from :mod:`snoop.registry`)::

    import snoop
    case = snoop.read_case("cases/schneider/completed")
    model, result = snoop.adjust_case(case)          # one adjustment
    sr = snoop.screen(case, snoop.ScreenSettings())  # the data-snooping loop
    print(sr.summary())
"""
__version__ = "0.2.0"

_API = {"read_case": "snoop.registry", "adjust_case": "snoop.registry", "screen": "snoop.registry",
        "build_model": "snoop.registry", "write_case": "snoop.registry", "ReadOptions": "snoop.registry",
        "ScreenSettings": "snoop.screening", "ScreeningResult": "snoop.screening"}


def __getattr__(name):
    if name in _API:
        import importlib
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'snoop' has no attribute {name!r}")


__all__ = list(_API)
