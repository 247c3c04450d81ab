"""Which cases a batch screens, and the directory name of each under ``--out``.

A path on the command line is a case as before (a case directory, a ``case.toml``, a
project file such as a DGAP ``*.cfg``), or a directory without a ``case.toml``: then
every case below it is screened, every ``case.toml``, every project file of a
registered format (:func:`snoop.registry.project_suffixes`, so a new format is found
once its plug-in registers it) and every directory that a format's directory signature
makes a case (a COLMAP model's ``sparse/0/``, :func:`snoop.registry.formats`; named
after the directory, its case file the signature's first file, which also stands for
such a directory given by itself); a directory with no case below it is given back as it
is, and fails as one: "no cases found below DIR" (:func:`snoop.io.case.locate_case`; the
command line says so before a batch starts). A project file that a ``case.toml`` names
in its ``[files]`` is that case's input, not a case of its own. Hidden directories and the
batch's own output directories are not searched. Cases below a directory come in
sorted order, the paths on the command line in their order; a case given twice is
screened once.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from snoop import registry
from snoop.io.case import CASE_FILE, signature_matches
from snoop.io.case import cases_below as case_files_below


@dataclass(frozen=True)
class CaseRef:
    """One case of a batch: ``path`` as given or found, ``slug`` its directory under
    ``--out`` (unique in the batch)."""

    path: Path
    slug: str


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.") or "case"


def cases_below(root: Path, exclude=frozenset()) -> list:
    """Every case file below ``root``, sorted (see the module doc): the one rule of every
    verb, :func:`snoop.io.case.cases_below`, with the registry's project files."""
    return case_files_below(root, registry.project_suffixes(), exclude, registry.formats())


def _signature_file(path: Path):
    """The case file of ``path`` when it is a directory without case.toml that a
    format's signature makes a case, else None."""
    if not path.is_dir() or (path / CASE_FILE).exists():
        return None
    found = signature_matches(path, registry.formats())
    return found[0][1] if found else None


def _location(case_file: Path) -> Path:
    """What a case is called after: its directory (also of a signature's case file), or
    a project file without suffix."""
    if case_file.name == CASE_FILE or _signature_file(case_file.parent) == case_file:
        return case_file.parent
    return case_file.with_suffix("")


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
        signed = _signature_file(path)
        if signed is not None:          # its case file stands for it (the command line checks directories)
            add(signed, path.resolve().name)
            continue
        found = cases_below(path, exclude) if path.is_dir() and not (path / CASE_FILE).exists() else []
        for case_file in found:
            add(case_file, "-".join(_location(case_file).relative_to(path).parts))
        if found:
            continue
        case_file = path / CASE_FILE if path.is_dir() else path
        loc = _location(case_file).resolve()
        add(path, loc.name if case_file.name == CASE_FILE else f"{loc.parent.name}-{loc.name}")
    return refs
