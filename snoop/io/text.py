"""The one rule for reading input text: UTF-8, with or without a byte-order mark (as
Windows editors write it). Anything else is bad input (exit 2) naming the file."""
from __future__ import annotations

from pathlib import Path

from snoop.errors import InputError


def read_text(path) -> str:
    """The text of ``path``; InputError for a missing, unreadable or non-UTF-8 file."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, None, "file not found")
    if path.is_dir():
        raise InputError(path, None, "is a directory, not a file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputError(path, line, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                                     f"save the file as UTF-8") from None
