"""The model registry: for every model type, which functional model adjusts its cases,
how the outputs present them, and a small sample case for the contract tests (one
:class:`ModelPlugin` each, in :data:`PLUGINS`); and how cases are read and written,
through the file formats (:data:`snoop.io.formats.FORMATS`, one
:class:`snoop.io.formats.FileFormat` per format: its suffixes, directory signature or
``[files] format``, its reader and writer). Adding a functional model means adding its
own modules (data, io, model, presenter), one :class:`ModelPlugin` here and a
``FileFormat`` entry per file format it reads; adding a file format of a known model
type is that one entry. Nothing else changes.

A plug-in names its model, presenter and sample by dotted names
(``"snoop.models.planar:PlanarBlockModel"``), a format its reader and writer
(``"snoop.io.planar:write_planar_case"``); they are imported when first used: the
command line loads only the modules of the model and format it reads (``snoop --help``
none of them). A plug-in's ``read`` and ``write`` are, by default, those of its
formats: :func:`read_located` (the located case's format reads it) and
:func:`write_own_format` (a case is written in the format it was read in,
:func:`case_format`). Formats are active when their model type has a plug-in
(:func:`formats`).

The top-level entry points :func:`read_case`, :func:`adjust_case` and :func:`screen`
(also as ``snoop.read_case``, ``snoop.adjust_case``, ``snoop.screen``) wire a case to
its format and plug-in.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from snoop.errors import InputError, UsageError
from snoop.io.case import CaseFile, locate_case
from snoop.io.formats import FORMATS, FileFormat, check_detach_format, resolve

if TYPE_CHECKING:                       # annotations only: imported where they are used
    from snoop.adjustment import AdjustmentResult, AdjustOptions
    from snoop.output.presenter import Presenter
    from snoop.screening import ScreeningResult, ScreenSettings


@dataclass(frozen=True)
class ReadOptions:
    """Options that change how a case is read (``--approximations``, ``--detach-format``)."""

    approximations: str | None = None   # bundle: "given", "auto", None (auto where the EO file lacks them)
    detach_format: str | None = None    # planar: new number of a detached tie, "{k}{point:0>6}"


_LAZY = frozenset({"read", "build", "write", "presenter", "sample"})


class _FromFormats:
    """The default of :attr:`ModelPlugin.read` and ``write``: through the formats."""

    def __repr__(self):
        return "FROM_FORMATS"


FROM_FORMATS = _FromFormats()


@dataclass(frozen=True)
class ModelPlugin:
    """Everything snoop knows about one model type but its file formats.

    ``build`` and ``sample`` are callables or the dotted names of callables,
    ``presenter`` a Presenter or the dotted name of its class; a dotted name is imported
    on first access (the presenter class instantiated) and the object kept. ``read``
    and ``write`` are, by default (:data:`FROM_FORMATS`), :func:`read_located` and
    :func:`write_own_format` when a format of the model type (:data:`FORMATS`) has a
    reader or writer, else None (the linear model: Python API only). A plug-in that
    reads its own files without a format entry gives ``read`` ((CaseFile, ReadOptions)
    -> case) and ``write`` itself, and its ``project_suffixes``."""

    model_type: str
    description: str
    build: Callable | str               # case -> FunctionalModel
    presenter: Presenter | str
    sample: Callable | str              # directory -> snoop.synthetic.Sample (contract tests)
    read: Callable | str | None = FROM_FORMATS      # (CaseFile, ReadOptions) -> case
    write: Callable | str | None = FROM_FORMATS     # (case, directory) -> path of the written case
    project_suffixes: tuple = ()        # project files that a plug-in's own ``read`` takes (beyond the formats')

    def __getattribute__(self, name):
        value = object.__getattribute__(self, name)
        if value is FROM_FORMATS:
            mine = _formats_of(object.__getattribute__(self, "model_type"))
            given = [object.__getattribute__(f, name) for f in mine]     # not resolved: nothing imported
            return ({"read": read_located, "write": write_own_format}[name]
                    if any(g is not None for g in given) else None)
        if name in _LAZY and isinstance(value, str):
            value = resolve(value)
            if name == "presenter":
                value = value()
            object.__setattr__(self, name, value)       # resolved once
        return value


PLUGINS = {p.model_type: p for p in (
    ModelPlugin("planar-block", "planar independent-model block (PAT-M 4)", "snoop.models.planar:PlanarBlockModel",
                "snoop.output.planar:PlanarPresenter", "snoop.synthetic.planar:planar_sample"),
    ModelPlugin("bundle", "bundle block (DGAP / PAT-B)", "snoop.models.bundle:BundleBlockModel",
                "snoop.output.bundle:BundlePresenter", "snoop.synthetic.aerial:bundle_sample"),
    ModelPlugin("linear", "linear Gauss-Markov model l + v = A x (Python API)",
                "snoop.models.linear:LinearModel.from_case", "snoop.output.presenter:Presenter",
                "snoop.synthetic.linear:linear_sample"),
    ModelPlugin("network", "geodetic network: levelling, 2-D/3-D terrestrial, GNSS (GNU Gama's gama-local XML)",
                "snoop.models.network:NetworkModel", "snoop.output.network:NetworkPresenter",
                "snoop.synthetic.network:network_sample"),
    ModelPlugin("sfm", "structure-from-motion bundle block (COLMAP sparse model)", "snoop.models.sfm:SfMModel",
                "snoop.output.sfm:SfMPresenter", "snoop.synthetic.sfm:sfm_sample"),
)}


def plugin(model_type: str) -> ModelPlugin:
    try:
        return PLUGINS[model_type]
    except KeyError:
        raise ValueError(f"no model type {model_type!r} (known: {', '.join(PLUGINS)})") from None


# -- the file formats ---------------------------------------------------------------------------------
def _formats_of(model_type: str) -> list:
    return [f for f in FORMATS if f.model_type == model_type]


def formats() -> list:
    """The active file formats: those of :data:`FORMATS` whose model type has a plug-in
    (a format of a model not registered is not looked for)."""
    return [f for f in FORMATS if f.model_type in PLUGINS]


def file_format(name: str) -> FileFormat:
    """The format called ``name``."""
    for f in FORMATS:
        if f.name == name:
            return f
    raise ValueError(f"no file format {name!r} (known: {', '.join(f.name for f in FORMATS)})")


def _reader_args(cf: CaseFile, fmt: FileFormat) -> tuple:
    """(path, spec, text) of the format's reader for the located case: the case.toml
    with its TOML, the project file, or the signature directory."""
    if not cf.is_project_file:
        return cf.path, cf.spec, cf.text
    if cf.path.suffix.lower() in fmt.suffixes:
        return cf.path, None, ""
    return cf.directory, None, ""


def _record_format(case, name: str):
    """``case.file_format = name`` where the record takes it (an edit that copies the
    record keeps it; :func:`case_format` falls back where it does not)."""
    try:
        case.file_format = name
    except (AttributeError, TypeError):
        pass
    return case


def read_located(cf: CaseFile, options: ReadOptions | None = None):
    """Read the located case ``cf`` with its format's reader (:attr:`CaseFile.format`),
    the ReadOptions the format takes as keywords; the case records the format."""
    if cf.format is None:
        raise InputError(cf.path, None, f"no file format reads this case of model '{cf.model_type}'")
    fmt = file_format(cf.format)
    if fmt.read is None:
        raise UsageError(f"format {fmt.name!r} has no reader")
    options = options or ReadOptions()
    kw = {k: getattr(options, k) for k in fmt.options}
    return _record_format(fmt.read(*_reader_args(cf, fmt), **kw), fmt.name)


def case_format(case) -> FileFormat | None:
    """The format ``case`` is written in: the one it was read in (``case.file_format``,
    or the format of the project it was made from, ``case.origin.format``: a close-range
    case), else the first format of its model type that has a writer (a synthetic case;
    a record that an edit rebuilt without the attribute); None when there is none."""
    mine = _formats_of(case.model_type)
    for name in (getattr(case, "file_format", None), getattr(getattr(case, "origin", None), "format", None)):
        for f in mine:
            if f.name == name:
                return f
    writing = [f for f in mine if object.__getattribute__(f, "write") is not None]
    return writing[0] if writing else None


def write_own_format(case, directory) -> Path:
    """Write ``case`` with the writer of its format (:func:`case_format`)."""
    fmt = case_format(case)
    if fmt is None or fmt.write is None:
        raise UsageError(f"model type {case.model_type!r} has no file format to write"
                         + (f" (format {fmt.name!r} has no writer)" if fmt is not None else ""))
    return fmt.write(case, Path(directory))


# the modules the formats' readers in snoop.io.formats import when they first read a case
_READER_MODULES = ("snoop.io.planar", "snoop.io.dgap", "snoop.io.closerange", "snoop.io.network")


def load_plugins() -> None:
    """Import every plug-in's model and presenter and every active format's reader and
    writer now, not on first use: for a worker's fork server, so that every worker starts
    with them imported."""
    for name in _READER_MODULES:
        importlib.import_module(name)
    for f in formats():
        f.read, f.write, f.inputs           # noqa: B018 (resolved on access)
    for p in PLUGINS.values():
        p.build, p.write, p.presenter       # noqa: B018 (resolved on access)


def readable_types() -> list:
    return [t for t, p in PLUGINS.items() if p.read is not None]


def project_suffixes() -> dict:
    """Suffix -> model type of the project files that are cases on their own: the active
    formats', and those of plug-ins that read their own files."""
    out = {s: f.model_type for f in formats() for s in f.suffixes}
    out.update({s: t for t, p in PLUGINS.items() for s in p.project_suffixes})
    return out


def locate(path) -> CaseFile:
    """The case at ``path`` (:func:`snoop.io.case.locate_case` with the registry's model
    types and active formats)."""
    return locate_case(path, readable_types(), project_suffixes(), formats())


def input_files(cf: CaseFile) -> list:
    """The files the located case ``cf`` reads beyond its directory and the files its
    case.toml names in [files] (:attr:`FileFormat.inputs`; may include those too)."""
    if cf.format is None:
        return []
    fmt = file_format(cf.format)
    return list(fmt.inputs(_reader_args(cf, fmt)[0])) if fmt.inputs is not None else []


def read_case(path, options: ReadOptions | None = None):
    """Read the case at ``path`` (a case directory, its case.toml, a project file, or a
    directory that a format's signature makes a case)."""
    cf = locate(path)
    return plugin(cf.model_type).read(cf, options or ReadOptions())


def build_model(case):
    """The functional model of ``case``."""
    return plugin(case.model_type).build(case)


def presenter_for(model_type: str) -> Presenter:
    return plugin(model_type).presenter


def write_case(case, directory) -> Path:
    """Write ``case`` (e.g. the cleaned case of a screening) in its own format."""
    p = plugin(case.model_type)
    if p.write is None:
        raise UsageError(f"model type {case.model_type!r} has no file format to write")
    return p.write(case, Path(directory))


def write_notes(case) -> list:
    """What writing ``case`` in its format changes beyond its eliminations (a COLMAP model:
    the 3-D points deleted for want of two observations); sentences, maybe none."""
    fmt = case_format(case)
    notes = fmt.notes if fmt is not None else None
    return list(notes(case)) if notes is not None else []


def adjust_case(case, options: AdjustOptions | None = None) -> tuple[object, AdjustmentResult]:
    """Build and adjust ``case``: (functional model, AdjustmentResult)."""
    from snoop.adjustment import adjust
    model = build_model(case)
    return model, adjust(model, case.sigma0, options)


def screen(case, settings: ScreenSettings | None = None, options: AdjustOptions | None = None,
           progress: Callable | None = None) -> ScreeningResult:
    """Screen ``case`` (a case record or a path) for gross errors; ``progress``: see
    :mod:`snoop.screening.progress`."""
    from snoop.screening import screen as screen_loop
    if isinstance(case, (str, Path)):
        case = read_case(case)
    return screen_loop(case, settings, build_model=build_model, options=options, progress=progress)


def __getattr__(name):
    if name == "LinearCase":            # the linear model's case record, for the Python API
        from snoop.data.linear import LinearCase
        return LinearCase
    raise AttributeError(f"module 'snoop.registry' has no attribute {name!r}")


__all__ = ["ModelPlugin", "ReadOptions", "PLUGINS", "FORMATS", "FileFormat", "FROM_FORMATS", "plugin", "formats",
           "file_format", "case_format", "locate", "input_files", "read_case", "read_located", "build_model",
           "presenter_for", "write_case", "write_own_format", "adjust_case", "screen", "check_detach_format",
           "resolve"]      # and LinearCase, resolved lazily
