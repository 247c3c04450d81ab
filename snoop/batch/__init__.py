"""Screening many cases: discovery, packing, workers (local processes or a Dask
cluster), the ``--out`` directory with its resumable ``batch.jsonl``, index and
summary. Above the registry (it screens through it), below the command line.

``discover`` (which cases, :mod:`snoop.batch.discover`) -> ``pack`` (their files as
bytes, the content key, :mod:`snoop.batch.pack`) -> a runner (:mod:`snoop.batch.runners`)
runs ``run_task`` (:mod:`snoop.batch.work`) for each -> ``OutDir`` writes the results
(:mod:`snoop.batch.store`); :func:`run_batch` (:mod:`snoop.batch.run`) drives it.
"""
from snoop.batch.discover import CaseRef, discover
from snoop.batch.run import BatchRequest, run_batch

__all__ = ["CaseRef", "discover", "BatchRequest", "run_batch"]
