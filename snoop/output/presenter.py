"""How the outputs show one family of functional models: the model-specific part of the
JSON, the model's own listing, its per-run listing and flags in reports, and its
overview figure. The registry (:mod:`snoop.registry`) gives every model type its
presenter; the base class shows nothing model-specific, so a new model works with
every output before it has a presenter of its own.
"""
from __future__ import annotations

from dataclasses import dataclass, field


def critical_w(settings=None, alpha: float | None = None) -> float:
    """The critical |w| above which a run's view marks an observation as suspect: at the
    run's per-test level ``alpha`` (the level the screening decided that run at:
    ``--alpha0``, capped by ``--familywise``), else at ``settings.alpha0`` (the
    :class:`~snoop.screening.ScreenSettings` of the screening), else at the default
    alpha0."""
    from snoop.statistics import BMethod, normal_critical
    if alpha is None:
        alpha = settings.alpha0 if settings is not None else BMethod().alpha0
    return float(normal_critical(alpha))


@dataclass
class ReportSection:
    """A section of the report that only the model knows how to show: ``blocks`` are
    paragraphs (str), tables ``("table", title, headers, rows)`` and figures
    ``("figure", file name, PNG bytes, caption)``."""

    title: str
    anchor: str
    blocks: list = field(default_factory=list)


@dataclass
class SvgFigure:
    """A figure drawn as SVG text (put into the report's page as it is, and beside
    report.md as the file ``name``)."""

    name: str
    svg: str
    caption: str


@dataclass
class RunView:
    """What a report shows of one run in the model's own terms, built once per run:
    the listing text (None: the model has none per run), the units its listing flags
    as ``(kind, group, point, components)`` (PAT-M's CHV digits) and its check values."""

    listing: str | None = None
    flagged: list = field(default_factory=list)
    check_values: tuple | None = None


class Presenter:
    """The defaults: no model-specific JSON, listing or figure."""

    def model_json(self, model, result) -> dict:
        """Keys added to the JSON's ``final`` (``points``, ``stations``, ...)."""
        return {}

    def observation_fields(self, model, result) -> list | None:
        """Per observation row, fields added to (or replacing) its JSON OBSERVATION
        record (``from``, ``to``, ``line``, ...); None: nothing added."""
        return None

    def elimination_fields(self, model, elimination) -> dict:
        """Fields added to the JSON ELIMINATION record of ``elimination`` (``model``: the
        final functional model of the screening)."""
        return {}

    def adjust_tables(self, model, result) -> list:
        """Rich tables that ``snoop adjust`` prints after its generic ones (the adjusted
        points of a network, ...); none by default."""
        return []

    def listing(self, model, result) -> str | None:
        """The model's full listing of one adjustment (``snoop adjust --listing``)."""
        return None

    def gama_listing(self, model, result) -> str | None:
        """The observations in GNU Gama's conventions beside snoop's (``snoop adjust
        --gama``); None for models that do not come from Gama."""
        return None

    def overview_caption(self, title: str, clean: bool, settings=None, alpha: float | None = None) -> str:
        """The caption of the overview figure in reports."""
        return (f"Block overview, {title}. Grey: model outlines (convex hull of each model's points); blue arrows: "
                f"residuals to scale (PAT-M: adjusted = transformed + v); orange: CHV flags of this run; red circles: "
                f"{'eliminated (kept out)' if clean else 'eliminated after this run'}.")

    def run_view(self, model, result, title: str, settings=None, alpha: float | None = None) -> RunView:
        """The view of one run; ``settings``: the screening's ScreenSettings, ``alpha``:
        the run's per-test level (:func:`critical_w`: what its flags are measured
        against)."""
        return RunView()

    def run_listing_text(self) -> str | None:
        """What the report says of the listing of :meth:`run_view` (one phrase, "PAT-M 4
        listing of every adjustment run ..."); None: the model has no listing per run,
        and the report says none."""
        return None

    def overview(self, model, result, title: str, flagged=(), eliminated=(), settings=None,
                 alpha: float | None = None):
        """A matplotlib Figure of the run (residuals to scale), or None; ``settings`` and
        ``alpha`` as for :meth:`run_view`."""
        return None

    def plan(self, sr):
        """A plan of the whole block for the report's figures, as an SVG figure
        (:class:`SvgFigure`), or None: what a model without a per-run overview shows of
        its geometry (a bundle block: the images and points, eliminations marked)."""
        return None

    def figures(self, model, result) -> list:
        """The model's own figures of the clean solution for reports: [(file name,
        matplotlib Figure, caption)]; none by default."""
        return []

    def report_sections(self, sr) -> list:
        """The model's own sections of the report of screening ``sr`` (its clean run):
        :class:`ReportSection` records, after the figures; none by default."""
        return []
