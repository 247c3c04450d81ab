"""DBAT projects: the XML script file and its plain-text point tables.

``read_dbat(xml_path)`` reads a DBAT script (``<document dbat_script_version=..>``, as
in DBAT's demos ``sxb.xml`` and ``romabundledemo.xml``) and every table it names, and
returns a :class:`snoop.data.closerange.CloseRangeProject`. What is read:

* ``input/ctrl_pts``, ``input/check_pts``: ``<file format="id,label,x,y,z,sx,sy,sz">``
  (format fields below) with ``<filter id="351,410">remove|keep</filter>``; a control
  point without sigmas is fixed;
* ``input/images``: ``<file format="id,path">``;
* ``input/prior_eo``: ``<file format="id,x,y,z,omega,phi,kappa" units="degrees">``
  (the initial exterior orientation; ``units`` degrees or radians);
* ``input/image_pts``: ``<file format="id,im,x,y" sxy="0.5">`` (pixels, origin
  top-left, rows down); ``sxy`` on the element overrides/replaces the sigma columns;
* ``input/cameras``: ``<camera>`` elements or ``<file>`` naming a camera XML
  (``<document dbat_camera_version=..><cameras><camera>``). Camera fields: id, name,
  unit (mm), sensor "w,h" in mm ("auto" for one of them), image "w,h" in pixels,
  aspect (pixel width / height, DBAT's as = aspect - 1), focal, cc, pp "px,py" (mm,
  from the top-left, py down), K "K1,K2,K3", P "P1,P2", skew, model (3 only), nK, nP;
* ``operations``: ``check_ray_count min_rays``, ``set_initial_values`` (io
  loaded/default, single values), ``set_bundle_estimate_params`` (io true/false or per
  parameter), ``set_datum ref_cam ref_base="longest"`` (``depend``: the EO of the
  reference camera fixed and, of the camera with the largest coordinate difference to
  it, that coordinate), the rest recorded only.

Table fields: id (point), im (image), x, y (pixels), sx, sy, sxy (pixels), label,
path, z, sz, sxyz, omega, phi, kappa, cam; lines starting with ``#`` are comments, fields
are separated by commas (or blanks). Files named in the XML are looked up: the
``paths`` mapping first (XML text -> file), then relative to ``base_dir`` ($HERE = the
XML's directory, $DBAT, $HOME), then by base name in the XML's directory (DBAT's demo
files flattened into one folder). Errors: :class:`snoop.errors.InputError` naming file,
line and field.
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
import xml.parsers.expat
from pathlib import Path

import numpy as np

from snoop.data.closerange import CloseRangeProject, CRCamera, CRMark, CRPhoto, CRPoint
from snoop.errors import InputError
from snoop.io.fields import number, point_id, read_text
from snoop.io.limits import (ANGLE, CAMERA_CONSTANT, COORDINATE, PIXEL_COORDINATE, PIXEL_COUNT, PRINCIPAL_POINT,
                             SIGMA)

TABLE_FIELDS = ("id", "im", "x", "y", "z", "sx", "sy", "sz", "sxy", "sxyz", "label", "path", "omega", "phi",
                "kappa", "cam")
IO_NAMES = ("cc", "px", "py", "as", "sk", "K1", "K2", "K3", "P1", "P2")
INPUT_SECTIONS = ("ctrl_pts", "check_pts", "images", "prior_eo", "image_pts", "cameras")
# operations that change what is adjusted; the others (resection, intersection, the
# bundle itself) only compute initial values or run it
OPERATIONS = ("check_ray_count", "set_initial_values", "set_bundle_estimate_params", "set_datum",
              "spatial_resection", "forward_intersection", "bundle_adjustment")
# XML element names of single IO parameters -> DBAT names (pp, K and P expand below)
IO_ALIASES = {"cc": ("cc",), "f": ("cc",), "pp": ("px", "py"), "px": ("px",), "py": ("py",), "aspect": ("as",),
              "as": ("as",), "skew": ("sk",), "sk": ("sk",), "K1": ("K1",), "K2": ("K2",), "K3": ("K3",),
              "P1": ("P1",), "P2": ("P2",)}


# -- XML with line numbers ---------------------------------------------------------------------
class XmlDoc:
    """An ElementTree document parsed by expat, with the line of every element."""

    def __init__(self, path):
        self.path = Path(path)
        text = "\n".join(read_text(self.path, max_line_length=None))
        self.text = text
        parser = xml.parsers.expat.ParserCreate()
        builder = ET.TreeBuilder()
        self.lines: dict = {}

        def start(tag, attrs):
            self.lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

        parser.StartElementHandler = start
        parser.EndElementHandler = builder.end
        parser.CharacterDataHandler = builder.data
        try:
            parser.Parse(text, True)
        except xml.parsers.expat.ExpatError as exc:
            raise InputError(self.path, exc.lineno, f"XML: {xml.parsers.expat.ErrorString(exc.code)}") from None
        self.root = builder.close()

    def line(self, elem):
        return self.lines.get(elem)

    def error(self, elem, message):
        return InputError(self.path, self.line(elem), message)


def _text(elem) -> str:
    return (elem.text or "").strip()


def _children(elem, tag=None):
    return [c for c in elem if c.tag != "c" and (tag is None or c.tag == tag)]


# -- tables ---------------------------------------------------------------------------------------
def parse_format(doc: XmlDoc | None, elem, fmt: str, need: tuple, path_for_error=None) -> list[str]:
    """The column names of a format string, checked: known names, no duplicates, and
    the ``need`` ones present."""
    cols = [c.strip() for c in fmt.split(",")]
    where = (lambda m: doc.error(elem, m)) if doc is not None else (lambda m: InputError(path_for_error, None, m))
    for c in cols:
        if c not in TABLE_FIELDS:
            raise where(f"format '{fmt}': unknown field '{c}' (known: {', '.join(TABLE_FIELDS)})")
    if len(set(cols)) != len(cols):
        raise where(f"format '{fmt}': a field is named twice")
    missing = [n for n in need if n not in cols]
    if missing:
        raise where(f"format '{fmt}': needs the field(s) {', '.join(missing)}")
    return cols


def read_table(path, cols: list[str]) -> list[tuple[int, dict]]:
    """Rows of a DBAT text table with the given columns: [(line, {field: text})]."""
    out = []
    for lineno, line in enumerate(read_text(path), 1):
        t = line.strip()
        if not t or t.startswith("#"):
            continue
        fields = [f.strip() for f in t.split(",")] if "," in t else t.split()
        if len(fields) != len(cols):
            raise InputError(path, lineno, f"{len(fields)} field(s), want {len(cols)} ({','.join(cols)})")
        out.append((lineno, dict(zip(cols, fields))))
    return out


def _sigma(path, line, what, text) -> float:
    v = number(path, line, what, text)
    if v > 0:
        SIGMA.check(path, line, what, v)
    if v < 0:
        raise InputError(path, line, f"{what}: a standard deviation must not be negative, got {v:g}")
    return v


def read_points_table(path, fmt: str, check: bool = False) -> dict:
    """Control or check points of a table with format ``fmt`` (id, label, x, y, z and
    optionally sx, sy, sz or sxyz in metres). No sigma: fixed (0)."""
    cols = parse_format(None, None, fmt, ("id", "x", "y", "z"), path)
    out = {}
    for line, row in read_table(path, cols):
        pid = point_id(path, line, "id", row["id"])
        xyz = np.array([number(path, line, k, row[k], COORDINATE) for k in ("x", "y", "z")])
        if "sxyz" in row:
            s = _sigma(path, line, "sxyz", row["sxyz"])
            sig = (s, s, s)
        elif any(k in row for k in ("sx", "sy", "sz")):
            if not all(k in row for k in ("sx", "sy", "sz")):
                raise InputError(path, None, f"format '{fmt}': give all of sx, sy, sz or none")
            sig = tuple(_sigma(path, line, k, row[k]) for k in ("sx", "sy", "sz"))
        else:
            sig = (0.0, 0.0, 0.0)
        if pid in out:
            raise InputError(path, line, f"id: point {pid} given twice")
        out[pid] = CRPoint(pid, xyz, sig, row.get("label", ""), check, str(path), line)
    return out


# -- the script ------------------------------------------------------------------------------------
class _Resolver:
    def __init__(self, doc: XmlDoc, base_dir: str | None, paths: dict):
        self.doc = doc
        here = doc.path.parent
        self.here = here
        base = (base_dir or "$HERE").replace("$HERE", str(here)).replace("$HOME", str(Path.home()))
        base = base.replace("$DBAT", os.environ.get("DBAT_HOME", str(here)))
        self.base = Path(base) if Path(base).is_absolute() else here / base
        self.paths = {str(k): Path(v) for k, v in (paths or {}).items()}
        self.resolved: dict = {}          # XML text -> the file read

    def __call__(self, elem) -> Path:
        p = self._find(elem)
        self.resolved[_text(elem)] = str(p)
        return p

    def _find(self, elem) -> Path:
        name = _text(elem)
        if not name:
            raise self.doc.error(elem, f"<{elem.tag}>: no file name")
        if name in self.paths:
            p = self.paths[name]
            if not p.exists():
                raise InputError(p, None, f"file not found (given for '{name}' of {self.doc.path.name})")
            return p
        tried = []
        for cand in (Path(name) if Path(name).is_absolute() else self.base / name, self.here / Path(name).name):
            tried.append(str(cand))
            if cand.is_file():
                return cand
        raise self.doc.error(elem, f"file '{name}' not found (looked for {' and '.join(tried)})")


def input_files(xml_path, paths: dict | None = None) -> list[Path]:
    """The files that :func:`read_dbat` reads for the script ``xml_path``: the script and
    every file its ``<input>`` names, found as the reader finds them (``paths`` first,
    then ``base_dir``, then by base name next to the script). Only the XML is parsed; a
    file that cannot be parsed or found is left out (reading the case then fails on
    its own, with the reader's message)."""
    out = [Path(xml_path)]
    try:
        doc = XmlDoc(xml_path)
    except (InputError, OSError):
        return out
    inp = doc.root.find("input")
    if inp is None:
        return out
    resolve = _Resolver(doc, inp.get("base_dir"), paths or {})
    for section in INPUT_SECTIONS:
        for el in inp.findall(section):
            for f in _children(el, "file"):
                try:
                    out.append(resolve._find(f))
                except (InputError, OSError):
                    continue
    return out


POINTS_TABLE_FORMAT = "id,label,x,y,z,sx,sy,sz"


def write_points_table(path: Path, points) -> None:
    """A table of control or check points in :data:`POINTS_TABLE_FORMAT` (metres;
    sigma 0 where a point has none), as :func:`read_points_table` reads it back."""
    rows = ["# id, label, x, y, z, sx, sy, sz (m; written by snoop)"]
    for p in points:
        s = p.sigma if p.sigma is not None else (0.0, 0.0, 0.0)
        rows.append(", ".join([p.id, p.label or p.id] + [repr(float(v)) for v in p.xyz] + [repr(float(v)) for v in s]))
    Path(path).write_text("\n".join(rows) + "\n", encoding="utf-8")


def _floats(doc, elem, what, n=None) -> list[float]:
    parts = [p.strip() for p in _text(elem).split(",")]
    if n is not None and len(parts) != n:
        raise doc.error(elem, f"<{what}>: want {n} comma-separated values, got '{_text(elem)}'")
    return [number(doc.path, doc.line(elem), f"<{what}>", p) for p in parts]


def read_camera_element(doc: XmlDoc, elem, default_id: str) -> tuple[CRCamera, int, int]:
    """A DBAT ``<camera>`` element: (camera, nK, nP). Values missing in the element are
    DBAT's defaults (cc = focal, principal point at the sensor centre, no distortion)."""
    v = {c.tag: c for c in _children(elem)}
    known = {"id", "name", "unit", "sensor", "image", "aspect", "focal", "model", "nK", "nP", "cc", "pp", "K",
             "P", "skew", "calibrated"}
    for tag, c in v.items():
        if tag not in known:
            raise doc.error(c, f"<camera>: unknown element <{tag}> (known: {', '.join(sorted(known))})")
    cid = _text(v["id"]) if "id" in v else default_id
    unit = _text(v["unit"]) if "unit" in v else "mm"
    if unit != "mm":
        raise doc.error(v["unit"], f"<unit>: only mm cameras are supported, got '{unit}'")
    if "model" in v and _text(v["model"]) != "3":
        raise doc.error(v["model"], f"<model>: lens model {_text(v['model'])} not supported "
                                    "(backward model 3 only)")
    if "image" not in v:
        raise doc.error(elem, "<camera>: needs <image>width,height</image> (pixels)")
    w, h = _floats(doc, v["image"], "image", 2)
    if w <= 0 or h <= 0 or w != int(w) or h != int(h):
        raise doc.error(v["image"], "<image>: want two positive integers (pixels)")
    for val in (w, h):
        PIXEL_COUNT.check(doc.path, doc.line(v["image"]), "<image>", val)
    aspect_ratio = _floats(doc, v["aspect"], "aspect", 1)[0] if "aspect" in v else 1.0
    if "sensor" not in v:
        raise doc.error(elem, "<camera>: needs <sensor>width,height</sensor> (mm, one may be 'auto')")
    parts = [p.strip() for p in _text(v["sensor"]).split(",")]
    if len(parts) != 2 or parts == ["auto", "auto"]:
        raise doc.error(v["sensor"], f"<sensor>: want 'width,height' in mm (one may be auto), got "
                                     f"'{_text(v['sensor'])}'")
    line = doc.line(v["sensor"])
    if parts[1] == "auto":
        sw = number(doc.path, line, "<sensor> width", parts[0])
        s = sw / w / aspect_ratio
    else:
        sh = number(doc.path, line, "<sensor> height", parts[1])
        s = sh / h
        if parts[0] != "auto":
            sw = number(doc.path, line, "<sensor> width", parts[0])
            aspect_ratio = sw / w / s if "aspect" not in v else aspect_ratio
    if not s > 0:
        raise doc.error(v["sensor"], "<sensor>: the size must be positive")
    PRINCIPAL_POINT.check(doc.path, line, "<sensor>", s * max(w, h))
    focal = _floats(doc, v["focal"], "focal", 1)[0] if "focal" in v else None
    cc = _floats(doc, v["cc"], "cc", 1)[0] if "cc" in v else focal
    if cc is None:
        raise doc.error(elem, "<camera>: needs <cc> or <focal>")
    CAMERA_CONSTANT.check(doc.path, doc.line(v["cc"] if "cc" in v else v["focal"]), "<cc>", cc)
    px, py = _floats(doc, v["pp"], "pp", 2) if "pp" in v else (w * s / 2.0, h * s / 2.0)
    for val in (px, py):
        PRINCIPAL_POINT.check(doc.path, doc.line(v["pp"]) if "pp" in v else doc.line(elem), "<pp>", val)
    n_k = int(_floats(doc, v["nK"], "nK", 1)[0]) if "nK" in v else 3
    n_p = int(_floats(doc, v["nP"], "nP", 1)[0]) if "nP" in v else 2
    if not 0 <= n_k <= 3 or n_p not in (0, 2):
        raise doc.error(elem, f"<camera>: nK {n_k} / nP {n_p} not supported (at most 3 K, 0 or 2 P)")
    K = _floats(doc, v["K"], "K") if "K" in v else []
    P = _floats(doc, v["P"], "P") if "P" in v else []
    if len(K) > 3 or len(P) > 2:
        raise doc.error(v.get("K", v.get("P")), "<K>/<P>: at most 3 K and 2 P values")
    skew = _floats(doc, v["skew"], "skew", 1)[0] if "skew" in v else 0.0
    name = _text(v["name"]) if "name" in v else f"camera {cid}"
    cam = CRCamera(cid, name, (int(w), int(h)), s, cc, px, py, tuple(K) + (0.0,) * (3 - len(K)),
                   tuple(P) + (0.0,) * (2 - len(P)), aspect_ratio - 1.0, skew, set(), focal, "mm",
                   str(doc.path), doc.line(elem))
    return cam, n_k, n_p


def _io_names(doc, elem, n_k, n_p) -> list[str]:
    names = IO_ALIASES.get(elem.tag)
    if elem.tag == "K":
        names = tuple(f"K{i + 1}" for i in range(n_k))
    elif elem.tag == "P":
        names = tuple(f"P{i + 1}" for i in range(n_p))
    elif elem.tag == "all":
        names = ("cc", "px", "py", "as", "sk") + tuple(f"K{i + 1}" for i in range(n_k)) + \
            tuple(f"P{i + 1}" for i in range(n_p))
    if names is None:
        raise doc.error(elem, f"<io>: unknown parameter <{elem.tag}>")
    return list(names)


def _flag(doc, elem) -> bool:
    t = _text(elem).lower()
    if t in ("true", "1", "yes", "on"):
        return True
    if t in ("false", "0", "no", "off"):
        return False
    raise doc.error(elem, f"<{elem.tag}>: want true or false, got '{_text(elem)}'")


class _Input:
    """What the readers of the ``<input>`` sections share: the script, its ``<input>``
    element, the resolver of the file names, and the files read and their formats
    (``source``, as :class:`CloseRangeProject` keeps them)."""

    def __init__(self, doc: XmlDoc, element, paths: dict | None):
        self.doc, self.element = doc, element
        self.resolve = _Resolver(doc, element.get("base_dir"), paths or {})
        self.files = [str(doc.path)]
        self.source = {"xml": str(doc.path), "directory": str(doc.path.parent), "image_pts": [], "images": [],
                       "prior_eo": [], "ctrl_pts": [], "check_pts": [], "camera_files": [], "operations": []}

    def file(self, elem) -> Path:
        """The file a ``<file>`` element names, found (:class:`_Resolver`) and recorded."""
        p = self.resolve(elem)
        self.files.append(str(p))
        return p

    def section(self, tag):
        """The one ``<tag>`` section the reader needs."""
        el = self.element.find(tag)
        if el is None:
            raise self.doc.error(self.element, f"<input> needs <{tag}>")
        return el


def read_dbat(xml_path, paths: dict | None = None) -> CloseRangeProject:
    """Read a DBAT script and its tables (see the module docstring)."""
    doc = XmlDoc(xml_path)
    root = doc.root
    if root.tag != "document":
        raise doc.error(root, f"root element <{root.tag}>, want <document> (a DBAT script)")
    inp = root.find("input")
    if inp is None:
        raise doc.error(root, "no <input> section")
    for c in _children(inp):
        if c.tag not in INPUT_SECTIONS:
            raise doc.error(c, f"<input>: <{c.tag}> is not supported (known: {', '.join(INPUT_SECTIONS)})")
    sections = _Input(doc, inp, paths)
    name_el = root.find("meta/name")
    name = _text(name_el) if name_el is not None else doc.path.stem
    cameras, kp = _read_cameras(sections)
    photos = _read_images(sections, cameras)
    _read_prior_eo(sections, photos)
    marks, warnings = _read_image_points(sections, photos)
    control = _read_control_points(sections)
    sections.source["resolved"] = sections.resolve.resolved
    project = CloseRangeProject(name, "dbat", cameras, photos, marks, control, warnings=warnings,
                                source=sections.source, files=sections.files)
    _operations(doc, root, project, kp)
    return project


def _read_cameras(sections: _Input) -> tuple[dict, dict]:
    """``<cameras>``: (camera id -> CRCamera, camera id -> (nK, nP)), from ``<camera>``
    elements and the camera files that ``<file>`` names."""
    doc = sections.doc
    cameras, kp = {}, {}
    for c in _children(sections.section("cameras")):
        if c.tag == "camera":
            cam, nk, np_ = read_camera_element(doc, c, str(len(cameras) + 1))
            cameras[cam.id], kp[cam.id] = cam, (nk, np_)
        elif c.tag == "file":
            p = sections.file(c)
            sections.source["camera_files"].append(str(p))
            cdoc = XmlDoc(p)
            found = cdoc.root.findall("cameras/camera")
            if not found:
                raise cdoc.error(cdoc.root, "no <cameras><camera> in this camera file")
            for ce in found:
                cam, nk, np_ = read_camera_element(cdoc, ce, str(len(cameras) + 1))
                cameras[cam.id], kp[cam.id] = cam, (nk, np_)
        else:
            raise doc.error(c, f"<cameras>: unknown element <{c.tag}>")
        if len(set(cameras)) != len(cameras):
            raise doc.error(c, "camera defined twice")
    return cameras, kp


def _read_images(sections: _Input, cameras: dict) -> dict:
    """``<images>``: image id -> CRPhoto (its camera the table's ``cam``, else the first)."""
    first_cam = next(iter(cameras))
    photos = {}
    img_el = sections.section("images")
    for f in _children(img_el, "file"):
        p = sections.file(f)
        cols = parse_format(sections.doc, f, f.get("format", "id,path"), ("id",))
        sections.source["images"].append((str(p), ",".join(cols)))
        for line, row in read_table(p, cols):
            iid = point_id(p, line, "id", row["id"])
            cam = row.get("cam", first_cam)
            if cam not in cameras:
                raise InputError(p, line, f"cam: camera {cam} is not defined")
            if iid in photos:
                raise InputError(p, line, f"id: image {iid} given twice")
            photos[iid] = CRPhoto(iid, cam, row.get("path", ""), None, (False,) * 6, str(p), line)
    if not photos:
        raise sections.doc.error(img_el, "no images")
    return photos


def _read_prior_eo(sections: _Input, photos: dict) -> None:
    """``<prior_eo>``: the initial exterior orientations, into ``photos`` (radians)."""
    for pe in sections.element.findall("prior_eo"):
        for f in _children(pe, "file"):
            p = sections.file(f)
            cols = parse_format(sections.doc, f, f.get("format", "id,x,y,z,omega,phi,kappa"),
                                ("id", "x", "y", "z", "omega", "phi", "kappa"))
            units = f.get("units", "degrees")
            if units not in ("degrees", "radians"):
                raise sections.doc.error(f, f"units: want degrees or radians, got '{units}'")
            k = math.pi / 180.0 if units == "degrees" else 1.0
            angle_factor = 0.9 if units == "degrees" else math.pi / 200.0    # the range's gon in the file's unit
            sections.source["prior_eo"].append((str(p), ",".join(cols), units))
            for line, row in read_table(p, cols):
                iid = point_id(p, line, "id", row["id"])
                if iid not in photos:
                    raise InputError(p, line, f"id: image {iid} is not in the image list")
                vals = [number(p, line, n, row[n], COORDINATE) for n in ("x", "y", "z")] + \
                       [number(p, line, n, row[n], ANGLE, angle_factor) * k for n in ("omega", "phi", "kappa")]
                photos[iid].eo = np.array(vals)


def _read_image_points(sections: _Input, photos: dict) -> tuple[list, list]:
    """``<image_pts>``: (the marks, the warnings: tables without sigmas)."""
    doc = sections.doc
    marks, seen = [], set()
    ip_el = sections.section("image_pts")
    warnings = []
    for f in _children(ip_el, "file"):
        p = sections.file(f)
        cols = parse_format(doc, f, f.get("format", "im,id,x,y"), ("id", "im", "x", "y"))
        sxy = f.get("sxy")
        if sxy is not None:
            sxy = number(doc.path, doc.line(f), "sxy", sxy)
            if sxy > 0:
                SIGMA.check(doc.path, doc.line(f), "sxy", sxy)
            if not sxy > 0:
                raise doc.error(f, f"sxy: want a positive sigma (pixels), got {sxy:g}")
        elif not any(c in cols for c in ("sxy", "sx")):
            warnings.append(f"{p.name}: no sigma for the image points, 1 pixel assumed")
        sections.source["image_pts"].append((str(p), ",".join(cols), sxy))
        ps, known = str(p), {}                  # ids repeat: each text is checked once
        for line, row in read_table(p, cols):
            iid = known.get(row["im"]) or known.setdefault(row["im"], point_id(p, line, "im", row["im"]))
            pid = known.get(row["id"]) or known.setdefault(row["id"], point_id(p, line, "id", row["id"]))
            if iid not in photos:
                raise InputError(p, line, f"im: image {iid} is not in the image list")
            col, rw = number(p, line, "x", row["x"], PIXEL_COORDINATE), number(p, line, "y", row["y"], PIXEL_COORDINATE)
            if sxy is not None:
                sx = sy = sxy
            elif "sxy" in row:
                sx = sy = _sigma(p, line, "sxy", row["sxy"])
            elif "sx" in row:
                sx, sy = _sigma(p, line, "sx", row["sx"]), _sigma(p, line, "sy", row.get("sy", row["sx"]))
            else:
                sx = sy = 1.0
            if not (sx > 0 and sy > 0):
                raise InputError(p, line, "sxy: the sigma of an image point must be positive")
            if (iid, pid) in seen:
                raise InputError(p, line, f"id: point {pid} measured twice in image {iid}")
            seen.add((iid, pid))
            marks.append(CRMark(iid, pid, col, rw, sx, sy, ps, line))
    if not marks:
        raise doc.error(ip_el, "no image points")
    return marks, warnings


def _read_control_points(sections: _Input) -> dict:
    """``<ctrl_pts>`` and ``<check_pts>``: point id -> CRPoint, filtered by their
    ``<filter>`` elements."""
    doc = sections.doc
    control = {}
    for tag, check in (("ctrl_pts", False), ("check_pts", True)):
        for el in sections.element.findall(tag):
            keep, drop = _point_filter(doc, el)
            for f in _children(el, "file"):
                fmt = f.get("format", "id,label,x,y,z")
                parse_format(doc, f, fmt, ("id", "x", "y", "z"))
                p = sections.file(f)
                sections.source[tag].append((str(p), fmt))
                pts = read_points_table(p, fmt, check)
                for pid, pt in pts.items():
                    if pid in drop or (keep is not None and pid not in keep):
                        continue
                    if pid in control:
                        raise InputError(p, pt.line, f"id: point {pid} is a control and a check point")
                    control[pid] = pt
            for c in _children(el):
                if c.tag not in ("file", "filter"):
                    raise doc.error(c, f"<{tag}>: unknown element <{c.tag}>")
    return control


def _point_filter(doc: XmlDoc, el) -> tuple[set | None, set]:
    """The ``<filter>`` elements of a point section: (the ids to keep, None: all; the
    ids to remove)."""
    keep, drop = None, set()
    for flt in _children(el, "filter"):
        ids = {point_id(doc.path, doc.line(flt), "filter id", t) for t in flt.get("id", "").split(",")
               if t.strip()}
        mode = _text(flt)
        if mode == "remove":
            drop |= ids
        elif mode == "keep":
            keep = ids if keep is None else keep | ids
        else:
            raise doc.error(flt, f"<filter>: want remove or keep, got '{mode}'")
    return keep, drop


def _operations(doc: XmlDoc, root, project: CloseRangeProject, kp: dict) -> None:
    ops = root.find("operations")
    if ops is None:
        return
    for op in _children(ops, "operation"):
        kids = _children(op)
        name = kids[0].tag if kids else _text(op)
        project.source["operations"].append(name)
        if name not in OPERATIONS:
            project.warnings.append(f"{doc.path.name}:{doc.line(op)}: operation '{name}' not interpreted")
        if name == "check_ray_count":
            project.min_rays = int(number(doc.path, doc.line(op), "min_rays", op.get("min_rays", "2")))
        elif name == "set_initial_values":
            io = kids[0].find("io")
            if io is not None:
                _initial_io(doc, io, project, kp)
        elif name == "set_bundle_estimate_params":
            io = kids[0].find("io")
            if io is not None:
                _estimate_io(doc, io, project, kp)
            eo = kids[0].find("eo")
            if eo is not None and _children(eo):
                for c in _children(eo):
                    if c.tag != "all" or not _flag(doc, c):
                        raise doc.error(c, "<eo>: only <all>true</all> is supported")
        elif name == "set_datum":
            _datum(doc, kids[0], project)


def _initial_io(doc, io, project, kp):
    kids = _children(io)
    if not kids:
        kids = [ET.Element("all")]
        kids[0].text = _text(io)
    for c in kids:
        value = _text(c)
        for cam in project.cameras.values():
            nk, np_ = kp[cam.id]
            if c.tag == "all":
                if value == "default":
                    w, h = cam.image_size
                    cam.cc = cam.focal if cam.focal is not None else cam.cc
                    cam.px, cam.py = w * cam.pixel_size / 2.0, h * cam.pixel_size / 2.0
                    cam.K, cam.P, cam.skew = (0.0, 0.0, 0.0), (0.0, 0.0), 0.0
                elif value != "loaded":
                    raise doc.error(c, f"<{c.tag}>: want loaded or default, got '{value}'")
                continue
            names = _io_names(doc, c, nk, np_)
            if value in ("loaded", "default"):
                continue
            v = number(doc.path, doc.line(c), f"<{c.tag}>", value)
            for n in names:
                if n == "as":
                    cam.aspect = v - 1.0          # the element gives the pixel aspect ratio
                elif n == "sk":
                    cam.skew = v
                elif n in ("cc", "px", "py"):
                    setattr(cam, n, v)
                elif n.startswith("K"):
                    k = list(cam.K)
                    k[int(n[1]) - 1] = v
                    cam.K = tuple(k)
                else:
                    p = list(cam.P)
                    p[int(n[1]) - 1] = v
                    cam.P = tuple(p)


def _estimate_io(doc, io, project, kp):
    kids = _children(io)
    for cam in project.cameras.values():
        nk, np_ = kp[cam.id]
        est = set()
        if not kids:
            if _flag(doc, io):
                est = set(_io_names(doc, ET.Element("all"), nk, np_))
        for c in kids:
            names = set(_io_names(doc, c, nk, np_))
            if _flag(doc, c):
                est |= names
            else:
                est -= names
        cam.estimate = est


def _datum(doc, op, project):
    kind = _text(op)
    if kind != "depend":
        raise doc.error(op, f"set_datum: only 'depend' is supported, got '{kind}'")
    ref = point_id(doc.path, doc.line(op), "ref_cam", op.get("ref_cam", "1"))
    photos = project.photos
    if ref not in photos or photos[ref].eo is None:
        raise doc.error(op, f"set_datum: reference camera {ref} has no initial EO")
    base = op.get("ref_base", "longest")
    x0 = photos[ref].eo[:3]
    if base == "longest":
        # the largest coordinate difference (maximum norm of the base): what DBAT's roma
        # report shows (photo 19's Yc fixed; by Euclidean length photo 20 is farther)
        cand = [(float(np.max(np.abs(p.eo[:3] - x0))), k) for k, p in photos.items()
                if k != ref and p.eo is not None]
        if not cand:
            raise doc.error(op, "set_datum: no second camera with initial EO")
        other = max(cand)[1]
    else:
        other = point_id(doc.path, doc.line(op), "ref_base", base)
        if other not in photos or photos[other].eo is None:
            raise doc.error(op, f"set_datum: base camera {other} has no initial EO")
    k = int(np.argmax(np.abs(photos[other].eo[:3] - x0)))
    photos[ref].fixed = (True,) * 6
    photos[other].fixed = tuple(i == k for i in range(6))
    project.source["datum"] = {"ref_cam": ref, "base_cam": other, "fixed": "XYZ"[k]}


# -- writer ---------------------------------------------------------------------------------------
def write_dbat(project: CloseRangeProject, out: Path, removed: set, to_check: set, moved: dict | None = None) -> Path:
    """Write the project into ``out``: each image-point table with the removed
    measurements' lines left out and the ``moved`` ones ((image, point) -> (x, y)
    pixels: corrected by an accommodated shift) with their new coordinates, the control
    points in ``control.txt`` and the check points (given ones and ``to_check``) in
    ``check.txt`` (format id,label,x,y,z,sx,sy,sz), the other tables copied, and the XML
    with its file names pointing at these files (base_dir $HERE). Returns the XML's
    path."""
    src = project.source
    doc = XmlDoc(src["xml"])
    root = doc.root
    inp = root.find("input")
    inp.set("base_dir", "$HERE")
    drop_lines = {(m.file, m.line) for m in project.marks if (m.image, m.point) in removed}
    moved = moved or {}
    new_xy = {(m.file, m.line): moved[(m.image, m.point)] for m in project.marks if (m.image, m.point) in moved}
    columns = {path: cols.split(",") for path, cols, _ in src.get("image_pts", [])}
    written = {}

    def copy(path, keep=lambda ln: True, edit=lambda i, ln: ln):
        name = Path(path).name
        while name in written.values():
            name = "_" + name
        lines = read_text(path)
        (out / name).write_text("\n".join(edit(i, ln) for i, ln in enumerate(lines, 1) if keep(i)) + "\n",
                                encoding="utf-8")
        written[path] = name
        return name

    def moved_line(path):
        cols = columns.get(path, [])

        def edit(i, line):
            xy = new_xy.get((path, i))
            if xy is None or "x" not in cols or "y" not in cols:
                return line
            comma = "," in line
            fields = [f.strip() for f in line.split(",")] if comma else line.split()
            fields[cols.index("x")], fields[cols.index("y")] = repr(float(xy[0])), repr(float(xy[1]))
            return (", " if comma else " ").join(fields)
        return edit

    for tag in ("images", "prior_eo", "image_pts"):
        for el in inp.findall(tag):
            for f in _children(el, "file"):
                path = src["resolved"][_text(f)]
                if tag == "image_pts":
                    f.text = copy(path, lambda i, p=path: (p, i) not in drop_lines, moved_line(path))
                else:
                    f.text = copy(path)
    cam_el = inp.find("cameras")
    for f in _children(cam_el, "file"):
        path = src["resolved"][_text(f)]
        f.text = copy(path)
    for tag in ("ctrl_pts", "check_pts"):
        for el in inp.findall(tag):
            inp.remove(el)
    ctrl = [p for p in project.control.values() if not p.check and p.id not in to_check]
    chk = [p for p in project.control.values() if p.check or p.id in to_check]
    pos = list(inp).index(cam_el) if cam_el in list(inp) else 0
    for tag, pts, fname in (("check_pts", chk, "check.txt"), ("ctrl_pts", ctrl, "control.txt")):
        if not pts:
            continue
        el = ET.Element(tag)
        el.text, el.tail = "\n      ", "\n\n    "
        f = ET.SubElement(el, "file", {"format": POINTS_TABLE_FORMAT})
        f.text, f.tail = fname, "\n    "
        inp.insert(pos, el)
        write_points_table(out / fname, pts)
    note = ET.Element("c")
    note.text = (f"\n    Cleaned by snoop from {Path(src['xml']).name}: {len(removed)} image measurement(s) left "
                 f"out" + (f", {len(moved)} corrected by an estimated shift" if moved else "")
                 + (f", control point(s) {', '.join(sorted(to_check))} made check points" if to_check else "")
                 + ".\n  ")
    note.tail = "\n  "
    root.insert(0, note)
    xml_out = out / Path(src["xml"]).name
    xml_out.write_text('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n",
                       encoding="utf-8")
    return xml_out

