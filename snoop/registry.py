"""The model registry: for every model type, how its cases are read and written, which
functional model adjusts them, how the outputs present them, and a small sample case
for the contract tests. Adding a functional model means adding its own modules
(data, io, model, presenter) and one :class:`ModelPlugin` here; nothing else changes.

A plug-in names its reader, model, writer, presenter and sample by dotted names
(``"snoop.io.planar:write_planar_case"``), imported when first used: the command line
loads only the modules of the model it reads (``snoop --help`` none of them).

The top-level entry points :func:`read_case`, :func:`adjust_case` and :func:`screen`
(also as ``snoop.read_case``, ``snoop.adjust_case``, ``snoop.screen``) wire a case to
its plug-in.
"""
from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from snoop.errors import InputError, UsageError
from snoop.io.case import CaseFile, locate_case

if TYPE_CHECKING:                       # annotations only: imported where they are used
    from snoop.adjust import AdjustmentResult, AdjustOptions
    from snoop.output.presenter import Presenter
    from snoop.screening import ScreeningResult, ScreenSettings


@dataclass(frozen=True)
class ReadOptions:
    """Options that change how a case is read (``--approximations``, ``--detach-format``)."""

    approximations: str | None = None   # bundle: "given", "auto", None (auto where the EO file lacks them)
    detach_format: str | None = None    # planar: new number of a detached tie, "{k}{point:0>6}"


def resolve(name: str):
    """The object a dotted name ``"package.module:attribute"`` (or ``:Class.attribute``)
    names, its module imported."""
    module, _, attribute = name.partition(":")
    return functools.reduce(getattr, attribute.split("."), importlib.import_module(module))


_LAZY = frozenset({"read", "build", "write", "presenter", "sample", "inputs"})


@dataclass(frozen=True)
class ModelPlugin:
    """Everything snoop knows about one model type.

    ``read``, ``build``, ``write``, ``sample`` and ``inputs`` are callables or the dotted
    names of callables, ``presenter`` a Presenter or the dotted name of its class; a dotted name
    is imported on first access (the presenter class instantiated) and the object kept."""

    model_type: str
    description: str
    read: Callable | str | None         # (CaseFile, ReadOptions) -> case; None: Python API only
    build: Callable | str               # case -> FunctionalModel
    write: Callable | str | None        # (case, directory) -> path of the written case
    presenter: Presenter | str
    sample: Callable | str              # directory -> snoop.synthetic.Sample (contract tests)
    project_suffixes: tuple = ()        # project files that are cases on their own
    # CaseFile -> the files reading the case opens (paths), where they are not the case's
    # own directory or the files its case.toml names in [files] (a DBAT script's tables):
    # what the batch packs with the case (snoop.batch.pack); None: nothing more
    inputs: Callable | str | None = None

    def __getattribute__(self, name):
        value = object.__getattribute__(self, name)
        if name in _LAZY and isinstance(value, str):
            value = resolve(value)
            if name == "presenter":
                value = value()
            object.__setattr__(self, name, value)       # resolved once
        return value


def _read_planar(cf: CaseFile, options: ReadOptions):
    from snoop.io.planar import read_planar_case
    if cf.is_project_file:
        raise InputError(cf.path, None, "a planar block needs a case.toml")
    case = read_planar_case(cf.directory, cf.spec, cf.path, cf.text)
    if options.detach_format:
        check_detach_format(options.detach_format)
        case.detach_format = options.detach_format
    return case


def _read_bundle(cf: CaseFile, options: ReadOptions):
    from snoop.io.dgap import read_dgap_case
    if cf.is_project_file:
        return read_dgap_case(cf.path, options.approximations)
    if isinstance(cf.spec.get("files"), dict) and "format" in cf.spec["files"]:    # PhotoModeler, DBAT
        from snoop.io.closerange import read_closerange_bundle
        return read_closerange_bundle(cf.path, options.approximations)
    from snoop.io.keys import check_dgap_case_toml
    check_dgap_case_toml(cf.path, cf.text, cf.spec)
    cfg = cf.spec.get("files", {}).get("cfg") if isinstance(cf.spec.get("files"), dict) else None
    if not cfg or not isinstance(cfg, str):
        raise InputError(cf.path, None, "[files] needs 'cfg' (the DGAP project file) or 'format' "
                                        "(photomodeler, dbat) for model 'bundle'")
    return read_dgap_case(cf.directory / cfg, options.approximations)


def _bundle_inputs(cf: CaseFile) -> list:
    """The files a bundle case reads (:attr:`ModelPlugin.inputs`): a PhotoModeler or DBAT
    project's (:func:`snoop.io.closerange.input_files`), or those a DGAP ``.cfg`` names
    next to it."""
    files = cf.spec.get("files") if not cf.is_project_file and isinstance(cf.spec, dict) else None
    if isinstance(files, dict) and "format" in files:
        from snoop.io.closerange import input_files
        return input_files(cf.path)
    cfg = cf.path if cf.is_project_file else (cf.directory / files["cfg"] if isinstance(files, dict)
                                              and isinstance(files.get("cfg"), str) else None)
    if cfg is None:
        return []
    from snoop.io.dgap import STOP, Tokens
    try:
        items = [tok for tok, _ in Tokens(cfg).items]
    except (InputError, OSError):
        return []
    items = items[:items.index(STOP)] if STOP in items else items      # keyword, file name, ...
    return [cfg] + [cfg.parent / name for name in items[1::2]]


def _read_network(cf: CaseFile, options: ReadOptions):
    from snoop.io.network import read_gama_case, read_network_case
    if cf.is_project_file:
        return read_gama_case(cf.path)
    return read_network_case(cf.directory, cf.spec, cf.path, cf.text)


def check_detach_format(fmt: str) -> None:
    """UsageError unless ``fmt`` makes distinct new numbers from {k} and {point}."""
    try:
        a, b = fmt.format(k=1, point="221"), fmt.format(k=2, point="221")
    except (KeyError, IndexError, ValueError) as exc:
        raise UsageError(f"--detach-format {fmt!r}: not a format with {{k}} and {{point}} ({exc})") from None
    if a == b or a == "221":
        raise UsageError(f"--detach-format {fmt!r} must use {{k}} so that new numbers differ")


PLUGINS = {p.model_type: p for p in (
    ModelPlugin("planar-block", "planar independent-model block (PAT-M 4)", _read_planar,
                "snoop.models.planar:PlanarBlockModel", "snoop.io.planar:write_planar_case",
                "snoop.output.planar:PlanarPresenter", "snoop.synthetic.planar:planar_sample"),
    ModelPlugin("bundle", "bundle block (DGAP / PAT-B)", _read_bundle, "snoop.models.bundle:BundleBlockModel",
                "snoop.io.closerange:write_bundle_case", "snoop.output.bundle:BundlePresenter",
                "snoop.synthetic.aerial:bundle_sample", project_suffixes=(".cfg", ".prj"),
                inputs=_bundle_inputs),
    ModelPlugin("linear", "linear Gauss-Markov model l + v = A x (Python API)", None,
                "snoop.models.linear:LinearModel.from_case", None, "snoop.output.presenter:Presenter",
                "snoop.synthetic.linear:linear_sample"),
    ModelPlugin("network", "geodetic network: levelling, 2-D/3-D terrestrial, GNSS (GNU Gama's gama-local XML)",
                _read_network, "snoop.models.network:NetworkModel", "snoop.io.network:write_network_case",
                "snoop.output.network:NetworkPresenter", "snoop.synthetic.network:network_sample",
                project_suffixes=(".gkf",)),
)}


def plugin(model_type: str) -> ModelPlugin:
    try:
        return PLUGINS[model_type]
    except KeyError:
        raise ValueError(f"no model type {model_type!r} (known: {', '.join(PLUGINS)})") from None


# the modules the readers above import when they first read a case
_READER_MODULES = ("snoop.io.planar", "snoop.io.dgap", "snoop.io.closerange", "snoop.io.network")


def load_plugins() -> None:
    """Import every plug-in's reader, model, writer and presenter now, not on first use:
    for a worker's fork server, so that every worker starts with them imported."""
    for name in _READER_MODULES:
        importlib.import_module(name)
    for p in PLUGINS.values():
        p.build, p.write, p.presenter       # noqa: B018 (resolved on access)


def readable_types() -> list:
    return [t for t, p in PLUGINS.items() if p.read is not None]


def project_suffixes() -> dict:
    return {s: t for t, p in PLUGINS.items() for s in p.project_suffixes}


def input_files(cf: CaseFile) -> list:
    """The files the located case ``cf`` reads beyond its directory and the files its
    case.toml names in [files] (:attr:`ModelPlugin.inputs`; may include those too)."""
    inputs = plugin(cf.model_type).inputs
    return list(inputs(cf)) if inputs is not None else []


def read_case(path, options: ReadOptions | None = None):
    """Read the case at ``path`` (a case directory, its case.toml, or a project file)."""
    cf = locate_case(path, readable_types(), project_suffixes())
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


def adjust_case(case, options: AdjustOptions | None = None) -> tuple[object, AdjustmentResult]:
    """Build and adjust ``case``: (functional model, AdjustmentResult)."""
    from snoop.adjust import adjust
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


__all__ = ["ModelPlugin", "ReadOptions", "PLUGINS", "plugin", "input_files", "read_case", "build_model",
           "presenter_for", "write_case", "adjust_case", "screen"]      # and LinearCase, resolved lazily
