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
