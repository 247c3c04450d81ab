"""Command line: ``snoop adjust``, ``snoop screen``, ``snoop report``, ``snoop compare``.

All argparse lives here. ``screen``, ``report`` and ``compare`` are one job (read,
screen, present) with the same options, parsed once (:func:`settings_from_args`,
:func:`read_options_from_args`); they differ in what they print and write by default:
``screen`` the history, ``report`` the report files (``--out``, default reports/),
``compare`` the comparison with a manual Fehlersuche (its log defaults to
``manual.toml`` in the case directory or its parent; ``report`` adds the comparison
when it finds one).

One case is screened here, in this process, with a live line per run on a terminal.
Several cases (or ``--out``, ``--scheduler``, ``--case-timeout``) are a batch
(:mod:`snoop.batch`): ``--jobs`` worker processes or a Dask cluster, results written
as the cases finish, resumable from ``--out``.

Exit codes: 0 done / nothing found, 1 gross errors found and eliminated, 2 bad input
or a bad option value, 3 adjustment failed, 4 internal error (a bug). Errors are one
line on stderr, never a traceback (SNOOP_DEBUG=1 shows it for internal errors). With
several cases, the worst code.
"""
from __future__ import annotations

import argparse
import functools
import os
import re
import sys
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console

from snoop import registry
from snoop.batch import discover
from snoop.errors import (EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, InputError, SnoopError, UsageError,
                          one_line)
from snoop.io.case import CASE_FILE, DEFAULT_CASE, no_cases_below

if TYPE_CHECKING:
    from snoop.screening import ScreenSettings

# Start-up: the modules a verb needs are imported where it needs them (the numerical
# ones by the verbs' options, the outputs by the verbs and options that write them), so
# that ``snoop --help`` imports neither numpy nor scipy (benchmarks/startup.py).

SCREENING_VERBS = ("screen", "report", "compare")
# the bundled cases and their manual logs, for ``snoop report --all``: in the source
# tree's cases/ (wherever snoop is run from; installed without its source tree, the
# shipped sample with its log)
BUNDLED = [("cases/schneider/completed", "cases/schneider/manual.toml"),
           ("cases/schneider", None)]
SOURCE_TREE = Path(__file__).resolve().parent.parent
# the default case as --help names it: short, not the absolute path of the installation
DEFAULT_SHOWN = (DEFAULT_CASE.relative_to(SOURCE_TREE).as_posix() if DEFAULT_CASE.is_relative_to(SOURCE_TREE)
                 else DEFAULT_CASE.name)
DEFAULT_REPORT_DIR = "reports"
REPORT_WORST = 30          # observations per run in a report's modern listing


def installed_version() -> str:
    """snoop's version: the installed package's metadata, else the source tree's
    pyproject.toml, else "unknown"."""
    from importlib import metadata
    try:
        return metadata.version("snoop-qa")
    except metadata.PackageNotFoundError:
        pass
    import tomllib
    try:
        pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
        return tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["version"]
    except (OSError, ValueError, KeyError, TypeError):
        return "unknown"


class _Version(argparse.Action):
    """``--version``: ``snoop <version>`` (looked up only when asked for)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"snoop {installed_version()}")
        parser.exit(EXIT_OK)


class _Parser(argparse.ArgumentParser):
    """A parser whose options may be added when it is first used (:func:`_when_used`).
    Errors are one line on stderr, ``snoop: error: --alpha0: 2 is not between 0 and 1;
    snoop screen --help lists the options``, exit 2, without the usage block."""

    verbs: tuple = ()       # the command line's own parser: its verbs, one of which it needs

    def __init__(self, *args, **kwargs):
        self._pending, self._adding = [], False
        super().__init__(*args, **kwargs)

    def add_argument(self, *args, **kwargs):
        if self._pending and not self._adding:      # after deferred options: in their order
            self._pending.append(functools.partial(argparse.ArgumentParser.add_argument, self, *args, **kwargs))
            return None
        return super().add_argument(*args, **kwargs)

    def _add_pending(self):
        self._adding = True
        try:
            while self._pending:
                self._pending.pop(0)()
        finally:
            self._adding = False

    def parse_known_args(self, args=None, namespace=None):
        self._add_pending()
        namespace, extras = super().parse_known_args(args, namespace)
        if self.verbs and getattr(namespace, "verb", None) is None:
            self.error("give a verb: " + ", ".join(self.verbs[:-1]) + " or " + self.verbs[-1])
        return namespace, extras

    def parse_args(self, args=None, namespace=None):
        namespace, extras = self.parse_known_args(args, namespace)
        if extras:              # a verb's unknown option: point to the verb's help
            verb = getattr(namespace, "verb", None)
            self._fail(f"unrecognized arguments: {' '.join(extras)}", f"{self.prog} {verb}" if verb else self.prog)
        return namespace

    def format_usage(self):
        self._add_pending()
        return super().format_usage()

    def format_help(self):
        self._add_pending()
        return super().format_help()

    def error(self, message):
        self._fail(message, self.prog)

    def _fail(self, message, prog):
        # argparse says "argument --alpha0: ..." and "argument verb: invalid choice: 'x' (choose from ...)"
        unknown_verb = re.match(r"argument verb: invalid choice: (\S+)", message)
        if unknown_verb and self.verbs:
            message = f"unknown verb {unknown_verb.group(1)}: give " + ", ".join(self.verbs[:-1]) + " or " + \
                self.verbs[-1]
        message = re.sub(r"^argument ([^:]+): ", r"\1: ", message)
        pointer = f"{prog} --help says what each does" if prog == self.prog and self.verbs else \
            f"{prog} --help lists the options"
        print(f"snoop: error: {one_line(message)}; {pointer}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def _when_used(add_options):
    """``add_options(p)`` runs when the verb's parser p is first used (parsed, its usage or
    help printed), not when the command line's parser is built: the defaults and choices
    of these options come from snoop.screening and snoop.statistics (numpy, scipy), which
    ``snoop --help`` does not need."""
    @functools.wraps(add_options)
    def add_later(p):
        if isinstance(p, _Parser) and not p._adding:
            p._pending.append(functools.partial(add_options, p))
        else:
            add_options(p)
    return add_later


def _number(accept, why: str, kind=float):
    """An argparse type: a number (``kind`` float, or int for a whole number) that
    ``accept`` takes; otherwise the option's message is ``<text> <why>``."""
    noun = "a whole number" if kind is int else "a number"

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not {noun}") from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f"{text} {why}")
        return value
    return parse


_probability = _number(lambda v: 0 < v < 1, "is not between 0 and 1")
_level_or_off = _number(lambda v: v == 0 or 0 < v < 1, "is not between 0 and 1 (0 switches it off)")
_fraction = _number(lambda v: 0 <= v <= 1, "is not between 0 and 1")
_positive = _number(lambda v: v > 0, "is not positive")
_jobs = _number(lambda v: v >= 1, "is not at least 1", int)
_count = _number(lambda v: v >= 0, "is negative", int)


# -- options ------------------------------------------------------------------------
def _add_reading_options(p):
    p.add_argument("--approximations", choices=["given", "auto"], default=None,
                   help="bundle blocks: exterior orientations from the EO file (given) or PAT-B's "
                        "automatic approximations (auto); default: auto only where the file has none")
    p.add_argument("--detach-format", default=None, metavar="FMT",
                   help="planar blocks: new number of a detached tie measurement, a Python format with {k} "
                        "(1, 2, ...) and {point}; default PAT-M's '{k}{point:0>6}': 221 -> 1000221")


@_when_used
def _add_test_options(p):
    from snoop.screening.settings import ScreenSettings       # (not the loop: adjust needs the defaults only)
    d = ScreenSettings()
    p.add_argument("--alpha0", type=_probability, default=d.alpha0,
                   help=f"level of the one-dimensional test and of the B-method (default {d.alpha0:g})")
    p.add_argument("--power", type=_probability, default=d.power,
                   help=f"power beta0 of the B-method for the MDBs (default {d.power:g})")
    p.add_argument("--alpha-global", type=_probability, default=d.alpha_global,
                   help=f"level of the global test (default {d.alpha_global:g})")


def _add_variance_option(p):
    p.add_argument("--variance-components", action="store_true",
                   help="estimate a variance factor per observation group (kind; image points by mark class: "
                        "Foerstner's estimator, iterated) and print it with its sigma; screen: in the clean "
                        "solution")


@_when_used
def _add_screening_options(p):
    from snoop.screening import ScreenSettings, Strategy, Unit
    from snoop.screening.settings import BULK_CORRELATION
    from snoop.statistics import POORLY_CONTROLLED, Statistic
    d = ScreenSettings()
    p.add_argument("paths", nargs="*", metavar="PATH",
                   help=f"cases (a case directory, a case.toml, a DGAP project .cfg/.prj or a gama-local .gkf; default: the "
                        f"bundled sample, W. Schneider's block, {DEFAULT_SHOWN})")
    p.add_argument("--strategy", choices=[s.value for s in Strategy], default=d.strategy.value,
                   help="iterative: one elimination per run (default); schneider: several uncorrelated "
                        "ones per run; danish: robust reweighting, then an iterative pass")
    p.add_argument("--test", choices=[s.value for s in Statistic], default=None,
                   help="w: Baarda, a priori sigma0 (the default); tau: Pope, a posteriori sigma0 (the "
                        "default for structure from motion, whose a priori image sigma is a convention)")
    p.add_argument("--familywise", type=_level_or_off, default=d.familywise, metavar="ALPHA",
                   help=f"family-wise level over all tests of a run, Sidak (default {d.familywise:g}; "
                        f"0 switches it off)")
    p.add_argument("--unit", choices=[u.value for u in Unit], default=d.unit.value,
                   help="test and eliminate whole points (default) or single coordinates")
    p.add_argument("--min-redundancy", type=_fraction, default=d.min_redundancy, metavar="R",
                   help=f"never eliminate observations with redundancy number below R (default {POORLY_CONTROLLED:g})")
    p.add_argument("--min-hypothesis-redundancy", type=_fraction, default=d.min_hypothesis_redundancy, metavar="R",
                   help=f"never accept a systematic-error hypothesis whose mean redundancy number is below R "
                        f"(default {d.min_hypothesis_redundancy:g})")
    p.add_argument("--max-eliminations", type=_count, default=None, metavar="N", help="stop after N eliminations")
    p.add_argument("--max-runs", type=_count, default=None, metavar="N",
                   help="stop after N adjustment runs, with a warning if the last still had significant tests")
    p.add_argument("--correlation-limit", type=_positive, default=d.correlation_limit, metavar="RHO",
                   help=f"schneider strategy: |rho| from which a smaller significant test waits "
                        f"(default {d.correlation_limit:g}; above 1: none waits)")
    p.add_argument("--run-fraction", type=_fraction, default=d.run_fraction, metavar="F",
                   help=f"schneider strategy: tests below F x the run's largest ratio wait (default {d.run_fraction:g})")
    p.add_argument("--bulk-from", type=_count, default=d.bulk_from, metavar="N",
                   help=f"iterative strategy: a run with N or more significant units, at most "
                        f"--bulk-share of the tested ones (scattered blunders of a large block), "
                        f"eliminates those that do not see each other (|rho| < {BULK_CORRELATION:g}) together "
                        f"(default {d.bulk_from}; 0: always one per run)")
    p.add_argument("--bulk-share", type=_fraction, default=d.bulk_share, metavar="F",
                   help=f"iterative strategy: --bulk-from applies when the significant units are at most F of "
                        f"the tested ones "
                        f"(default {d.bulk_share:g})")
    p.add_argument("--keep-out", action="store_true",
                   help="do not put back eliminated observations that the clean solution accepts")
    p.add_argument("--exact", action="store_true",
                   help="the reference loop: rebuild the model and adjust it from scratch after every "
                        "elimination (slow; the default makes eliminations as low-rank weight edits)")
    p.add_argument("--no-hypotheses", action="store_true",
                   help="test single observations and points only, no systematic errors (image and marks "
                        "shifts, control points as a whole, deformed models)")
    _add_variance_option(p)
    _add_reading_options(p)
    _add_test_options(p)
    p.add_argument("--json", metavar="FILE", help="write the result as JSON (schema snoop.result/1; "
                                                  "several cases: snoop.batch/1 with one result each)")
    _add_output_options(p)
    p.add_argument("--clean-out", metavar="DIR", help="write the cleaned case(s) here in their own format "
                                                      "(several cases: one sub-directory each)")
    p.add_argument("--report", nargs="?", const=True, metavar="DIR",
                   help=f"write HTML and Markdown reports, one sub-directory per case: into DIR (snoop report: "
                        f"default {DEFAULT_REPORT_DIR}/), or with --out into each case's directory there")
    p.add_argument("--manual", metavar="FILE",
                   help="manual Fehlersuche log to compare with (report and compare; default: manual.toml in "
                        "the case directory or its parent; report without one: no comparison)")
    p.add_argument("--worst", type=_count, default=REPORT_WORST, metavar="N",
                   help=f"observations per run in the report's modern listing, worst |w| first (default {REPORT_WORST})")
    p.add_argument("--quiet", action="store_true", help="only the verdict (one case) or the summary table")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="several cases on a terminal: every case's full history (default there: one line per case "
                        "beside the progress bar; one case, or output to a file or pipe: always the history)")
    _add_batch_options(p)


def _add_output_options(p):
    p.add_argument("--json-format", choices=("auto", "indented", "compact"), default="auto",
                   help="the layout of --json: indented (2 spaces), compact (one line), auto (the default): "
                        "indented up to 10 000 observations, compact beyond")
    p.add_argument("--table", metavar="FILE",
                   help="one row per observation (the final solution): FILE.csv, or FILE.parquet (pyarrow, "
                        "snoop-qa[table]); columns and units in docs/result-json.md")


def _add_batch_options(p):
    cores = os.cpu_count() or 1
    p.add_argument("--out", metavar="DIR",
                   help="batch results: DIR/<case>/result.json (+ report), batch.jsonl, index.html, summary.md; "
                        "a second run with the same DIR screens only new or changed cases")
    p.add_argument("--jobs", type=_jobs, default=None, metavar="N",
                   help=f"screen N cases at a time in worker processes (1: one after the other in this process; "
                        f"default: in this process, adding up to the cores ({cores}) as worker processes once "
                        f"the work left is worth their start-up)")
    p.add_argument("--case-timeout", type=_positive, default=None, metavar="S",
                   help="record a case that runs longer than S seconds as a time-out and go on")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="screen on a running dask.distributed cluster (tcp://host:8786; extra snoop-qa[dask])")
    p.add_argument("--force", action="store_true", help="with --out: screen every case again")


TOP_EPILOG = """\
inputs (PATH): a case directory or its case.toml (model planar-block, bundle with a DGAP
project, a PhotoModeler export or a DBAT project, network with gama-local XML or plain
CSV), a DGAP project file (*.cfg, *.prj), a gama-local network (*.gkf), or a directory:
every case below it. Without PATH: the bundled sample (W. Schneider's block).

exit codes: 0 done, nothing found; 1 gross errors found and eliminated; 2 bad input or
option (one line file:line: what is wrong); 3 the adjustment failed (datum defect,
divergence); 4 internal error (SNOOP_DEBUG=1 shows the traceback); 130 Ctrl-C. Several
cases: the worst.
"""


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="snoop", description="Automatic blunder detection (data snooping) in block adjustments.",
                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=TOP_EPILOG)
    ap.verbs = ("adjust", *SCREENING_VERBS)
    ap.add_argument("--version", action=_Version, help="print snoop's version and exit")
    sub = ap.add_subparsers(dest="verb", parser_class=_Parser)   # required: _Parser.verbs says which

    p = sub.add_parser("adjust", help="adjust one case and print the test statistics")
    p.add_argument("path", nargs="?", default=str(DEFAULT_CASE),
                   help=f"case directory, case.toml, DGAP .cfg/.prj or gama-local .gkf (default: the bundled sample, "
                        f"{DEFAULT_SHOWN})")
    p.add_argument("--json", metavar="FILE", help="write the result as JSON (schema snoop.result/1)")
    _add_output_options(p)
    p.add_argument("--worst", type=_count, default=10, help="how many observations to list (default 10)")
    p.add_argument("--listing", action="store_true",
                   help="print the model's full listing (PAT-M 4 for planar blocks, DGAP for bundles)")
    p.add_argument("--gama", action="store_true",
                   help="networks: every observation in GNU Gama's conventions beside snoop's (f = 100 (1 - "
                        "sqrt(1 - r)), |std-residual| with Gama's m0, err-obs), to check against gama-local")
    _add_variance_option(p)
    _add_reading_options(p)
    _add_test_options(p)

    p = sub.add_parser("screen", help="find, eliminate and re-test gross errors (data snooping loop)")
    _add_screening_options(p)
    p = sub.add_parser("report", help="screen and write HTML + Markdown reports (listings, history, comparison, "
                                      "figures)")
    _add_screening_options(p)
    p.add_argument("--all", action="store_true",
                   help="the bundled cases: " + ", ".join(c + (f" with {m}" if m else "") for c, m in BUNDLED))
    p = sub.add_parser("compare", help="screen and compare with a manual Fehlersuche log")
    _add_screening_options(p)
    return ap


def settings_from_args(args, keep_runs: bool = False) -> ScreenSettings:
    """The screening settings of ``screen``, ``report`` and ``compare`` (validated)."""
    from snoop.screening import ScreenSettings
    return ScreenSettings(strategy=args.strategy, test=args.test, alpha0=args.alpha0, power=args.power,
                          familywise=args.familywise or None, unit=args.unit,
                          min_redundancy=args.min_redundancy, max_eliminations=args.max_eliminations,
                          max_runs=args.max_runs,
                          correlation_limit=args.correlation_limit, run_fraction=args.run_fraction,
                          bulk_from=args.bulk_from, bulk_share=args.bulk_share,
                          reinstate=not args.keep_out, alpha_global=args.alpha_global,
                          keep_runs=keep_runs, exact=args.exact, hypotheses=not args.no_hypotheses,
                          min_hypothesis_redundancy=args.min_hypothesis_redundancy,
                          variance_components=args.variance_components).validate()


def read_options_from_args(args) -> registry.ReadOptions:
    if args.detach_format:
        registry.check_detach_format(args.detach_format)
    return registry.ReadOptions(approximations=args.approximations, detach_format=args.detach_format)


# -- adjust ---------------------------------------------------------------------------
def cmd_adjust(args, console) -> int:
    from snoop.output.text import adjustment_tables
    from snoop.statistics import BMethod
    case = registry.read_case(args.path, read_options_from_args(args))
    model, result = registry.adjust_case(case)
    presenter = registry.presenter_for(case.model_type)
    for w in model.warnings:
        console.print(f"[yellow]warning:[/yellow] {w}", highlight=False)
    console.print(f"[bold]{case.name}[/bold] ({case.model_type})", highlight=False)
    if args.listing:
        text = presenter.listing(model, result)
        if text is None:
            console.print(f"(no listing for model type {case.model_type})")
        else:
            console.print(text, highlight=False, markup=False)
    if args.gama:
        text = presenter.gama_listing(model, result)
        if text is None:
            console.print(f"(no Gama listing for model type {case.model_type}: --gama is for networks)")
        else:
            console.print(text, highlight=False, markup=False)
    for item in adjustment_tables(result, BMethod(args.alpha0, args.power), args.worst, args.alpha_global):
        console.print(item)
    for item in presenter.adjust_tables(model, result):
        console.print(item)
    variance = None
    if args.variance_components:
        from snoop.output.variance import variance_table
        from snoop.variance import estimate_variance_components
        variance = estimate_variance_components(model, case.sigma0, x0=result.x)
        console.print(variance_table(variance))
    if args.json:
        from snoop.output.json import adjust_document, write_json
        settings = {"alpha0": args.alpha0, "power": args.power, "alpha_global": args.alpha_global}
        write_json(adjust_document(case, model, result, settings, presenter, variance, columns=True), args.json,
                   args.json_format)
    if args.table:
        from snoop.output.table import observation_table, write_table
        write_table(observation_table(model, result, bmethod=BMethod(args.alpha0, args.power)), args.table)
    return EXIT_OK


# -- screen, report, compare -----------------------------------------------------------
def _cases(args, exclude) -> tuple[list, list]:
    """The cases (snoop.batch.CaseRef) and their manual logs (path or None)."""
    if getattr(args, "all", False):
        pairs = [(ref, m) for c, m in bundled_cases() for ref in discover([str(c)])]
        return [r for r, _ in pairs], [m for _, m in pairs]
    refs = discover(args.paths or [str(DEFAULT_CASE)], exclude)
    for ref in refs:       # a directory with no case below it: before a batch starts (nothing written)
        if ref.path.is_dir() and not (ref.path / CASE_FILE).exists():
            raise no_cases_below(ref.path, registry.project_suffixes())
    manuals = []
    for ref in refs:
        manual = Path(args.manual) if args.manual else None
        if manual is None and args.verb in ("compare", "report"):   # report: compared when there is a log
            from snoop.io.manual import find_manual_log
            manual = find_manual_log(ref.path)
            if manual is None and args.verb == "compare":
                raise InputError(ref.path, None, "no manual log: give --manual FILE (or put manual.toml in the case "
                                                 "directory or its parent)")
        manuals.append(manual)
    return refs, manuals


def bundled_cases() -> list:
    """(case, manual log or None) of ``snoop report --all``: :data:`BUNDLED` in the
    source tree's cases/ (absolute, so that any working directory finds them), else the
    sample shipped in the package with its log."""
    pairs = [(SOURCE_TREE / c, SOURCE_TREE / m if m else None) for c, m in BUNDLED]
    if all(c.is_dir() for c, _ in pairs):
        return pairs
    return [(DEFAULT_CASE, DEFAULT_CASE.parent / "manual.toml")]


def _report_destination(args) -> tuple[bool, str | None]:
    """(write reports, the directory they go to without --out)."""
    if args.out:
        if isinstance(args.report, str):
            raise UsageError("--report DIR with --out: give --report without DIR, the reports go into each "
                             "case's directory under --out")
        return bool(args.report) or args.verb == "report", None
    if args.report is True:
        raise UsageError("--report without DIR needs --out DIR")
    report_dir = args.report or (DEFAULT_REPORT_DIR if args.verb == "report" else None)
    return report_dir is not None, report_dir


def cmd_screening(args, console) -> int:
    """``screen``, ``report`` and ``compare``: read, screen and present every case."""
    report, report_dir = _report_destination(args)
    settings = settings_from_args(args, keep_runs=report or args.verb == "compare")
    read_options = read_options_from_args(args)
    refs, manuals = _cases(args, [d for d in (args.out, args.clean_out, report_dir) if d])
    if len(refs) == 1 and not (args.out or args.scheduler or args.case_timeout):
        return _screen_one(args, console, refs[0].path, manuals[0], settings, read_options, report_dir)
    if args.table:
        raise UsageError(f"--table writes the observations of one case: {len(refs)} cases were given"
                         if len(refs) > 1 else "--table does not go with --out, --scheduler or --case-timeout")
    from snoop.batch import BatchRequest, run_batch
    return run_batch(BatchRequest(
        refs, settings, read_options, text=batch_text(args, len(refs), console.is_terminal),
        summary=args.verb == "screen", jobs=args.jobs, case_timeout=args.case_timeout, scheduler=args.scheduler,
        out=Path(args.out) if args.out else None, force=args.force, report=report,
        report_dir=Path(report_dir) if report_dir else None, worst=args.worst, manuals=manuals,
        clean_out=Path(args.clean_out) if args.clean_out else None, json=Path(args.json) if args.json else None,
        quiet=args.quiet), console)


def batch_text(args, cases: int, terminal: bool) -> str:
    """What each case of a batch prints: ``compare`` its comparison; one case, ``-v`` or
    output that is not a terminal (a log) the full history; several cases on a terminal
    nothing of their own beside the progress bar but one line each (the verdict line of
    snoop.output.batch.case_line)."""
    if args.verb == "compare":
        return "comparison"
    return "history" if cases <= 1 or args.verbose or not terminal else ""


def _screen_one(args, console, path, manual, settings, read_options, report_dir) -> int:
    """One case in this process; errors are raised (one line from main)."""
    log = None
    if manual:                                            # a bad log fails before screening
        from snoop.io.manual import read_manual_log
        log = read_manual_log(manual)
    case = registry.read_case(path, read_options)
    live = None
    if console.is_terminal and not args.quiet:
        from snoop.output.progress import RunLine
        live = RunLine(console, case.name, prior=case.sigma0, plain=case.model_type != "bundle")   # sigma0/prior
    with live or nullcontext():
        sr = registry.screen(case, settings, progress=live)
    presenter = registry.presenter_for(sr.model_type)
    if args.verb == "compare":
        from snoop.output.compare import compare, print_comparison
        console.print(f"[bold]{sr.case_name}[/bold] against {manual}", highlight=False)
        print_comparison(compare(sr, log, presenter), console)
    elif not args.quiet:
        from snoop.output.history import print_screening
        print_screening(sr, console)
    else:
        console.print(sr.verdict(), highlight=False, markup=False, soft_wrap=True)
    if args.json:
        from snoop.output.json import screening_document, write_json
        write_json(screening_document(sr, presenter, columns=True), args.json, args.json_format)
    if args.table:
        from snoop.output.table import observation_table, write_table
        write_table(observation_table(sr.final_model, sr.final_result, sr, settings.bmethod()), args.table)
    if args.clean_out:
        out = registry.write_case(sr.cleaned_case, Path(args.clean_out))
        console.print(f"cleaned case written to {out}", highlight=False)
        for note in registry.write_notes(sr.cleaned_case):
            console.print(f"  {note}", highlight=False)
    if report_dir:
        from snoop.output.html import write_report    # matplotlib: the optional extra "report"
        page = write_report(sr, Path(report_dir), presenter, manual=log, worst=args.worst)
        console.print(f"report of {sr.case_name} written to {page}", highlight=False)
    return sr.exit_code


def _columns() -> int | None:
    """The width COLUMNS asks for, or None."""
    try:
        return int(os.environ.get("COLUMNS", "")) or None
    except ValueError:
        return None


def main(argv=None) -> int:
    # wide enough for the tables when the output goes to a file or a pipe (COLUMNS, when set, wins)
    console = Console(highlight=False, width=None if sys.stdout.isatty() or _columns() else 150)
    try:
        args = build_parser().parse_args(argv)
        if args.verb == "adjust":
            return cmd_adjust(args, console)
        return cmd_screening(args, console)
    except SnoopError as exc:
        print(f"snoop: error: {one_line(str(exc))}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("snoop: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_INPUT
    except OSError as exc:
        print(f"snoop: error: {one_line(str(exc.filename or ''))}: {exc.strerror}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:   # a bug: one line, the traceback only on request
        if os.environ.get("SNOOP_DEBUG"):
            raise
        print(f"snoop: internal error: {type(exc).__name__}: {one_line(str(exc))} (a bug; SNOOP_DEBUG=1 shows the "
              f"traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
