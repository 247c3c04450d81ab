"""The model registry: for every model type, how its cases are read and written, which
functional model adjusts them, how the outputs present them, and a small sample case
for the contract tests. Adding a functional model means adding its own modules
(data, io, model, presenter) and one :class:`ModelPlugin` here; nothing else changes.

The top-level entry points :func:`read_case`, :func:`adjust_case` and :func:`screen`
(also as ``snoop.read_case``, ``snoop.adjust_case``, ``snoop.screen``) wire a case to
its plug-in.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from snoop.adjust import AdjustmentResult, AdjustOptions, adjust
from snoop.data.linear import LinearCase
from snoop.errors import InputError, UsageError
from snoop.io.case import CaseFile, locate_case
from snoop.io.closerange import read_closerange_bundle, write_bundle_case
from snoop.io.dgap import read_dgap_case
from snoop.io.network import read_gama_case, read_network_case, write_network_case
from snoop.io.planar import read_planar_case, write_planar_case
from snoop.models.bundle import BundleBlockModel
from snoop.models.linear import LinearModel
from snoop.models.network import NetworkModel
from snoop.models.planar import PlanarBlockModel
from snoop.output.bundle import BundlePresenter
from snoop.output.network import NetworkPresenter
from snoop.output.planar import PlanarPresenter
from snoop.output.presenter import Presenter
from snoop.screening import ScreeningResult, ScreenSettings
from snoop.screening import screen as screen_loop
from snoop.synthetic.aerial import bundle_sample
from snoop.synthetic.linear import linear_sample
from snoop.synthetic.network import network_sample
from snoop.synthetic.planar import planar_sample


@dataclass(frozen=True)
class ReadOptions:
    """Options that change how a case is read (``--approximations``, ``--detach-format``)."""

    approximations: str | None = None   # bundle: "given", "auto", None (auto where the EO file lacks them)
    detach_format: str | None = None    # planar: new number of a detached tie, "{k}{point:0>6}"


@dataclass(frozen=True)
class ModelPlugin:
    """Everything snoop knows about one model type."""

    model_type: str
    description: str
    read: Callable | None               # (CaseFile, ReadOptions) -> case; None: Python API only
    build: Callable                     # case -> FunctionalModel
    write: Callable | None              # (case, directory) -> path of the written case
    presenter: Presenter
    sample: Callable                    # directory -> snoop.synthetic.Sample (contract tests)
    project_suffixes: tuple = ()        # project files that are cases on their own


def _read_planar(cf: CaseFile, options: ReadOptions):
    if cf.is_project_file:
        raise InputError(cf.path, None, "a planar block needs a case.toml")
    case = read_planar_case(cf.directory, cf.spec, cf.path, cf.text)
    if options.detach_format:
        check_detach_format(options.detach_format)
        case.detach_format = options.detach_format
    return case


def _read_bundle(cf: CaseFile, options: ReadOptions):
    if cf.is_project_file:
        return read_dgap_case(cf.path, options.approximations)
    if isinstance(cf.spec.get("files"), dict) and "format" in cf.spec["files"]:    # PhotoModeler, DBAT
        return read_closerange_bundle(cf.path, options.approximations)
    cfg = cf.spec.get("files", {}).get("cfg") if isinstance(cf.spec.get("files"), dict) else None
    if not cfg or not isinstance(cfg, str):
        raise InputError(cf.path, None, "[files] needs 'cfg' (the DGAP project file) or 'format' "
                                        "(photomodeler, dbat) for model 'bundle'")
    return read_dgap_case(cf.directory / cfg, options.approximations)


def _read_network(cf: CaseFile, options: ReadOptions):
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
    ModelPlugin("planar-block", "planar independent-model block (PAT-M 4)", _read_planar, PlanarBlockModel,
                write_planar_case, PlanarPresenter(), planar_sample),
    ModelPlugin("bundle", "bundle block (DGAP / PAT-B)", _read_bundle, BundleBlockModel, write_bundle_case,
                BundlePresenter(), bundle_sample, project_suffixes=(".cfg", ".prj")),
    ModelPlugin("linear", "linear Gauss-Markov model l + v = A x (Python API)", None, LinearModel.from_case,
                None, Presenter(), linear_sample),
    ModelPlugin("network", "geodetic network: levelling, 2-D/3-D terrestrial, GNSS (GNU Gama's gama-local XML)",
                _read_network, NetworkModel, write_network_case, NetworkPresenter(), network_sample,
                project_suffixes=(".gkf",)),
)}


def plugin(model_type: str) -> ModelPlugin:
    try:
        return PLUGINS[model_type]
    except KeyError:
        raise ValueError(f"no model type {model_type!r} (known: {', '.join(PLUGINS)})") from None


def readable_types() -> list:
    return [t for t, p in PLUGINS.items() if p.read is not None]


def project_suffixes() -> dict:
    return {s: t for t, p in PLUGINS.items() for s in p.project_suffixes}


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
    model = build_model(case)
    return model, adjust(model, case.sigma0, options)


def screen(case, settings: ScreenSettings | None = None, options: AdjustOptions | None = None,
           progress: Callable | None = None) -> ScreeningResult:
    """Screen ``case`` (a case record or a path) for gross errors; ``progress``: see
    :mod:`snoop.screening.progress`."""
    if isinstance(case, (str, Path)):
        case = read_case(case)
    return screen_loop(case, settings, build_model=build_model, options=options, progress=progress)


__all__ = ["ModelPlugin", "ReadOptions", "PLUGINS", "plugin", "read_case", "build_model", "presenter_for",
           "write_case", "adjust_case", "screen", "LinearCase"]
