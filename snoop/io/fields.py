"""Small helpers of the close-range readers (DBAT tables, PhotoModeler exports): the
lines of a text file, numbers and ids of one field, each an InputError naming the
file, the line and the field when it is bad."""
from __future__ import annotations

import math
from pathlib import Path

from snoop.errors import InputError


def read_text(path) -> list[str]:
    """The lines of a UTF-8 text file (with or without BOM); InputError when it is
    missing or not UTF-8."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, None, "file not found")
    if path.is_dir():
        raise InputError(path, None, "is a directory, want a file")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputError(path, line, f"not UTF-8 text (byte 0x{data[exc.start]:02x})") from None
    return text.splitlines()


def number(path, line: int, what: str, text: str) -> float:
    """A finite float from ``text``, or InputError naming the field."""
    try:
        v = float(text)
    except ValueError:
        raise InputError(path, line, f"{what}: '{text}' is not a number") from None
    if not math.isfinite(v):
        raise InputError(path, line, f"{what}: '{text}' is not a finite number")
    return v


def point_id(path, line: int, what: str, text: str) -> str:
    """A point or image id: an integer in DBAT's files (kept as its string, '07' -> '7')."""
    t = text.strip()
    if t.isdigit() and t.isascii():              # the common case, without float()
        return str(int(t))
    if not t:
        raise InputError(path, line, f"{what}: missing")
    try:
        v = float(t)
    except ValueError:
        raise InputError(path, line, f"{what}: '{t}' is not an integer id") from None
    if not math.isfinite(v) or v != int(v) or v < 0:
        raise InputError(path, line, f"{what}: '{t}' is not a non-negative integer id")
    return str(int(v))


