"""Command line: ``snoop adjust``, ``snoop screen``, ``snoop compare``, ``snoop report``.

Exit codes: 0 done (screen: nothing found), 1 gross errors found and eliminated
(screen), 2 bad input, 3 adjustment failed, 4 internal error (a bug). Errors are one
line on stderr, never a traceback (SNOOP_DEBUG=1 shows it for internal errors).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from rich.console import Console

from snoop.errors import InputError, SnoopError
from snoop.io.case import DEFAULT_CASE

EXIT_OK, EXIT_FOUND, EXIT_INPUT, EXIT_ADJUSTMENT, EXIT_INTERNAL = 0, 1, 2, 3, 4


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"snoop: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def _probability(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"{text} is not between 0 and 1")
    return value


def _add_test_options(p):
    p.add_argument("--alpha0", type=_probability, default=0.001,
                   help="level of the one-dimensional test and of the B-method (default 0.001)")
    p.add_argument("--power", type=_probability, default=0.80,
                   help="power beta0 of the B-method for the MDBs (default 0.80)")
    p.add_argument("--alpha-global", type=_probability, default=0.05,
                   help="level of the global test (default 0.05)")
    p.add_argument("--approximations", choices=["given", "auto"], default=None,
                   help="bundle blocks: exterior orientations from the EO file (given) or PAT-B's "
                        "automatic approximations (auto); default: auto only where the file has none")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="snoop", description="Automatic blunder detection (data snooping) in block adjustments.")
    sub = ap.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    p = sub.add_parser("adjust", help="adjust one case and print the test statistics")
    p.add_argument("path", nargs="?", default=str(DEFAULT_CASE),
                   help=f"case directory, case.toml or DGAP .cfg (default {DEFAULT_CASE})")
    p.add_argument("--json", metavar="FILE", help="write the result as JSON (schema snoop.result/1)")
    p.add_argument("--worst", type=int, default=10, help="how many observations to list (default 10)")
    p.add_argument("--listing", action="store_true", help="print the model's full listing (DGAP style for bundles)")
    _add_test_options(p)

    from snoop.strategy import add_screen_arguments
    p = sub.add_parser("screen", help="find, eliminate and re-test gross errors (data snooping loop)")
    add_screen_arguments(p)
    _add_test_options(p)

    try:
        from snoop.report.cli import add_report_parsers
    except ImportError:     # the reporter is optional at import time
        add_report_parsers = None
    if add_report_parsers is not None:
        add_report_parsers(sub, _add_test_options)
    return ap


def cmd_adjust(args, console) -> int:
    from snoop.adjust import adjust
    from snoop.io import read_case
    from snoop.models import build_model
    from snoop.report.text import adjustment_tables
    from snoop.result import adjust_document, write_json
    from snoop.statistics import BMethod

    case = read_case(args.path, args.approximations)
    model = build_model(case)
    for w in getattr(model, "warnings", []):
        console.print(f"[yellow]warning:[/yellow] {w}", highlight=False)
    result = adjust(model, case.sigma0)
    bm = BMethod(args.alpha0, args.power)
    console.print(f"[bold]{case.name}[/bold] ({case.model_type})", highlight=False)
    if args.listing and hasattr(model, "listing"):
        console.print(model.listing(result), highlight=False, markup=False)
    for item in adjustment_tables(result, bm, args.worst, args.alpha_global):
        console.print(item)
    if args.json:
        settings = {"alpha0": args.alpha0, "power": args.power, "alpha_global": args.alpha_global}
        write_json(adjust_document(case, model, result, settings), args.json)
    return EXIT_OK


def main(argv=None) -> int:
    # wide enough for the tables when the output goes to a file or a pipe
    console = Console(highlight=False, width=None if sys.stdout.isatty() else 150)
    try:
        args = build_parser().parse_args(argv)
        if args.verb == "adjust":
            return cmd_adjust(args, console)
        if args.verb == "screen":
            from snoop.strategy import cmd_screen
            return cmd_screen(args, console)
        from snoop.report.cli import run_report_verb
        return run_report_verb(args, console)
    except SnoopError as exc:
        print(f"snoop: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("snoop: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_INPUT
    except OSError as exc:
        print(f"snoop: error: {exc.filename or ''}: {exc.strerror}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:   # a bug: one line, the traceback only on request
        if os.environ.get("SNOOP_DEBUG"):
            raise
        print(f"snoop: internal error: {type(exc).__name__}: {exc} (a bug; SNOOP_DEBUG=1 shows the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
