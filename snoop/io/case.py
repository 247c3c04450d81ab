"""Locate a case: a directory with ``case.toml``, the ``case.toml`` itself, a project
file of a format that carries its own model type (a DGAP ``*.cfg`` / ``*.prj``), or a
directory without ``case.toml`` that holds exactly one case below it.

:func:`locate_case` reads and checks the TOML and says which model type the case is;
which reader reads it is the registry's business (:mod:`snoop.registry`).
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
    """What a case path points to: the file (``case.toml`` or a project file), its
    directory, the model type, and the parsed TOML (empty for a project file)."""

    path: Path
    directory: Path
    model_type: str
    spec: dict = field(default_factory=dict)
    text: str = ""

    @property
    def is_project_file(self) -> bool:
        return self.path.name != CASE_FILE and self.path.suffix.lower() != ".toml"


def locate_case(path, model_types, project_suffixes: dict) -> CaseFile:
    """``model_types``: the known model types; ``project_suffixes``: file suffix ->
    model type of project files that are cases on their own (".cfg": "bundle"). A
    directory without case.toml is the one case below it (:func:`cases_below`; a
    UsageError when it holds several or none, :func:`no_cases_below`)."""
    path = Path(path)
    problem = file_name_problem(path)
    if problem:
        raise InputError(path, None, f"not a usable case path ({problem})")
    suffix = path.suffix.lower()
    if suffix in project_suffixes and not path.is_dir():
        if not path.exists():
            raise InputError(path, None, "no such project file")
        return CaseFile(path, path.parent, project_suffixes[suffix])
    if path.is_dir() and not (path / CASE_FILE).exists():
        return locate_case(_the_case_below(path, project_suffixes), model_types, project_suffixes)
    if path.is_dir():
        toml_path = path / CASE_FILE
    elif not path.exists():
        raise InputError(path, None, f"no such case (want a directory with {CASE_FILE}, a {CASE_FILE} or a "
                                     f"project file: {', '.join('*' + s for s in project_suffixes)})")
    elif suffix != ".toml":
        raise InputError(path, None, f"not a case: give a case directory, a {CASE_FILE} or a project file "
                                     f"({', '.join('*' + s for s in project_suffixes)})")
    else:
        toml_path = path
    text = read_text(toml_path)
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"\(at line (\d+)", str(exc))
        line = getattr(exc, "lineno", None) or (int(found.group(1)) if found else None)
        msg = str(exc).split(" (at line")[0]
        raise InputError(toml_path, line, f"TOML: {msg}") from None
    if "case" not in spec or not isinstance(spec["case"], dict):
        raise InputError(toml_path, None, "missing table [case]")
    model = spec["case"].get("model")
    if model is None:
        raise InputError(toml_path, None, "[case] needs 'model' (one of: " + ", ".join(model_types) + ")")
    if model not in model_types:
        raise InputError(toml_path, line_of(text, "model"),
                         f"unknown model type '{model}' (known: {', '.join(model_types)})")
    return CaseFile(toml_path, toml_path.parent, model, spec, text)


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


def cases_below(root, project_suffixes, exclude=frozenset()) -> list:
    """Every case file below the directory ``root``, sorted: every ``case.toml`` and every
    project file (``project_suffixes``, as for :func:`locate_case`) that no case.toml
    names in its [files]; hidden directories and ``exclude`` (resolved paths) are not
    searched."""
    tomls, projects, named = [], [], set()
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not skipped(here / d, exclude))
        if CASE_FILE in filenames:
            tomls.append(here / CASE_FILE)
            named |= named_files(here / CASE_FILE)
        projects += [here / f for f in filenames
                     if Path(f).suffix.lower() in project_suffixes and not f.startswith(".")]
    found = tomls + [p for p in projects if p.resolve() not in named]
    return sorted(found, key=lambda p: p.as_posix())


def no_cases_below(directory, project_suffixes) -> InputError | UsageError:
    """The error of a directory without a case below it: a directory with files of its
    own is taken for a case directory without its case.toml, any other says that there
    is no case below it."""
    directory = Path(directory)
    if any(not p.name.startswith(".") and p.is_file() for p in directory.iterdir()):
        return InputError(directory / CASE_FILE, None, f"file not found (a case directory needs a {CASE_FILE}; "
                                                       f"no cases found below {directory} either)")
    return UsageError(f"no cases found below {directory} (a case is a directory with a {CASE_FILE}, or a "
                      f"project file: {', '.join('*' + s for s in project_suffixes)})")


def _the_case_below(directory: Path, project_suffixes) -> Path:
    """The one case below ``directory`` (which has no case.toml of its own); a
    UsageError when it holds several, :func:`no_cases_below` when none."""
    found = cases_below(directory, project_suffixes)
    if not found:
        raise no_cases_below(directory, project_suffixes)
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
