"""Locate a case: a directory with ``case.toml``, the ``case.toml`` itself, a project
file of a format that carries its own model type (a DGAP ``*.cfg`` / ``*.prj``), a
directory that is a case by the files it holds (a format's directory signature: a
COLMAP model's ``cameras.txt``, ``images.txt``, ``points3D.txt``), or a directory
without ``case.toml`` that holds exactly one case below it.

:func:`locate_case` reads and checks the TOML and says which model type and which file
format the case is (``[files] format``, or the format of its model type's case.toml);
the formats are passed in (:class:`snoop.io.formats.FileFormat` records, the registry's
active ones) and which reader reads the case is the registry's business
(:mod:`snoop.registry`).
:func:`cases_below` is how every verb finds the cases below a directory (a batch screens
them all, :mod:`snoop.batch.discover`; ``adjust`` and :func:`locate_case` take the one).
"""
from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from snoop.errors import InputError, UsageError
from snoop.io.text import file_name_problem, read_text, split_lines

CASE_FILE = "case.toml"
# the bundled sample cases, installed with the package (package data), so that the
# default case works from any directory; the repository's cases/schneider/completed and
# cases/schneider/manual.toml are the same files (tests/test_first_hour_cli.py checks it)
SAMPLES = Path(__file__).resolve().parent.parent / "samples"
DEFAULT_CASE = SAMPLES / "schneider" / "completed"
SKIPPED_DIRS = {"__pycache__", "node_modules"}
NAMED_CASES = 5            # cases a message names (of a directory that holds several)


@dataclass
class CaseFile:
    """What a case path points to: the file (``case.toml``, a project file, or the first
    signature file of a signature directory), its directory, the model type, the parsed
    TOML (empty for a project file) and the name of its file format (None where no
    formats were given, or for a plug-in that reads its files itself)."""

    path: Path
    directory: Path
    model_type: str
    spec: dict = field(default_factory=dict)
    text: str = ""
    format: str | None = None

    @property
    def is_project_file(self) -> bool:
        return self.path.name != CASE_FILE and self.path.suffix.lower() != ".toml"


def locate_case(path, model_types, project_suffixes: dict, formats=()) -> CaseFile:
    """``model_types``: the known model types; ``project_suffixes``: file suffix ->
    model type of project files that are cases on their own (".cfg": "bundle");
    ``formats``: the file formats (:class:`snoop.io.formats.FileFormat`) that are read,
    for their suffixes, directory signatures and ``[files] format`` names. A directory
    without case.toml is a case when it holds a format's signature (its case file the
    signature's first file; a signature file given stands for its directory), else the
    one case below it (:func:`cases_below`; a UsageError when it holds several or none,
    :func:`no_cases_below`)."""
    path = Path(path)
    problem = file_name_problem(path)
    if problem:
        raise InputError(path, None, f"not a usable case path ({problem})")
    suffix = path.suffix.lower()
    if suffix in project_suffixes and not path.is_dir():
        if not path.exists():
            raise InputError(path, None, "no such project file")
        claims = [f.name for f in formats if suffix in f.suffixes]
        return CaseFile(path, path.parent, project_suffixes[suffix], format=claims[0] if claims else None)
    if path.is_file() and suffix != ".toml" and not (path.parent / CASE_FILE).exists() and any(
            path.name in files for f, _ in signature_matches(path.parent, formats) for files in f.directory_signature):
        path = path.parent              # a file of a signature directory: the directory's case
    if path.is_dir() and not (path / CASE_FILE).exists():
        signed = _signature_case(path, formats)
        if signed is not None:
            return signed
        return locate_case(_the_case_below(path, project_suffixes, formats), model_types, project_suffixes, formats)
    if path.is_dir():
        toml_path = path / CASE_FILE
    elif not path.exists():
        raise InputError(path, None, f"no such case (want a directory with {CASE_FILE}, a {CASE_FILE} or a "
                                     f"project file: {', '.join('*' + s for s in project_suffixes)}"
                                     f"{_signatures(formats)})")
    elif suffix != ".toml":
        raise InputError(path, None, f"not a case: give a case directory, a {CASE_FILE} or a project file "
                                     f"({', '.join('*' + s for s in project_suffixes)}{_signatures(formats)})")
    else:
        toml_path = path
    text = read_text(toml_path)
    spec = parse_toml(toml_path, text)
    if "case" not in spec or not isinstance(spec["case"], dict):
        from snoop.io.keys import missing_table       # [kase]: did you mean [case]?
        raise missing_table(toml_path, text, spec, "case")
    model = spec["case"].get("model")
    if model is None:
        raise InputError(toml_path, None, "[case] needs 'model' (one of: " + ", ".join(model_types) + ")")
    if model not in model_types:
        raise InputError(toml_path, line_of(text, "model"),
                         f"unknown model type '{model}' (known: {', '.join(model_types)})")
    return CaseFile(toml_path, toml_path.parent, model, spec, text, toml_format(toml_path, text, spec, formats))


def toml_format(toml_path: Path, text: str, spec: dict, formats=()) -> str | None:
    """The name of the format of a case.toml (``spec``, with a known ``[case] model``):
    the one its ``[files] format`` names, which must be a format of that model type
    (InputError otherwise, naming the known ones with a "did you mean"), else its model
    type's case.toml format; None without ``formats`` or when the model type has none
    (its reader then says what is wrong with ``[files]``)."""
    if not formats:
        return None
    model = spec["case"]["model"]
    files = spec.get("files")
    named = {f.toml_format: f for f in formats if f.toml_format}
    mine = [name for name, f in named.items() if f.model_type == model]
    if isinstance(files, dict) and "format" in files:
        given = files["format"]
        fmt = named.get(given) if isinstance(given, str) else None
        if fmt is not None and fmt.model_type != model:
            raise InputError(toml_path, _key_line(text, "case", "model"),
                             f"[case] model '{model}' does not read [files] format '{given}': that is a format of "
                             f"model '{fmt.model_type}' (model = \"{fmt.model_type}\")")
        if fmt is not None:
            return fmt.name
        if mine:
            from snoop.io.keys import did_you_mean
            guess = did_you_mean(given, mine) if isinstance(given, str) else None
            raise InputError(toml_path, _key_line(text, "files", "format"),
                             f"[files] format: want one of {', '.join(mine)}, got {given!r}"
                             + (f"; did you mean '{guess}'?" if guess else ""))
    default = [f for f in formats if f.case_toml and f.model_type == model]
    if default:
        return default[0].name
    if mine:
        raise InputError(toml_path, None, f"[files] needs 'format' ({', '.join(mine)}) for model '{model}'")
    return None


def _key_line(text: str, table: str, key: str):
    from snoop.io.keys import key_line
    return key_line(text, table, key) or line_of(text, key)


def signature_matches(directory, formats, names=None) -> list:
    """(format, case file) of every format of ``formats`` whose directory signature
    ``directory`` holds (one of its alternatives: every file of it); the case file is
    the alternative's first file. ``names``: the names of the directory's files, when
    known."""
    if not formats:
        return []
    if names is None:
        try:
            names = set(os.listdir(directory))
        except OSError:
            return []
    out = []
    for f in formats:
        for files in f.directory_signature:
            if all(name in names for name in files):
                out.append((f, Path(directory) / files[0]))
                break
    return out


def _signature_case(directory: Path, formats) -> CaseFile | None:
    """The case of a directory (without case.toml) that holds a format's signature."""
    found = [(f, p) for f, p in signature_matches(directory, formats) if p.is_file()]
    if len(found) > 1:
        raise InputError(directory, None, f"holds the files of {' and '.join(f.name for f, _ in found)}: give a "
                                          f"{CASE_FILE} whose [files] format says which")
    if not found:
        return None
    fmt, case_file = found[0]
    return CaseFile(case_file, directory, fmt.model_type, format=fmt.name)


def parse_toml(path, text: str) -> dict:
    """The parsed TOML ``text`` of the file ``path``; InputError with the line for bad TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"\(at line (\d+)", str(exc))
        line = getattr(exc, "lineno", None) or (int(found.group(1)) if found else None)
        raise InputError(path, line, f"TOML: {str(exc).split(' (at line')[0]}") from None


def named_files(toml_path: Path) -> set:
    """The files a case.toml names in its [files] table (resolved; empty if it does not
    parse: the case then fails on its own)."""
    try:
        spec = tomllib.loads(toml_path.read_text(encoding="utf-8", errors="replace"))
    except (OSError, tomllib.TOMLDecodeError):
        return set()
    files = spec.get("files")
    if not isinstance(files, dict):
        return set()
    return {(toml_path.parent / v).resolve() for v in files.values() if isinstance(v, str)}


def skipped(path: Path, exclude) -> bool:
    return path.name.startswith(".") or path.name in SKIPPED_DIRS or path.resolve() in exclude


def cases_below(root, project_suffixes, exclude=frozenset(), formats=()) -> list:
    """Every case file below the directory ``root``, sorted: every ``case.toml``, every
    project file (``project_suffixes``, as for :func:`locate_case`) and every directory
    without case.toml that holds a directory signature of ``formats`` (as the
    signature's first file), that no case.toml names in its [files]; hidden directories
    and ``exclude`` (resolved paths) are not searched."""
    tomls, projects, signed, named = [], [], [], set()
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not skipped(here / d, exclude))
        if CASE_FILE in filenames:
            tomls.append(here / CASE_FILE)
            named |= named_files(here / CASE_FILE)
        else:
            signed += [p for _, p in signature_matches(here, formats, set(filenames))][:1]
        projects += [here / f for f in filenames
                     if Path(f).suffix.lower() in project_suffixes and not f.startswith(".")]
    found = tomls + [p for p in projects if p.resolve() not in named]
    found += [p for p in signed if p.resolve() not in named and p.parent.resolve() not in named]
    return sorted(found, key=lambda p: p.as_posix())


def no_cases_below(directory, project_suffixes, formats=()) -> InputError | UsageError:
    """The error of a directory without a case below it: a directory with files of its
    own is taken for a case directory without its case.toml, any other says that there
    is no case below it (and what a case is: also a directory signature of ``formats``)."""
    directory = Path(directory)
    if any(not p.name.startswith(".") and p.is_file() for p in directory.iterdir()):
        return InputError(directory / CASE_FILE, None, f"file not found (a case directory needs a {CASE_FILE}; "
                                                       f"no cases found below {directory} either)")
    return UsageError(f"no cases found below {directory} (a case is a directory with a {CASE_FILE}, or a "
                      f"project file: {', '.join('*' + s for s in project_suffixes)}{_signatures(formats)})")


def _signatures(formats) -> str:
    """", or a directory with cameras.txt, images.txt, points3D.txt (colmap)" for every
    format of ``formats`` with a directory signature (its first alternative)."""
    return "".join(f", or a directory with {', '.join(f.directory_signature[0])} ({f.name})"
                   for f in formats if f.directory_signature)


def _the_case_below(directory: Path, project_suffixes, formats=()) -> Path:
    """The one case below ``directory`` (which has no case.toml of its own); a
    UsageError when it holds several, :func:`no_cases_below` when none."""
    found = cases_below(directory, project_suffixes, formats=formats)
    if not found:
        raise no_cases_below(directory, project_suffixes, formats)
    if len(found) > 1:
        names = [p.relative_to(directory).as_posix() for p in found[:NAMED_CASES]]
        more = f", ... ({len(found)} in all)" if len(found) > NAMED_CASES else ""
        raise UsageError(f"{directory}: {len(found)} cases below it ({', '.join(names)}{more}): adjust takes one "
                         f"case, give one of them (snoop screen takes them all)")
    return found[0]


def line_of(text: str, key: str):
    """The line (1-based) where ``key = ...`` is set in a TOML text, or None (lines
    numbered as :func:`snoop.io.text.split_lines` numbers them: a line separator
    U+2028 in a string does not end a line)."""
    for i, line in enumerate(split_lines(text), 1):
        if line.strip().startswith(key) and "=" in line:
            return i
    return None
