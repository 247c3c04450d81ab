"""The file formats: one :class:`FileFormat` record per format that snoop reads, in
:data:`FORMATS`. A record says how a case of the format is recognised and names its
reader, writer and the files reading it opens; :mod:`snoop.registry` dispatches every
read and write through it, and :mod:`snoop.io.case` finds cases by it.

A case is recognised by one of:

* ``suffixes``: a project file that is a case on its own (a DGAP ``*.cfg``, a
  gama-local ``*.gkf``); found below a directory by a batch;
* ``directory_signature``: files whose presence makes a directory a case by itself
  (alternatives: a COLMAP model directory holds ``cameras.txt``, ``images.txt``,
  ``points3D.txt``, or the same ``.bin`` set); found below a directory by a batch too
  (``project/sparse/0/``), where no ``case.toml`` names it. The directory's first
  signature file present stands for it as its case file (the batch lists it);
* ``toml_format``: the value of ``[files] format`` in a ``case.toml``; ``[case] model``
  must then be the format's ``model_type``;
* ``case_toml``: the format of a ``case.toml`` of its model type without ``[files]
  format`` (at most one per model type: the planar block, a DGAP ``[files] cfg``, the
  plain network).

The reader is called ``read(path, spec=None, text="", **options)``: ``path`` is the
project file, the signature directory, or the ``case.toml`` (then ``spec`` is its
parsed TOML and ``text`` its text); ``options`` are the fields of
:class:`snoop.registry.ReadOptions` that the record lists in ``options``
(``approximations``, ``detach_format``) as keywords. The writer is ``write(case,
directory) -> path`` of the written case (what reads it back); ``inputs(path)`` (the
reader's ``path``) lists the files reading opens beyond the case's directory and the
files its case.toml names (a DBAT script's tables: what a batch packs; it may list
those too). ``read``, ``write`` and
``inputs`` are callables or dotted names (``"snoop.io.colmap:read_colmap_case"``,
also ``"module:OBJECT.method"``), imported when first used, so that ``snoop --help``
imports no reader.

**Adding a format** is one ``FileFormat(...)`` entry in :data:`FORMATS` (its reader and
writer in their own module under ``snoop/io/``); it is active once a model plug-in of
its ``model_type`` is registered (:data:`snoop.registry.PLUGINS`). ``tests/test_formats.py``
then checks that it claims no suffix, signature or ``[files] format`` another format
claims, and that a case of it round-trips (add its sample there). This module imports
no reader; it is a leaf of the ``io`` layer (:mod:`snoop.io.case` gets the records
passed in and does not import it, and finds signatures with
:func:`snoop.io.case.signature_matches`).
"""
from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from snoop.errors import InputError, UsageError


def resolve(name: str):
    """The object a dotted name ``"package.module:attribute"`` (or ``:Class.attribute``)
    names, its module imported."""
    module, _, attribute = name.partition(":")
    return functools.reduce(getattr, attribute.split("."), importlib.import_module(module))


_LAZY = frozenset({"read", "write", "inputs", "notes"})


@dataclass(frozen=True)
class FileFormat:
    """One file format (see the module doc for the calling conventions)."""

    name: str                           # the format's name: what a case records, what messages say
    model_type: str                     # the model plug-in that adjusts its cases
    description: str
    read: Callable | str | None         # (path, spec=None, text="", **options) -> case
    write: Callable | str | None = None  # (case, directory) -> path of the written case
    suffixes: tuple = ()                # project files that are cases on their own (lower case, with the dot)
    directory_signature: tuple = ()     # alternatives, each a tuple of file names a case directory holds
    toml_format: str | None = None      # the value of [files] format in a case.toml
    case_toml: bool = False             # reads a case.toml of model_type without [files] format
    options: tuple = ()                 # the ReadOptions fields the reader takes as keywords
    inputs: Callable | str | None = None  # (path) -> the files reading opens
    # parent directories above a signature directory that the reader's default case name
    # uses (COLMAP: project/sparse/0 is 'project'): a batch packs them with the case
    name_parents: int = 0
    notes: Callable | str | None = None   # (case) -> what writing a cleaned case changed beyond the
                                          # eliminations (sentences the command line prints)

    def __getattribute__(self, name):
        value = object.__getattribute__(self, name)
        if name in _LAZY and isinstance(value, str):
            value = resolve(value)
            object.__setattr__(self, name, value)       # resolved once
        return value


# -- the formats ----------------------------------------------------------------------------
FORMATS = (
    FileFormat("planar", "planar-block", "planar independent-model block (PAT-M 4): case.toml, models.csv, "
               "control.csv", "snoop.io.formats:read_planar", "snoop.io.planar:write_planar_case",
               case_toml=True, options=("detach_format",)),
    FileFormat("dgap", "bundle", "DGAP / PAT-B bundle project: *.cfg / *.prj, or a case.toml with [files] cfg",
               "snoop.io.formats:read_dgap", "snoop.io.dgap:write_dgap_case", suffixes=(".cfg", ".prj"),
               case_toml=True, options=("approximations",), inputs="snoop.io.formats:dgap_inputs"),
    FileFormat("photomodeler", "bundle", "PhotoModeler export (case.toml [files] format = \"photomodeler\")",
               "snoop.io.closerange:PHOTOMODELER.read_case", "snoop.io.closerange:PHOTOMODELER.write_case",
               toml_format="photomodeler", options=("approximations",), inputs="snoop.io.closerange:input_files"),
    FileFormat("dbat", "bundle", "DBAT project script (case.toml [files] format = \"dbat\")",
               "snoop.io.closerange:DBAT.read_case", "snoop.io.closerange:DBAT.write_case",
               toml_format="dbat", options=("approximations",), inputs="snoop.io.closerange:input_files"),
    FileFormat("gama", "network", "GNU Gama gama-local XML (*.gkf)", "snoop.io.formats:read_gama",
               "snoop.io.network:write_network_case", suffixes=(".gkf",)),
    FileFormat("network-csv", "network", "geodetic network case.toml: points.csv and observations.csv "
               "(or [files] gkf)", "snoop.io.formats:read_network_toml", "snoop.io.network:write_network_case",
               case_toml=True),
    FileFormat("colmap", "sfm", "COLMAP sparse model: cameras, images, points3D (.txt or .bin); or a case.toml "
               "with [files] format = \"colmap\" and model = the model directory",
               "snoop.io.colmap:read_colmap_case", "snoop.io.colmap:write_colmap_case",
               directory_signature=(("cameras.txt", "images.txt", "points3D.txt"),
                                    ("cameras.bin", "images.bin", "points3D.bin")),
               toml_format="colmap", inputs="snoop.io.colmap:input_files", notes="snoop.io.colmap:clean_notes",
               name_parents=2),
)


def by_name(name: str, formats=FORMATS) -> FileFormat:
    for f in formats:
        if f.name == name:
            return f
    raise ValueError(f"no file format {name!r} (known: {', '.join(f.name for f in formats)})")


def of_model(model_type: str, formats=FORMATS) -> list:
    """The formats of ``model_type``, in their order in ``formats``."""
    return [f for f in formats if f.model_type == model_type]


def toml_formats(model_type: str | None = None, formats=FORMATS) -> list:
    """The ``[files] format`` names (of ``model_type``, or of all)."""
    return [f.toml_format for f in formats if f.toml_format and model_type in (None, f.model_type)]


def conflicts(formats=FORMATS) -> list:
    """What two formats of ``formats`` both claim, one line each (empty: none): a name,
    a suffix, a ``[files] format``, a signature (one format's alternative holds all the
    files of another's, so that a directory of the one is also one of the other), the
    case.toml of a model type, or a file both a project suffix and a signature file."""
    out = []

    def clash(what, owners):
        for key, names in owners.items():
            if len(names) > 1:
                out.append(f"{what} {key!r} claimed by {', '.join(names)}")

    def owners(keys_of):
        table = {}
        for f in formats:
            for key in dict.fromkeys(keys_of(f)):
                table.setdefault(key, []).append(f.name)
        return table

    clash("name", owners(lambda f: [f.name]))
    clash("suffix", owners(lambda f: [s.lower() for s in f.suffixes]))
    clash("[files] format", owners(lambda f: [f.toml_format] if f.toml_format else []))
    clash("the case.toml of model", owners(lambda f: [f.model_type] if f.case_toml else []))
    sets = [(f.name, frozenset(files)) for f in formats for files in f.directory_signature]
    for i, (a, sa) in enumerate(sets):
        for b, sb in sets[i + 1:]:
            if a != b and (sa <= sb or sb <= sa):
                out.append(f"directory signature {sorted(sa)} of {a} and {sorted(sb)} of {b}: a directory of one "
                           f"is a directory of the other")
    suffixes = {s.lower(): f.name for f in formats for s in f.suffixes}
    for name, files in sets:
        for file in sorted(files):
            owner = suffixes.get(Path(file).suffix.lower())
            if owner is not None:
                out.append(f"signature file {file!r} of {name} has the suffix of {owner}'s project files")
    for f in formats:
        if f.suffixes and any(s != s.lower() or not s.startswith(".") for s in f.suffixes):
            out.append(f"suffixes of {f.name} must be lower case with the dot: {f.suffixes}")
    return out


# -- readers of the formats whose modules take other arguments ------------------------------------
def check_detach_format(fmt: str) -> None:
    """UsageError unless ``fmt`` makes distinct new numbers from {k} and {point}."""
    try:
        a, b = fmt.format(k=1, point="221"), fmt.format(k=2, point="221")
    except (KeyError, IndexError, ValueError) as exc:
        raise UsageError(f"--detach-format {fmt!r}: not a format with {{k}} and {{point}} ({exc})") from None
    if a == b or a == "221":
        raise UsageError(f"--detach-format {fmt!r} must use {{k}} so that new numbers differ")


def read_planar(path, spec=None, text="", detach_format=None):
    """The planar block of a case.toml (:func:`snoop.io.planar.read_planar_case`), its
    detached ties numbered by ``detach_format`` (``--detach-format``) when given."""
    from snoop.io.planar import read_planar_case
    path = Path(path)
    if spec is None:
        raise InputError(path, None, "a planar block needs a case.toml")
    case = read_planar_case(path.parent, spec, path, text)
    if detach_format:
        check_detach_format(detach_format)
        case.detach_format = detach_format
    return case


def read_dgap(path, spec=None, text="", approximations=None):
    """A DGAP project: the ``.cfg`` / ``.prj`` itself, or a bundle case.toml whose
    ``[files] cfg`` names it (:func:`snoop.io.dgap.read_dgap_case`)."""
    from snoop.io.dgap import read_dgap_case
    path = Path(path)
    if spec is None:
        return read_dgap_case(path, approximations)
    from snoop.io.keys import check_dgap_case_toml
    check_dgap_case_toml(path, text, spec)
    cfg = _dgap_cfg(spec)
    if not cfg:
        raise InputError(path, None, "[files] needs 'cfg' (the DGAP project file) or 'format' "
                                     f"({', '.join(toml_formats('bundle'))}) for model 'bundle'")
    return read_dgap_case(path.parent / cfg, approximations)


def _dgap_cfg(spec: dict):
    files = spec.get("files")
    cfg = files.get("cfg") if isinstance(files, dict) else None
    return cfg if cfg and isinstance(cfg, str) else None


def dgap_inputs(path) -> list:
    """The files of a DGAP project (``path`` the ``.cfg`` / ``.prj``, or a case.toml
    whose ``[files] cfg`` names it): the ``.cfg`` and those it names next to it; none
    when the case.toml does not parse (reading the case then fails on its own)."""
    path = Path(path)
    cfg = path
    if path.suffix.lower() == ".toml":
        import tomllib
        try:
            name = _dgap_cfg(tomllib.loads(path.read_text(encoding="utf-8", errors="replace")))
        except (OSError, tomllib.TOMLDecodeError):
            return []
        if name is None:
            return []
        cfg = path.parent / name
    from snoop.io.dgap import STOP, Tokens
    try:
        items = [tok for tok, _ in Tokens(cfg).items]
    except (InputError, OSError):
        return []
    items = items[:items.index(STOP)] if STOP in items else items      # keyword, file name, ...
    return [cfg] + [cfg.parent / name for name in items[1::2]]


def read_gama(path, spec=None, text=""):
    """A gama-local XML network (:func:`snoop.io.network.read_gama_case`)."""
    from snoop.io.network import read_gama_case
    return read_gama_case(path)


def read_network_toml(path, spec=None, text=""):
    """A network case.toml (:func:`snoop.io.network.read_network_case`)."""
    from snoop.io.network import read_network_case
    path = Path(path)
    if spec is None:
        raise InputError(path, None, "a plain network needs a case.toml")
    return read_network_case(path.parent, spec, path, text)
