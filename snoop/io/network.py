"""Network cases: gama-local XML (``*.gkf``, :mod:`snoop.io.gama`) and the plain case
format for users who do not come from Gama, and the writers of cleaned cases in the
input's own format.

Plain format: ``case.toml`` with ``model = "network"``::

    [case]
    name = "my-network"
    model = "network"
    [files]
    points = "points.csv"
    observations = "observations.csv"
    [network]                        # all optional
    axes-xy = "ne"                   # where x and y point (Gama's axes-xy)
    angles = "left-handed"           # clockwise observed angles (Gama's default)
    angle-unit = "gon"               # or "deg" (decimal degrees); d-m-s values always work
    distance-stdev = "2 2"           # defaults as Gama's <points-observations>: a [b [c]] mm
    direction-stdev = 10             # cc (arc seconds for degrees)
    [stochastic]
    sigma0 = 1.0                     # Gama's sigma-apr (sigmas in mm and cc)

``points.csv``: ``id[,x,y][,z][,fix][,adj]`` (metres; ``fix`` / ``adj`` as Gama's:
``xy``, ``z``, ``xyz``; capitals in ``adj`` mark the free network's datum points).

``observations.csv``: ``kind,from,to,val[,stdev][,set][,bs,fs][,from_dh,to_dh][,dist]
[,dx,dy,dz,sdx,sdy,sdz][,x,y,z,sx,sy,sz]``. ``kind`` is Gama's element name
(``height-diff``, ``distance``, ``s-distance``, ``direction``, ``angle``, ``z-angle``,
``azimuth``, ``vector``, ``coordinate``); ``val`` in metres or the angle unit;
``stdev`` in mm or cc (arc seconds for degrees); ``set`` names a direction set (one
orientation unknown per ``from`` and ``set``; without it one set per stand-point);
angles give ``bs`` and ``fs`` instead of ``to``; ``dist`` the levelling section in km
(sigma = sigma0 sqrt(dist) mm); vectors ``dx,dy,dz`` with ``sdx,sdy,sdz`` (mm,
uncorrelated: correlated clusters need Gama's XML); observed coordinates ``from`` the
point and any of ``x,y,z`` with ``sx,sy,sz``. Other columns are kept, unless their name
is close to one of these that the file lacks (``value``, ``fixed``: a misspelling, exit
2 on line 1, :mod:`snoop.io.csvfile`). A table or key of case.toml that is not one of
the above is an error with a "did you mean" (:mod:`snoop.io.keys`); a gama-local case
(``[files] gkf``) has no ``[network]`` or ``[stochastic]``: the XML sets them.

Bad input: :class:`snoop.errors.InputError` naming file, line and field (exit 2).
Input files are never modified.
"""
from __future__ import annotations

import csv
import io
import math
import re
import tomllib
from pathlib import Path

import numpy as np

from snoop.data.network import (ARCSEC, CC, GON, MM, GamaCluster, GamaNetwork, GamaObservation, GamaPoint, Kind,
                                NetworkCase)
from snoop.errors import InputError
from snoop.io import limits
from snoop.io.csvfile import csv_rows
from snoop.io.fields import number
from snoop.io.gama import DEGREES_PER_GON, read_gama, write_gama
from snoop.io.keys import CASE_KEYS, check_case_toml, check_tables, key_line, table_line
from snoop.io.text import read_text, split_lines

__all__ = ["read_network_case", "read_gama_case", "read_plain_network", "write_network_case"]

POINT_COLUMNS = ("id", "x", "y", "z", "fix", "adj")
OBS_COLUMNS = ("kind", "from", "to", "val", "stdev", "set", "bs", "fs", "from_dh", "to_dh", "dist",
               "dx", "dy", "dz", "sdx", "sdy", "sdz", "x", "y", "z", "sx", "sy", "sz")
_FLAGS = {"", "xy", "XY", "z", "Z", "xyz", "XYZ", "xyZ", "XYz"}
_AXES = {"ne", "sw", "es", "wn", "en", "nw", "se", "ws"}
_SCALAR = {"height-diff": (Kind.HEIGHT_DIFF, "dh", "dh"), "distance": (Kind.DISTANCE, "distance", "d"),
           "s-distance": (Kind.S_DISTANCE, "s-distance", "s"), "direction": (Kind.DIRECTION, "direction", "dir"),
           "angle": (Kind.ANGLE, "angle", "ang"), "z-angle": (Kind.Z_ANGLE, "z-angle", "zen"),
           "azimuth": (Kind.AZIMUTH, "azimuth", "az")}
_DEFAULT_ATTR = {Kind.DISTANCE: "distance-stdev", Kind.S_DISTANCE: "distance-stdev",
                 Kind.DIRECTION: "direction-stdev", Kind.ANGLE: "angle-stdev", Kind.Z_ANGLE: "zenith-angle-stdev",
                 Kind.AZIMUTH: "azimuth-stdev"}
KM_LENGTH = limits.Range("a length", None, limits.LENGTH.high * 1e-3, "km", absolute=True)   # dist, km
_DMS = re.compile(r"^([+-]?)(\d+)-(\d+)-(\d+\.?\d*|\.\d+)$")
_NETWORK_KEYS = {"axes-xy", "angles", "angle-unit", "distance-stdev", "direction-stdev", "angle-stdev",
                 "zenith-angle-stdev", "azimuth-stdev"}
#: the tables and keys of a network case.toml (:func:`snoop.io.keys.check_case_toml`)
CASE_TOML = {"case": CASE_KEYS, "files": frozenset({"gkf", "points", "observations"}),
             "network": frozenset(_NETWORK_KEYS), "stochastic": frozenset({"sigma0"})}


# -- reading ------------------------------------------------------------------------------
def read_gama_case(path) -> NetworkCase:
    """A network case from a gama-local XML file."""
    path = Path(path)
    net = read_gama(path)
    return NetworkCase(name=path.stem, network=net, path=path, source_format="gama",
                       description=net.description.strip())


def read_network_case(directory: Path, spec: dict, toml_path: Path, toml_text: str) -> NetworkCase:
    """A network case from its case.toml: ``[files] gkf = ...`` (gama-local XML) or
    ``[files] points = ..., observations = ...`` (the plain format)."""
    files = spec.get("files")
    if not isinstance(files, dict):
        if files is None:            # a misspelt [files] is named as such
            check_tables(toml_path, toml_text, spec, CASE_TOML, line_of=lambda key: _line_of(toml_text, key))
        raise InputError(toml_path, None, "missing table [files] (gkf = ..., or points = ... and observations = ...)")
    for table in ("network", "stochastic"):
        if not isinstance(spec.get(table, {}), dict):
            raise InputError(toml_path, _line_of(toml_text, table), f"[{table}] must be a table")
    check_case_toml(toml_path, toml_text, spec, CASE_TOML, line_of=lambda key: _line_of(toml_text, key),
                    context={"files": " for model 'network'"})
    for key, value in files.items():
        if not isinstance(value, str) or not value.strip():
            raise InputError(toml_path, key_line(toml_text, "files", key), f"[files] {key} must be a file name")
    name = spec["case"].get("name", directory.name)
    if not isinstance(name, str):
        raise InputError(toml_path, _line_of(toml_text, "name"), "[case] name must be a string")
    if "gkf" in files:
        if "points" in files or "observations" in files:
            raise InputError(toml_path, _line_of(toml_text, "gkf"),
                             "[files]: give either gkf or points and observations, not both")
        for table, where in (("stochastic", "sigma-apr"), ("network", "<points-observations>")):
            if table in spec:
                raise InputError(toml_path, table_line(toml_text, table),
                                 f"[{table}]: not read for a gama-local case ([files] gkf): the XML's {where} "
                                 "says it; remove the table")
        case = read_gama_case(directory / files["gkf"])
        case.name, case.toml_text = name, toml_text
        return case
    for key in ("points", "observations"):
        if key not in files:
            raise InputError(toml_path, None, f"[files] needs '{key}' for model 'network' (or 'gkf')")
    net = read_plain_network(directory / files["points"], directory / files["observations"], spec, toml_path,
                             toml_text)
    desc = spec["case"].get("description", "")
    return NetworkCase(name=name, network=net, path=toml_path, source_format="csv",
                       description=desc if isinstance(desc, str) else "", toml_text=toml_text)


def _line_of(text: str, key: str):
    """The line where ``key = ...`` is set in a TOML text, or None (numbered as the
    reader numbers lines: :func:`split_lines`, not ``str.splitlines``, which also
    ends a line at U+2028 or a form feed in a string)."""
    for i, line in enumerate(split_lines(text), 1):
        s = line.strip()
        if s.startswith(key) and "=" in s and s[len(key):].lstrip().startswith("="):
            return i
        if s.startswith(f'"{key}"') and "=" in s:
            return i
    return None


def _rows(path: Path, required: tuple, known: tuple):
    """(header line, header, [(line, {column: text})]) of a CSV file with a header line;
    blank lines and lines starting with # are skipped, a column close to a known one
    that the header lacks is an error (:func:`snoop.io.csvfile.csv_rows`)."""
    return csv_rows(path, required, known)


class _Fields:
    """Typed access to one CSV row with errors naming file, line and field; a field
    the row needs whose column the header lacks is named on the header's line."""

    def __init__(self, path, line, row, header_line=1, what="row"):
        self.path, self.line, self.row, self.header_line, self.what = path, line, row, header_line, what

    def error(self, message):
        raise InputError(self.path, self.line, message)

    def missing_column(self, names, why=""):
        """InputError on the header line: the columns ``names`` are missing, which the
        row on this line needs."""
        names = [names] if isinstance(names, str) else list(names)
        why = why or f"the {self.what} on line {self.line} needs {'it' if len(names) == 1 else 'them'}"
        raise InputError(self.path, self.header_line, f"missing column {' or '.join(names)} ({why}; "
                                                      f"header has {', '.join(self.row)})")

    def need(self, name):
        """The column ``name`` must be in the header (InputError on its line)."""
        if name not in self.row:
            self.missing_column(name)

    def text(self, name) -> str:
        return self.row.get(name, "")

    def number(self, name, required=False, positive=False, plausible: limits.Range | None = None,
               unit: str | None = None):
        """The field as a finite number (None when empty and not required), in the
        ``plausible`` range when one is given."""
        t = self.text(name)
        if not t:
            if required:
                self.need(name)
                self.error(f"field '{name}' is empty")
            return None
        v = number(self.path, self.line, name, t, label=f"field '{name}'")
        if positive and not v > 0:
            self.error(f"field '{name}': must be positive, got {t}")
        if plausible is not None:
            plausible.check(self.path, self.line, name, v, unit=unit)
        return v

    def angle(self, name, degrees: bool):
        """(radians, arc seconds as the sigma unit) of an angle field."""
        t = self.text(name)
        if not t:
            self.need(name)
            self.error(f"field '{name}' is empty")
        m = _DMS.match(t)
        if m:
            sign, d, mi, se = m.groups()
            if int(mi) >= 60 or float(se) >= 60:
                self.error(f"field '{name}': '{t}': minutes and seconds must be below 60")
            deg = int(d) + int(mi) / 60 + float(se) / 3600
            limits.ANGLE.check(self.path, self.line, name, deg, DEGREES_PER_GON, "deg")
            return (-deg if sign == "-" else deg) * math.pi / 180, True
        v = self.number(name, required=True)
        limits.ANGLE.check(self.path, self.line, name, v, DEGREES_PER_GON if degrees else 1.0,
                           "deg" if degrees else "gon")
        return (v * math.pi / 180, True) if degrees else (v * GON, False)


def _network_settings(spec, toml_path, toml_text) -> tuple[dict, float]:
    section = spec.get("network", {})
    if not isinstance(section, dict):
        raise InputError(toml_path, _line_of(toml_text, "network"), "[network] must be a table")
    for key in section:
        if key not in _NETWORK_KEYS:
            raise InputError(toml_path, _line_of(toml_text, key),
                             f"[network] {key}: unknown setting (known: {', '.join(sorted(_NETWORK_KEYS))})")
    sto = spec.get("stochastic", {})
    if not isinstance(sto, dict):
        raise InputError(toml_path, _line_of(toml_text, "stochastic"), "[stochastic] must be a table")
    sigma0 = sto.get("sigma0", 10.0)
    value = limits.as_float(sigma0)
    if value is None or not value > 0 or not math.isfinite(value):
        raise InputError(toml_path, _line_of(toml_text, "sigma0"),
                         f"[stochastic] sigma0 must be a positive number (Gama's sigma-apr), got {sigma0!r}")
    limits.SIGMA0.check(toml_path, _line_of(toml_text, "sigma0"), "sigma0", value)
    return section, value


def _defaults(section, toml_path, toml_text) -> dict:
    out = {}
    for key in ("distance-stdev", "direction-stdev", "angle-stdev", "zenith-angle-stdev", "azimuth-stdev"):
        if key not in section:
            continue
        value = section[key]
        line = _line_of(toml_text, key)
        parts = value.split() if isinstance(value, str) else [value]
        nums = [limits.parse_number(p) if isinstance(p, str) else limits.as_float(p) for p in parts]
        if any(v is None or not math.isfinite(v) for v in nums):
            raise InputError(toml_path, line, f"[network] {key}: {value!r} is not a number")
        if key == "distance-stdev":
            if not 1 <= len(nums) <= 3 or nums[0] < 0 or (len(nums) > 1 and nums[1] < 0) \
                    or nums[0] + (nums[1] if len(nums) > 1 else 0) <= 0:
                raise InputError(toml_path, line, f"[network] {key} = {value!r}: want a [b [c]] (a + b D^c mm, "
                                                  "D in km), positive")
            out[key] = tuple(nums + [0.0, 1.0][len(nums) - 1:])[:3]
        else:
            if len(nums) != 1 or not nums[0] > 0 or not math.isfinite(nums[0]):
                raise InputError(toml_path, line, f"[network] {key} = {value!r}: want one positive number (cc)")
            out[key] = nums[0]
    return out


def read_plain_network(points_path: Path, obs_path: Path, spec: dict, toml_path: Path, toml_text: str) -> GamaNetwork:
    """The plain format (module doc) as a :class:`GamaNetwork` (metres, radians)."""
    section, sigma0 = _network_settings(spec, toml_path, toml_text)
    net = GamaNetwork(path=str(obs_path))
    net.parameters.sigma_apr = sigma0
    for key, attr, allowed in (("axes-xy", "axes_xy", _AXES), ("angles", "angles", {"left-handed", "right-handed"})):
        if key in section:
            if not isinstance(section[key], str) or section[key] not in allowed:   # a list is unhashable
                raise InputError(toml_path, _line_of(toml_text, key),
                                 f"[network] {key} = {section[key]!r}: want one of {', '.join(sorted(allowed))}")
            setattr(net, attr, section[key])
    unit = section.get("angle-unit", "gon")
    if unit not in ("gon", "deg"):
        raise InputError(toml_path, _line_of(toml_text, "angle-unit"), f"[network] angle-unit = {unit!r}: want gon or deg")
    defaults = _defaults(section, toml_path, toml_text)
    _read_points(points_path, net)
    _read_observations(obs_path, net, defaults, unit == "deg")
    return net


def _read_points(path, net):
    header_line, header, rows = _rows(path, ("id",), POINT_COLUMNS)
    if not rows:
        raise InputError(path, None, "no points")
    for line, r in rows:
        f = _Fields(path, line, r, header_line, "point")
        pid = r["id"]
        if not pid:
            f.error("field 'id' is empty")
        if pid in net.points:
            f.error(f"point {pid} given twice (first on line {net.points[pid].line})")
        x, y, z = (f.number(c, plausible=limits.COORDINATE) for c in "xyz")
        if (x is None) != (y is None):
            f.error("fields 'x' and 'y' must be given together")
        for flag in ("fix", "adj"):
            if f.text(flag) not in _FLAGS:
                f.error(f"field '{flag}': {f.text(flag)!r} is not one of xy, XY, z, Z, xyz, XYZ, xyZ, XYz")
        net.points[pid] = GamaPoint(pid, x, y, z, fix=f.text("fix"), adj=f.text("adj"), line=line)
    if not any(p.adjusted_xy or p.adjusted_z for p in net.points.values()):
        # as in Gama, a point without adj is not adjusted: with none there is nothing to do
        what = ("no column 'adj'" if "adj" not in header else
                "column 'adj': no point is adjusted (empty, or only on fixed points)")
        raise InputError(path, header_line, f"{what}: nothing to adjust; give the new points "
                                            f"adj = xy, z or xyz (and the known ones fix)")


def _read_observations(path, net, defaults, degrees):
    header_line, _, rows = _rows(path, ("kind", "from"), OBS_COLUMNS)
    if not rows:
        raise InputError(path, None, "no observations")
    clusters: dict = {}

    def cluster(tag, key, label, from_id, line):
        if key not in clusters:
            taken = {c.label for c in net.clusters}
            lab, j = label, 2
            while lab in taken:
                lab, j = f"{label}#{j}", j + 1
            cl = GamaCluster(tag, len(net.clusters), lab, line, from_id=from_id)
            net.clusters.append(cl)
            clusters[key] = cl
        return clusters[key]

    for line, r in rows:
        kind_text = r["kind"]
        f = _Fields(path, line, r, header_line, kind_text or "observation")
        frm = r["from"]
        if not frm:
            f.error("field 'from' is empty")
        if frm not in net.points:
            f.error(f"field 'from': point {frm!r} is not in the points file")
        for name in ("to", "bs", "fs"):
            if f.text(name) and f.text(name) not in net.points:
                f.error(f"field '{name}': point {f.text(name)!r} is not in the points file")
        if kind_text in _SCALAR:
            kind, element, comp = _SCALAR[kind_text]
            o = _scalar(f, kind, element, comp, frm, degrees, net, defaults)
            if kind == Kind.HEIGHT_DIFF:
                cl = cluster("height-differences", ("hd",), "height-differences 1", None, line)
            else:
                cl = cluster("obs", ("obs", frm, f.text("set")), frm, frm, line)
        elif kind_text == "vector":
            o = _vector(f, frm)
            cl = cluster("vectors", ("vec", line), f"vectors {line}", None, line)
        elif kind_text == "coordinate":
            o = _coordinate(f, frm)
            cl = cluster("coordinates", ("coord",), "coordinates 1", None, line)
        else:
            f.error(f"field 'kind': unknown observation {kind_text!r} (height-diff, distance, s-distance, direction, "
                    "angle, z-angle, azimuth, vector, coordinate)")
        o.cluster = cl.index
        cl.observations.append(len(net.observations))
        net.observations.append(o)


def _scalar(f: _Fields, kind, element, comp, frm, degrees, net, defaults) -> GamaObservation:
    angular = kind in (Kind.DIRECTION, Kind.ANGLE, Kind.Z_ANGLE, Kind.AZIMUTH)
    if angular:
        val, arcsec = f.angle("val", degrees)
        scale = ARCSEC if arcsec else CC
    else:
        val, arcsec = f.number("val", required=True, positive=kind != Kind.HEIGHT_DIFF, plausible=limits.LENGTH), False
        scale = MM
    o = GamaObservation(kind, element, -1, f.line, from_id=frm, value=np.array([val]), components=(comp,),
                        unit_scale=np.array([scale]), dms=arcsec, from_dh=f.number("from_dh", plausible=limits.LENGTH),
                        to_dh=f.number("to_dh", plausible=limits.LENGTH),
                        dist_km=f.number("dist", positive=True, plausible=KM_LENGTH, unit="km"))
    if kind == Kind.ANGLE:
        if not f.text("bs") or not f.text("fs"):
            lacking = [c for c in ("bs", "fs") if c not in f.row]
            f.error("an angle needs fields 'bs' and 'fs' (backsight and foresight" +
                    (f"; the header has no column {' and '.join(lacking)})" if lacking else ")"))
        if f.text("bs") == f.text("fs"):
            f.error(f"fields 'bs' and 'fs' are the same point {f.text('bs')!r}")
        o.left_id, o.right_id = f.text("bs"), f.text("fs")
    else:
        if not f.text("to"):
            f.need("to")
            f.error("field 'to' is empty")
        o.to_id = f.text("to")
    if frm in (o.to_id, o.left_id, o.right_id):
        f.error(f"fields 'from' and 'to' are the same point {frm!r}")
    s = f.number("stdev", positive=True, plausible=limits.SIGMA)
    if s is not None:
        o.sigma, o.sigma_source = np.array([s * scale]), "stdev"
    elif kind == Kind.HEIGHT_DIFF:
        if o.dist_km is None:
            if "stdev" not in f.row and "dist" not in f.row:
                f.missing_column(("stdev", "dist"), f"the height difference on line {f.line} needs one of them")
            f.error("field 'stdev' is empty (a height difference needs stdev or dist)")
        o.sigma, o.sigma_source = np.array([net.parameters.sigma_apr * math.sqrt(o.dist_km) * MM]), "dist"
    else:
        d = defaults.get(_DEFAULT_ATTR[kind])
        if d is None:
            if "stdev" not in f.row:
                f.missing_column("stdev", f"the {f.what} on line {f.line} has no stdev and [network] has no "
                                          f"{_DEFAULT_ATTR[kind]}")
            f.error(f"field 'stdev' is empty and [network] has no {_DEFAULT_ATTR[kind]}")
        if kind in (Kind.DISTANCE, Kind.S_DISTANCE):
            a, b, c = d
            o.sigma = np.array([(a + b * (val / 1000.0) ** c) * MM])
        else:
            o.sigma = np.array([d * scale])
        o.sigma_source = "default"
    return o


def _vector(f: _Fields, frm) -> GamaObservation:
    to = f.text("to")
    if not to:
        f.need("to")
        f.error("field 'to' is empty")
    if to == frm:
        f.error(f"fields 'from' and 'to' are the same point {frm!r}")
    val = np.array([f.number(c, required=True, plausible=limits.LENGTH) for c in ("dx", "dy", "dz")])
    sig = np.array([f.number(c, required=True, positive=True, plausible=limits.SIGMA, unit="mm")
                    for c in ("sdx", "sdy", "sdz")]) * MM
    return GamaObservation(Kind.VECTOR, "vec", -1, f.line, from_id=frm, to_id=to, value=val,
                           components=("dx", "dy", "dz"), sigma=sig, sigma_source="stdev",
                           unit_scale=np.full(3, MM), from_dh=f.number("from_dh", plausible=limits.LENGTH),
                           to_dh=f.number("to_dh", plausible=limits.LENGTH))


def _coordinate(f: _Fields, frm) -> GamaObservation:
    comps = tuple(c for c in "xyz" if f.text(c))
    if not comps:
        if not any(c in f.row for c in "xyz"):
            f.missing_column(tuple("xyz"), f"the coordinate on line {f.line} needs at least one of them")
        f.error("an observed coordinate needs at least one of the fields 'x', 'y', 'z'")
    if ("x" in comps) != ("y" in comps):
        f.error("fields 'x' and 'y' must be given together")
    val = np.array([f.number(c, required=True, plausible=limits.COORDINATE) for c in comps])
    sig = np.array([f.number("s" + c, required=True, positive=True, plausible=limits.SIGMA, unit="mm")
                    for c in comps]) * MM
    return GamaObservation(Kind.COORDINATE, "point", -1, f.line, from_id=frm, to_id=frm, value=val,
                           components=comps, sigma=sig, sigma_source="stdev", unit_scale=np.full(len(comps), MM))


# -- writing ------------------------------------------------------------------------------
def write_network_case(case: NetworkCase, directory: Path) -> Path:
    """Write ``case`` in its input's format into ``directory`` with the eliminated
    observations left out (an observed point keeps its components that stayed in).
    gama-local XML: ``<name>.gkf`` (returned); plain: case.toml and its two CSV files
    (the directory is returned). Never writes over the input."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    net = case.network
    keep = case.kept()
    dropped = {k: comps for k, comps in case.removed.items() if keep[k]}
    if case.source_format == "gama":
        out = directory / Path(case.path).name
        if out.resolve() == Path(case.path).resolve():
            raise InputError(out, None, "the cleaned case would overwrite the input: choose another directory")
        write_gama(net, out, keep=keep, dropped=dropped, notes={k: why for k, why in case.notes.items() if k in case.removed})
        return out
    src = Path(case.path).parent
    files = {"points": None, "observations": None}
    spec = tomllib.loads(case.toml_text)
    files.update(spec.get("files", {}))
    if (directory / "case.toml").resolve() == Path(case.path).resolve():
        raise InputError(directory, None, "the cleaned case would overwrite the input: choose another directory")
    (directory / "case.toml").write_text(case.toml_text)
    (directory / files["points"]).write_bytes((src / files["points"]).read_bytes())
    _write_observations(src / files["observations"], directory / files["observations"], net, keep, dropped)
    return directory


def _write_observations(src: Path, dst: Path, net: GamaNetwork, keep, dropped) -> None:
    """The observations file with the lines of eliminated observations left out and the
    eliminated components of an observed point emptied; every other line as it was."""
    by_line = {o.line: k for k, o in enumerate(net.observations)}
    lines = split_lines(read_text(src), keepends=True)       # numbered as the reader numbers them
    header = None
    out = []
    for no, text in enumerate(lines, 1):
        k = by_line.get(no)
        if k is None:
            out.append(text)
            if header is None and text.strip() and not text.lstrip().startswith("#"):
                header = next(csv.reader([text]))
                header = [h.strip() for h in header]
            continue
        if not keep[k]:
            continue
        if k in dropped:
            row = next(csv.reader([text]))
            for comp in dropped[k]:
                for col in (comp, "s" + comp):
                    if col in header:
                        row[header.index(col)] = ""
            buf = io.StringIO()
            csv.writer(buf, lineterminator="").writerow(row)
            text = buf.getvalue() + ("\n" if text.endswith("\n") else "")
        out.append(text)
    dst.write_text("".join(out))

