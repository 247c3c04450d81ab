"""The fields of input files: the number rule of every reader (:func:`number`), and
for the close-range readers (DBAT tables, PhotoModeler exports) the lines of a text
file and the ids of one field, by the input rules every reader follows
(:mod:`snoop.io.text`: UTF-8, line lengths; :mod:`snoop.io.limits`: strict decimal
numbers, plausible ranges), each an InputError naming the file, the line and the
field when it is bad."""
from __future__ import annotations

import math

from snoop.errors import InputError
from snoop.io.csvfile import number_hint
from snoop.io.limits import MAX_LINE_LENGTH, Range, check_length, parse_number
from snoop.io.text import read_text as _read_text
from snoop.io.text import split_lines


def read_text(path, max_line_length: int | None = MAX_LINE_LENGTH) -> list[str]:
    """The lines of a UTF-8 text file (with or without BOM), numbered as an editor
    numbers them; InputError when it is missing, not UTF-8 or has a line longer than
    ``max_line_length`` (None: XML, which may come on one line)."""
    return split_lines(_read_text(path, max_line_length))


def plain(text: str) -> bool:
    """True when ``float``'s grammar is the number rule's for ``text``: ASCII without
    ``_`` (``float`` also takes ``1_000`` and other scripts' digits)."""
    return text.isascii() and "_" not in text


def number(path, line: int, what: str, text: str, plausible: Range | None = None, factor: float = 1.0,
           unit: str | None = None, hint: str = "", *, label: str | None = None, quote: bool = True,
           finite: bool = True, words: bool = True) -> float:
    """The number rule of every reader: a decimal number (``12``, ``-1.5``, ``1e-3``;
    not ``1_000`` or ``1,5``: :func:`snoop.io.limits.parse_number`), finite, within
    ``plausible`` when given (its limits times ``factor``: the file's unit ``unit``;
    ``hint`` ends the message); else InputError naming the field: ``{label}: '12,5'
    is not a number`` (with the decimal comma's hint), ``... is not a finite number``
    or the range's message (which names the field ``what``; ``label`` defaults to
    it; ``quote=False`` for a label that shows the text itself: ``{label}: not a
    number``). ``finite=False`` returns inf and nan for the caller to judge;
    ``words=False`` (gama-local's XML) takes 'nan' and 'inf' for no number at all."""
    check_length(path, line, what, text)
    v = None
    if words and plain(text):                    # then float's grammar is parse_number's, and faster
        try:
            v = float(text)
        except ValueError:
            pass
    else:
        v = parse_number(text, words)
    label = what if label is None else label
    shown = f"'{text.strip()}' is " if quote else ""
    if v is None:
        raise InputError(path, line, f"{label}: {shown}not a number{number_hint(text)}")
    if finite and not math.isfinite(v):
        raise InputError(path, line, f"{label}: {shown}not a finite number")
    if plausible is not None:                    # inline for the common case; check() words the message
        a = abs(v) if plausible.absolute else v
        if not a < plausible.high * factor or (plausible.low is not None and a < plausible.low * factor):
            plausible.check(path, line, what, v, factor, unit, hint)
    return v


def point_id(path, line: int, what: str, text: str) -> str:
    """A point or image id: an integer in DBAT's files (kept as its string, '07' -> '7')."""
    t = text.strip()
    if t.isdigit() and t.isascii() and len(t) <= 30:     # the common case
        return str(int(t))
    if not t:
        raise InputError(path, line, f"{what}: missing")
    check_length(path, line, what, t)
    v = parse_number(t)
    if v is None:
        raise InputError(path, line, f"{what}: '{t}' is not an integer id")
    if not math.isfinite(v) or v != int(v) or v < 0:
        raise InputError(path, line, f"{what}: '{t}' is not a non-negative integer id")
    return str(int(v))
