"""Command line verbs of the reporter: ``snoop report`` and ``snoop compare``.

``snoop report [CASE ...] --out DIR [--manual FILE] [screen options]``
    screens each case and writes DIR/<case>/index.html (self-contained), report.md
    with its PNG figures, listings.txt (the PAT-M listings of every run) and
    result.json. ``--all`` makes the reports of the bundled cases (``reports/make.sh``).
``snoop compare [CASE] [--manual FILE] [screen options]``
    screens the case and prints the comparison with the manual Fehlersuche; the manual
    log defaults to ``manual.toml`` in the case directory or its parent
    (cases/schneider/completed -> cases/schneider/manual.toml). ``--report DIR`` also
    writes the report.

Both take the options of ``snoop screen`` (strategy, test, levels, ...). Exit 0 when
done, 2 for bad input (a malformed manual log: ``file:line: message``), 3 when an
adjustment fails.
"""
from __future__ import annotations

from pathlib import Path

# the bundled cases and their manual logs, for ``snoop report --all``
BUNDLED = [("cases/schneider/completed", "cases/schneider/manual.toml"),
           ("cases/schneider", None)]


def add_report_parsers(subparsers, add_test_options) -> None:
    from snoop.strategy import add_screen_arguments

    p = subparsers.add_parser("report", help="screen and write HTML + Markdown reports (PAT-M listings, history, "
                                             "comparison, figures)")
    add_screen_arguments(p)
    p.add_argument("--out", metavar="DIR", help="where to write the reports, one sub-directory per case "
                                                "(default: --report DIR, else reports/)")
    p.add_argument("--all", action="store_true",
                   help="the bundled cases: " + ", ".join(c + (f" with {m}" if m else "") for c, m in BUNDLED))
    p.add_argument("--worst", type=int, default=30, metavar="N",
                   help="observations per run in the report's modern listing, worst |w| first (default 30)")
    add_test_options(p)

    p = subparsers.add_parser("compare", help="compare the automatic screening with a manual Fehlersuche log")
    add_screen_arguments(p)
    add_test_options(p)


def _screen(path, args, console):
    from snoop.io import read_case
    from snoop.report.history import print_screening
    from snoop.strategy import screen, settings_from_args
    from dataclasses import replace

    settings = replace(settings_from_args(args), keep_runs=True)
    if settings.familywise is not None and not 0 < settings.familywise < 1:
        from snoop.errors import SnoopError
        raise SnoopError("--familywise must be between 0 and 1 (0 switches it off)")
    case = read_case(path)
    sr = screen(case, settings)
    if not args.quiet and args.verb == "report":
        print_screening(sr, console)
    return sr


def run_report_verb(args, console) -> int:
    from snoop.io.case import DEFAULT_CASE
    from snoop.report.compare import compare, find_manual_log, print_comparison, read_manual_log
    from snoop.result import write_json
    from snoop.strategy import screening_document
    from snoop.errors import InputError

    if args.verb == "report":
        from snoop.report.html import write_report
        out = Path(args.out or args.report or "reports")
        if args.all:
            jobs = [(c, Path(m) if m else None) for c, m in BUNDLED]
        else:
            jobs = [(p, Path(args.manual) if args.manual else None) for p in (args.paths or [str(DEFAULT_CASE)])]
        documents = []
        for path, manual in jobs:
            log = read_manual_log(manual) if manual else None      # bad logs fail before screening
            sr = _screen(path, args, console)
            written = write_report(sr, out, manual=log)
            documents.append(screening_document(sr))
            console.print(f"report of {sr.case_name} written to {written}", highlight=False)
            if args.clean_out:
                sr.final_case.write(Path(args.clean_out) / Path(path).name if len(jobs) > 1 else args.clean_out)
        if args.json:
            write_json(documents[0] if len(documents) == 1 else
                       {"schema": "snoop.batch/1", "results": documents, "errors": []}, args.json)
        return 0

    if args.verb == "compare":
        paths = args.paths or [str(DEFAULT_CASE)]
        for path in paths:
            manual = Path(args.manual) if args.manual else find_manual_log(path)
            if manual is None:
                raise InputError(path, None, "no manual log: give --manual FILE (or put manual.toml in the case "
                                             "directory or its parent)")
            log = read_manual_log(manual)
            sr = _screen(path, args, console)
            cmp = compare(sr, log)
            console.print(f"[bold]{sr.case_name}[/bold] against {manual}", highlight=False)
            print_comparison(cmp, console)
            if args.report:
                from snoop.report.html import write_report
                written = write_report(sr, Path(args.report), manual=log)
                console.print(f"report written to {written}", highlight=False)
            if args.json:
                write_json(screening_document(sr), args.json)
        return 0
    raise ValueError(f"unknown verb {args.verb!r}")
