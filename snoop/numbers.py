"""sigma0 as numbers are shown: in the unit of the case's sigma0 and beside its a priori
value. Pure (no numpy), below the layers that write text: the screening's verdict line
and every output use the same rules."""
from __future__ import annotations

import math


def sigma0_text(sigma0, scale=(1.0, ""), spec: str = ".4g") -> str:
    """``sigma0`` in the unit of ``scale`` (:func:`sigma0_scale`): "1.179 px", "0.1056";
    "-" for None and nan."""
    factor, unit = scale
    try:
        if sigma0 is None or not math.isfinite(sigma0):
            return "-"
    except TypeError:
        return str(sigma0)
    text = format(factor * sigma0, spec)
    return f"{text} {unit}" if unit else text


def sigma0_ratio(sigma0, prior) -> float | None:
    """sigma0 a posteriori / a priori (the factor by which the a priori sigmas are off;
    DBAT's sigma0), None when either is missing or the prior is not positive."""
    try:
        if sigma0 is None or prior is None or not (math.isfinite(sigma0) and math.isfinite(prior)) or prior <= 0:
            return None
    except TypeError:
        return None
    return sigma0 / prior
