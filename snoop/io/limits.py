"""Plausible ranges of the numbers in input files, and the length limits of lines and
fields, defined once for every reader.

A number outside the range of its field is bad input (exit 2), reported as
``file:line: field 'X': 1e+308 is outside the plausible range of a coordinate
(|X| < 1e+08 m)``. The ranges are wide on purpose: they must never reject real data,
only numbers no survey can contain, which would otherwise end in overflow, in lost
precision or in a misleading "not determined" far from the cause.

What real data contains, and why the limits are where they are:

* coordinates (ground, object, model, projection centres): UTM northings reach 1e7 m
  on the southern hemisphere (false northing 10 000 km), German UTM eastings are
  written with the zone in front (32 512 345 m), geocentric coordinates are 6.4e6 m,
  Schneider's block lies at 770 000 m: |X| < 1e8 m (in the file's length unit); the
  same for lengths (distances, height differences, GNSS vectors, instrument heights:
  the longest baseline is shorter than the Earth's diameter, 1.3e7 m);
* standard deviations and sigma0: 1e-12 <= s < 1e6 in the file's unit (DGAP's sigmas
  below smin or above smax are not standard deviations but states, fixed or free, and
  are not range-checked);
* angles: a few turns at most; 10 full turns, |a| < 4000 gon = 3600 deg = 20 pi rad;
* image coordinates: metric |x| < 1 m (the largest aerial format is 230 mm; a value
  beyond 1 m is a wrong scale factor), pixel coordinates |x| < 1e6 px (sensors have
  up to about 1e5 columns); camera constants 0.1 mm <= |c| < 1e5 mm (a phone 2 mm, a
  satellite camera 13 m); pixel sizes 1e-3 um <= s < 1e4 um.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from snoop.errors import InputError

# -- lengths of lines and fields (characters) -------------------------------------------
MAX_LINE_LENGTH = 10_000        # a line of a text input file (CSV row, DGAP record, TOML line)
MAX_FIELD_LENGTH = 1_000        # one CSV field or DGAP token (an id, a number, a code)


@dataclass(frozen=True)
class Range:
    """A plausible range: ``low <= value < high`` (of |value| when ``absolute``; no
    lower limit when ``low`` is None), in ``unit``; ``quantity`` names it in messages
    ("a coordinate")."""

    quantity: str
    low: float | None
    high: float
    unit: str = ""
    absolute: bool = False

    def describe(self, field_name: str, factor: float = 1.0, unit: str | None = None) -> str:
        """The range as a message shows it, e.g. ``|X| < 1e+08 m``; ``factor`` converts
        the limits to the file's unit (``unit``)."""
        unit = self.unit if unit is None else unit
        u = f" {unit}" if unit else ""
        name = f"|{field_name}|" if self.absolute else field_name
        if self.low is None:
            return f"{name} < {_g(self.high * factor)}{u}"
        return f"{_g(self.low * factor)} <= {name} < {_g(self.high * factor)}{u}"

    def contains(self, value: float, factor: float = 1.0) -> bool:
        v = abs(value) if self.absolute else value
        if not math.isfinite(v) or not v < self.high * factor:
            return False
        return self.low is None or v >= self.low * factor

    def check(self, path, line, field_name: str, value: float, factor: float = 1.0, unit: str | None = None,
              hint: str = "") -> float:
        """``value`` if it is in the range (limits times ``factor``: the file's unit),
        else InputError naming the field, the value and the range."""
        if not self.contains(value, factor):
            raise InputError(path, line, f"field '{field_name}': {_g(value)} is outside the plausible range of "
                                         f"{self.quantity} ({self.describe(field_name, factor, unit)})" + hint)
        return value


def _g(x: float) -> str:
    return f"{x:g}"


# -- the ranges ----------------------------------------------------------------------------
COORDINATE = Range("a coordinate", None, 1e8, "m", absolute=True)
LENGTH = Range("a length", None, 1e8, "m", absolute=True)        # distances, height differences, vectors
SIGMA = Range("a standard deviation", 1e-12, 1e6)
SIGMA0 = Range("sigma0", 1e-12, 1e6)
ANGLE_LIMIT_GON = 4000.0         # 10 full turns
ANGLE = Range("an angle", None, ANGLE_LIMIT_GON, "gon", absolute=True)
IMAGE_COORDINATE = Range("a metric image coordinate", None, 1.0, "m", absolute=True)
PIXEL_COORDINATE = Range("a pixel coordinate", None, 1e6, "px", absolute=True)
CAMERA_CONSTANT = Range("a camera constant", 0.1, 1e5, "mm", absolute=True)
PRINCIPAL_POINT = Range("a principal point or image format", None, 1e3, "mm", absolute=True)
PIXEL_SIZE = Range("a pixel size", 1e-3, 1e4, "um")
PIXEL_COUNT = Range("a number of pixels", 1, 1e6)
SCALE_FACTOR = Range("a scale factor", 1e-12, 1e6)
QUATERNION = Range("a quaternion element", None, 1e6, absolute=True)
ROTATION_ELEMENT = Range("a rotation matrix element", None, 1.0 + 1e-5, absolute=True)
WEIGHT = Range("a weight", 1e-30, 1e30)


# -- numbers as files write them -------------------------------------------------------------
_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?\d+", re.ASCII)
_NOT_FINITE = ("nan", "inf", "infinity")


def parse_number(text: str, words: bool = True) -> float | None:
    """The value of a decimal number as input files write it (``12``, ``-1.5``, ``.5``,
    ``1e-3``; ``nan`` and ``inf`` too, which the caller rejects as not finite, unless
    ``words`` is False), or None. Stricter than ``float``, which also takes ``1_000``
    and non-ASCII digits: a number a reader does not recognise is an error, never a
    guess. :func:`snoop.io.fields.number` is the rule every reader follows."""
    text = text.strip()
    if _DECIMAL.fullmatch(text) or (words and text.lower().lstrip("+-") in _NOT_FINITE):
        return float(text)
    return None


def parse_integer(text: str) -> int | None:
    """The value of a whole number in ASCII digits, or None (see :func:`parse_number`)."""
    text = text.strip()
    return int(text) if _INTEGER.fullmatch(text) else None


def as_float(value) -> float | None:
    """A TOML number as a float (an integer too large for a float is inf: tomllib's
    integers have no limit), None for anything else (a string, a boolean)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def check_length(path, line, field_name: str, text: str) -> str:
    """``text`` unless it is longer than MAX_FIELD_LENGTH characters."""
    if len(text) > MAX_FIELD_LENGTH:
        raise InputError(path, line, f"field '{field_name}': {len(text)} characters, more than the limit of "
                                     f"{MAX_FIELD_LENGTH} for a field")
    return text
