"""Screening many cases: discovery, packing, workers (local processes or a Dask
cluster), the ``--out`` directory with its resumable ``batch.jsonl``, index and
summary. Above the registry (it screens through it), below the command line.

``discover`` (which cases, :mod:`snoop.batch.discover`) -> ``pack`` (their files as
bytes, the content key, :mod:`snoop.batch.pack`) -> a runner (:mod:`snoop.batch.runners`)
runs ``run_task`` (:mod:`snoop.batch.work`) for each -> ``OutDir`` writes the results
(:mod:`snoop.batch.store`); :func:`run_batch` (:mod:`snoop.batch.run`) drives it.

``BatchRequest`` and ``run_batch`` are resolved on first use, so that discovering the
cases of one command line does not import the runners and the batch outputs.
"""
from snoop.batch.discover import CaseRef, discover

_LAZY = {"BatchRequest": "snoop.batch.run", "run_batch": "snoop.batch.run"}


def __getattr__(name):
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'snoop.batch' has no attribute {name!r}")


__all__ = ["CaseRef", "discover", "BatchRequest", "run_batch"]
