"""The ``--out`` directory of a batch::

    DIR/batch.jsonl           one line per finished case, appended (and fsync'd) as it finishes
    DIR/<slug>/result.json    the case's snoop.result/1 document (+ its report with --report)
    DIR/index.html            sortable table of the cases, links to their reports
    DIR/summary.md            the same in Markdown, with the failures and their reasons

A line of ``batch.jsonl`` (:class:`BatchLine`, schema ``snoop.batch-line/1``,
``docs/result-json.md``) carries the case's content key; a later run with the same
``--out`` takes a case whose key is unchanged from its last line instead of screening
it again, unless that line is a failure (exit 2-4, a time-out, a worker that died):
a failed case is screened again on every run. Only files that a line lists are ever
replaced or removed.
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path, PurePosixPath

from snoop.batch.pack import SNOOP_VERSION
from snoop.batch.work import DONE, CaseOutcome
from snoop.errors import EXIT_FOUND, EXIT_OK
from snoop.output.json import clean

LINE_SCHEMA = "snoop.batch-line/1"
LINES, INDEX, SUMMARY, RESULT = "batch.jsonl", "index.html", "summary.md", "result.json"
SCREENED = (EXIT_OK, EXIT_FOUND)      # the exit codes of a case that was screened; the others failed


def iso(t: float) -> str:
    return datetime.fromtimestamp(t, timezone.utc).isoformat(timespec="milliseconds") if t else ""


@dataclass
class BatchLine:
    """One finished case (see ``docs/result-json.md``)."""

    path: str                       # the case file or directory, as given or found
    slug: str                       # its directory below --out
    key: str                        # content key: inputs, settings, snoop version
    status: str                     # "done", "timeout", "worker-died"
    exit_code: int
    reason: str | None = None       # one line, for exit codes 2-4
    case: str | None = None         # case name
    model: str | None = None
    observations: int | None = None
    runs: int | None = None
    eliminated: list = field(default_factory=list)
    sigma0: float | None = None
    sigma0_prior: float | None = None
    sigma0_factor: float | None = None  # sigma0 in the case's unit = factor x sigma0 (bundle: px or um)
    sigma0_unit: str | None = None      # that unit ("px", "um"; "" where the case's sigma0 is a number)
    global_test_passed: bool | None = None
    files: list = field(default_factory=list)    # written below --out, "slug/result.json", ...
    seconds: float = 0.0            # the worker's wall time for the case
    started: str = ""               # ISO 8601, UTC
    finished: str = ""
    worker: str = ""                # host:pid, or the Dask worker's address
    attempts: int = 1
    snoop: str = SNOOP_VERSION
    schema: str = LINE_SCHEMA

    @classmethod
    def of(cls, path: str, slug: str, key: str, model: str | None, outcome: CaseOutcome) -> "BatchLine":
        line = cls(path, slug, key, outcome.status, outcome.exit_code, outcome.reason, model=model,
                   seconds=round(outcome.seconds, 3), started=iso(outcome.started),
                   finished=iso(outcome.started + outcome.seconds) if outcome.started else "",
                   worker=outcome.worker, attempts=outcome.attempts)
        s = outcome.summary
        if s is not None:
            line.case, line.model, line.observations, line.runs = s.case, s.model, s.observations, s.runs
            line.eliminated, line.sigma0, line.sigma0_prior = list(s.eliminated), s.sigma0, s.sigma0_prior
            line.sigma0_factor, line.sigma0_unit = s.sigma0_factor, s.sigma0_unit
            line.global_test_passed = s.global_test_passed
        return line

    def record(self) -> dict:
        return clean(asdict(self))


def _inside(rel: str) -> bool:
    p = PurePosixPath(rel)
    return bool(p.parts) and not p.is_absolute() and ".." not in p.parts


class OutDir:
    """The ``--out`` directory (see the module doc)."""

    def __init__(self, root):
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.lines = self.root / LINES
        self.previous = self._read()

    def _read(self) -> dict:
        """slug -> the last line of that case; a line cut short by a crash is skipped."""
        last = {}
        if self.lines.exists():
            for text in self.lines.read_text(encoding="utf-8", errors="replace").splitlines():
                try:
                    rec = json.loads(text)
                except json.JSONDecodeError:
                    continue
                if isinstance(rec, dict) and rec.get("schema") == LINE_SCHEMA and "slug" in rec:
                    last[rec["slug"]] = rec
        return last

    def finished(self, slug: str, key: str) -> dict | None:
        """The last line of ``slug`` when it finished with this key, was screened (exit 0
        or 1) and its files are there. A failed case (exit 2-4, a time-out, a worker that
        died) is never taken as done: it is screened again."""
        rec = self.previous.get(slug)
        if (rec and rec.get("key") == key and rec.get("status") == DONE and rec.get("exit_code") in SCREENED
                and all(_inside(f) and (self.root / f).is_file() for f in rec.get("files", []))):
            return rec
        return None

    def write_case(self, slug: str, outcome: CaseOutcome, report: bool) -> list:
        """Write the case's result (and report) below ``slug``; returns the files written
        (relative to the root). Files of the case's previous line that are not written
        again are removed."""
        files = dict(outcome.report_files) if report else {}
        if outcome.result_json is not None:
            files[RESULT] = outcome.result_json
        written = [f"{slug}/{rel}" for rel in files]
        for old in self.previous.get(slug, {}).get("files", []):
            if old not in written and _inside(old) and (self.root / old).is_file():
                (self.root / old).unlink()
        for rel, data in files.items():
            target = self.root / slug / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        return written

    def append(self, line: BatchLine) -> None:
        with open(self.lines, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(line.record(), allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def write_text(self, name: str, text: str) -> Path:
        """Write a file of the root whole or not at all."""
        target = self.root / name
        tmp = target.with_name(f".{name}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, target)
        return target
