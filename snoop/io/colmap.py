"""COLMAP sparse models: the reader into a :class:`snoop.data.sfm.SfMCase` and the
writer of the cleaned model, numpy only.

A model directory (``sparse/0``) holds ``cameras``, ``images`` and ``points3D`` and,
from COLMAP 3.12 on, ``rigs`` and ``frames``, all in the text format (``.txt``) or
all in the binary one (``.bin``), as COLMAP writes them (``Reconstruction::WriteText``
and ``WriteBinary``; docs: colmap.github.io/format.html):

* text: ``#`` comment lines, one line per camera / rig / frame / 3-D point, two per
  image (the pose line, then the POINTS2D line ``X Y POINT3D_ID ...``, -1 for a 2-D
  point without a 3-D point); numbers as C++ streams them with precision 17;
* binary, little endian: a uint64 count, then the records. camera: uint32 id, int32
  model id, uint64 width, height, float64 params; image: uint32 id, float64 qw qx qy
  qz tx ty tz, uint32 camera id, the name NUL-terminated, uint64 number of 2-D points,
  each float64 x y and uint64 point3D id (2^64-1: none); point3D: uint64 id, float64
  x y z, uint8 r g b, float64 error, uint64 track length, each uint32 image id and
  uint32 2-D point index; rig: uint32 id, uint32 number of sensors, the reference
  sensor (int32 type, uint32 id), each other sensor (int32 type, uint32 id, uint8 has
  pose, then float64 qw qx qy qz tx ty tz when it has one); frame: uint32 id, uint32
  rig id, float64 rig_from_world qw qx qy qz tx ty tz, uint32 number of data ids, each
  int32 sensor type, uint32 sensor id, uint64 data id (an image id for a camera).

When a directory holds a complete model of both formats, the binary one is read (as
COLMAP does; a warning says so). A model with stray files of the other format is read
(a warning names them); a directory whose files make no complete model of one format
is an error, as is ``rigs`` without ``frames`` or the other way round.

Every bad input is an :class:`snoop.errors.InputError` naming the file and the line
(text) or ``byte N:`` (binary); nothing is ever modified. Rigs and frames are kept as
:class:`RigRecord` / :class:`FrameRecord` (the record as read plus its fields) and
written back identically.

The writer (:func:`write_colmap_model`) writes the cleaned model in COLMAP's own
layout and number format (an unchanged model comes out byte-identical to what COLMAP
writes for it): an eliminated observation (``case.removed``) becomes POINT3D_ID -1 in
its image and leaves its point's track; a 3-D point that lost observations and is left
with fewer than two is deleted (its other 2-D points get -1). Points that had fewer than
two observations in the input are written as read.

``case.toml`` of a COLMAP case (:func:`read_colmap_case`)::

    [case]
    model = "sfm"
    name = "..."                     # optional
    [files]
    format = "colmap"
    model = "sparse/0"               # the model directory, relative to the case.toml
    [stochastic]
    image_sigma_px = 1.0             # a priori sigma of an image coordinate, px
    [camera]
    refine_principal_point = false
    refine_intrinsics = true
    [datum]
    gauge_images = ["a.jpg", "b.jpg"]   # optional: the two images that hold the gauge
"""
from __future__ import annotations

import math
import struct
import tomllib
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path

import numpy as np

from snoop.data.sfm import SfMCamera, SfMCase, SfMImage
from snoop.errors import InputError, UsageError
from snoop.geometry.colmap_cameras import CAMERA_MODELS, CAMERA_MODELS_BY_ID, SUPPORTED
from snoop.io.case import parse_toml
from snoop.io.fields import number, plain
from snoop.io.keys import COLMAP_CASE_TOML, check_case_toml, check_tables, did_you_mean, key_line, table_line
from snoop.io.text import read_text

KINDS = ("cameras", "images", "points3D")
RIG_KINDS = ("rigs", "frames")
SUFFIXES = {"text": ".txt", "binary": ".bin"}
FORMATS = tuple(SUFFIXES)
NO_POINT3D = 2 ** 64 - 1            # POINT3D_ID of a 2-D point without a 3-D point (binary; -1 in text)
UINT32_MAX = 2 ** 32 - 1
INT64_MAX = 2 ** 63 - 1
QUATERNION_TOLERANCE = 1e-6         # |norm - 1| up to which a quaternion is normalised; beyond, an error
LISTED = 10                         # ids a note names
SENSOR_TYPES = {"INVALID": -1, "CAMERA": 0, "IMU": 1}
SENSOR_NAMES = {v: k for k, v in SENSOR_TYPES.items()}
IMAGE_FIELDS = ("IMAGE_ID", "QW", "QX", "QY", "QZ", "TX", "TY", "TZ", "CAMERA_ID", "NAME")
POINT_FIELDS = ("POINT3D_ID", "X", "Y", "Z", "R", "G", "B", "ERROR")

_COUNT = struct.Struct("<Q")
_CAMERA = struct.Struct("<IiQQ")            # 24 bytes, then the params
_IMAGE = struct.Struct("<I7dI")             # 64 bytes, then the name, NUL, uint64 and the 2-D points
_POINT = struct.Struct("<Q3d3BdQ")          # 51 bytes, then the track
_POSE = struct.Struct("<7d")
_RIG = struct.Struct("<II")
_SENSOR = struct.Struct("<iI")
_FRAME = struct.Struct("<II7dI")            # 68 bytes, then the data ids
_POINT2D = np.dtype([("x", "<f8"), ("y", "<f8"), ("id", "<u8")])
_POINT_HEAD = np.dtype([("id", "<u8"), ("xyz", "<f8", 3), ("rgb", "u1", 3), ("error", "<f8"), ("n", "<u8")])
_TRACK = np.dtype([("image", "<u4"), ("point2d", "<u4")])
_DATA_ID = np.dtype([("type", "<i4"), ("sensor", "<u4"), ("id", "<u8")])
assert _POINT_HEAD.itemsize == _POINT.size == 51

_TEXT_HEADERS = {
    "cameras": ("# Camera list with one line of data per camera:\n"
                "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                "# Number of cameras: {n}\n"),
    "images": ("# Image list with two lines of data per image:\n"
               "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
               "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
               "# Number of images: {n}, mean observations per image: {mean}\n"),
    "points3D": ("# 3D point list with one line of data per point:\n"
                 "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
                 "# Number of points: {n}, mean track length: {mean}\n"),
    "rigs": ("# Rig calib list with one line of data per calib:\n"
             "#   RIG_ID, NUM_SENSORS, REF_SENSOR_TYPE, REF_SENSOR_ID, SENSORS[] as (SENSOR_TYPE, SENSOR_ID, "
             "HAS_POSE, [QW, QX, QY, QZ, TX, TY, TZ])\n"
             "# Number of rigs: {n}\n"),
    "frames": ("# Frame list with one line of data per frame:\n"
               "#   FRAME_ID, RIG_ID, RIG_FROM_WORLD[QW, QX, QY, QZ, TX, TY, TZ], NUM_DATA_IDS, DATA_IDS[] as "
               "(SENSOR_TYPE, SENSOR_ID, DATA_ID)\n"
               "# Number of frames: {n}\n"),
}


# -- records kept as read ---------------------------------------------------------------------
@dataclass(frozen=True)
class RigRecord:
    """A rig as read: ``raw`` (the text line or the binary record, written back as it is
    when the model is written in its own format), ``rig_id`` and ``sensors``: (type
    name, sensor id, sensor_from_rig as (qw, qx, qy, qz, tx, ty, tz) or None), the
    reference sensor first (no pose); ``source``: (file, line or byte offset)."""

    raw: str | bytes
    rig_id: int
    sensors: tuple
    source: tuple = field(default=("", None), compare=False)


@dataclass(frozen=True)
class FrameRecord:
    """A frame as read: ``raw`` as :class:`RigRecord`, ``frame_id``, ``rig_id``,
    ``rig_from_world`` (qw, qx, qy, qz, tx, ty, tz) and ``data_ids``: (sensor type name,
    sensor id, data id); for a camera the data id is an image id."""

    raw: str | bytes
    frame_id: int
    rig_id: int
    rig_from_world: tuple
    data_ids: tuple
    source: tuple = field(default=("", None), compare=False)

    @property
    def image_ids(self) -> tuple:
        return tuple(d for t, _, d in self.data_ids if t == "CAMERA")


@dataclass
class _Origin:
    """What the writer needs beyond the SfMCase: the tracks in file order (``track_obs``:
    the observation of each track element, points in file order, each point's elements
    in its track's order), and the quaternions as read where they were normalised."""

    track_obs: np.ndarray
    raw_qvec: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)


class _At(int):
    """A byte offset in a binary file (a plain int is a line of a text file)."""


def _error(path, at, message: str) -> InputError:
    if isinstance(at, _At):
        return InputError(path, None, f"byte {int(at)}: {message}")
    return InputError(path, at, message)


def _source(path, at) -> tuple:
    return (str(path), None if at is None else int(at))


def _plural(n: int, word: str, plural: str | None = None) -> str:
    return f"{n} {word if n == 1 else (plural or word + 's')}"


def _listed(items, limit: int = LISTED) -> str:
    items = [str(i) for i in items]
    more = f" and {len(items) - limit} more" if len(items) > limit else ""
    return ", ".join(items[:limit]) + more


# -- the files of a model ----------------------------------------------------------------------
def model_files(model_dir) -> tuple[str, dict, list]:
    """(format "text" or "binary", kind -> path of the model's files, warnings) of a
    COLMAP model directory; InputError when it is no complete model of one format."""
    d = Path(model_dir)
    if not d.exists():
        raise InputError(d, None, "no such directory (want a COLMAP sparse model directory, e.g. sparse/0)")
    if not d.is_dir():
        raise InputError(d, None, "not a directory (want a COLMAP sparse model directory with cameras, images "
                                  "and points3D .txt or .bin files)")
    have = {fmt: [k for k in KINDS + RIG_KINDS if (d / (k + suf)).is_file()] for fmt, suf in SUFFIXES.items()}
    complete = [fmt for fmt in ("binary", "text") if all(k in have[fmt] for k in KINDS)]
    found = [k + SUFFIXES[fmt] for fmt in FORMATS for k in have[fmt]]
    if not complete:
        if have["text"] and have["binary"]:
            raise InputError(d, None, f"mixed text and binary model files ({', '.join(found)}): a COLMAP model is "
                                      "all .txt or all .bin files (cameras, images, points3D)")
        fmt = "text" if have["text"] else "binary" if have["binary"] else None
        if fmt is None:
            raise InputError(d, None, "no COLMAP model here: want cameras, images and points3D as .txt or .bin "
                                      "files")
        missing = [k + SUFFIXES[fmt] for k in KINDS if k not in have[fmt]]
        raise InputError(d / missing[0], None, f"file not found (a COLMAP {fmt} model needs "
                                               f"{', '.join(k + SUFFIXES[fmt] for k in KINDS)}; missing: "
                                               f"{', '.join(missing)})")
    fmt = complete[0]
    other = "text" if fmt == "binary" else "binary"
    suf = SUFFIXES[fmt]
    warnings = []
    if len(complete) == 2:
        warnings.append(f"{d}: both a binary and a text model; the binary files were read (as COLMAP reads them)")
    rigs = [k for k in RIG_KINDS if k in have[fmt]]
    if len(rigs) == 1:
        lacking = next(k for k in RIG_KINDS if k not in rigs)
        raise InputError(d / (lacking + suf), None, f"file not found: {rigs[0]}{suf} needs {lacking}{suf} "
                                                    "(a COLMAP 3.12 model has both, an older one neither)")
    stray = [k + SUFFIXES[other] for k in have[other]]
    if not rigs and any(k in have[other] for k in RIG_KINDS) and len(complete) == 1:
        raise InputError(d, None, f"mixed text and binary model files ({', '.join(found)}): the {fmt} model has "
                                  f"no {'/'.join(k + suf for k in RIG_KINDS)}, the "
                                  f"{'/'.join(k + SUFFIXES[other] for k in RIG_KINDS if k in have[other])} "
                                  f"beside it are {other}")
    if stray and len(complete) == 1:
        warnings.append(f"{d}: {', '.join(stray)} ignored (the model is the {fmt} files)")
    files = {k: d / (k + suf) for k in KINDS + tuple(rigs)}
    return fmt, files, warnings


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror}") from None


def _text_lines(path: Path) -> list:
    """The lines of a model text file (split at LF, as COLMAP reads them; a CR before it
    is whitespace), UTF-8 with or without BOM."""
    data = _read_bytes(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(path, data.count(b"\n", 0, exc.start) + 1,
                         f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None
    if "\x00" in text:
        raise InputError(path, text.count("\n", 0, text.index("\x00")) + 1,
                         "not a text file (a NUL character): is it a binary model file named .txt?")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def _data_lines(lines):
    """(line number, stripped line) of every line that is not empty or a comment."""
    for no, line in enumerate(lines, 1):
        s = line.strip()
        if s and s[0] != "#":
            yield no, s


# -- fields ------------------------------------------------------------------------------------
def _int(path, at, what: str, tok: str, low: int = 0, high: int = INT64_MAX) -> int:
    try:
        if not plain(tok):
            raise ValueError
        v = int(tok)
    except ValueError:
        raise _error(path, at, f"{what}: '{tok}' is not an integer") from None
    if not low <= v <= high:
        raise _error(path, at, f"{what}: {v} is out of range ({low} to {high})")
    return v


def _float(path, at, what: str, tok: str, finite: bool = True) -> float:
    """A number field of a text file (:func:`snoop.io.fields.number`'s rule); with
    ``finite``, inf and nan are errors."""
    v = number(path, at, what, tok, finite=False)
    if finite and not math.isfinite(v):
        raise _error(path, at, f"{what}: {tok} is not a finite number")
    return v


def _bulk_floats(tokens: list, locate) -> np.ndarray:
    """float64 array of ``tokens``; on a bad one ``locate(k, reason)`` gives the error."""
    try:
        return np.fromiter(map(float, tokens), np.float64, len(tokens))
    except ValueError:
        for k, tok in enumerate(tokens):
            try:
                float(tok)
            except ValueError:
                raise locate(k, f"'{tok}' is not a number") from None
        raise


def _bulk_ints(tokens: list, locate) -> np.ndarray:
    try:
        return np.fromiter(map(int, tokens), np.int64, len(tokens))
    except (ValueError, OverflowError):
        for k, tok in enumerate(tokens):
            try:
                v = int(tok)
            except ValueError:
                raise locate(k, f"'{tok}' is not an integer") from None
            if not -2 ** 63 <= v <= INT64_MAX:
                raise locate(k, f"{tok} is out of range") from None
        raise


def _check_strict_tokens(path, no, tokens, describe) -> None:
    """InputError for the first token of a line that is not plain ASCII without '_'
    (float() and int() would take '1_000' or non-ASCII digits: :func:`snoop.io.fields.plain`)."""
    for k, tok in enumerate(tokens):
        if not plain(tok):
            raise _error(path, no, f"{describe(k)}: '{tok}' is not a number")


def _norm(q) -> float:
    return math.hypot(*(float(v) for v in q))         # no overflow for absurd values


def _quaternion(path, at, what: str, q: np.ndarray) -> tuple[np.ndarray, bool]:
    """(the unit quaternion, whether it was normalised); InputError when its norm is far from 1."""
    norm = _norm(q)
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise _error(path, at, f"{what}: the quaternion (QW, QX, QY, QZ) = ({', '.join(repr(float(v)) for v in q)}) "
                               f"has norm {norm:.9g}, not 1 (a rotation needs a unit quaternion)")
    if norm == 1.0:
        return q, False
    return q / norm, True


# -- cameras ---------------------------------------------------------------------------------------
def _camera(path, at, cid: int, info, width, height, params: np.ndarray, cameras: dict) -> None:
    if cid in cameras:
        first = cameras[cid].source[1]
        where = f"byte {first}" if isinstance(at, _At) else f"line {first}"
        raise _error(path, at, f"duplicate camera id {cid} (first at {where})")
    if info.name not in SUPPORTED:
        raise _error(path, at, f"camera {cid}: model {info.name} is not supported by snoop (supported: "
                               f"{', '.join(SUPPORTED)})")
    bad = np.flatnonzero(~np.isfinite(params))
    if len(bad):
        raise _error(path, at, f"camera {cid}: parameter {info.params[bad[0]]} is {params[bad[0]]} (want a finite "
                               "number)")
    if width < 1 or height < 1:
        raise _error(path, at, f"camera {cid}: image size {width} x {height} px (want positive WIDTH and HEIGHT)")
    cameras[cid] = SfMCamera(cid, info.name, int(width), int(height), params, _source(path, at))


def _unknown_model(name) -> str:
    guess = did_you_mean(str(name), CAMERA_MODELS)
    hint = f"; did you mean {guess}?" if guess else ""
    return f"unknown camera model '{name}' (COLMAP's models: {', '.join(CAMERA_MODELS)}){hint}"


def _cameras_text(path: Path) -> dict:
    cameras: dict = {}
    for no, s in _data_lines(_text_lines(path)):
        t = s.split()
        if len(t) < 4:
            raise _error(path, no, f"want CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got {_plural(len(t), 'field')}")
        cid = _int(path, no, "CAMERA_ID", t[0], 0, UINT32_MAX)
        info = CAMERA_MODELS.get(t[1])
        if info is None:
            raise _error(path, no, f"camera {cid}: {_unknown_model(t[1])}")
        width = _int(path, no, f"camera {cid}: WIDTH", t[2])
        height = _int(path, no, f"camera {cid}: HEIGHT", t[3])
        if len(t) - 4 != info.num_params:
            raise _error(path, no, f"camera {cid}: model {info.name} has {info.num_params} parameters "
                                   f"({', '.join(info.params)}), got {len(t) - 4}")
        params = np.array([_float(path, no, f"camera {cid}: parameter {p}", tok, finite=False)
                           for p, tok in zip(info.params, t[4:])], float)
        _camera(path, no, cid, info, width, height, params, cameras)
    return cameras


class _Buffer:
    """A binary model file with the checks of its records."""

    def __init__(self, path: Path):
        self.path = path
        self.buf = _read_bytes(path)
        self.size = len(self.buf)

    def need(self, off: int, n: int, what: str) -> None:
        if off + n > self.size:
            raise _error(self.path, _At(off), f"truncated record of {what} (want {n} bytes, {self.size - off} left)")

    def count(self, kind: str) -> int:
        if self.size < 8:
            raise _error(self.path, _At(0), f"truncated file: want the 8-byte number of {kind}, "
                                            f"{_plural(self.size, 'byte')} in the file")
        return _COUNT.unpack_from(self.buf, 0)[0]

    def label(self, kind: str, off: int, fmt: str, i: int, n: int) -> str:
        """"image 7" when the id is there, else "image #3 of 12"."""
        width = struct.calcsize(fmt)
        if off + width <= self.size:
            return f"{kind} {struct.unpack_from(fmt, self.buf, off)[0]}"
        return f"{kind} #{i + 1} of {n}"

    def done(self, off: int, n: int, kind: str) -> None:
        if off != self.size:
            raise _error(self.path, _At(off), f"{_plural(self.size - off, 'byte')} after the last of the {n} {kind} "
                                              "the file announces (a damaged file?)")


def _cameras_binary(path: Path) -> dict:
    b = _Buffer(path)
    n = b.count("cameras")
    cameras: dict = {}
    off = 8
    for i in range(n):
        b.need(off, _CAMERA.size, b.label("camera", off, "<I", i, n))
        cid, mid, width, height = _CAMERA.unpack_from(b.buf, off)
        info = CAMERA_MODELS_BY_ID.get(mid)
        if info is None:
            known = ", ".join(f"{m.id} {m.name}" for m in CAMERA_MODELS_BY_ID.values())
            raise _error(path, _At(off + 4), f"camera {cid}: unknown camera model id {mid} (COLMAP's models: {known})")
        b.need(off + _CAMERA.size, 8 * info.num_params, f"camera {cid} ({info.name}: {info.num_params} parameters)")
        params = np.frombuffer(b.buf, "<f8", info.num_params, off + _CAMERA.size).astype(float)
        _camera(path, _At(off), cid, info, width, height, params, cameras)
        off += _CAMERA.size + 8 * info.num_params
    b.done(off, n, "cameras")
    return cameras


# -- images ------------------------------------------------------------------------------------------
@dataclass
class _Images:
    """The images of a file, as arrays in file order."""

    path: Path
    ids: list
    names: list
    camera_ids: list
    poses: np.ndarray           # (I, 7) qw qx qy qz tx ty tz as read
    at: list                    # the pose line / the record's offset
    points_at: list             # the POINTS2D line / the offset of the 2-D points
    counts: np.ndarray          # (I,) 2-D points per image
    xy: np.ndarray              # (M, 2) every 2-D point, images in file order
    point3d: np.ndarray         # (M,) int64, -1: none


def _images_text(path: Path) -> _Images:
    lines = _text_lines(path)
    heads, points = [], []
    i, n = 0, len(lines)
    while i < n:
        s = lines[i].strip()
        if not s or s[0] == "#":
            i += 1
            continue
        heads.append((i + 1, s))
        if i + 1 >= n:
            raise _error(path, i + 1, f"image {s.split()[0]}: its POINTS2D line is missing (end of file; an image "
                                      "takes two lines)")
        p = lines[i + 1].strip()
        if p.startswith("#"):
            raise _error(path, i + 2, f"image {s.split()[0]}: want its POINTS2D line (X Y POINT3D_ID ...), got a "
                                      "comment")
        points.append((i + 2, p))
        i += 2
    ids, names, cams, poses, at = [], [], [], [], []
    for no, s in heads:
        t = s.split(None, 9)
        if len(t) < 10:
            raise _error(path, no, f"want {' '.join(IMAGE_FIELDS)}, got {_plural(len(t), 'field')}")
        iid = _int(path, no, "IMAGE_ID", t[0], 0, UINT32_MAX)
        poses.append([_float(path, no, f"image {iid}: {IMAGE_FIELDS[k]}", t[k]) for k in range(1, 8)])
        cams.append(_int(path, no, f"image {iid}: CAMERA_ID", t[8], 0, UINT32_MAX))
        ids.append(iid)
        names.append(t[9])
        at.append(no)
    rows = [p.split() for _, p in points]
    lens = np.fromiter(map(len, rows), np.int64, len(rows))
    bad = np.flatnonzero(lens % 3)
    if len(bad):
        k = int(bad[0])
        raise _error(path, points[k][0], f"image {ids[k]}: want POINTS2D as X Y POINT3D_ID triples, got "
                                         f"{_plural(int(lens[k]), 'field')} (not a multiple of 3)")
    for k, (no, p) in enumerate(points):
        if not p.isascii() or "_" in p:
            _check_strict_tokens(path, no, rows[k], lambda j: f"image {ids[k]}: point2D {j // 3}: {'XY?'[j % 3]}"
                                 if j % 3 < 2 else f"image {ids[k]}: point2D {j // 3}: POINT3D_ID")
    counts = lens // 3
    starts = np.concatenate([[0], np.cumsum(counts)])
    flat = list(chain.from_iterable(rows))

    def locate(column):
        def where(k, reason):
            img = int(np.searchsorted(starts, k, "right") - 1)
            what = ("X", "Y", "POINT3D_ID")[column]
            return _error(path, points[img][0], f"image {ids[img]}: point2D {k - starts[img]}: {what} {reason}")
        return where

    x = _bulk_floats(flat[0::3], locate(0))
    y = _bulk_floats(flat[1::3], locate(1))
    p3d = _bulk_ints(flat[2::3], locate(2))
    xy = np.column_stack([x, y]) if len(x) else np.zeros((0, 2))
    bad = np.flatnonzero(p3d < -1)
    if len(bad):
        raise locate(2)(int(bad[0]), f"{p3d[bad[0]]} is negative (-1: no 3-D point)")
    return _Images(path, ids, names, cams, np.array(poses, float).reshape(-1, 7), at, [no for no, _ in points],
                   counts, xy, p3d)


def _images_binary(path: Path) -> _Images:
    b = _Buffer(path)
    n = b.count("images")
    buf = b.buf
    ids, names, cams, poses, at, points_at, counts = [], [], [], [], [], [], []
    off = 8
    for i in range(n):
        b.need(off, _IMAGE.size, b.label("image", off, "<I", i, n))
        v = _IMAGE.unpack_from(buf, off)
        iid = v[0]
        end = buf.find(b"\x00", off + _IMAGE.size)
        if end < 0:
            raise _error(path, _At(off + _IMAGE.size), f"truncated record of image {iid}: its name has no "
                                                       "terminating NUL byte")
        try:
            name = buf[off + _IMAGE.size:end].decode("utf-8")
        except UnicodeDecodeError:
            raise _error(path, _At(off + _IMAGE.size), f"image {iid}: its name is not UTF-8 text") from None
        if not name:
            raise _error(path, _At(off + _IMAGE.size), f"image {iid}: empty name")
        b.need(end + 1, 8, f"image {iid}")
        k = _COUNT.unpack_from(buf, end + 1)[0]
        b.need(end + 9, 24 * k, f"image {iid} ({k} points2D of 24 bytes)")
        ids.append(iid)
        poses.append(v[1:8])
        cams.append(v[8])
        names.append(name)
        at.append(_At(off))
        points_at.append(end + 9)
        counts.append(k)
        off = end + 9 + 24 * k
    b.done(off, n, "images")
    blocks = [np.frombuffer(buf, _POINT2D, c, o) for c, o in zip(counts, points_at)]
    pts = np.concatenate(blocks) if blocks else np.zeros(0, _POINT2D)
    raw = pts["id"]
    none = raw == NO_POINT3D
    big = np.flatnonzero(~none & (raw > INT64_MAX))
    counts = np.array(counts, np.int64)
    if len(big):
        starts = np.concatenate([[0], np.cumsum(counts)])
        img = int(np.searchsorted(starts, big[0], "right") - 1)
        j = int(big[0] - starts[img])
        raise _error(path, _At(points_at[img] + 24 * j + 16), f"image {ids[img]}: point2D {j}: POINT3D_ID "
                                                              f"{raw[big[0]]} is out of range")
    p3d = raw.astype(np.int64)
    p3d[none] = -1
    xy = np.column_stack([pts["x"], pts["y"]]).astype(float)
    return _Images(path, ids, names, cams, np.array(poses, float).reshape(-1, 7), at,
                   [_At(o) for o in points_at], counts, xy, p3d)


# -- points3D ---------------------------------------------------------------------------------------
@dataclass
class _Points:
    path: Path
    ids: np.ndarray             # (P,) int64
    xyz: np.ndarray
    rgb: np.ndarray
    errors: np.ndarray
    at: list                    # line / offset of each point
    lengths: np.ndarray         # (P,) track lengths
    track_image: np.ndarray     # (N,) the track elements, points in file order
    track_point2d: np.ndarray
    track_at: object            # (N,) byte offsets of the elements (binary), or None: the point's line


def _points_text(path: Path) -> _Points:
    data = list(_data_lines(_text_lines(path)))
    at = [no for no, _ in data]
    rows = [s.split() for _, s in data]
    lens = np.fromiter(map(len, rows), np.int64, len(rows))
    bad = np.flatnonzero((lens < 8) | ((lens - 8) % 2 != 0))
    if len(bad):
        k = int(bad[0])
        raise _error(path, at[k], f"want {' '.join(POINT_FIELDS)} then IMAGE_ID POINT2D_IDX pairs, got "
                                  f"{_plural(int(lens[k]), 'field')}")
    for k, (no, s) in enumerate(data):
        if not s.isascii() or "_" in s:
            _check_strict_tokens(path, no, rows[k], lambda j: POINT_FIELDS[j] if j < 8 else
                                 f"track element {(j - 8) // 2}: {('IMAGE_ID', 'POINT2D_IDX')[j % 2]}")
    heads = list(chain.from_iterable(r[:8] for r in rows))
    tracks = list(chain.from_iterable(r[8:] for r in rows))
    lengths = (lens - 8) // 2
    starts = np.concatenate([[0], np.cumsum(lengths)])

    def head(column):
        def where(k, reason):
            pid = rows[k][0]
            prefix = "" if column == 0 else f"point3D {pid}: "
            return _error(path, at[k], f"{prefix}{POINT_FIELDS[column]} {reason}")
        return where

    def element(column):
        def where(k, reason):
            p = int(np.searchsorted(starts, k, "right") - 1)
            return _error(path, at[p], f"point3D {rows[p][0]}: track element {k - starts[p]}: "
                                       f"{('IMAGE_ID', 'POINT2D_IDX')[column]} {reason}")
        return where

    ids = _bulk_ints(heads[0::8], head(0))
    xyz = np.column_stack([_bulk_floats(heads[c::8], head(c)) for c in (1, 2, 3)]) if len(rows) else np.zeros((0, 3))
    rgb = np.column_stack([_bulk_ints(heads[c::8], head(c)) for c in (4, 5, 6)]) if len(rows) else np.zeros((0, 3))
    errors = _bulk_floats(heads[7::8], head(7))
    for c in range(3):
        bad = np.flatnonzero((rgb[:, c] < 0) | (rgb[:, c] > 255))
        if len(bad):
            raise head(4 + c)(int(bad[0]), f"{rgb[bad[0], c]} is out of range (0 to 255)")
    bad = np.flatnonzero(ids < 0)
    if len(bad):
        raise head(0)(int(bad[0]), f"{ids[bad[0]]} is negative")
    timg = _bulk_ints(tracks[0::2], element(0))
    tidx = _bulk_ints(tracks[1::2], element(1))
    for column, arr in enumerate((timg, tidx)):
        bad = np.flatnonzero((arr < 0) | (arr > UINT32_MAX))
        if len(bad):
            raise element(column)(int(bad[0]), f"{arr[bad[0]]} is out of range (0 to {UINT32_MAX})")
    return _Points(path, ids, xyz.astype(float), rgb.astype(np.uint8), errors, at, lengths, timg, tidx, None)


def _points_binary(path: Path) -> _Points:
    b = _Buffer(path)
    n = b.count("points3D")
    buf, size = b.buf, b.size
    length_at = struct.Struct("<Q").unpack_from
    offs, lens = [], []
    off = 8
    head = _POINT.size
    for i in range(n):
        if off + head > size:
            b.need(off, head, b.label("point3D", off, "<Q", i, n))
        k = length_at(buf, off + 43)[0]
        if off + head + 8 * k > size:
            pid = length_at(buf, off)[0]
            b.need(off + head, 8 * k, f"point3D {pid} (a track of {k} elements, 8 bytes each)")
        offs.append(off)
        lens.append(k)
        off += head + 8 * k
    b.done(off, n, "points3D")
    offs = np.array(offs, np.int64)
    lens = np.array(lens, np.int64)
    raw = np.frombuffer(buf, np.uint8)
    heads = raw[offs[:, None] + np.arange(head)].copy().view(_POINT_HEAD).reshape(-1) if n else \
        np.zeros(0, _POINT_HEAD)
    total = int(lens.sum())
    starts = np.concatenate([[0], np.cumsum(lens)])
    el_off = np.repeat(offs + head, lens) + 8 * (np.arange(total) - np.repeat(starts[:-1], lens))
    tracks = raw[el_off[:, None] + np.arange(8)].copy().view(_TRACK).reshape(-1) if total else np.zeros(0, _TRACK)
    big = np.flatnonzero(heads["id"] > INT64_MAX)
    if len(big):
        raise _error(path, _At(offs[big[0]]), f"POINT3D_ID {heads['id'][big[0]]} is out of range")
    return _Points(path, heads["id"].astype(np.int64), heads["xyz"].astype(float), heads["rgb"].copy(),
                   heads["error"].astype(float), [_At(o) for o in offs.tolist()], lens,
                   tracks["image"].astype(np.int64), tracks["point2d"].astype(np.int64), el_off)


# -- rigs and frames --------------------------------------------------------------------------------
class _Tokens:
    def __init__(self, path, no, tokens, what):
        self.path, self.no, self.t, self.what, self.pos = path, no, tokens, what, 0

    def next(self, name: str) -> str:
        if self.pos >= len(self.t):
            raise _error(self.path, self.no, f"{self.what}: too few fields (missing {name} at field "
                                             f"{self.pos + 1})")
        self.pos += 1
        return self.t[self.pos - 1]

    def int(self, name, high=UINT32_MAX):
        return _int(self.path, self.no, f"{self.what}: {name}", self.next(name), 0, high)

    def sensor(self, name):
        tok = self.next(name)
        if tok not in SENSOR_TYPES:
            raise _error(self.path, self.no, f"{self.what}: {name} '{tok}' is not a sensor type "
                                             f"({', '.join(SENSOR_TYPES)})")
        return tok

    def pose(self, name):
        v = tuple(_float(self.path, self.no, f"{self.what}: {name} {c}", self.next(f"{name} {c}"))
                  for c in ("QW", "QX", "QY", "QZ", "TX", "TY", "TZ"))
        _quaternion(self.path, self.no, f"{self.what}: {name}", np.array(v[:4]))
        return v

    def end(self):
        if self.pos != len(self.t):
            raise _error(self.path, self.no, f"{self.what}: {len(self.t) - self.pos} fields too many "
                                             f"(want {self.pos})")


def _rigs_text(path: Path) -> list:
    out = []
    for no, s in _data_lines(_text_lines(path)):
        t = _Tokens(path, no, s.split(), "rig")
        rid = t.int("RIG_ID")
        t.what = f"rig {rid}"
        n = t.int("NUM_SENSORS")
        sensors = []
        if n > 0:
            sensors.append((t.sensor("REF_SENSOR_TYPE"), t.int("REF_SENSOR_ID"), None))
        for j in range(max(n - 1, 0)):
            kind, sid = t.sensor("SENSOR_TYPE"), t.int("SENSOR_ID")
            has = t.next("HAS_POSE")
            if has not in ("0", "1"):
                raise _error(path, no, f"rig {rid}: HAS_POSE '{has}' (want 0 or 1)")
            sensors.append((kind, sid, t.pose("sensor_from_rig") if has == "1" else None))
        t.end()
        out.append(RigRecord(s, rid, tuple(sensors), _source(path, no)))
    return out


def _frames_text(path: Path) -> list:
    out = []
    for no, s in _data_lines(_text_lines(path)):
        t = _Tokens(path, no, s.split(), "frame")
        fid = t.int("FRAME_ID")
        t.what = f"frame {fid}"
        rid = t.int("RIG_ID")
        pose = t.pose("RIG_FROM_WORLD")
        n = t.int("NUM_DATA_IDS")
        data = tuple((t.sensor("SENSOR_TYPE"), t.int("SENSOR_ID"), t.int("DATA_ID", 2 ** 64 - 1)) for _ in range(n))
        t.end()
        out.append(FrameRecord(s, fid, rid, pose, data, _source(path, no)))
    return out


def _rigs_binary(path: Path) -> list:
    b = _Buffer(path)
    n = b.count("rigs")
    out = []
    off = 8
    for i in range(n):
        start = off
        b.need(off, _RIG.size, b.label("rig", off, "<I", i, n))
        rid, ns = _RIG.unpack_from(b.buf, off)
        off += _RIG.size
        sensors = []
        for j in range(ns):
            b.need(off, _SENSOR.size + (1 if j else 0), f"rig {rid} (sensor {j + 1} of {ns})")
            kind, sid = _SENSOR.unpack_from(b.buf, off)
            if kind not in SENSOR_NAMES:
                raise _error(path, _At(off), f"rig {rid}: sensor type {kind} (known: "
                                             f"{', '.join(f'{v} {k}' for k, v in SENSOR_TYPES.items())})")
            off += _SENSOR.size
            pose = None
            if j:
                has = b.buf[off]
                if has not in (0, 1):
                    raise _error(path, _At(off), f"rig {rid}: has-pose byte {has} (want 0 or 1)")
                off += 1
                if has:
                    b.need(off, _POSE.size, f"rig {rid} (the pose of sensor {j + 1})")
                    pose = _POSE.unpack_from(b.buf, off)
                    _finite_pose(path, _At(off), f"rig {rid}: sensor_from_rig", pose)
                    off += _POSE.size
            sensors.append((SENSOR_NAMES[kind], sid, pose))
        out.append(RigRecord(b.buf[start:off], rid, tuple(sensors), _source(path, start)))
    b.done(off, n, "rigs")
    return out


def _frames_binary(path: Path) -> list:
    b = _Buffer(path)
    n = b.count("frames")
    out = []
    off = 8
    for i in range(n):
        start = off
        b.need(off, _FRAME.size, b.label("frame", off, "<I", i, n))
        v = _FRAME.unpack_from(b.buf, off)
        fid, rid, pose, nd = v[0], v[1], v[2:9], v[9]
        _finite_pose(path, _At(off + 8), f"frame {fid}: rig_from_world", pose)
        off += _FRAME.size
        b.need(off, _DATA_ID.itemsize * nd, f"frame {fid} ({nd} data ids of 16 bytes)")
        ids = np.frombuffer(b.buf, _DATA_ID, nd, off)
        bad = [k for k, kind in enumerate(ids["type"].tolist()) if kind not in SENSOR_NAMES]
        if bad:
            raise _error(path, _At(off + 16 * bad[0]), f"frame {fid}: sensor type {ids['type'][bad[0]]} (known: "
                                                       f"{', '.join(f'{v} {k}' for k, v in SENSOR_TYPES.items())})")
        off += _DATA_ID.itemsize * nd
        data = tuple((SENSOR_NAMES[t], s, d) for t, s, d in zip(ids["type"].tolist(), ids["sensor"].tolist(),
                                                                ids["id"].tolist()))
        out.append(FrameRecord(b.buf[start:off], fid, rid, tuple(pose), data, _source(path, start)))
    b.done(off, n, "frames")
    return out


def _finite_pose(path, at, what, pose) -> None:
    if not all(math.isfinite(v) for v in pose):
        raise _error(path, at, f"{what}: {', '.join(repr(v) for v in pose)}: not finite numbers")
    _quaternion(path, at, what, np.array(pose[:4], float))


# -- the model --------------------------------------------------------------------------------------
def _default_name(model_dir: Path) -> str:
    d = Path(model_dir).resolve()
    if d.name.isdigit() and d.parent.name:
        if d.parent.name == "sparse" and d.parent.parent.name:
            return d.parent.parent.name + ("" if d.name == "0" else f"-{d.name}")
        return f"{d.parent.name}-{d.name}"
    return d.name or "colmap"


def read_colmap_model(model_dir, *, name: str | None = None, directory=None) -> SfMCase:
    """The COLMAP sparse model in ``model_dir`` (text or binary, :func:`model_files`) as
    an :class:`SfMCase` with the default settings; ``name`` (default: from the directory,
    ``project/sparse/0`` -> ``project``) and ``directory`` (the case's directory,
    default ``model_dir``) as given. InputError for anything that is not a consistent
    COLMAP model (see the module docstring)."""
    model_dir = Path(model_dir)
    fmt, files, warnings = model_files(model_dir)
    text = fmt == "text"
    cameras = (_cameras_text if text else _cameras_binary)(files["cameras"])
    rigs = frames = []
    if "rigs" in files:
        rigs = (_rigs_text if text else _rigs_binary)(files["rigs"])
        frames = (_frames_text if text else _frames_binary)(files["frames"])
    images = (_images_text if text else _images_binary)(files["images"])
    points = (_points_text if text else _points_binary)(files["points3D"])
    case = _assemble(model_dir, fmt, files, cameras, images, points, rigs, frames)
    case.name = name or _default_name(model_dir)
    case.directory = Path(directory) if directory is not None else model_dir
    case.warnings = warnings
    return case


def _first_duplicate(values) -> tuple[int, int] | None:
    """(first index, later index) of the first value seen twice, or None."""
    seen: dict = {}
    for k, v in enumerate(values):
        if v in seen:
            return seen[v], k
        seen[v] = k
    return None


def _where(at) -> str:
    return f"byte {int(at)}" if isinstance(at, _At) else f"line {at}"


def _assemble(model_dir, fmt, files, cameras, im: _Images, pts: _Points, rigs, frames) -> SfMCase:
    ipath, ppath = im.path, pts.path
    n_img = len(im.ids)
    # -- rigs and frames
    if rigs or frames:
        fpath, rpath = files["frames"], files["rigs"]
        binary = fmt == "binary"
        at = (lambda r: _At(r.source[1])) if binary else (lambda r: r.source[1])           # noqa: E731
        for recs, kind, path in ((rigs, "rig", rpath), (frames, "frame", fpath)):
            dup = _first_duplicate(r.rig_id if kind == "rig" else r.frame_id for r in recs)
            if dup:
                rid = recs[dup[1]].rig_id if kind == "rig" else recs[dup[1]].frame_id
                raise _error(path, at(recs[dup[1]]), f"duplicate {kind} id {rid} (first at "
                                                     f"{_where(at(recs[dup[0]]))})")
        rig_ids = {r.rig_id for r in rigs}
        for f in frames:
            if f.rig_id not in rig_ids:
                raise _error(fpath, at(f), f"frame {f.frame_id}: rig {f.rig_id} is not in {rpath.name}")
        in_frame = set(chain.from_iterable(f.image_ids for f in frames))
        for k, iid in enumerate(im.ids):
            if iid not in in_frame:
                raise _error(ipath, im.at[k], f"image {iid} ({im.names[k]}) is in no frame of {fpath.name} (a model "
                                              "with rigs and frames puts every image in a frame)")
    # -- images
    dup = _first_duplicate(im.ids)
    if dup:
        raise _error(ipath, im.at[dup[1]], f"duplicate image id {im.ids[dup[1]]} (first at {_where(im.at[dup[0]])})")
    dup = _first_duplicate(im.names)
    if dup:
        raise _error(ipath, im.at[dup[1]], f"image {im.ids[dup[1]]}: duplicate image name {im.names[dup[1]]} (also "
                                           f"image {im.ids[dup[0]]}, {_where(im.at[dup[0]])})")
    bad = np.flatnonzero(~np.isfinite(im.poses).all(axis=1))
    if len(bad):
        k = int(bad[0])
        c = int(np.flatnonzero(~np.isfinite(im.poses[k]))[0])
        raise _error(ipath, im.at[k], f"image {im.ids[k]}: {IMAGE_FIELDS[1 + c]} is {im.poses[k, c]} (want a finite "
                                      "number)")
    qvecs, raw_qvec = [], {}
    for k in range(n_img):
        if im.camera_ids[k] not in cameras:
            raise _error(ipath, im.at[k], f"image {im.ids[k]}: camera {im.camera_ids[k]} is not in "
                                          f"{files['cameras'].name}")
        q, changed = _quaternion(ipath, im.at[k], f"image {im.ids[k]}", im.poses[k, :4])
        if changed:
            raw_qvec[im.ids[k]] = im.poses[k, :4].copy()
        qvecs.append(q)
    starts = np.concatenate([[0], np.cumsum(im.counts)]).astype(np.int64)
    bad = np.flatnonzero(~np.isfinite(im.xy).all(axis=1))
    if len(bad):
        g = int(bad[0])
        k = int(np.searchsorted(starts, g, "right") - 1)
        raise _error(ipath, _point2d_at(im, k, g - starts[k]),
                     f"image {im.ids[k]}: point2D {g - starts[k]}: X Y = {im.xy[g, 0]} {im.xy[g, 1]} (want finite "
                     "numbers)")
    # -- points
    dup = _first_duplicate(pts.ids.tolist())
    if dup:
        raise _error(ppath, pts.at[dup[1]], f"duplicate point3D id {pts.ids[dup[1]]} (first at "
                                            f"{_where(pts.at[dup[0]])})")
    bad = np.flatnonzero(~np.isfinite(pts.xyz).all(axis=1))
    if len(bad):
        k = int(bad[0])
        raise _error(ppath, pts.at[k], f"point3D {pts.ids[k]}: X Y Z = {' '.join(str(v) for v in pts.xyz[k])} (want "
                                       "finite numbers)")
    # -- tracks against the images' POINT3D_IDs
    n_el = len(pts.track_image)
    el_point = np.repeat(np.arange(len(pts.ids)), pts.lengths)        # point (index) of each track element

    def el_error(e, message):
        p = int(el_point[e])
        at = _At(pts.track_at[e]) if pts.track_at is not None else pts.at[p]
        return _error(ppath, at, f"point3D {pts.ids[p]}: {message}")

    id_order = np.argsort(np.array(im.ids, np.int64), kind="stable")
    sorted_ids = np.array(im.ids, np.int64)[id_order]
    pos = np.minimum(np.searchsorted(sorted_ids, pts.track_image), max(n_img - 1, 0))
    missing = np.flatnonzero(sorted_ids[pos] != pts.track_image) if n_img else np.arange(n_el)
    if len(missing):
        e = int(missing[0])
        raise el_error(e, f"its track names image {pts.track_image[e]}, which {ipath.name} does not have")
    el_img = id_order[pos]                                            # image index of each element
    over = np.flatnonzero(pts.track_point2d >= im.counts[el_img])
    if len(over):
        e = int(over[0])
        k = int(el_img[e])
        raise el_error(e, f"its track names point2D {pts.track_point2d[e]} of image {im.ids[k]}, which has "
                          f"{_plural(int(im.counts[k]), 'point2D', 'points2D')}"
                          + (f" (indices 0 to {im.counts[k] - 1})" if im.counts[k] else ""))
    g = starts[el_img] + pts.track_point2d                            # the 2-D point of each element
    wrong = np.flatnonzero(im.point3d[g] != pts.ids[el_point])
    if len(wrong):
        e = int(wrong[0])
        k, j = int(el_img[e]), int(pts.track_point2d[e])
        has = int(im.point3d[g[e]])
        raise el_error(e, f"its track names image {im.ids[k]} point2D {j}, whose POINT3D_ID in {ipath.name} "
                          f"({_where(_point2d_at(im, k, j))}) is {has}")
    order = np.argsort(g, kind="stable")
    twice = np.flatnonzero(g[order][1:] == g[order][:-1])
    if len(twice):
        e1, e2 = sorted((int(order[twice[0]]), int(order[twice[0] + 1])))
        k, j = int(el_img[e2]), int(pts.track_point2d[e2])
        raise el_error(e2, f"its track names image {im.ids[k]} point2D {j} a second time"
                           if el_point[e1] == el_point[e2] else
                           f"its track names image {im.ids[k]} point2D {j}, which is in the track of point3D "
                           f"{pts.ids[el_point[e1]]} too")
    in_track = np.zeros(len(im.point3d), bool)
    in_track[g] = True
    lost = np.flatnonzero((im.point3d != -1) & ~in_track)
    if len(lost):
        g0 = int(lost[0])
        k = int(np.searchsorted(starts, g0, "right") - 1)
        j = g0 - int(starts[k])
        pid = int(im.point3d[g0])
        known = np.flatnonzero(pts.ids == pid)
        why = (f"whose track ({ppath.name} {_where(pts.at[int(known[0])])}) does not have it" if len(known) else
               f"which {ppath.name} does not have")
        raise _error(ipath, _point2d_at(im, k, j), f"image {im.ids[k]}: point2D {j} names point3D {pid}, {why}")
    # -- observations: by image id, then 2-D point index
    obs_g = np.flatnonzero(im.point3d != -1)
    img_of_g = np.repeat(np.arange(n_img), im.counts)
    ids_arr = np.array(im.ids, np.int64)
    obs_g = obs_g[np.argsort(ids_arr[img_of_g[obs_g]], kind="stable")]
    obs_index = np.full(len(im.point3d), -1, np.int64)
    obs_index[obs_g] = np.arange(len(obs_g))
    track_obs = obs_index[g]
    images = {}
    for k in range(n_img):
        a, b = int(starts[k]), int(starts[k + 1])
        images[im.ids[k]] = SfMImage(im.ids[k], im.names[k], im.camera_ids[k], qvecs[k], im.poses[k, 4:7].copy(),
                                     im.xy[a:b], im.point3d[a:b], _source(ipath, im.at[k]))
    n_obs = len(obs_g)
    case = SfMCase(name="", directory=Path(model_dir), model_dir=Path(model_dir), format=fmt, cameras=cameras,
                   images=images, point_ids=pts.ids, xyz=pts.xyz, rgb=pts.rgb, point_errors=pts.errors,
                   obs_image=ids_arr[img_of_g[obs_g]], obs_point2d=(obs_g - starts[img_of_g[obs_g]]).astype(np.int64),
                   obs_point3d=im.point3d[obs_g].copy(), obs_xy=im.xy[obs_g].copy(), removed=np.zeros(n_obs, bool),
                   rigs=list(rigs), frames=list(frames))
    case.__dict__["_colmap"] = _Origin(track_obs=track_obs, raw_qvec=raw_qvec, files=dict(files))
    return case


def _point2d_at(im: _Images, k: int, j: int):
    """Where 2-D point ``j`` of image ``k`` is: its POINTS2D line, or its byte offset."""
    at = im.points_at[k]
    return _At(at + 24 * j) if isinstance(at, _At) else at


# -- case.toml --------------------------------------------------------------------------------------
def read_colmap_case(path, spec: dict | None = None, text: str = "") -> SfMCase:
    """A structure-from-motion case: ``path`` a COLMAP model directory (``spec`` None:
    the default settings) or a ``case.toml`` (its parsed ``spec`` and raw ``text``; read
    here when ``spec`` is None, also from a directory that holds one) whose ``[files]``
    names the model (module docstring)."""
    path = Path(path)
    if spec is None:
        if path.is_dir() and not (path / "case.toml").is_file():
            return read_colmap_model(path)
        path = path / "case.toml" if path.is_dir() else path
        text = read_text(path)
        spec = parse_toml(path, text)
    toml_path = path / "case.toml" if path.is_dir() else path
    base = toml_path.parent

    def line(table, key=None):
        return key_line(text, table, key) if key is not None else table_line(text, table)

    files = spec.get("files")
    if not isinstance(files, dict):
        if files is None:            # a misspelt [files] is named as such
            check_tables(toml_path, text, spec, {k: v for k, v in COLMAP_CASE_TOML.items()})
            raise InputError(toml_path, None, 'missing table [files] (format = "colmap", model = "sparse/0")')
        raise InputError(toml_path, line("files"), "[files] must be a table")
    for table in COLMAP_CASE_TOML:
        if table in spec and not isinstance(spec[table], dict):
            raise InputError(toml_path, line(table), f"[{table}] must be a table")
    check_case_toml(toml_path, text, spec, COLMAP_CASE_TOML, context={"files": " for format 'colmap'"})
    fmt = files.get("format")
    if fmt != "colmap":
        raise InputError(toml_path, line("files", "format"),
                         f"[files] format: want \"colmap\" for a structure-from-motion case, got {fmt!r}")
    model = files.get("model")
    if model is None:
        raise InputError(toml_path, line("files"), '[files] needs \'model\': the COLMAP model directory '
                                                   '(e.g. "sparse/0"), relative to the case.toml')
    if not isinstance(model, str) or not model.strip():
        raise InputError(toml_path, line("files", "model"), "[files] model: want a directory name (string)")
    model_dir = base / model
    if not model_dir.is_dir():
        raise InputError(toml_path, line("files", "model"),
                         f"[files] model: {model!r} is not a directory ({model_dir} "
                         f"{'is a file' if model_dir.exists() else 'does not exist'}); want the COLMAP model "
                         "directory, e.g. sparse/0")
    head = spec.get("case", {})
    name = head.get("name", base.name)
    if not isinstance(name, str) or not name.strip():
        raise InputError(toml_path, line("case", "name"), "[case] name: want a non-empty string")
    description = head.get("description", "")
    if not isinstance(description, str):
        raise InputError(toml_path, line("case", "description"), "[case] description: want a string")
    settings = {}
    sigma = spec.get("stochastic", {}).get("image_sigma_px", 1.0)
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not math.isfinite(sigma) or sigma <= 0:
        raise InputError(toml_path, line("stochastic", "image_sigma_px"),
                         f"[stochastic] image_sigma_px: want a positive number of pixels, got {sigma!r}")
    settings["image_sigma_px"] = float(sigma)
    camera = spec.get("camera", {})
    for key, default in (("refine_principal_point", False), ("refine_intrinsics", True)):
        v = camera.get(key, default)
        if not isinstance(v, bool):
            raise InputError(toml_path, line("camera", key), f"[camera] {key}: want true or false, got {v!r}")
        settings[key] = v
    held = camera.get("held")
    if held is not None and (not isinstance(held, list) or not all(isinstance(h, str) for h in held)):
        raise InputError(toml_path, line("camera", "held"), "[camera] held: want a list of parameter names "
                                                            "(COLMAP's, e.g. [\"k4\", \"k5\", \"k6\"])")
    known = {p for m in CAMERA_MODELS.values() for p in m.params}
    unknown = [h for h in held or () if h not in known]
    if unknown:
        raise InputError(toml_path, line("camera", "held"), f"[camera] held: {unknown[0]!r} is no parameter of a "
                                                            f"COLMAP camera model")
    gauge = spec.get("datum", {}).get("gauge_images")
    if gauge is not None:
        gline = line("datum", "gauge_images")
        if not isinstance(gauge, list) or not all(isinstance(g, str) for g in gauge):
            raise InputError(toml_path, gline, "[datum] gauge_images: want a list of two image names")
        if len(gauge) != 2:
            raise InputError(toml_path, gline, f"[datum] gauge_images: want two image names, got "
                                               f"{_plural(len(gauge), 'name')}")
        if gauge[0] == gauge[1]:
            raise InputError(toml_path, gline, f"[datum] gauge_images: want two different images, got "
                                               f"{gauge[0]!r} twice")
    case = read_colmap_model(model_dir, name=name, directory=base)
    case.description = description
    case.image_sigma_px = settings["image_sigma_px"]
    case.refine_principal_point = settings["refine_principal_point"]
    case.refine_intrinsics = settings["refine_intrinsics"]
    case.held_params = None if held is None else tuple(held)
    if gauge is not None:
        by_name = {im.name: i for i, im in case.images.items()}
        for g in gauge:
            if g not in by_name:
                guess = did_you_mean(g, by_name)
                hint = f"; did you mean {guess!r}?" if guess else ""
                raise InputError(toml_path, line("datum", "gauge_images"),
                                 f"[datum] gauge_images: no image named {g!r} in the model "
                                 f"({case.__dict__['_colmap'].files['images']}){hint}")
        case.gauge_images = tuple(by_name[g] for g in gauge)
    return case


def input_files(path) -> list[Path]:
    """The files :func:`read_colmap_case` reads for ``path`` (a model directory or a
    case.toml): the case.toml and the model's files; those that are not there, or all
    when the case.toml does not parse, are left out."""
    path = Path(path)
    if path.is_dir() and not (path / "case.toml").is_file():
        model_dir, out = path, []
    else:
        toml_path = path / "case.toml" if path.is_dir() else path
        out = [toml_path]
        try:
            spec = tomllib.loads(toml_path.read_text(encoding="utf-8", errors="replace"))
            model_dir = toml_path.parent / spec["files"]["model"]
        except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError):
            return [p for p in out if p.is_file()]
    try:
        _, files, _ = model_files(model_dir)
    except InputError:
        return [p for p in out if p.is_file()]
    return [p for p in out if p.is_file()] + list(files.values())


# -- writing ----------------------------------------------------------------------------------------
@dataclass
class _Plan:
    """The cleaned model: per image (file order) its new POINT3D_IDs, the points kept,
    the track elements kept (as observation indices, in file order) and the notes."""

    point3d: list
    keep_point: np.ndarray
    track_obs: np.ndarray       # the kept track elements (observation indices), points in order
    track_len: np.ndarray       # (P,) kept elements per point
    notes: list


def _obs_points(case: SfMCase) -> np.ndarray:
    """The point (index into ``case.point_ids``) of each observation."""
    order = np.argsort(case.point_ids, kind="stable")
    pos = np.minimum(np.searchsorted(case.point_ids[order], case.obs_point3d), max(len(order) - 1, 0))
    if len(case.obs_point3d) and (not len(order) or np.any(case.point_ids[order][pos] != case.obs_point3d)):
        raise ValueError("an observation names a point3D the case does not have")
    return order[pos]


def _plan(case: SfMCase) -> _Plan:
    n_obs = len(case.obs_image)
    removed = np.asarray(case.removed, bool)
    n_pts = len(case.point_ids)
    obs_pt = _obs_points(case)
    active = np.bincount(obs_pt[~removed], minlength=n_pts)
    touched = np.bincount(obs_pt[removed], minlength=n_pts) > 0
    deleted = touched & (active < 2)
    drop = removed | deleted[obs_pt]
    origin = case.__dict__.get("_colmap")
    if isinstance(origin, _Origin) and len(origin.track_obs) == n_obs:
        track_obs = origin.track_obs
    else:                           # not read by this module: each track in image order
        track_obs = np.lexsort((case.obs_point2d, case.obs_image, obs_pt))
    kept = track_obs[~drop[track_obs]]
    track_len = np.bincount(obs_pt[kept], minlength=n_pts)
    # the images' POINT3D_IDs
    counts = np.array([len(im.point3d_ids) for im in case.images.values()], np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    ids = np.concatenate([np.asarray(im.point3d_ids, np.int64) for im in case.images.values()]) if counts.size \
        else np.zeros(0, np.int64)
    image_ids = np.fromiter(case.images, np.int64, len(case.images))
    by_id = np.argsort(image_ids, kind="stable")
    img_k = by_id[np.minimum(np.searchsorted(image_ids[by_id], case.obs_image), max(len(image_ids) - 1, 0))]
    if len(img_k) and np.any(image_ids[img_k] != case.obs_image):
        raise ValueError("an observation names an image the case does not have")
    g = starts[img_k] + case.obs_point2d
    ids[g[drop]] = -1
    point3d = [ids[starts[k]:starts[k + 1]] for k in range(len(counts))]
    # notes
    notes = []
    n_removed = int(removed.sum())
    if n_removed == 0:
        notes.append("no observation was eliminated: the model is written as read")
    else:
        names = case.image_names
        which = [f"image {names[int(i)]} point3D {int(p)}" for i, p in
                 zip(case.obs_image[removed][:LISTED], case.obs_point3d[removed][:LISTED])]
        listed = ", ".join(which) + (f" and {n_removed - LISTED} more" if n_removed > LISTED else "")
        if n_removed == 1:
            notes.append(f"1 observation eliminated by screening was set to POINT3D_ID -1 in its image and left "
                         f"its point's track: {listed}")
        else:
            notes.append(f"{n_removed} observations eliminated by screening were set to POINT3D_ID -1 in their "
                         f"images and left their points' tracks: {listed}")
    n_deleted = int(deleted.sum())
    if n_deleted:
        rest = int((deleted[obs_pt] & ~removed).sum())
        ids = _listed(case.point_ids[deleted].tolist())
        if n_deleted == 1:
            note = f"1 point3D left with fewer than two observations was deleted: {ids}"
        else:
            note = f"{n_deleted} points3D left with fewer than two observations were deleted: {ids}"
        if rest:
            note += (f" ({'its' if n_deleted == 1 else 'their'} {_plural(rest, 'remaining observation')} "
                     f"{'was' if rest == 1 else 'were'} set to POINT3D_ID -1)")
        notes.append(note)
    return _Plan(point3d, ~deleted, kept, track_len, notes)


def clean_notes(case: SfMCase) -> list[str]:
    """The notes :func:`write_colmap_model` returns for ``case``, without writing."""
    return _plan(case).notes


def _g17(v) -> str:
    return "%.17g" % v


def _qvec(case: SfMCase, im: SfMImage) -> np.ndarray:
    origin = case.__dict__.get("_colmap")
    raw = origin.raw_qvec.get(im.id) if isinstance(origin, _Origin) else None
    if raw is not None and np.array_equal(im.qvec, raw / _norm(raw)):
        return raw
    return np.asarray(im.qvec, float)


def write_colmap_model(case: SfMCase, directory, fmt: str | None = None) -> tuple[Path, list]:
    """Write the cleaned model of ``case`` (module docstring) into ``directory``
    (created) in the format it was read in, or ``fmt`` ("text", "binary"). Returns the
    directory and the notes (plain sentences: what was eliminated, which points3D were
    deleted). UsageError for the input model's own directory and for a directory that
    holds model files this model would not overwrite."""
    fmt = fmt or case.format
    if fmt not in SUFFIXES:
        raise UsageError(f"COLMAP model format {fmt!r}: want one of {', '.join(FORMATS)}")
    out = Path(directory)
    if case.model_dir is not None and out.resolve() == Path(case.model_dir).resolve():
        raise UsageError(f"{out}: will not write into the input model's directory (input files are never "
                         "modified): choose another directory")
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: not a directory")
    has_rigs = bool(case.rigs or case.frames)
    written = {k + SUFFIXES[fmt] for k in KINDS + (RIG_KINDS if has_rigs else ())}
    stale = [k + s for k in KINDS + RIG_KINDS for s in SUFFIXES.values()
             if k + s not in written and (out / (k + s)).exists()]
    if stale:
        raise UsageError(f"{out}: holds {', '.join(stale)}, which the written {fmt} model would not replace (a "
                         "mixed model directory): choose an empty directory")
    plan = _plan(case)
    out.mkdir(parents=True, exist_ok=True)
    if fmt == "text":
        _write_text(case, out, plan, has_rigs)
    else:
        _write_binary(case, out, plan, has_rigs)
    return out, plan.notes


def write_colmap_case(case: SfMCase, directory) -> Path:
    """The plug-in writer (``--clean-out``): the cleaned model (:func:`write_colmap_model`,
    in the format it was read in) and a ``case.toml`` with the case's settings that
    reads it back (``[files] model = "."``), both in ``directory``. Returns the
    directory; the notes are :func:`clean_notes`."""
    out = Path(directory)
    if out.exists() and case.directory is not None and out.resolve() == Path(case.directory).resolve() \
            and (out / "case.toml").exists():
        raise UsageError(f"{out}: will not write into the input case's directory (its case.toml would be "
                         "overwritten): choose another directory")
    out, _ = write_colmap_model(case, out)
    s = lambda v: '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'       # noqa: E731
    lines = ["# written by snoop --clean-out: the cleaned COLMAP model (the model files are in this directory)",
             "[case]", f"name = {s(case.name + '-cleaned')}", 'model = "sfm"']
    if case.description:
        lines.append(f"description = {s(case.description)}")
    lines += ["", "[files]", 'format = "colmap"', 'model = "."', "", "[stochastic]",
              f"image_sigma_px = {float(case.image_sigma_px)!r}", "", "[camera]",
              f"refine_principal_point = {'true' if case.refine_principal_point else 'false'}",
              f"refine_intrinsics = {'true' if case.refine_intrinsics else 'false'}"]
    if case.held_params is not None:
        lines.append("held = [" + ", ".join(s(h) for h in case.held_params) + "]")
    if case.gauge_images:
        lines += ["", "[datum]", "gauge_images = [" + ", ".join(s(case.images[int(i)].name)
                                                               for i in case.gauge_images) + "]"]
    (out / "case.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out


def _rig_text(r: RigRecord) -> str:
    if isinstance(r.raw, str):
        return r.raw
    parts = [str(r.rig_id), str(len(r.sensors))]
    for j, (kind, sid, pose) in enumerate(r.sensors):
        parts += [kind, str(sid)]
        if j:
            parts += ["1", *map(_g17, pose)] if pose is not None else ["0"]
    return " ".join(parts)


def _frame_text(f: FrameRecord) -> str:
    if isinstance(f.raw, str):
        return f.raw
    parts = [str(f.frame_id), str(f.rig_id), *map(_g17, f.rig_from_world), str(len(f.data_ids))]
    for kind, sid, did in f.data_ids:
        parts += [kind, str(sid), str(did)]
    return " ".join(parts)


def _rig_binary(r: RigRecord) -> bytes:
    if isinstance(r.raw, bytes):
        return r.raw
    out = [_RIG.pack(r.rig_id, len(r.sensors))]
    for j, (kind, sid, pose) in enumerate(r.sensors):
        out.append(_SENSOR.pack(SENSOR_TYPES[kind], sid))
        if j:
            out.append(b"\x01" + _POSE.pack(*pose) if pose is not None else b"\x00")
    return b"".join(out)


def _frame_binary(f: FrameRecord) -> bytes:
    if isinstance(f.raw, bytes):
        return f.raw
    ids = np.array([(SENSOR_TYPES[k], s, d) for k, s, d in f.data_ids], _DATA_ID)
    return _FRAME.pack(f.frame_id, f.rig_id, *f.rig_from_world, len(f.data_ids)) + ids.tobytes()


def _write_text(case: SfMCase, out: Path, plan: _Plan, has_rigs: bool) -> None:
    def write(kind, header, body):
        with open(out / (kind + ".txt"), "w", encoding="utf-8", newline="\n") as f:
            f.write(header)
            f.writelines(body)

    if has_rigs:
        write("rigs", _TEXT_HEADERS["rigs"].format(n=len(case.rigs)), (_rig_text(r) + "\n" for r in case.rigs))
    write("cameras", _TEXT_HEADERS["cameras"].format(n=len(case.cameras)),
          (f"{c.id} {c.model} {c.width} {c.height} " + " ".join(map(_g17, np.asarray(c.params, float).tolist()))
           + "\n" for c in case.cameras.values()))
    if has_rigs:
        write("frames", _TEXT_HEADERS["frames"].format(n=len(case.frames)),
              (_frame_text(f) + "\n" for f in case.frames))
    n_obs = int(sum(int((ids != -1).sum()) for ids in plan.point3d))
    n_img = len(case.images)
    body = []
    for im, ids in zip(case.images.values(), plan.point3d):
        q = _qvec(case, im)
        body.append("%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d %s\n"
                    % (im.id, *q.tolist(), *np.asarray(im.tvec, float).tolist(), im.camera_id, im.name))
        xy = np.asarray(im.xy, float)
        n = len(ids)
        if n:
            vals = tuple(chain.from_iterable(zip(xy[:, 0].tolist(), xy[:, 1].tolist(), ids.tolist())))
            body.append(("%.17g %.17g %d " * n) % vals + "\n")
        else:
            body.append("\n")
    write("images", _TEXT_HEADERS["images"].format(n=n_img, mean=_g17(n_obs / n_img if n_img else 0.0)), body)
    keep = np.flatnonzero(plan.keep_point)
    n_kept = len(keep)
    el_img = case.obs_image[plan.track_obs]
    el_idx = case.obs_point2d[plan.track_obs]
    pairs = np.column_stack([el_img, el_idx]).ravel()
    strs = list(map(str, pairs.tolist()))
    ends = (2 * np.cumsum(plan.track_len)).tolist()
    starts = [0] + ends[:-1]
    rgb = np.asarray(case.rgb).astype(int)
    body = []
    ids, xyz, err = case.point_ids.tolist(), np.asarray(case.xyz, float).tolist(), \
        np.asarray(case.point_errors, float).tolist()
    rgbl = rgb.tolist()
    for p in keep.tolist():
        x, y, z = xyz[p]
        r, g_, b = rgbl[p]
        body.append("%d %.17g %.17g %.17g %d %d %d %.17g " % (ids[p], x, y, z, r, g_, b, err[p])
                    + " ".join(strs[starts[p]:ends[p]]) + "\n")
    n_el = int(plan.track_len[keep].sum())
    write("points3D", _TEXT_HEADERS["points3D"].format(n=n_kept, mean=_g17(n_el / n_kept if n_kept else 0.0)), body)


def _write_binary(case: SfMCase, out: Path, plan: _Plan, has_rigs: bool) -> None:
    if has_rigs:
        (out / "rigs.bin").write_bytes(_COUNT.pack(len(case.rigs)) + b"".join(map(_rig_binary, case.rigs)))
    parts = [_COUNT.pack(len(case.cameras))]
    for c in case.cameras.values():
        parts.append(_CAMERA.pack(c.id, CAMERA_MODELS[c.model].id, c.width, c.height)
                     + np.asarray(c.params, "<f8").tobytes())
    (out / "cameras.bin").write_bytes(b"".join(parts))
    if has_rigs:
        (out / "frames.bin").write_bytes(_COUNT.pack(len(case.frames)) + b"".join(map(_frame_binary, case.frames)))
    with open(out / "images.bin", "wb") as f:
        f.write(_COUNT.pack(len(case.images)))
        for im, ids in zip(case.images.values(), plan.point3d):
            q = _qvec(case, im)
            f.write(_IMAGE.pack(im.id, *q.tolist(), *np.asarray(im.tvec, float).tolist(), im.camera_id)
                    + im.name.encode("utf-8") + b"\x00" + _COUNT.pack(len(ids)))
            block = np.empty(len(ids), _POINT2D)
            xy = np.asarray(im.xy, float).reshape(-1, 2)
            block["x"], block["y"] = xy[:, 0], xy[:, 1]
            block["id"] = ids.astype(np.int64).view(np.uint64)          # -1 -> 2^64 - 1
            f.write(block.tobytes())
    keep = np.flatnonzero(plan.keep_point)
    lens = plan.track_len[keep].astype(np.int64)
    head = np.empty(len(keep), _POINT_HEAD)
    head["id"] = case.point_ids[keep]
    head["xyz"] = np.asarray(case.xyz, float)[keep]
    head["rgb"] = np.asarray(case.rgb)[keep]
    head["error"] = np.asarray(case.point_errors, float)[keep]
    head["n"] = lens
    tracks = np.empty(len(plan.track_obs), _TRACK)
    tracks["image"] = case.obs_image[plan.track_obs]
    tracks["point2d"] = case.obs_point2d[plan.track_obs]
    sizes = _POINT.size + 8 * lens
    offs = 8 + np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if len(keep) else np.zeros(0, np.int64)
    buf = np.zeros(8 + int(sizes.sum()), np.uint8)
    buf[:8] = np.frombuffer(_COUNT.pack(len(keep)), np.uint8)
    if len(keep):
        buf[offs[:, None] + np.arange(_POINT.size)] = head.view(np.uint8).reshape(-1, _POINT.size)
    total = len(tracks)
    if total:
        el_starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
        el_off = np.repeat(offs + _POINT.size, lens) + 8 * (np.arange(total) - np.repeat(el_starts, lens))
        buf[el_off[:, None] + np.arange(8)] = tracks.view(np.uint8).reshape(-1, 8)
    (out / "points3D.bin").write_bytes(buf.tobytes())
