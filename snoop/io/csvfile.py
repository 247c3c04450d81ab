"""The one way CSV input files are read (planar blocks, plain networks): the text rule
of :mod:`snoop.io.text`, one record per line (a quoted field cannot run over lines, so
line numbers stay the file's), fields of at most MAX_FIELD_LENGTH characters, blank
lines and lines starting with ``#`` skipped, a header line naming the columns."""
from __future__ import annotations

import csv
from pathlib import Path

from snoop.errors import InputError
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


def csv_rows(path: Path, required) -> tuple[int, list, list]:
    """(line of the header, the header's column names, [(line, {column: text})]) of a
    CSV file; the required columns must be there, no column twice, none unnamed."""
    lines = split_lines(read_text(path))
    start = 0
    while start < len(lines) and (not lines[start].strip() or lines[start].lstrip().startswith("#")):
        start += 1
    if start == len(lines):
        raise InputError(path, None, "file is empty (no header line)")
    header_line = start + 1
    header = [h.strip() for h in csv_fields(path, header_line, lines[start])]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(path, header_line, f"missing column(s) {', '.join(missing)} "
                                            f"(header has {', '.join(header)})")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputError(path, header_line, f"duplicate column(s) {', '.join(dup)}")
    if any(not h for h in header):
        raise InputError(path, header_line, "empty column name in the header")
    rows = []
    for line, text in enumerate(lines[start + 1:], start + 2):
        if not text.strip() or text.lstrip().startswith("#"):
            continue
        row = csv_fields(path, line, text)
        if all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise InputError(path, line, f"{len(row)} fields, the header has {len(header)}")
        rows.append((line, dict(zip(header, (c.strip() for c in row)))))
    return header_line, header, rows
