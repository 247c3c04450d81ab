"""Number formats shared by the outputs."""
from __future__ import annotations

import math


def fmt(x, digits: int = 3) -> str:
    """``x`` with ``digits`` decimals; "-" for None, nan and inf."""
    if x is None:
        return "-"
    try:
        if not math.isfinite(x):
            return "-"
    except TypeError:
        return str(x)
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text      # no "-0.000"


def fmt_with_sigma(value, sigma, least: int = 2) -> str:
    """``value +- sigma`` with as many decimals as show two significant digits of the
    sigma, at least ``least`` (3.40 +- 0.12; 0.00123 +- 0.00040 where 2 decimals would
    print 0.00 +- 0.00)."""
    digits = least
    try:
        if sigma is not None and math.isfinite(sigma) and sigma > 0:
            digits = max(least, 1 - math.floor(math.log10(sigma)))
    except (TypeError, ValueError):
        pass
    return f"{fmt(value, digits)} +- {fmt(sigma, digits)}"


def fmt_like_sigma(value, sigma, least: int = 2) -> str:
    """``value`` with the decimals of :func:`fmt_with_sigma` (two significant digits of
    ``sigma``, at least ``least``): "0.000123" where 2 decimals would print "0.00"."""
    return fmt_with_sigma(value, sigma, least).split(" +- ")[0]


def display_scale_of(model, kind) -> tuple:
    """(factor, unit) in which outputs show lengths of observations of ``kind`` (v,
    nabla, MDB): the model's ``display_scales`` for that kind, else its
    ``display_scale``. Bundle blocks: image points in pixels for pixel projects (DBAT,
    PhotoModeler, DGAP CCD cameras) or micrometres, control coordinates in the object
    unit (m)."""
    scales = getattr(model, "display_scales", None) or {}
    found = scales.get(kind)
    if found is None:
        found = {str(k): v for k, v in scales.items()}.get(str(kind))
    return found if found is not None else getattr(model, "display_scale", (1.0, ""))


display_scale = display_scale_of       # the one helper, under both names


def sigma0_scale(model) -> tuple:
    """(factor, unit) in which outputs show sigma0, a priori and a posteriori: the
    model's ``sigma0_scale``, the unit of the case's own sigma0. A bundle block weighs its
    image points in metres of the image plane, so its sigma0 is a length there: shown in
    the display unit of image points (px for pixel projects: a DBAT case's ``sigma0 =
    1.0`` reads 1 px; um otherwise). Every other model's sigma0 is the number its case
    gives (factor 1, no unit)."""
    return tuple(getattr(model, "sigma0_scale", (1.0, "")))


class ScaledColumns:
    """Length columns of one table whose rows may be of different kinds: a unit shared
    by all rows goes into the header ("MDB [um]"), otherwise every value carries its own
    ("0.512 m", "12.300 um")."""

    def __init__(self, model, kinds):
        self._scales = {str(k): display_scale_of(model, k) for k in kinds}
        units = {unit for _, unit in self._scales.values()}
        self.common = units.pop() if len(units) == 1 else None
        self._model = model

    def header(self, column: str) -> str:
        """The column's header for rich tables (the brackets escaped: rich would read
        "[m]" as markup and drop it)."""
        return f"{column} \\[{self.common}]" if self.common else column

    def value(self, kind, x, digits: int = 3) -> str:
        factor, unit = self._scales.get(str(kind)) or display_scale_of(self._model, kind)
        text = fmt(None if x is None else factor * x, digits)
        return text if self.common is not None or not unit or text == "-" else f"{text} {unit}"
