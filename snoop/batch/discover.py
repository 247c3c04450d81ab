"""Which cases a batch screens, and the directory name of each under ``--out``.

A path on the command line is a case as before (a case directory, a ``case.toml``, a
project file such as a DGAP ``*.cfg``), or a directory without a ``case.toml``: then
every case below it is screened, every ``case.toml`` and every project file of a
registered format (:func:`snoop.registry.project_suffixes`, so a new format is found
once its plug-in registers it); a directory with no case below it is taken as a case
directory (and fails as one without its case.toml). A project file that a ``case.toml`` names in its
``[files]`` is that case's input, not a case of its own. Hidden directories and the
batch's own output directories are not searched. Cases below a directory come in
sorted order, the paths on the command line in their order; a case given twice is
screened once.
"""
from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from snoop import registry
from snoop.io.case import CASE_FILE

SKIPPED_DIRS = {"__pycache__", "node_modules"}


@dataclass(frozen=True)
class CaseRef:
    """One case of a batch: ``path`` as given or found, ``slug`` its directory under
    ``--out`` (unique in the batch)."""

    path: Path
    slug: str


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.") or "case"


def _is_project_file(name: str, suffixes) -> bool:
    return Path(name).suffix.lower() in suffixes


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


def cases_below(root: Path, exclude=frozenset()) -> list:
    """Every case file below ``root``, sorted (see the module doc)."""
    suffixes = registry.project_suffixes()
    tomls, projects, named = [], [], set()
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not skipped(here / d, exclude))
        if CASE_FILE in filenames:
            tomls.append(here / CASE_FILE)
            named |= named_files(here / CASE_FILE)
        projects += [here / f for f in filenames if _is_project_file(f, suffixes) and not f.startswith(".")]
    found = tomls + [p for p in projects if p.resolve() not in named]
    return sorted(found, key=lambda p: p.as_posix())


def _location(case_file: Path) -> Path:
    """What a case is called after: its directory, or a project file without suffix."""
    return case_file.parent if case_file.name == CASE_FILE else case_file.with_suffix("")


def discover(paths, exclude=()) -> list:
    """The cases of ``paths`` (see the module doc); ``exclude``: directories not to
    search (the batch's outputs)."""
    exclude = {Path(e).resolve() for e in exclude}
    refs, seen, slugs = [], set(), set()

    def add(path: Path, name: str):
        resolved = path.resolve()
        if resolved.is_dir() and (resolved / CASE_FILE).exists():
            resolved = resolved / CASE_FILE
        if resolved in seen:
            return
        seen.add(resolved)
        slug, k = _slug(name), 2
        while slug in slugs:
            slug, k = f"{_slug(name)}-{k}", k + 1
        slugs.add(slug)
        refs.append(CaseRef(path, slug))

    for given in paths:
        path = Path(given)
        found = cases_below(path, exclude) if path.is_dir() and not (path / CASE_FILE).exists() else []
        for case_file in found:
            add(case_file, "-".join(_location(case_file).relative_to(path).parts))
        if found:
            continue
        case_file = path / CASE_FILE if path.is_dir() else path
        loc = _location(case_file).resolve()
        add(path, loc.name if case_file.name == CASE_FILE else f"{loc.parent.name}-{loc.name}")
    return refs
