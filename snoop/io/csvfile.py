"""The one way CSV input files are read (planar blocks, plain networks): the text rule
of :mod:`snoop.io.text`, one record per line (a quoted field cannot run over lines, so
line numbers stay the file's), fields of at most MAX_FIELD_LENGTH characters, blank
lines and lines starting with ``#`` skipped, a header line naming the columns.

The header is checked once here for every reader: a missing column is named on the
header's line (with the header's column it may be a misspelling of); a column the
reader does not know whose name is close to a known column the header lacks
(``value`` for ``val``, ``fixed`` for ``fix``) is an error, not an extra column kept;
a header separated by semicolons or tabs gets a hint, and so do rows that look like
decimal commas (more fields than the header, digits on both sides of the extra commas)
and numbers written with one (:func:`number_hint`)."""
from __future__ import annotations

import csv
import re
from pathlib import Path

from snoop.errors import InputError
from snoop.io.keys import did_you_mean
from snoop.io.limits import check_length
from snoop.io.text import read_text, split_lines


def csv_fields(path, line: int, text: str) -> list:
    """The fields of one CSV line (not stripped)."""
    try:
        row = next(csv.reader([text], strict=True), [])
    except csv.Error as exc:
        raise InputError(path, line, f"CSV: {exc}") from None
    for k, field_text in enumerate(row):
        check_length(path, line, f"column {k + 1}", field_text)
    return row


COLUMN_CUTOFF = 0.75     # difflib ratio above which an unknown column is taken for a known one misspelt
_INTEGER = re.compile(r"^\s*[+-]?\d+\s*$")
_DIGITS = re.compile(r"^\s*\d+(?:[eE][+-]?\d+)?\s*$")
_DECIMAL_COMMA = re.compile(r"^[+-]?(?:\d+|\d{1,3}(?:\.\d{3})+)?,\d+(?:[eE][+-]?\d+)?$")


def number_hint(text: str) -> str:
    """What to add to "'12,5' is not a number": the decimal comma it looks like (" (a
    decimal comma? write 12.5)"), or the semicolon in it; else ""."""
    t = (text or "").strip()
    if _DECIMAL_COMMA.match(t):
        mantissa = t.split(",")[0].replace(".", "") + "." + t.split(",", 1)[1]
        return f" (a decimal comma? write {mantissa})"
    if ";" in t:
        return " (fields are separated by ',', not ';')"
    return ""


def _separator_problem(raw: str):
    """The separator a header line uses instead of commas, or None."""
    if "," in raw:
        return None
    if ";" in raw:
        return "semicolons"
    if "\t" in raw:
        return "tabs"
    return None


def _decimal_commas(row: list, extra: int) -> bool:
    """Whether ``extra`` surplus fields of ``row`` can be commas between the integer
    and fraction digits of numbers (12,5 -> '12', '5')."""
    pairs, k = 0, 0
    while k + 1 < len(row):
        if _INTEGER.match(row[k]) and _DIGITS.match(row[k + 1]):
            pairs, k = pairs + 1, k + 2
        else:
            k += 1
    return pairs >= extra > 0


def csv_rows(path: Path, required, known=None) -> tuple[int, list, list]:
    """(line of the header, the header's column names, [(line, {column: text})]) of a
    CSV file; the required columns must be there, no column twice, none unnamed, and
    (with ``known``, every column the reader reads) none whose name is close to a known
    column that the header lacks (module doc)."""
    lines = split_lines(read_text(path))
    start = 0
    while start < len(lines) and (not lines[start].strip() or lines[start].lstrip().startswith("#")):
        start += 1
    if start == len(lines):
        raise InputError(path, None, "file is empty (no header line)")
    header_line = start + 1
    header = [h.strip() for h in csv_fields(path, header_line, lines[start])]
    sep = _separator_problem(lines[start])
    if sep is not None:
        raise InputError(path, header_line, f"the header is separated by {sep}, not commas: write the file "
                                            "comma-separated, with '.' as the decimal point")
    missing = [c for c in required if c not in header]
    if missing:
        unknown = [h for h in header if h not in (known if known is not None else required) and h]
        hints = []
        for c in missing:
            guess = did_you_mean(c, unknown)
            if guess is not None:
                hints.append(f"'{c}' for '{guess}'")
        raise InputError(path, header_line, f"missing column(s) {', '.join(missing)} "
                                            f"(header has {', '.join(header)})"
                                            + (f"; did you mean {', '.join(hints)}?" if hints else ""))
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputError(path, header_line, f"duplicate column(s) {', '.join(dup)}")
    if any(not h for h in header):
        raise InputError(path, header_line, "empty column name in the header")
    if known is not None:
        absent = [c for c in known if c not in header]
        for h in header:
            if h in known:
                continue
            guess = did_you_mean(h, absent, COLUMN_CUTOFF)
            if guess is not None:
                raise InputError(path, header_line, f"column '{h}': unknown (known: {', '.join(_ordered(known))}); "
                                                    f"did you mean '{guess}'?")
    rows = []
    for line, text in enumerate(lines[start + 1:], start + 2):
        if not text.strip() or text.lstrip().startswith("#"):
            continue
        row = csv_fields(path, line, text)
        if all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            hint = ""
            if _decimal_commas(row, len(row) - len(header)):
                hint = " (decimal commas? write numbers as 12.5, not 12,5: the comma separates fields)"
            raise InputError(path, line, f"{len(row)} fields, the header has {len(header)}{hint}")
        rows.append((line, dict(zip(header, (c.strip() for c in row)))))
    return header_line, header, rows


def _ordered(known) -> list:
    return list(known) if isinstance(known, (list, tuple)) else sorted(known)
