"""Locate a case: a directory with ``case.toml``, the ``case.toml`` itself, or a project
file of a format that carries its own model type (a DGAP ``*.cfg`` / ``*.prj``).

:func:`locate_case` reads and checks the TOML and says which model type the case is;
which reader reads it is the registry's business (:mod:`snoop.registry`).
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from snoop.errors import InputError
from snoop.io.text import file_name_problem, read_text, split_lines

CASE_FILE = "case.toml"
# the bundled default case, relative to the project root (the working directory)
DEFAULT_CASE = Path("cases/schneider/completed")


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
    model type of project files that are cases on their own (".cfg": "bundle")."""
    path = Path(path)
    problem = file_name_problem(path)
    if problem:
        raise InputError(path, None, f"not a usable case path ({problem})")
    suffix = path.suffix.lower()
    if suffix in project_suffixes and not path.is_dir():
        if not path.exists():
            raise InputError(path, None, "no such project file")
        return CaseFile(path, path.parent, project_suffixes[suffix])
    if path.is_dir():
        toml_path = path / CASE_FILE
        if not toml_path.exists():
            raise InputError(toml_path, None, "file not found (a case directory needs a case.toml)")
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


def line_of(text: str, key: str):
    """The line (1-based) where ``key = ...`` is set in a TOML text, or None (lines
    numbered as :func:`snoop.io.text.split_lines` numbers them: a line separator
    U+2028 in a string does not end a line)."""
    for i, line in enumerate(split_lines(text), 1):
        if line.strip().startswith(key) and "=" in line:
            return i
    return None
