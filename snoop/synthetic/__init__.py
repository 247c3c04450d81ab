"""Synthetic blocks for tests and benchmarks, and the small sample cases (one planted
gross error each) that the registry's contract tests screen for every model type."""
from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class Sample:
    """A small case and the (kind, group, point) of its planted blunder(s)."""

    case: object
    blunders: set
