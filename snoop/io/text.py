"""The one rule for reading input text: UTF-8, with or without a byte-order mark (as
Windows editors write it), lines of at most MAX_LINE_LENGTH characters. Anything else
is bad input (exit 2) naming the file (and the line)."""
from __future__ import annotations

import re
from pathlib import Path

from snoop.errors import InputError
from snoop.io.limits import MAX_LINE_LENGTH


def read_text(path, max_line_length: int | None = MAX_LINE_LENGTH) -> str:
    """The text of ``path``; InputError for a missing, unreadable or non-UTF-8 file, or
    a line longer than ``max_line_length`` characters (None: no limit, for formats such
    as XML that may come on one line)."""
    path = Path(path)
    problem = file_name_problem(path)
    if problem:
        raise InputError(_shown(path), None, f"not a usable file name ({problem})")
    if not path.exists():
        raise InputError(path, None, "file not found")
    if path.is_dir():
        raise InputError(path, None, "is a directory, not a file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = _line_number(data[:exc.start].decode("utf-8-sig"))
        raise InputError(path, line, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                                     f"save the file as UTF-8") from None
    if "\x00" in text:
        line = _line_number(text[:text.index("\x00")])
        raise InputError(path, line, "not a text file (a NUL character); save the file as UTF-8 text")
    if max_line_length is not None and len(text) > max_line_length:
        for lineno, line in enumerate(split_lines(text), 1):
            if len(line) > max_line_length:
                raise InputError(path, lineno, f"line of {len(line)} characters, more than the limit of "
                                               f"{max_line_length}")
    return text


_NEWLINE = re.compile(r"\r\n|\r|\n")
_LINE_WITH_END = re.compile(r"[^\r\n]*(?:\r\n|\r|\n)|[^\r\n]+\Z")


def _line_number(before: str) -> int:
    """The line (1-based, numbered as :func:`split_lines` numbers them: CR LF, CR or LF
    end a line) on which the character after ``before`` stands."""
    return len(_NEWLINE.findall(before)) + 1


def split_lines(text: str, keepends: bool = False) -> list:
    """The lines of ``text`` as an editor numbers them: only CR LF, CR and LF end a line
    (``str.splitlines`` also splits at form feeds and other separators, which would
    shift the line numbers of messages); with ``keepends`` each with its line end."""
    if keepends:
        return _LINE_WITH_END.findall(text)
    lines = _NEWLINE.split(text)
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def file_name_problem(path) -> str | None:
    """Why ``path`` cannot name a file (a NUL character, a name too long for the file
    system), or None."""
    if "\x00" in str(path):
        return "a NUL character"
    try:
        Path(path).exists()
    except (OSError, ValueError) as exc:
        return getattr(exc, "strerror", None) or str(exc)
    return None


def _shown(path, limit: int = 80) -> str:
    text = repr(str(path))[1:-1]
    return text if len(text) <= limit else text[:limit] + "..."
