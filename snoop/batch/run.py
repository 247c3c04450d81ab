"""Screening many cases: :func:`run_batch`.

It packs every case (:mod:`snoop.batch.pack`), takes the cases that ``--out`` already
holds with the same content key from their line in ``batch.jsonl`` (unless ``force``),
screens the rest on a runner (:mod:`snoop.batch.runners`: in this process, local worker
processes or a Dask cluster), writes each case's files and line as it finishes, and
prints the cases' texts in their order. At the end, also after Ctrl-C, it writes the
index and the summary and prints the summary table. It returns the worst exit code of
the cases, 130 after Ctrl-C.

Which runner: ``--scheduler`` a Dask cluster; ``--jobs 1`` this process; ``--jobs N``
N worker processes (at most one per case); the default (``jobs`` None) up to the cores:
:class:`~snoop.batch.runners.AutoPool`, which screens in this process and starts workers
once the work left is worth their start-up (the rule: :mod:`snoop.batch.runners`), or,
with ``--case-timeout`` (a case in this process cannot be timed out), worker processes
from the start. A single case without a time-out runs in this process.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path

from rich.text import Text

from snoop import registry
from snoop.batch import work
from snoop.batch.discover import CaseRef
from snoop.batch.pack import SNOOP_VERSION, content_key, locate, pack
from snoop.batch.runners import AutoPool, DaskCluster, InProcess, LocalPool, largest_first
from snoop.batch.store import INDEX, RESULT, SUMMARY, BatchLine, OutDir, iso
from snoop.batch.work import DONE, CaseOutcome, CaseTask
from snoop.errors import EXIT_FOUND, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, InputError, SnoopError, UsageError
from snoop.io.manual import read_manual_log
from snoop.output.batch import NOT_SCREENED, case_line, counts_text, index_html, summary_markdown, summary_table
from snoop.output.json import batch_document, write_json
from snoop.output.progress import BatchProgress, RunLine
from snoop.screening import ScreenSettings


@dataclass
class BatchRequest:
    """What to screen and where the results go (the command line's options)."""

    refs: list                              # CaseRef, in order
    settings: ScreenSettings
    read_options: registry.ReadOptions
    text: str = "history"                   # each case prints: "history", "comparison" or "" (several
                                            # cases: one line each, snoop.output.batch.case_line)
    summary: bool = True                    # the summary table of several cases
    jobs: int | None = None                 # --jobs N; None: the default (up to the cores, AutoPool)
    case_timeout: float | None = None
    scheduler: str | None = None
    out: Path | None = None
    force: bool = False
    report: bool = False
    report_dir: Path | None = None          # without --out: reports here, one directory per case name
    worst: int = 30
    manuals: list = field(default_factory=list)   # per case: the manual log's path, or None
    clean_out: Path | None = None
    json: Path | None = None
    quiet: bool = False


@dataclass
class _Entry:
    """One case of the batch as it goes."""

    ref: CaseRef
    model: str | None = None
    key: str = ""
    task: CaseTask | None = None
    record: dict | None = None              # its batch.jsonl line, once finished
    early: BatchLine | None = None          # failed before screening (not a case, unreadable)
    resumed: bool = False
    result_json: bytes | None = None
    text: str = ""
    verdict: str = ""
    messages: list = field(default_factory=list)
    detail: str = ""


def settings_text(s: ScreenSettings) -> str:
    return (f"strategy {s.strategy}, test {s.test if s.test is not None else 'per case'}, unit {s.unit}, alpha0 {s.alpha0:g}, power {s.power:g}, "
            f"familywise {s.familywise if s.familywise is not None else 'off'}, min redundancy "
            f"{s.min_redundancy:g}")


class Batch:
    """One run of :func:`run_batch`."""

    def __init__(self, req: BatchRequest, console):
        self.req, self.console = req, console
        self.several = len(req.refs) > 1
        self.printed = 0
        exclude = [d for d in (req.out, req.clean_out, req.report_dir) if d is not None]
        self.entries = [self._prepare(i, ref, exclude) for i, ref in enumerate(req.refs)]
        self.store = OutDir(req.out) if req.out else None

    # -- before screening ------------------------------------------------------------
    def _fingerprint(self) -> dict:
        r = self.req
        return {"settings": json.loads(json.dumps(asdict(r.settings), default=str)),
                "read": asdict(r.read_options),
                "report": r.report, "worst": r.worst if r.report else None, "clean": r.clean_out is not None}

    def _prepare(self, index: int, ref: CaseRef, exclude) -> _Entry:
        r, e = self.req, _Entry(ref)
        try:
            cf = locate(ref.path)
            e.model = cf.model_type
            self._check_out(cf.directory, ref)
            manual_path = r.manuals[index] if r.manuals else None
            manual = read_manual_log(manual_path) if manual_path else None
            inputs = pack(cf, exclude)
            if r.clean_out is not None and self._clean_dir(ref).resolve() == cf.directory.resolve():
                raise InputError(self._clean_dir(ref), None, "refusing to overwrite the input case: choose "
                                                             "another directory")
        except UsageError:
            raise
        except SnoopError as exc:
            return self._failed_early(e, str(exc), exc.exit_code)
        except OSError as exc:
            return self._failed_early(e, f"{exc.filename or ref.path}: {exc.strerror}", EXIT_INPUT)
        digest = hashlib.sha256(Path(manual_path).read_bytes()).hexdigest() if manual_path else None
        e.key = content_key(inputs, {**self._fingerprint(), "manual": digest})
        e.task = CaseTask(index, str(ref.path), ref.slug, e.key, inputs, r.settings, r.read_options,
                          text="" if r.quiet else r.text, width=self.console.width,
                          color=self.console.is_terminal, report=r.report, worst=r.worst, manual=manual,
                          manual_path=str(manual_path or ""), clean=r.clean_out is not None,
                          hooks=work.TEST_HOOKS, debug=bool(os.environ.get("SNOOP_DEBUG")))
        return e

    def _check_out(self, directory: Path, ref: CaseRef) -> None:
        if self.req.out is None:
            return
        out, d = Path(self.req.out).resolve(), directory.resolve()
        if out == d or out in d.parents:
            raise UsageError(f"--out {self.req.out} holds the input case {ref.path}: choose another directory")

    def _failed_early(self, e: _Entry, reason: str, code: int) -> _Entry:
        e.early = BatchLine.of(str(e.ref.path), e.ref.slug, "", e.model, CaseOutcome(-1, DONE, code, reason))
        e.early.attempts = 0
        e.record = e.early.record()
        return e

    def _clean_dir(self, ref: CaseRef) -> Path:
        return Path(self.req.clean_out) / ref.slug if self.several else Path(self.req.clean_out)

    # -- screening --------------------------------------------------------------------
    def _runner(self, todo: list):
        r = self.req
        if r.scheduler:
            return DaskCluster(r.scheduler, r.case_timeout)
        jobs = r.jobs if r.jobs is not None else os.cpu_count() or 1
        if r.case_timeout is None and (jobs == 1 or len(todo) <= 1):
            return InProcess()
        if r.jobs is None and r.case_timeout is None:
            return AutoPool(min(jobs, len(todo)))
        return LocalPool(min(jobs, len(todo)), r.case_timeout)

    def _display(self, runner, todo: list):
        if not self.console.is_terminal or self.req.quiet or not todo:
            return nullcontext()
        if len(todo) == 1 and isinstance(runner, InProcess):
            line = RunLine(self.console, todo[0].path)
            runner.progress = lambda task: line
            return line
        if self.several:
            return BatchProgress(self.console, len(todo), f"screening {len(todo)} case(s)")
        return nullcontext()

    def run(self) -> int:
        started, t0 = time.time(), time.perf_counter()
        for e in self.entries:
            if e.task is not None and self.store and not self.req.force:
                rec = self.store.finished(e.ref.slug, e.key)
                if rec is not None:
                    e.record, e.resumed = rec, True
        todo = [e.task for e in self.entries if e.task is not None and e.record is None]
        runner = self._runner(todo)          # a scheduler that cannot be reached: nothing written
        if isinstance(runner, (LocalPool, DaskCluster)):
            todo = largest_first(todo)       # AutoPool: so the cases it hands to its workers
        for e in self.entries:
            if e.early is not None and self.store:
                self.store.append(e.early)
        interrupted = False
        try:
            with self._display(runner, todo) as display:
                self._print_ready()
                outcomes = runner.run(todo)
                try:
                    for outcome in outcomes:
                        self._finished(self.entries[outcome.index], outcome)
                        if isinstance(display, BatchProgress):
                            display.done(failed=outcome.exit_code > EXIT_FOUND)
                        self._print_ready()
                except KeyboardInterrupt:
                    interrupted = True
                finally:
                    outcomes.close()          # stops the workers
        finally:
            if isinstance(runner, DaskCluster):
                runner.close()
        self._print_ready(all_done=True)
        return self._conclude(started, time.perf_counter() - t0, interrupted)

    def _finished(self, e: _Entry, outcome: CaseOutcome) -> None:
        r = self.req
        files = self.store.write_case(e.ref.slug, outcome, r.report) if self.store else []
        line = BatchLine.of(str(e.ref.path), e.ref.slug, e.key, e.model, outcome)
        line.files = files
        if self.store:
            self.store.append(line)
        e.record, e.text, e.detail = line.record(), outcome.text, outcome.detail
        e.verdict = outcome.summary.verdict if outcome.summary else ""
        if r.json:
            e.result_json = outcome.result_json
        if outcome.clean_files:
            dest = self._clean_dir(e.ref)
            _write_files(dest, outcome.clean_files)
            e.messages.append(f"cleaned case written to {dest / outcome.clean_case_file}")
        if r.report and not self.store and outcome.report_files:
            dest = Path(r.report_dir) / outcome.report_dir
            _write_files(dest, outcome.report_files)
            e.messages.append(f"report of {outcome.summary.case} written to {dest / INDEX}")

    # -- output -----------------------------------------------------------------------
    def _print_ready(self, all_done: bool = False) -> None:
        """Print the finished cases in their order (after Ctrl-C: all finished ones)."""
        while self.printed < len(self.entries):
            e = self.entries[self.printed]
            if e.record is None and not all_done:
                return
            self.printed += 1
            if e.record is not None:
                self._print(e)

    def _print(self, e: _Entry) -> None:
        rec, quiet = e.record, self.req.quiet
        if e.resumed:
            if not quiet:
                self.console.print(f"{rec['path']}: unchanged since the last run with these settings (exit "
                                   f"{rec['exit_code']}), not screened again", highlight=False, markup=False)
            return
        if rec.get("reason"):
            print(f"snoop: error: {rec['reason']}", file=sys.stderr)
            if e.detail:
                print(e.detail, file=sys.stderr)
        if e.text and not quiet:
            self.console.print(Text.from_ansi(e.text.rstrip("\n")))
        elif quiet and not self.several and e.verdict:
            self.console.print(e.verdict, highlight=False, markup=False)
        elif not quiet and self.several and not self.req.text and not rec.get("reason"):
            # several cases on a terminal (BatchRequest.text ""): one line each beside the progress bar
            self.console.print(case_line(rec), highlight=False, markup=False, soft_wrap=True)
        for m in e.messages:
            self.console.print(m, highlight=False, markup=False)

    def _records(self) -> list:
        return [e.record or {"path": str(e.ref.path), "slug": e.ref.slug, "status": NOT_SCREENED}
                for e in self.entries]

    def _conclude(self, started: float, seconds: float, interrupted: bool) -> int:
        r, records = self.req, self._records()
        if self.several and r.summary:
            self.console.print(summary_table(records))
        if r.json:
            self._write_json()
        if self.store:
            meta = {"title": f"snoop: {len(records)} case(s)", "snoop": SNOOP_VERSION, "started": iso(started),
                    "seconds": seconds, "settings": settings_text(r.settings), "interrupted": interrupted}
            page = self.store.write_text(INDEX, index_html(records, meta))
            self.store.write_text(SUMMARY, summary_markdown(records, meta))
            self.console.print(f"{counts_text(records)}; index: {page}", highlight=False, markup=False)
        if interrupted:
            done = sum(1 for e in self.entries if e.record is not None)
            print(f"snoop: interrupted: {done} of {len(self.entries)} case(s) finished", file=sys.stderr)
            return EXIT_INTERRUPTED
        return max((rec["exit_code"] for rec in records if rec.get("exit_code") is not None), default=EXIT_OK)

    def _document(self, e: _Entry) -> dict | None:
        if e.result_json is not None:
            return json.loads(e.result_json)
        if e.resumed and self.store and f"{e.ref.slug}/{RESULT}" in e.record.get("files", []):
            return json.loads((self.store.root / e.ref.slug / RESULT).read_text())
        return None

    def _write_json(self) -> None:
        docs = [(e, self._document(e)) for e in self.entries if e.record is not None]
        if not self.several:
            if docs and docs[0][1] is not None:
                write_json(docs[0][1], self.req.json)
            return
        errors = [{"path": e.record["path"], "error": e.record["reason"], "exit_code": e.record["exit_code"]}
                  for e, _ in docs if e.record.get("reason")]
        write_json(batch_document([d for _, d in docs if d is not None], errors), self.req.json)


def _write_files(directory: Path, files: dict) -> None:
    for rel, data in files.items():
        target = Path(directory) / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)


def run_batch(req: BatchRequest, console) -> int:
    """Screen ``req.refs`` (see the module doc); returns the exit code."""
    return Batch(req, console).run()
