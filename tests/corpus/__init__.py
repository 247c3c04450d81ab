"""A corpus of malformed and harmless variants of the bundled cases, as a new user's
files would come in (tests/test_corpus.py runs it).

Every input format has a generator module here (``planar``, ``dgap``, ``gama``) that lists its
:class:`Variant` s: an edit of a copy of a bundled case, labelled *reject* (with the
exit code, the file and line the one-line message must name, and what it must say)
or *accept* (the same eliminations and sigma0 as the original). A new format is added
by adding a module with a ``FORMAT`` and listing it in :func:`formats` below.

The edit helpers fail when their pattern is not in the file, so that a variant
can never silently test the original.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"


@dataclass(frozen=True)
class Reject:
    """What a rejected variant must produce: ``code`` (2 bad input, 3 adjustment
    failed), the file the message names (relative to the case directory; None for an
    adjustment error, which names the part or observation instead), its line (None:
    the message names none) and a piece of the message."""

    code: int
    file: str | None
    line: int | None
    text: str


@dataclass(frozen=True)
class Variant:
    """One variant: ``edit(directory)`` changes the copy of the case; ``reject`` says
    how it must fail (None: it must give the original's result). ``target`` is the
    path given to snoop relative to the case directory (None: the format's), run from
    inside the case directory when ``relative``. ``edits_files`` is False for variants
    that only change how the case is named. ``check(doc)`` asserts more about an
    accepted variant's JSON result. ``same_sigma0`` is False for an accepted variant
    that adds a harmless observation (a repeated measurement): its eliminations must
    be the original's, its sigma0 may differ."""

    name: str
    edit: Callable[[Path], None]
    reject: Reject | None = None
    target: str | None = None
    relative: bool = False
    edits_files: bool = True
    options: tuple = ()
    check: Callable[[dict], None] | None = None
    same_sigma0: bool = True


@dataclass(frozen=True)
class Format:
    """An input format of the corpus: the bundled case its variants start from (copied
    without the files in ``ignore``, then changed by ``prepare``, e.g. a planted gross
    error), the path given to snoop (relative to the copy) and the generator of its
    variants."""

    name: str
    source: Path | Callable[[Path], None]      # a bundled case, or what writes the case into a directory
    target: str
    variants: Callable[[], list]
    prepare: Callable[[Path], None] | None = None
    ignore: tuple = field(default=("*.md", "*.json", "published", "completed", "manual.toml"))


def accept(name, edit, **kw) -> Variant:
    return Variant(name, edit, None, **kw)


def reject(name, edit, code, file, line, text, **kw) -> Variant:
    return Variant(name, edit, Reject(code, file, line, text), **kw)


# -- edits -------------------------------------------------------------------------------
def nothing(d: Path) -> None:
    """No edit (variants that only name the case differently)."""


def read(d: Path, name: str) -> str:
    """The text of a case file with LF line ends (the bundled CSV files have CRLF)."""
    return (d / name).read_bytes().decode("utf-8").replace("\r\n", "\n")


def write(d: Path, name: str, text: str) -> None:
    (d / name).write_bytes(text.encode("utf-8"))


def replace(name: str, old: str, new: str, count: int = 1) -> Callable[[Path], None]:
    """Replace ``old`` by ``new`` in file ``name`` (``count`` occurrences, 0: all; the
    pattern must occur)."""
    def edit(d: Path) -> None:
        text = read(d, name)
        assert old in text, f"{name}: {old!r} not found"
        write(d, name, text.replace(old, new) if count == 0 else text.replace(old, new, count))
    return edit


def on_line(name: str, line: int, change: Callable[[str], str]) -> Callable[[Path], None]:
    """Change line ``line`` (1-based) of file ``name``; the change must change it."""
    def edit(d: Path) -> None:
        lines = read(d, name).split("\n")
        new = change(lines[line - 1])
        assert new != lines[line - 1], f"{name}:{line}: the edit changes nothing"
        lines[line - 1] = new
        write(d, name, "\n".join(lines))
    return edit


def field_on_line(name: str, line: int, index: int, value: str, sep: str | None = ",") -> Callable[[Path], None]:
    """Set field ``index`` of line ``line`` (CSV with ``sep``, whitespace for None)."""
    def change(text: str) -> str:
        if sep is None:
            lead = text[:len(text) - len(text.lstrip())]
            parts = text.split()
            parts[index] = value
            return lead + " ".join(parts)
        parts = text.split(sep)
        parts[index] = value
        return sep.join(parts)
    return on_line(name, line, change)


def set_bytes(name: str, data: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    def edit(d: Path) -> None:
        path = d / name
        new = data(path.read_bytes())
        assert new != path.read_bytes()
        path.write_bytes(new)
    return edit


def every_file(change: Callable[[str, bytes], bytes], suffixes=None) -> Callable[[Path], None]:
    """Apply ``change(name, bytes)`` to every file of the case (with one of ``suffixes``)."""
    def edit(d: Path) -> None:
        for path in sorted(d.iterdir()):
            if path.is_file() and (suffixes is None or path.suffix in suffixes):
                path.write_bytes(change(path.name, path.read_bytes()))
    return edit


def chain(*edits) -> Callable[[Path], None]:
    def edit(d: Path) -> None:
        for e in edits:
            e(d)
    return edit


def case_named(name: str) -> Callable[[dict], None]:
    """A check of the JSON result: the case's name (a DGAP project: its directory and
    stem; a relative test.cfg was once named "/test")."""
    def check(doc: dict) -> None:
        assert doc["case"] == name, doc["case"]
    return check


def bom(data: bytes) -> bytes:
    return b"\xef\xbb\xbf" + data


def crlf(data: bytes) -> bytes:
    return data.replace(b"\r\n", b"\n").replace(b"\n", b"\r\n")


def permute_rows(name: str, keep_head: int, how: str, seed: int = 0) -> Callable[[Path], None]:
    """Reverse (``how='reverse'``) or shuffle the lines after the first ``keep_head``
    lines of file ``name`` (blank and trailing lines included in the permuted part
    only when they are data lines)."""
    def edit(d: Path) -> None:
        lines = read(d, name).rstrip("\n").split("\n")
        head, body = lines[:keep_head], lines[keep_head:]
        body = body[::-1] if how == "reverse" else random.Random(seed).sample(body, len(body))
        assert body != lines[keep_head:]
        write(d, name, "\n".join(head + body) + "\n")
    return edit


def csv_columns(name: str, change) -> Callable[[Path], None]:
    """Apply ``change(fields, k) -> fields`` to every line of the CSV ``name`` (k = 0: the header)."""
    def edit(d):
        lines = read(d, name).rstrip("\n").split("\n")
        write(d, name, "\n".join(",".join(change(line.split(","), k)) for k, line in enumerate(lines)) + "\n")
    return edit


def add_column(name: str, header: str, value: str) -> Callable[[Path], None]:
    return csv_columns(name, lambda f, k: f + [header if k == 0 else value])


def drop_lines(name: str, keep) -> Callable[[Path], None]:
    """Keep the lines of ``name`` for which ``keep(line_number, line)`` holds (some must go)."""
    def edit(d):
        lines = read(d, name).rstrip("\n").split("\n")
        new = [line for k, line in enumerate(lines, 1) if keep(k, line)]
        assert new != lines
        write(d, name, "\n".join(new) + "\n")
    return edit


def harmless_text_variants(files: tuple, csv_files: tuple) -> list:
    """The harmless variants every text format shares: a BOM on each of ``files`` and on
    all, CR LF, both; and per CSV file of ``csv_files``: CR-only line ends, no final
    newline, trailing blank lines, comment lines, spaces around fields, quoted fields,
    an extra column, the rows reversed and shuffled."""
    v = [accept(f"bom-{name}", set_bytes(name, bom)) for name in files]
    v += [accept("bom-every-file", every_file(lambda n, b: bom(b))),
          accept("crlf-every-file", every_file(lambda n, b: crlf(b))),
          accept("bom-and-crlf-every-file", every_file(lambda n, b: bom(crlf(b))))]
    for name in csv_files:
        v += [accept(f"cr-only-{name}", set_bytes(name, lambda b: b.replace(b"\n", b"\r"))),
              accept(f"no-final-newline-{name}", set_bytes(name, lambda b: b.rstrip(b"\n"))),
              accept(f"trailing-blank-lines-{name}", set_bytes(name, lambda b: b + b"\n\n\n")),
              accept(f"comment-lines-{name}", replace(name, "\n", "\n# a comment, with commas\n", 2)),
              accept(f"spaces-around-fields-{name}", replace(name, ",", " , ", 0)),
              accept(f"quoted-fields-{name}", csv_columns(name, lambda f, k: [f'"{x}"' for x in f])),
              accept(f"extra-column-{name}", add_column(name, "operator", "ws")),
              accept(f"rows-reversed-{name}", permute_rows(name, 1, "reverse")),
              accept(f"rows-shuffled-{name}", permute_rows(name, 1, "shuffle", seed=7))]
    return v


def formats() -> list:
    from corpus import dgap, gama, network_csv, planar
    return [planar.FORMAT, dgap.FORMAT, gama.FORMAT, network_csv.FORMAT]


# -- running snoop in-process ----------------------------------------------------------------
@dataclass
class Run:
    code: int
    out: str
    err: str
    warnings: list


def run_snoop(argv) -> Run:
    """``snoop.cli.main(argv)`` with stdout, stderr and Python warnings captured."""
    import contextlib
    import io
    import warnings

    from snoop.cli import main
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        warnings.simplefilter("always")
        code = main([str(a) for a in argv])
    return Run(code, out.getvalue(), err.getvalue(), [f"{w.category.__name__}: {w.message}" for w in caught])


def copy_case(fmt: Format, dest: Path) -> Path:
    """A writable copy of the format's case (prepared) in ``dest``."""
    import shutil
    if callable(fmt.source):
        dest.mkdir(parents=True)
        fmt.source(dest)
    else:
        shutil.copytree(fmt.source, dest, ignore=shutil.ignore_patterns(*fmt.ignore))
    for p in dest.rglob("*"):
        p.chmod(0o755 if p.is_dir() else 0o644)
    if fmt.prepare:
        fmt.prepare(dest)
    return dest


def snapshot(d: Path) -> dict:
    """Every file below ``d`` with its bytes."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def outcome(doc: dict) -> dict:
    """What an accepted variant must reproduce: the exit code, the eliminations (unit,
    action, whether put back) and the final sigma0."""
    return {"exit_code": doc["exit_code"],
            "eliminations": [(e["kind"], e["group"], e["point"], e["component"], e["action"], e["reinstated"])
                             for e in doc["eliminations"]],
            "sigma0": doc["final"]["sigma0"]}
