"""Screening one packed case, wherever it runs: in the command line's own process
(``--jobs 1``), in a local worker process, or on a Dask worker. All three run
:func:`run_task`, so their results are the same to the byte.

:func:`run_task` writes the case's files into a temporary directory, reads and screens
the case there and returns a :class:`CaseOutcome`: the exit code, the ``snoop.result/1``
document as the bytes of ``result.json``, the terminal text, the report and the cleaned
case as ``{relative path: bytes}``. Errors become the exit code and a one-line reason
that names the case's own files, never the temporary ones. BLAS runs on one thread, so
the numbers do not depend on where the case ran or on ``--jobs``.

Test hooks (for the tests of worker failures; nothing happens unless the tests set
them): when :data:`TEST_HOOKS` is a directory in the process where the batch starts
(the tests set it with monkeypatch; each task carries it to its worker) and a case's
directory has a file ``snoop-test-hook``, a worker process (never the command line's
own process) screening that case first does what the file's first word says:
``exit`` ends the worker with ``os._exit(70)``; ``exit-once`` does so on the first
attempt only (a marker file in the directory remembers it); ``sleep S`` waits S
seconds; ``raise`` raises an internal error.
"""
from __future__ import annotations

import io
import os
import signal
import socket
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console
from threadpoolctl import threadpool_limits

from snoop import registry
from snoop.batch.pack import CaseInputs, materialise
from snoop.errors import EXIT_INPUT, EXIT_INTERNAL, InputError, SnoopError
from snoop.io.manual import ManualLog
from snoop.output.compare import compare, print_comparison
from snoop.output.format import sigma0_scale
from snoop.output.history import print_screening
from snoop.output.json import screening_document, write_json
from snoop.screening import ScreenSettings

# the fork server of the local workers imports this module once (snoop.batch.runners):
# with every model's modules, which the registry otherwise imports on first use
registry.load_plugins()

DONE, TIMEOUT, WORKER_DIED = "done", "timeout", "worker-died"
HOOK_FILE, HOOK_EXIT = "snoop-test-hook", 70
TEST_HOOKS: str | None = None        # the test hooks' directory (module doc); None: no hooks


@dataclass
class CaseTask:
    """Everything a worker needs to screen one case and present it."""

    index: int                       # position in the batch
    path: str                        # the case as given or found, for messages
    slug: str
    key: str                         # content key (snoop.batch.pack.content_key)
    inputs: CaseInputs
    settings: ScreenSettings
    read_options: registry.ReadOptions
    text: str = "history"            # terminal text: "history", "comparison" or "" (none)
    width: int = 150
    color: bool = False
    report: bool = False
    worst: int = 30
    manual: ManualLog | None = None
    manual_path: str = ""
    clean: bool = False
    hooks: str | None = None         # TEST_HOOKS where the batch started
    debug: bool = False              # SNOOP_DEBUG: the traceback of an internal error
    attempt: int = 1


@dataclass
class CaseSummary:
    """What the batch's index shows of a screened case."""

    case: str
    model: str
    observations: int                # n of run 1
    runs: int
    eliminated: list                 # labels of the eliminations kept out
    sigma0: float                    # final, a posteriori
    sigma0_prior: float
    global_test_passed: bool
    verdict: str
    sigma0_factor: float = 1.0       # sigma0 in the case's unit = factor x sigma0 (a bundle block's px or um)
    sigma0_unit: str = ""


@dataclass
class CaseOutcome:
    """How one case ended; ``status`` DONE (its own exit code 0-4), TIMEOUT or
    WORKER_DIED."""

    index: int
    status: str
    exit_code: int
    reason: str | None = None        # one line, for exit codes 2-4
    summary: CaseSummary | None = None
    result_json: bytes | None = None
    text: str = ""
    report_files: dict = field(default_factory=dict)
    report_dir: str = ""             # the directory write_report made (the case name's slug)
    clean_files: dict = field(default_factory=dict)
    clean_case_file: str = ""        # the written case file, relative to the cleaned case's directory
    detail: str = ""                 # traceback of an internal error (SNOOP_DEBUG)
    seconds: float = 0.0
    started: float = 0.0             # time.time() when the worker began
    worker: str = ""
    attempts: int = 1


def worker_init() -> None:
    """Initialiser of a local worker process: one BLAS thread; Ctrl-C is handled by the
    command line, which stops its workers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threadpool_limits(1)


def _files_below(directory: Path) -> dict:
    return {p.relative_to(directory).as_posix(): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


def _unmapped(text: str, top: Path, origin: str) -> str:
    """``text`` with the temporary directory replaced by the case's own."""
    for t in {str(top), str(top.resolve())}:
        text = text.replace(t + os.sep, "" if origin in ("", ".") else origin.rstrip(os.sep) + os.sep)
        text = text.replace(t, origin or ".")
    return text


def _test_hook(task: CaseTask) -> None:
    spec = task.inputs.files.get(HOOK_FILE)
    if not task.hooks or spec is None:
        return
    word, *rest = spec.decode(errors="replace").split() or [""]
    if word == "exit-once":
        try:
            (Path(task.hooks) / task.key.rpartition(":")[2]).touch(exist_ok=False)
        except FileExistsError:
            return
        os._exit(HOOK_EXIT)
    if word == "exit":
        os._exit(HOOK_EXIT)
    if word == "sleep":
        time.sleep(float(rest[0]))
    if word == "raise":
        raise RuntimeError("test hook")


def _text(task: CaseTask, sr, presenter) -> str:
    if not task.text:
        return ""
    buf = io.StringIO()
    console = Console(file=buf, width=task.width, force_terminal=task.color, highlight=False,
                      color_system="standard" if task.color else None)
    if task.text == "comparison":
        console.print(f"[bold]{sr.case_name}[/bold] against {task.manual_path}", highlight=False)
        print_comparison(compare(sr, task.manual, presenter), console)
    else:
        print_screening(sr, console)
    return buf.getvalue()


def _screen(task: CaseTask, case_file: Path, scratch: Path, progress) -> CaseOutcome:
    case = registry.read_case(case_file, task.read_options)
    sr = registry.screen(case, task.settings, progress=progress)
    presenter = registry.presenter_for(sr.model_type)
    write_json(screening_document(sr, presenter, columns=True), scratch / "result.json")
    fin = sr.runs[-1]
    factor, unit = sigma0_scale(sr.final_model)
    out = CaseOutcome(task.index, DONE, sr.exit_code, result_json=(scratch / "result.json").read_bytes(),
                      summary=CaseSummary(sr.case_name, sr.model_type, int(sr.runs[0].n), len(sr.runs),
                                          [e.label for e in sr.kept_out], float(fin.sigma0),
                                          float(sr.final_result.sigma0_prior), bool(fin.global_test["passed"]),
                                          sr.verdict(), float(factor), unit),
                      text=_text(task, sr, presenter))
    if task.report:
        from snoop.output.html import write_report    # matplotlib: the optional extra "report"
        page = write_report(sr, scratch / "report", presenter, manual=task.manual, worst=task.worst)
        out.report_files, out.report_dir = _files_below(page.parent), page.parent.name
    if task.clean:
        written = registry.write_case(sr.cleaned_case, scratch / "clean")
        out.clean_files = _files_below(scratch / "clean")
        out.clean_case_file = Path(written).relative_to(scratch / "clean").as_posix()
    return out


def run_task(task: CaseTask, progress=None, isolated: bool = False, worker: str = "") -> CaseOutcome:
    """Screen ``task``'s case (see the module doc). ``isolated``: this process is a
    worker of its own (test hooks apply); ``progress``: the screening's callback."""
    started, t0 = time.time(), time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="snoop-case-") as tmp, threadpool_limits(1):
        scratch = Path(tmp)
        top = scratch / "in" / task.inputs.top
        try:
            case_file = materialise(task.inputs, scratch / "in")
            if isolated:
                _test_hook(task)
            out = _screen(task, case_file, scratch, progress)
        except InputError as exc:
            out = CaseOutcome(task.index, DONE, exc.exit_code, _unmapped(str(exc), top, task.inputs.origin))
        except SnoopError as exc:
            out = CaseOutcome(task.index, DONE, exc.exit_code,
                              f"{task.path}: {_unmapped(str(exc), top, task.inputs.origin)}")
        except OSError as exc:
            where = _unmapped(str(exc.filename or task.path), top, task.inputs.origin)
            out = CaseOutcome(task.index, DONE, EXIT_INPUT, f"{where}: {exc.strerror or exc}")
        except Exception as exc:       # a bug: one line, the traceback with SNOOP_DEBUG
            text = _unmapped(f"{type(exc).__name__}: {exc}", top, task.inputs.origin)
            out = CaseOutcome(task.index, DONE, EXIT_INTERNAL,
                              f"{task.path}: internal error: {text} (a bug; SNOOP_DEBUG=1 shows the traceback)",
                              detail=traceback.format_exc() if task.debug else "")
    out.seconds, out.started, out.attempts = time.perf_counter() - t0, started, task.attempt
    out.worker = worker or f"{socket.gethostname()}:{os.getpid()}"
    return out
