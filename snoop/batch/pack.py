"""A case's input files as bytes, so that any process (a local worker, a Dask worker on
another machine) screens it the same way, and the content key that says whether a case
was screened before with the same inputs and settings.

A case's inputs are the files of its directory and its sub-directories, except hidden
ones, sub-directories that hold a ``case.toml`` of their own or a format's directory
signature that the case.toml does not name (other cases) and the batch's output
directories; files that ``case.toml`` names in ``[files]`` outside of
these are added, and every file that reading the case opens as its plug-in lists them
(:func:`snoop.registry.input_files`: the tables a DBAT script names, the files of a
DGAP ``.cfg``). They travel as ``{relative path: bytes}`` below their common directory,
whose name is kept (case names are made of directory names), with their relative layout,
so that the relative paths of a case.toml and of a project file land on the same files
when they are written back into a temporary directory where the case is screened
(:func:`materialise`). The input files are never changed.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from snoop import __version__, registry
from snoop.io.case import named_files, skipped
from snoop.errors import InputError
from snoop.io.case import CASE_FILE, CaseFile, signature_matches
from snoop.io.formats import by_name


# the source tree's own version (an editable install's metadata keeps the version it was
# installed with): a change of what the screening decides bumps it, so that a resumed
# batch does not take results of the older loop for the new one
SNOOP_VERSION = __version__


@dataclass(frozen=True)
class CaseInputs:
    """The files of one case below a directory called ``top``; ``case_file`` (the
    case.toml or project file) and the keys of ``files`` are relative POSIX paths;
    ``origin`` is the top directory as the user named it, for messages."""

    top: str
    case_file: str
    files: dict
    origin: str

    @property
    def size(self) -> int:
        return sum(len(b) for b in self.files.values())


def _walk(directory: Path, exclude, named=frozenset()) -> list:
    out, formats = [], registry.formats()
    for dirpath, dirnames, filenames in os.walk(directory):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not skipped(here / d, exclude)
                             and not (here / d / CASE_FILE).exists()
                             and not (signature_matches(here / d, formats) and (here / d).resolve() not in named))
        out += [here / f for f in sorted(filenames) if not f.startswith(".") and (here / f).is_file()]
    return out


def locate(path) -> CaseFile:
    """The case at ``path`` (InputError naming the file when it is not one)."""
    return registry.locate(path)


def pack(cf: CaseFile, exclude=()) -> CaseInputs:
    """Read the input files of the located case ``cf`` (see the module doc)."""
    exclude = {Path(e).resolve() for e in exclude}
    directory = _absolute(cf.directory)
    named = named_files(cf.path) if cf.path.name == CASE_FILE else set()
    files = {_absolute(p) for p in _walk(cf.directory, exclude, named)}
    if cf.path.name == CASE_FILE:
        files |= {_absolute(p) for p in named_files(cf.path) if p.is_file()}
    files |= {_absolute(p) for p in registry.input_files(cf) if p.is_file()}
    files.add(_absolute(cf.path))
    base = Path(os.path.commonpath([directory, *files]))
    origin = str(cf.directory) if base == directory else str(base)
    data = {}
    for p in sorted(files):
        try:
            data[p.relative_to(base).as_posix()] = p.read_bytes()
        except OSError as exc:
            raise InputError(p, None, f"cannot read: {exc.strerror}") from None
    top = base.name or "root"
    parents = _name_parents(cf) if base == directory else 0
    if parents and len(directory.parts) > 1:
        # the directories the reader names the case by travel (empty) above it
        top = PurePosixPath(*directory.parts[-parents - 1:]).as_posix()
    return CaseInputs(top, _absolute(cf.path).relative_to(base).as_posix(), data, origin)


def _name_parents(cf: CaseFile) -> int:
    """For a case that is a directory by its format's signature (no case.toml): the
    parent directories its default name uses (:attr:`FileFormat.name_parents`), else 0."""
    if cf.path.name == CASE_FILE or not getattr(cf, "format", None):
        return 0
    try:
        fmt = by_name(cf.format)
    except ValueError:
        return 0
    return fmt.name_parents if any(cf.path.name in names for names in fmt.directory_signature) else 0


def _absolute(path) -> Path:
    """``path`` absolute, its ``..`` taken lexically and symbolic links kept: the layout the
    case's relative paths describe (a case reached through a link, or naming data behind
    one, lands in the temporary directory as its paths read)."""
    return Path(os.path.abspath(path))


def materialise(inputs: CaseInputs, into: Path) -> Path:
    """Write ``inputs`` below ``into/<top>``; returns the case file there."""
    top = Path(into) / inputs.top
    for rel, data in inputs.files.items():
        parts = PurePosixPath(rel).parts
        if PurePosixPath(rel).is_absolute() or ".." in parts:
            raise ValueError(f"unsafe path in the case's files: {rel!r}")
        target = top.joinpath(*parts)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    return top.joinpath(*PurePosixPath(inputs.case_file).parts)


def content_key(inputs: CaseInputs, settings: dict) -> str:
    """``sha256:...`` of the input files (names and contents), the top directory's name,
    the settings and snoop's version: equal keys, equal results."""
    h = hashlib.sha256()
    head = {"snoop": SNOOP_VERSION, "top": inputs.top, "case_file": inputs.case_file, "settings": settings}
    h.update(json.dumps(head, sort_keys=True, default=str).encode())
    for rel in sorted(inputs.files):
        h.update(rel.encode() + b"\0" + hashlib.sha256(inputs.files[rel]).digest())
    return "sha256:" + h.hexdigest()
