"""The one check of a case.toml's tables and keys: every table and key that no reader
reads is an error (exit 2), one line naming the file, the line and the field, with a
"did you mean" when a known name is close (``sigam0`` -> ``sigma0``, ``[stocastic]``
-> ``[stochastic]``). A misspelt setting never falls back to a default in silence.

Every reader of a case.toml (:mod:`snoop.io.planar`, :mod:`snoop.io.network`,
:mod:`snoop.io.closerange`) calls :func:`check_case_toml` with its schema, after its
own checks that a table is a table and before it reads any value. The closeness rule
(:func:`did_you_mean`) is also the CSV readers' for column names
(:mod:`snoop.io.csvfile`).

tomllib gives no line numbers: :func:`key_line` and :func:`table_line` find them in
the text (numbered as :func:`snoop.io.text.split_lines` numbers lines), table-aware,
so that ``name`` in ``[case]`` is not taken for a ``name`` elsewhere.
"""
from __future__ import annotations

import re
from typing import Callable

from snoop.errors import InputError
from snoop.io.text import split_lines

#: the keys of [case], for every model type (``model`` is checked by snoop.io.case)
CASE_KEYS = frozenset({"name", "model", "description"})
#: a bundle case.toml that names a DGAP project (``[files] cfg``)
DGAP_CASE_TOML = {"case": CASE_KEYS, "files": frozenset({"cfg"})}
#: a structure-from-motion case.toml that names a COLMAP sparse model (:mod:`snoop.io.colmap`)
COLMAP_CASE_TOML = {"case": CASE_KEYS, "files": frozenset({"format", "model"}),
                    "stochastic": frozenset({"image_sigma_px"}),
                    "camera": frozenset({"refine_principal_point", "refine_intrinsics", "held"}),
                    "datum": frozenset({"gauge_images"})}

KEY_CUTOFF = 0.6        # difflib ratio of a "did you mean" for a TOML key or table (an error either way)

_BARE = r"[A-Za-z0-9_-]+"
_PART = rf'(?:{_BARE}|"(?:[^"\\]|\\.)*"|\'[^\']*\')'
_HEADER = re.compile(rf"^\s*\[\[?\s*({_PART}(?:\s*\.\s*{_PART})*)\s*\]\]?")
_KEY = re.compile(rf"^\s*({_PART}(?:\s*\.\s*{_PART})*)\s*=")
_SPLIT = re.compile(rf"\s*({_PART})\s*(?:\.|$)")


def _normal(name: str) -> str:
    return re.sub(r"[-_\s]", "", str(name)).lower()


def did_you_mean(name: str, known, cutoff: float = KEY_CUTOFF):
    """The known name closest to ``name``, or None: the same but for case and ``-``/``_``
    (``angle_unit`` -> ``angle-unit``, ``Val`` -> ``val``), else difflib's closest one
    with a ratio of at least ``cutoff``."""
    known = sorted(str(k) for k in known)
    same = [k for k in known if _normal(k) == _normal(name)]
    if same:
        return same[0]
    import difflib         # only when there is something to suggest
    close = difflib.get_close_matches(str(name), known, n=1, cutoff=cutoff)
    if not close:
        close = difflib.get_close_matches(str(name).lower(), {k.lower(): k for k in known}, n=1, cutoff=cutoff)
        close = [next(k for k in known if k.lower() == close[0])] if close else []
    return close[0] if close else None


def _parts(dotted: str) -> tuple:
    out = []
    for m in _SPLIT.finditer(dotted):
        p = m.group(1)
        if p[:1] in "\"'" and p[-1:] == p[:1] and len(p) > 1:
            p = p[1:-1]
        out.append(p)
    return tuple(out)


def _entries(text: str):
    """(line, kind, path) of every table header ("table") and key ("key", the full
    path: table + dotted key) of a TOML text; lines inside multi-line strings skipped."""
    table: tuple = ()
    quote = None
    for i, line in enumerate(split_lines(text), 1):
        if quote is not None:
            if line.count(quote) % 2 == 1:
                quote = None
            continue
        m = _HEADER.match(line)
        if m and not _KEY.match(line):
            table = _parts(m.group(1))
            yield i, "table", table
            continue
        m = _KEY.match(line)
        if m:
            yield i, "key", table + _parts(m.group(1))
            rest = line[m.end():]
            for q in ('"""', "'''"):
                if rest.count(q) % 2 == 1:
                    quote = q
                    break


def _path(name) -> tuple:
    if name is None or name == "":
        return ()
    return tuple(name) if isinstance(name, tuple) else tuple(str(name).split("."))


def key_line(text: str, table, key: str):
    """The line where ``key`` of ``table`` ("stochastic", "files.paths", None: the top
    level) is set, also as a dotted key or the header of a sub-table; or None."""
    want = _path(table) + (str(key),)
    for line, _, path in _entries(text):
        if path[:len(want)] == want:
            return line
    return None


def table_line(text: str, table):
    """The line of ``[table]`` (or of the first key that sets something in it: a dotted
    key, an inline table), or None."""
    want = _path(table)
    for line, _, path in _entries(text):
        if path[:len(want)] == want:
            return line
    return None


def _known_list(known) -> str:
    return ", ".join(sorted(str(k) for k in known)) or "none"


def unknown_key_message(table_name, key: str, known, context: str = "", suggest=()) -> str:
    """``[table] key: unknown setting{context} (known: ...); did you mean '...'?`` (the
    guess among ``known`` and ``suggest``; none for a key of ``suggest`` itself, which
    ``context`` explains: a key of another format)."""
    guess = None if key in suggest else did_you_mean(key, set(known) | set(suggest))
    hint = f"; did you mean '{guess}'?" if guess is not None else ""
    return f"[{table_name}] {key}: unknown setting{context} (known: {_known_list(known)}){hint}"


def check_keys(path, text: str, table_name: str, table: dict, known, line_of: Callable | None = None,
               context: str = "", suggest=()) -> None:
    """InputError(path, line, "[table] key: unknown setting (known: ...); did you mean
    'sigma0'?") for the first key of ``table`` that is not in ``known``. ``line_of(key)``
    finds the line when :func:`key_line` in ``table_name`` does not; ``context`` goes
    after "unknown setting" (" for format 'dbat'"); ``suggest``: more names a guess may
    be (the keys of another format)."""
    for key in table:
        if key not in known:
            line = key_line(text, table_name, key)
            if line is None and line_of is not None:
                line = line_of(key)
            raise InputError(path, line, unknown_key_message(table_name, key, known, context, suggest))


def check_tables(path, text: str, spec: dict, known, line_of: Callable | None = None) -> None:
    """InputError for the first top-level name of ``spec`` that is not one of the
    ``known`` tables: ``[stocastic]: unknown table (known: ...); did you mean
    [stochastic]?``; a key outside any table (``sigma0 = 0.1`` above ``[case]``) is
    named as such, with the table it belongs in when one of ``known`` (a dict: table
    -> its keys) has it."""
    for name, value in spec.items():
        if name in known:
            continue
        line = table_line(text, name)
        if line is None and line_of is not None:
            line = line_of(name)
        guess = did_you_mean(name, known)
        if isinstance(value, dict):
            hint = f"; did you mean [{guess}]?" if guess is not None else ""
            raise InputError(path, line, f"[{name}]: unknown table (known: {_known_list(known)}){hint}")
        home = [t for t, keys in known.items() if keys and name in keys] if isinstance(known, dict) else []
        if home:
            hint = f"; it belongs in a table: [{home[0]}] {name}"
        elif guess is not None:
            hint = f"; did you mean [{guess}]?"
        else:
            hint = ""
        raise InputError(path, line, f"{name}: unknown setting outside any table (known tables: "
                                     f"{_known_list(known)}){hint}")


def check_case_toml(path, text: str, spec: dict, schema: dict, line_of: Callable | None = None,
                    context: dict | None = None, suggest: dict | None = None) -> None:
    """Check every table and key of a parsed case.toml against ``schema``: table name
    ("files", or "files.paths" for a sub-table) -> its known keys (None: any keys, e.g.
    file names). Tables of ``schema`` that are not tables are left to the reader (its
    own message). ``context``: table -> the words after "unknown setting";
    ``suggest``: table -> more names a "did you mean" may give."""
    check_tables(path, text, spec, {k: v for k, v in schema.items() if "." not in k}, line_of)
    context, suggest = context or {}, suggest or {}

    def walk(name: str, table: dict):
        known = schema.get(name)
        if known is None:
            return
        check_keys(path, text, name, table, known, line_of, context.get(name, ""), suggest.get(name, ()))
        for key, value in table.items():
            if isinstance(value, dict) and f"{name}.{key}" in schema:
                walk(f"{name}.{key}", value)

    for name, value in spec.items():
        if isinstance(value, dict) and name in schema:
            walk(name, value)


def check_dgap_case_toml(path, text: str, spec: dict) -> None:
    """The check of a bundle case.toml that names a DGAP project (``[files] cfg``):
    [case] and [files] cfg only (the project's files say everything else); a misspelt
    ``format`` of a close-range case is guessed too."""
    check_case_toml(path, text, spec, DGAP_CASE_TOML, suggest={"files": ("format",)})


#: every table a case.toml of any model type may have (what a misspelt table is measured against)
CASE_TOML_TABLES = frozenset({"case", "files", "stochastic", "network", "camera", "datum"})


def missing_table(path, text: str, spec: dict, name: str, known=CASE_TOML_TABLES) -> InputError:
    """The error of a case.toml without its table ``[name]`` (``[case]``): a table that
    no reader knows and whose closest known name is ``name`` is taken for a misspelling
    of it, on its line (``case.toml:1: [kase]: unknown table (known: ...); did you mean
    [case]?``); otherwise "missing table [name]"."""
    for other, value in spec.items():
        if other == name or other in known or not isinstance(value, dict):
            continue
        if did_you_mean(other, known) == name:
            return InputError(path, table_line(text, other),
                              f"[{other}]: unknown table (known: {_known_list(known)}); did you mean [{name}]?")
    return InputError(path, None, f"missing table [{name}]")
