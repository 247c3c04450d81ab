"""GNU Gama's gama-local XML: the input reader and a writer (the cleaned network).
(gama-local's own adjustment output, which the tests compare with, is read by
``tests/gama_output.py``.)

Parser: the standard library's expat (``xml.parsers.expat``) with a small tree
builder that records ``CurrentLineNumber`` for every element. Expat is what
gama-local itself uses, it needs no extra dependency (lxml is not installed with
snoop), it reports the line of a syntax error, and it reads no external entities; a
DOCTYPE is refused outright (gama-local XML has none), so no entity expansion at all.

Units as Gama defines them (manual, chapter "XML input data format for gama-local"):
distances and coordinates in metres, their standard deviations in millimetres;
angles in gon with standard deviations in cc (1e-4 gon), or in degrees written
``d-m-s`` (e.g. ``240-0-0``) with standard deviations in arc seconds; covariance
matrices in mm^2 / cc^2 (arcsec^2 for d-m-s angles), upper band by rows. Defaults of
``<points-observations>``: ``distance-stdev="a [b [c]]"`` gives sigma = a + b D^c mm,
D the observed distance in km (b = 0, c = 1 when missing), for horizontal and slope
distances; ``direction-stdev``, ``angle-stdev``, ``zenith-angle-stdev``,
``azimuth-stdev`` in cc. A height difference without ``stdev`` but with ``dist``
(km) has sigma = sigma_apr sqrt(dist) mm. Internally: metres and radians.

Every error is an :class:`snoop.errors.InputError` ``file:line: what is wrong`` naming
the element and the attribute. Input files are never modified.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

import numpy as np

from snoop.data.network import (
    ARCSEC, CC, GON, MM, GamaCluster, GamaNetwork, GamaObservation, GamaParameters, GamaPoint, Kind)
from snoop.errors import InputError
from snoop.io import limits
from snoop.io.fields import number

__all__ = ["read_gama", "write_gama", "Element", "parse_xml"]


# -- a minimal element tree with line numbers ------------------------------------------
@dataclass
class Element:
    tag: str
    attrs: dict
    line: int
    children: list = field(default_factory=list)
    text: str = ""
    record: int | None = None      # index of the observation record made from it

    def find(self, tag):
        return [c for c in self.children if c.tag == tag]


def parse_xml(path) -> Element:
    """Parse ``path`` with expat into an :class:`Element` tree (1-based lines)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror or exc}") from None
    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[Element] = []
    root: list[Element] = []

    def start(tag, attrs):
        el = Element(tag, dict(attrs), parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(el)
        else:
            root.append(el)
        stack.append(el)

    def end(tag):
        stack.pop()

    def chars(text):
        if stack:
            stack[-1].text += text

    def doctype(*_args):
        raise InputError(path, parser.CurrentLineNumber, "a DOCTYPE is not allowed in gama-local XML")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    parser.StartDoctypeDeclHandler = doctype
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise InputError(path, exc.lineno, f"malformed XML: {expat.ErrorString(exc.code)}") from None
    return root[0]


# -- numbers ---------------------------------------------------------------------------
DEGREES_PER_GON = 0.9        # the angle range (limits.ANGLE, in gon) in degrees
KM_PER_M = 1e-3              # the length range (limits.LENGTH, in m) in km (<dh dist>)
_DMS = re.compile(r"^([+-]?)(\d+)-(\d+)-(\d+\.?\d*|\.\d+)$")


class _Ctx:
    def __init__(self, path):
        self.path = str(path)

    def error(self, el: Element | None, message: str):
        raise InputError(self.path, el.line if el is not None else None, message)

    def number(self, el, name, value=None, positive=False, nonnegative=False, plausible: limits.Range | None = None,
               factor: float = 1.0, unit: str | None = None):
        """The attribute ``name`` (or ``value``) as a finite number, in the ``plausible``
        range when one is given (its limits times ``factor``, in ``unit``)."""
        text = el.attrs.get(name) if value is None else value
        v = number(self.path, el.line, name, text, label=f"<{el.tag}> attribute {name}={text!r}", quote=False,
                   words=False)
        if positive and not v > 0:
            self.error(el, f"<{el.tag}> attribute {name}={text!r}: must be positive")
        if nonnegative and v < 0:
            self.error(el, f"<{el.tag}> attribute {name}={text!r}: must not be negative")
        if plausible is not None and not plausible.contains(v, factor):
            self.error(el, f"<{el.tag}> attribute {name}={text!r}: outside the plausible range of "
                           f"{plausible.quantity} ({plausible.describe(name, factor, unit)})")
        return v

    def opt_number(self, el, name, **kw):
        return self.number(el, name, **kw) if name in el.attrs else None

    def angle(self, el, name):
        """An angle attribute in gon or d-m-s: (radians, is_dms)."""
        text = el.attrs[name]
        s = text.strip()
        m = _DMS.match(s)
        if m:
            sign, d, mi, se = m.groups()
            if int(mi) >= 60 or float(se) >= 60:
                self.error(el, f"<{el.tag}> attribute {name}={text!r}: minutes and seconds must be below 60")
            deg = int(d) + int(mi) / 60 + float(se) / 3600
            if not limits.ANGLE.contains(deg, DEGREES_PER_GON):
                self.error(el, f"<{el.tag}> attribute {name}={text!r}: outside the plausible range of an angle "
                               f"({limits.ANGLE.describe(name, DEGREES_PER_GON, 'deg')})")
            return (-deg if sign == "-" else deg) * math.pi / 180, True
        if limits.parse_number(s, words=False) is None:
            self.error(el, f"<{el.tag}> attribute {name}={text!r}: not an angle (gon, or degrees as d-m-s)")
        return self.number(el, name, plausible=limits.ANGLE) * GON, False

    def check(self, el, allowed, required=()):
        for a in el.attrs:
            if a not in allowed:
                self.error(el, f"<{el.tag}>: unknown attribute {a!r}")
        for a in required:
            if a not in el.attrs:
                self.error(el, f"<{el.tag}>: missing attribute {a!r}")
            if not el.attrs[a].strip():
                self.error(el, f"<{el.tag}> attribute {a!r} is empty")
        if el.tag not in ("description", "cov-mat") and el.text.strip():
            self.error(el, f"<{el.tag}>: unexpected text {el.text.strip()[:30]!r}")

    def pid(self, el, name):
        v = el.attrs.get(name)
        if v is None:
            return None
        v = v.strip()
        if not v:
            self.error(el, f"<{el.tag}> attribute {name!r} is empty")
        return v


# -- the reader --------------------------------------------------------------------------
_AXES = {"ne", "sw", "es", "wn", "en", "nw", "se", "ws"}
_COORD_FLAGS = {"", "xy", "XY", "z", "Z", "xyz", "XYZ", "xyZ", "XYz"}
_PARAM_ATTRS = {"sigma-apr", "conf-pr", "tol-abs", "sigma-act", "update-constrained-coordinates",
                "algorithm", "cov-band", "latitude", "ellipsoid", "epoch", "angles"}
_PO_DEFAULTS = {"distance-stdev", "direction-stdev", "angle-stdev", "zenith-angle-stdev", "azimuth-stdev"}
_OBS_ELEMENTS = {
    # element: (kind, attributes allowed, required, component, default-stdev attribute)
    "direction": (Kind.DIRECTION, {"from", "to", "val", "stdev", "from_dh", "to_dh", "extern"},
                  ("to", "val"), "dir", "direction-stdev"),
    "distance": (Kind.DISTANCE, {"from", "to", "val", "stdev", "from_dh", "to_dh", "extern"},
                 ("to", "val"), "d", "distance-stdev"),
    "angle": (Kind.ANGLE, {"from", "bs", "fs", "left", "right", "val", "stdev", "from_dh", "bs_dh",
                           "fs_dh", "left_dh", "right_dh", "extern"}, ("val",), "ang", "angle-stdev"),
    "s-distance": (Kind.S_DISTANCE, {"from", "to", "val", "stdev", "from_dh", "to_dh", "extern"},
                   ("to", "val"), "s", "distance-stdev"),
    "z-angle": (Kind.Z_ANGLE, {"from", "to", "val", "stdev", "from_dh", "to_dh", "extern"},
                ("to", "val"), "zen", "zenith-angle-stdev"),
    "azimuth": (Kind.AZIMUTH, {"from", "to", "val", "stdev", "from_dh", "to_dh", "extern"},
                ("to", "val"), "az", "azimuth-stdev"),
}


def read_gama(path) -> GamaNetwork:
    """Read a gama-local XML input file into a :class:`GamaNetwork` (metres, radians)."""
    ctx = _Ctx(path)
    root = parse_xml(path)
    if root.tag != "gama-local":
        ctx.error(root, f"root element is <{root.tag}>, want <gama-local>")
    for a in root.attrs:
        if not (a == "xmlns" or a.startswith("xmlns:") or a.startswith("xsi:") or a == "version"):
            ctx.error(root, f"<gama-local>: unknown attribute {a!r}")
    nets = root.find("network")
    others = [c for c in root.children if c.tag != "network"]
    if others:
        ctx.error(others[0], f"<{others[0].tag}>: unknown element in <gama-local>")
    if len(nets) != 1:
        ctx.error(root, f"<gama-local> must contain exactly one <network>, found {len(nets)}")
    net_el = nets[0]
    ctx.check(net_el, {"axes-xy", "angles", "epoch"})
    net = GamaNetwork(path=str(path), tree=root)
    if "axes-xy" in net_el.attrs:
        ax = net_el.attrs["axes-xy"].strip()
        if ax not in _AXES:
            ctx.error(net_el, f"<network> attribute axes-xy={ax!r}: want one of {', '.join(sorted(_AXES))}")
        net.axes_xy = ax
    if "angles" in net_el.attrs:
        an = net_el.attrs["angles"].strip()
        if an not in ("left-handed", "right-handed"):
            ctx.error(net_el, f"<network> attribute angles={an!r}: want left-handed or right-handed")
        net.angles = an
    if "epoch" in net_el.attrs:
        ctx.number(net_el, "epoch")
    descriptions = []
    po_sections = []
    for sec in net_el.children:
        if sec.tag == "description":
            ctx.check(sec, set())
            if sec.children:
                ctx.error(sec.children[0], f"<{sec.children[0].tag}>: unexpected element in <description>")
            descriptions.append(sec.text.strip("\n"))
        elif sec.tag == "parameters":
            _read_parameters(ctx, sec, net.parameters)
        elif sec.tag == "points-observations":
            po_sections.append(sec)
        else:
            ctx.error(sec, f"<{sec.tag}>: unknown element in <network>")
    if not po_sections:
        ctx.error(net_el, "<network> has no <points-observations>")
    net.description = "\n".join(descriptions)
    for sec in po_sections:
        _read_points_observations(ctx, sec, net)
    _check_references(ctx, net)
    return net


def _read_parameters(ctx, el, par: GamaParameters):
    ctx.check(el, _PARAM_ATTRS)
    if el.children:
        ctx.error(el.children[0], f"<{el.children[0].tag}>: unexpected element in <parameters>")
    if "sigma-apr" in el.attrs:
        par.sigma_apr = ctx.number(el, "sigma-apr", positive=True, plausible=limits.SIGMA0)
    if "conf-pr" in el.attrs:
        par.conf_pr = ctx.number(el, "conf-pr")
        if not 0 < par.conf_pr < 1:
            ctx.error(el, f"<parameters> attribute conf-pr={el.attrs['conf-pr']!r}: must be between 0 and 1")
    if "tol-abs" in el.attrs:
        par.tol_abs = ctx.number(el, "tol-abs", positive=True)
    if "sigma-act" in el.attrs:
        v = el.attrs["sigma-act"].strip()
        if v not in ("apriori", "aposteriori"):
            ctx.error(el, f"<parameters> attribute sigma-act={v!r}: want apriori or aposteriori")
        par.sigma_act = v
    if "update-constrained-coordinates" in el.attrs:
        v = el.attrs["update-constrained-coordinates"].strip()
        if v not in ("yes", "no"):
            ctx.error(el, f"<parameters> attribute update-constrained-coordinates={v!r}: want yes or no")
        par.update_constrained_coordinates = v == "yes"
    if "algorithm" in el.attrs:
        v = el.attrs["algorithm"].strip()
        if v not in ("gso", "svd", "cholesky", "envelope"):
            ctx.error(el, f"<parameters> attribute algorithm={v!r}: want gso, svd, cholesky or envelope")
        par.algorithm = v
    if "cov-band" in el.attrs:
        par.cov_band = int(ctx.number(el, "cov-band"))
    for name in ("latitude", "epoch"):
        if name in el.attrs:
            ctx.number(el, name)


def _parse_defaults(ctx, el) -> dict:
    ctx.check(el, _PO_DEFAULTS)
    out = {}
    for name in _PO_DEFAULTS:
        if name not in el.attrs:
            continue
        parts = el.attrs[name].split()
        if name == "distance-stdev":
            if not 1 <= len(parts) <= 3:
                ctx.error(el, f"<points-observations> attribute distance-stdev={el.attrs[name]!r}: "
                              "want 1 to 3 numbers a [b [c]] (a + b D^c mm, D in km)")
            abc = [ctx.number(el, name, value=p) for p in parts] + [0.0, 1.0][len(parts) - 1:]
            if abc[0] < 0 or abc[1] < 0 or abc[0] + abc[1] <= 0:
                ctx.error(el, f"<points-observations> attribute distance-stdev={el.attrs[name]!r}: "
                              "must give a positive standard deviation")
            out[name] = tuple(abc[:3])
        else:
            if len(parts) != 1:
                ctx.error(el, f"<points-observations> attribute {name}={el.attrs[name]!r}: want one number (cc)")
            out[name] = ctx.number(el, name, value=parts[0], positive=True, plausible=limits.SIGMA, unit="cc")
    return out


def _read_points_observations(ctx, sec, net: GamaNetwork):
    defaults = _parse_defaults(ctx, sec)
    counters: dict[str, int] = {}
    for el in sec.children:
        if el.tag == "point":
            _read_point(ctx, el, net)
        elif el.tag in ("obs", "height-differences", "vectors", "coordinates"):
            counters[el.tag] = counters.get(el.tag, 0) + 1
            _read_cluster(ctx, el, net, defaults, counters)
        else:
            ctx.error(el, f"<{el.tag}>: unknown element in <points-observations>")


def _read_point(ctx, el, net):
    ctx.check(el, {"id", "x", "y", "z", "fix", "adj"}, ("id",))
    if el.children:
        ctx.error(el.children[0], f"<{el.children[0].tag}>: unexpected element in <point>")
    pid = ctx.pid(el, "id")
    for flag in ("fix", "adj"):
        if flag in el.attrs and el.attrs[flag].strip() not in _COORD_FLAGS:
            ctx.error(el, f"<point id={pid!r}> attribute {flag}={el.attrs[flag]!r}: want one of "
                          "xy, XY, z, Z, xyz, XYZ, xyZ, XYz")
    x, y, z = (ctx.opt_number(el, c, plausible=limits.COORDINATE) for c in "xyz")
    if (x is None) != (y is None):
        ctx.error(el, f"<point id={pid!r}>: x and y must be given together")
    p = net.points.get(pid)
    if p is None:
        p = net.points[pid] = GamaPoint(pid, line=el.line)
    # Gama merges repeated <point> entries of one id: later values complete earlier ones
    if x is not None:
        p.x, p.y = x, y
    if z is not None:
        p.z = z
    if "fix" in el.attrs:
        p.fix = el.attrs["fix"].strip()
    if "adj" in el.attrs:
        p.adj = el.attrs["adj"].strip()


def _read_cov(ctx, el, dim_expected, unit_scale, what) -> tuple[np.ndarray, int]:
    """The upper band of a <cov-mat> by rows -> full k x k matrix in internal units."""
    ctx.check(el, {"dim", "band"}, ("dim", "band"))
    if el.children:
        ctx.error(el.children[0], f"<{el.children[0].tag}>: unexpected element in <cov-mat>")
    dim_f = ctx.number(el, "dim", positive=True)
    band_f = ctx.number(el, "band", nonnegative=True)
    if dim_f != int(dim_f) or band_f != int(band_f):
        ctx.error(el, "<cov-mat> attributes dim and band must be integers")
    dim, band = int(dim_f), int(band_f)
    if dim != dim_expected:
        ctx.error(el, f"<cov-mat> dim={dim} does not match the {dim_expected} observations of {what}")
    band = min(band, dim - 1)
    tokens = el.text.split()
    want = sum(min(band, dim - 1 - i) + 1 for i in range(dim))
    if len(tokens) != want:
        ctx.error(el, f"<cov-mat dim={dim} band={band}>: has {len(tokens)} numbers, want {want} "
                      "(the upper band row by row)")
    cov = np.zeros((dim, dim))
    k = 0
    for i in range(dim):
        for j in range(i, min(dim, i + band + 1)):
            cov[i, j] = cov[j, i] = number(ctx.path, el.line, "<cov-mat>", tokens[k], words=False)
            k += 1
    if np.any(np.diag(cov) <= 0):
        ctx.error(el, f"<cov-mat>: variance {int(np.argmin(np.diag(cov))) + 1} is not positive")
    for i, var in enumerate(np.diag(cov)):
        if not limits.SIGMA.contains(math.sqrt(var)):
            ctx.error(el, f"<cov-mat>: variance {i + 1} ({var:g}) is outside the plausible range of a standard "
                          f"deviation squared ({limits.SIGMA.describe('sigma')})")
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        ctx.error(el, "<cov-mat>: the matrix is not positive definite")
    scale = np.asarray(unit_scale)
    return cov * np.outer(scale, scale), band


def _stdev(ctx, el, obs: GamaObservation, defaults, net, default_attr, input_scale):
    """The a priori sigma (internal units) of a scalar observation as Gama reads it."""
    if "stdev" in el.attrs:
        obs.sigma_source = "stdev"
        return ctx.number(el, "stdev", positive=True, plausible=limits.SIGMA) * input_scale
    if obs.kind == Kind.HEIGHT_DIFF:
        if obs.dist_km is not None:
            obs.sigma_source = "dist"
            return net.parameters.sigma_apr * math.sqrt(obs.dist_km) * MM
        return None
    d = defaults.get(default_attr)
    if d is None:
        return None
    obs.sigma_source = "default"
    if default_attr == "distance-stdev":
        a, b, c = d
        return (a + b * (obs.value[0] / 1000.0) ** c) * MM
    return d * CC


def _read_cluster(ctx, el, net, defaults, counters):
    tag = el.tag
    k = len(net.clusters)
    allowed = {"obs": {"from", "from_dh", "orientation"}, "height-differences": set(),
               "vectors": set(), "coordinates": set()}[tag]
    ctx.check(el, allowed)
    from_id = ctx.pid(el, "from") if tag == "obs" else None
    from_dh = ctx.opt_number(el, "from_dh", plausible=limits.LENGTH) if tag == "obs" else None
    if tag == "obs" and "orientation" in el.attrs:
        ctx.angle(el, "orientation")
    label = from_id if (tag == "obs" and from_id) else f"{tag} {counters[tag]}"
    taken = {c.label for c in net.clusters}
    if label in taken:
        j = 2
        while f"{label}#{j}" in taken:
            j += 1
        label = f"{label}#{j}"
    cl = GamaCluster(tag, k, label, el.line, from_id=from_id, from_dh=from_dh)
    net.clusters.append(cl)
    cov_el = None
    scales = []          # per scalar component: input sigma unit -> internal
    missing = []         # (observation, element) without a sigma
    child_tags = {"obs": set(_OBS_ELEMENTS), "height-differences": {"dh"}, "vectors": {"vec"},
                  "coordinates": {"point"}}[tag]
    for child in el.children:
        if child.tag == "cov-mat":
            if cov_el is not None:
                ctx.error(child, f"<{tag}> has more than one <cov-mat>")
            cov_el = child
            continue
        if cov_el is not None:
            ctx.error(child, f"<{child.tag}> after the <cov-mat> of <{tag}>: the cov-mat must come last")
        if child.tag not in child_tags:
            ctx.error(child, f"<{child.tag}>: unknown element in <{tag}>")
        if child.children:
            ctx.error(child.children[0], f"<{child.children[0].tag}>: unexpected element in <{child.tag}>")
        obs = _read_observation(ctx, child, cl, net)
        idx = len(net.observations)
        child.record = idx
        net.observations.append(obs)
        cl.observations.append(idx)
        scales.extend(obs.unit_scale)
        if tag == "obs" or tag == "height-differences":
            default_attr = _OBS_ELEMENTS[child.tag][4] if tag == "obs" else None
            s = _stdev(ctx, child, obs, defaults, net, default_attr, obs.unit_scale[0])
            obs.sigma = np.array([np.nan if s is None else s])
            if s is None:
                missing.append((obs, child))
        else:
            obs.sigma = np.full(obs.size, np.nan)
            missing.append((obs, child))
    if not cl.observations:
        ctx.error(el, f"<{tag}> contains no observations")
    if tag == "obs" and from_id is None and cl.from_id is not None:
        # an <obs> without 'from' whose directions name their stand-point: label it by it
        taken = {c.label for c in net.clusters[:-1]}
        label = cl.from_id
        j = 2
        while label in taken:
            label = f"{cl.from_id}#{j}"
            j += 1
        cl.label = label
    if cov_el is not None:
        what = f"<{tag}> at line {el.line}"
        cov, band = _read_cov(ctx, cov_el, len(scales), scales, what)
        cl.covariance, cl.cov_band, cl.cov_line = cov, band, cov_el.line
        sig = np.sqrt(np.diag(cov))
        pos = 0
        for i in cl.observations:
            o = net.observations[i]
            o.sigma = sig[pos:pos + o.size].copy()
            o.sigma_source = "cov-mat"
            pos += o.size
    elif missing:
        obs, child = missing[0]
        if tag in ("vectors", "coordinates"):
            ctx.error(child, f"<{child.tag}>: no standard deviations (<{tag}> needs a <cov-mat>)")
        hint = ("stdev or dist" if obs.kind == Kind.HEIGHT_DIFF
                else f"stdev, <points-observations {_OBS_ELEMENTS[child.tag][4]}> or a <cov-mat>")
        ctx.error(child, f"<{child.tag}>: no standard deviation (give {hint})")


def _read_observation(ctx, el, cl: GamaCluster, net) -> GamaObservation:
    tag = el.tag
    if tag == "dh":
        ctx.check(el, {"from", "to", "val", "stdev", "dist", "extern"}, ("from", "to", "val"))
        o = GamaObservation(Kind.HEIGHT_DIFF, tag, cl.index, el.line, from_id=ctx.pid(el, "from"),
                            to_id=ctx.pid(el, "to"), value=np.array([ctx.number(el, "val", plausible=limits.LENGTH)]),
                            components=("dh",), unit_scale=np.array([MM]),
                            dist_km=ctx.opt_number(el, "dist", positive=True, plausible=limits.LENGTH,
                                                   factor=KM_PER_M, unit="km"), extern=el.attrs.get("extern"))
        return o
    if tag == "vec":
        ctx.check(el, {"from", "to", "dx", "dy", "dz", "from_dh", "to_dh", "extern"},
                  ("from", "to", "dx", "dy", "dz"))
        o = GamaObservation(Kind.VECTOR, tag, cl.index, el.line, from_id=ctx.pid(el, "from"),
                            to_id=ctx.pid(el, "to"),
                            value=np.array([ctx.number(el, c, plausible=limits.LENGTH) for c in ("dx", "dy", "dz")]),
                            components=("dx", "dy", "dz"), unit_scale=np.full(3, MM),
                            from_dh=ctx.opt_number(el, "from_dh", plausible=limits.LENGTH),
                            to_dh=ctx.opt_number(el, "to_dh", plausible=limits.LENGTH),
                            extern=el.attrs.get("extern"))
        return o
    if tag == "point":       # a point of <coordinates>
        ctx.check(el, {"id", "x", "y", "z", "extern"}, ("id",))
        comps = tuple(c for c in "xyz" if c in el.attrs)
        if not comps:
            ctx.error(el, "<point> in <coordinates> gives no coordinate (x, y, z)")
        if ("x" in comps) != ("y" in comps):
            ctx.error(el, "<point> in <coordinates>: x and y must be given together")
        pid = ctx.pid(el, "id")
        return GamaObservation(Kind.COORDINATE, tag, cl.index, el.line, from_id=pid, to_id=pid,
                               value=np.array([ctx.number(el, c, plausible=limits.COORDINATE) for c in comps]),
                               components=comps,
                               unit_scale=np.full(len(comps), MM), extern=el.attrs.get("extern"))
    kind, allowed, required, comp, _ = _OBS_ELEMENTS[tag]
    ctx.check(el, allowed, required)
    frm = ctx.pid(el, "from") or cl.from_id
    if frm is None:
        ctx.error(el, f"<{tag}>: missing attribute 'from' (neither here nor in <obs>)")
    if kind == Kind.DIRECTION:
        if cl.from_id is None:
            cl.from_id = frm
        elif frm != cl.from_id:
            ctx.error(el, f"<direction> from={frm!r}: the directions of one <obs> must share one stand-point "
                          f"({cl.from_id!r})")
    from_dh = ctx.opt_number(el, "from_dh", plausible=limits.LENGTH)
    if from_dh is None:
        from_dh = cl.from_dh
    if kind in (Kind.DIRECTION, Kind.ANGLE, Kind.Z_ANGLE, Kind.AZIMUTH):
        val, dms = ctx.angle(el, "val")
        scale = ARCSEC if dms else CC
    else:
        val, dms = ctx.number(el, "val", positive=True, plausible=limits.LENGTH), False
        scale = MM
    o = GamaObservation(kind, tag, cl.index, el.line, from_id=frm, value=np.array([val]), components=(comp,),
                        unit_scale=np.array([scale]), dms=dms, from_dh=from_dh, extern=el.attrs.get("extern"))
    if kind == Kind.ANGLE:
        left = el.attrs.get("bs", el.attrs.get("left"))
        right = el.attrs.get("fs", el.attrs.get("right"))
        if ("bs" in el.attrs and "left" in el.attrs) or ("fs" in el.attrs and "right" in el.attrs):
            ctx.error(el, "<angle>: give the backsight as bs or left and the foresight as fs or right, not both")
        if left is None:
            ctx.error(el, "<angle>: missing attribute 'bs' (or 'left')")
        if right is None:
            ctx.error(el, "<angle>: missing attribute 'fs' (or 'right')")
        o.left_id, o.right_id = left.strip(), right.strip()
        if not o.left_id or not o.right_id:
            ctx.error(el, "<angle>: empty bs / fs point id")
        if o.left_id == o.right_id:
            ctx.error(el, f"<angle>: backsight and foresight are the same point {o.left_id!r}")
    else:
        o.to_id = ctx.pid(el, "to")
        o.to_dh = ctx.opt_number(el, "to_dh", plausible=limits.LENGTH)
    if o.from_id in (o.to_id, o.left_id, o.right_id):
        ctx.error(el, f"<{tag}>: from and to are the same point {o.from_id!r}")
    return o


def _check_references(ctx, net: GamaNetwork):
    for o in net.observations:
        el = _Located(o.line)
        if o.from_id == o.to_id and o.kind not in (Kind.COORDINATE,):
            ctx.error(el, f"<{o.element}>: from and to are the same point {o.from_id!r}")
        for pid in (o.from_id, o.to_id, o.left_id, o.right_id):
            if pid is not None and pid not in net.points:
                ctx.error(el, f"<{o.element}>: point {pid!r} is not defined by a <point>")


@dataclass
class _Located:
    line: int | None


# -- the writer --------------------------------------------------------------------------
def write_gama(network: GamaNetwork, path, keep=None, dropped=None, notes=None) -> None:
    """Write ``network`` as gama-local XML to ``path``, with the observation records not
    in ``keep`` (None: all; a boolean mask over ``network.observations``; or an
    iterable of record indices) commented out: ``<!-- snoop: eliminated (reason):
    <distance ... /> -->``, ``notes``: record index -> the reason (none given: no
    reason). ``dropped``: record index -> coordinate components (``x``, ``y``, ``z``)
    left out of a kept ``<point>`` of ``<coordinates>`` (a comment says which).
    Cov-mats are cut down to the kept rows; clusters left empty are commented out.
    The input's comments are kept where they were (read again from
    ``network.path``; left out when that file is gone or no longer the one read).
    Values are written as they were read (no rounding)."""
    n = len(network.observations)
    if keep is None:
        mask = np.ones(n, bool)
    else:
        arr = np.asarray(list(keep) if not isinstance(keep, np.ndarray) else keep)
        if arr.dtype == bool:
            if len(arr) != n:
                raise ValueError(f"keep has {len(arr)} entries, the network {n} observation records")
            mask = arr.copy()
        else:
            mask = np.zeros(n, bool)
            mask[arr.astype(int)] = True
    w = _Writer(network, mask, dropped or {}, notes or {}, _source_comments(network))
    w.out.append('<?xml version="1.0" ?>\n')
    w.comments("", None, 0)
    w.element(network.tree, 0, ())
    w.comments("", None, 1)
    Path(path).write_text("".join(w.out), encoding="utf-8")


def _attr_text(attrs):
    # the writer's escaping: imported here, as xml.sax.saxutils imports urllib.request and
    # http.client (10 ms), which reading a network never needs
    from xml.sax.saxutils import quoteattr
    return "".join(f" {k}={quoteattr(v)}" for k, v in attrs.items())


def _comment_text(text: str) -> str:
    """``text`` made safe inside an XML comment (no ``--``, no final ``-``)."""
    while "--" in text:
        text = text.replace("--", "- -")
    return text + " " if text.endswith("-") else text


def _source_comments(network: GamaNetwork) -> dict:
    """The comments of the input file: (parent's child-index path, or None above the
    root; index of the element child they precede) -> their texts. Empty when the file
    cannot be read or its elements are not those of ``network.tree`` any more."""
    if network.tree is None or not network.path:
        return {}
    try:
        data = Path(network.path).read_bytes()
    except OSError:
        return {}
    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list = []              # per open element: [its path, element children seen]
    top = [0]
    seen, found = [], {}

    def start(tag, attrs):
        if stack:
            parent = stack[-1]
            me = (*parent[0], parent[1])
            parent[1] += 1
        else:
            me = ()
            top[0] += 1
        seen.append((tag, parser.CurrentLineNumber))
        stack.append([me, 0])

    def end(tag):
        stack.pop()

    def comment(text):
        key = (stack[-1][0], stack[-1][1]) if stack else (None, top[0])
        found.setdefault(key, []).append(text)

    parser.StartElementHandler, parser.EndElementHandler, parser.CommentHandler = start, end, comment
    try:
        parser.Parse(data, True)
    except expat.ExpatError:
        return {}

    def walk(el):
        yield el.tag, el.line
        for c in el.children:
            yield from walk(c)

    return found if seen == list(walk(network.tree)) else {}


class _Writer:
    def __init__(self, net, mask, dropped, notes, source_comments):
        self.net, self.mask, self.dropped, self.notes, self.source = net, mask, dropped, notes, source_comments
        self.out: list = []

    def comments(self, ind, path, index):
        for text in self.source.get((path, index), ()):
            self.out.append(f"{ind}<!--{text}-->\n")

    def eliminated(self, ind, c, components=None):
        """``c`` commented out: eliminated (all of it, or ``components`` of a point)."""
        why = self.notes.get(c.record)
        text = "snoop: eliminated" + (f" {' '.join(components)}" if components else "")
        text += (f" ({why})" if why else "") + f": <{c.tag}{_attr_text(c.attrs)} />"
        self.out.append(f"{ind}<!-- {_comment_text(text)} -->\n")

    def element(self, el: Element, depth, path):
        ind = "" if depth <= 2 else "  " * (depth - 2)
        net, mask, dropped, out = self.net, self.mask, self.dropped, self.out
        if el.tag in ("obs", "height-differences", "vectors", "coordinates"):
            kept = [c for c in el.children if c.tag != "cov-mat" and mask[c.record]]
            if not kept:                  # every observation eliminated: the cluster as comments
                for k, c in enumerate(el.children):
                    self.comments(ind, path, k)
                    if c.tag != "cov-mat":
                        self.eliminated(ind, c)
                self.comments(ind, path, len(el.children))
                return
            out.append(f"{ind}<{el.tag}{_attr_text(el.attrs)}>\n")
            for k, c in enumerate(el.children):
                self.comments(ind + "  ", path, k)
                if c.tag == "cov-mat":
                    continue
                if not mask[c.record]:
                    self.eliminated(ind + "  ", c)
                    continue
                gone = dropped.get(c.record, "")
                attrs = {k: v for k, v in c.attrs.items() if k not in gone}
                if len(attrs) != len(c.attrs):
                    self.eliminated(ind + "  ", c, [a for a in c.attrs if a not in attrs])
                out.append(f"{ind}  <{c.tag}{_attr_text(attrs)} />\n")
            cov_el = el.find("cov-mat")
            if cov_el:
                cl = net.clusters[net.observations[kept[0].record].cluster]
                rows, pos = [], 0
                for i in cl.observations:
                    o = net.observations[i]
                    if mask[i]:
                        gone = dropped.get(i, "")
                        rows.extend(pos + j for j, comp in enumerate(o.components) if comp not in gone)
                    pos += o.size
                scale = np.concatenate([net.observations[i].unit_scale for i in cl.observations])
                cov = cl.covariance / np.outer(scale, scale)
                sub = cov[np.ix_(rows, rows)]
                dim = len(rows)
                band = min(cl.cov_band, dim - 1)
                out.append(f'{ind}  <cov-mat dim="{dim}" band="{band}">\n')
                for i in range(dim):
                    vals = " ".join(repr(float(sub[i, j])) for j in range(i, min(dim, i + band + 1)))
                    out.append(f"{ind}    {vals}\n")
                out.append(f"{ind}  </cov-mat>\n")
            self.comments(ind + "  ", path, len(el.children))
            out.append(f"{ind}</{el.tag}>\n")
            return
        if el.tag == "description":
            from xml.sax.saxutils import escape
            out.append(f"<description>{escape(el.text)}</description>\n")
            self.comments(ind, path, 0)          # a comment inside the description: after it
            return
        if not el.children and not self.source.get((path, 0)):
            out.append(f"{ind}<{el.tag}{_attr_text(el.attrs)} />\n")
            return
        out.append(f"{ind}<{el.tag}{_attr_text(el.attrs)}>\n")
        inner = "" if depth + 1 <= 2 else "  " * (depth - 1)
        for k, c in enumerate(el.children):
            self.comments(inner, path, k)
            self.element(c, depth + 1, path + (k,))
        self.comments(inner, path, len(el.children))
        out.append(f"{ind}</{el.tag}>\n")
