"""Close-range projects (DBAT, PhotoModeler): the case file, the conversion to snoop's
bundle case, and the writer of cleaned projects.

The readers (:mod:`snoop.io.photomodeler`, :mod:`snoop.io.dbat`) return a
:class:`snoop.data.closerange.CloseRangeProject` (its conventions: that module).
:func:`to_bundle_case` turns a project into a :class:`snoop.data.bundle.BundleCase`
(metres, DGAP's CCD image system), :func:`write_cleaned` writes a project in its own
format with the observations that screening eliminated left out,
:func:`read_closerange_case` reads a ``case.toml`` whose ``[files]`` table names a
close-range project (docs/closerange.md).

Each project format is one :class:`ProjectFormat` in :data:`PROJECT_FORMATS` (its
``[files]`` keys, its reader and writer); its methods are what the format's entry in
:data:`snoop.io.formats.FORMATS` names, so that a case.toml's ``[files] format``
reaches it through the format registry and nothing here branches on a format's name.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from snoop.data.bundle import (APSet, BundleCase, Camera, ControlSupport, Image, ImagePoint, LspOptions,
                               ObjectPoint, PrOptions, Station)
from snoop.data.closerange import DBAT_PARAMETERS, CloseRangeProject
from snoop.errors import InputError
from snoop.geometry.dgap_tables import AP_TYPES
from snoop.io.dbat import input_files as dbat_input_files
from snoop.io.dbat import read_dbat, write_dbat
from snoop.io.dgap import write_dgap_case
from snoop.io.fields import read_text
from snoop.io.keys import CASE_KEYS, check_case_toml, check_keys, check_tables
from snoop.io.photomodeler import read_photomodeler, write_photomodeler

FIXED, FREE = 1e-31, 1e31      # DGAP sigmas of a fixed / free parameter (below smin, above smax)
#: the parameters of a ``brown`` AP set -> DBAT's names
BROWN_FROM_DBAT = {"dxp": "px", "dyp": "py", "dc": "cc", "K1": "K1", "K2": "K2", "K3": "K3", "P1": "P1",
                   "P2": "P2", "aspect": "as", "skew": "sk"}


# -- conversion to snoop's bundle case -------------------------------------------------------
def to_bundle_case(project: CloseRangeProject, directory=None, name: str | None = None):
    """The project as :class:`snoop.data.bundle.BundleCase` (metres, radians), for snoop's
    bundle model. Conventions:

    * each camera becomes a CCD camera with square pixels s (the DBAT pixel size) and
      nc x nr pixels; a measurement (col, row) becomes the DGAP image coordinates
      x = (col - (nc-1)/2) s, y = ((nr-1)/2 - row) s (origin at the image centre, y up)
      with sigmas sx s, sy s; the principal point xp = px - (nc-1)/2 s,
      yp = (nr-1)/2 s - py; the camera constant is cc;
    * the lens model becomes a ``brown`` AP set (DBAT's model exactly: the correction of
      the measured coordinates around the estimated principal point, c acting on the
      projection, the residual in the corrected frame): dxp, dyp, dc = 0 (the camera
      file carries cc, px, py), K1..K3, P1, P2 in metre units (K1 mm^-2 -> m^-2: x 1e6,
      K2 x 1e12, K3 x 1e18, P x 1e3), aspect and skew as they are; the parameters the
      project estimates get sigma 1e31 (free), the others 1e-31 (fixed); a camera that
      estimates nothing and has no lens terms gets no set;
    * stations = images (``ext-ori-opk-rot``), free unless fixed by the datum; when an
      image has no initial EO, all get snoop's automatic approximations (PAT-B's, from
      the control points);
    * control points are object points with their sigmas (0 -> fixed), check points
      get control support ``ch``; object points with approximations are free points;
    * sigma0 a priori = ``sigma0_prior`` pixels (of the first camera) in metres, the
      image sigmas sx s, sy s: snoop's sigma0 / sigma0 a priori is then DBAT's sigma0
      (for ``sigma0_prior`` 1, DBAT's a priori value).
    """
    directory = Path(directory) if directory is not None else Path(project.source.get("directory", "."))
    cams, aps = {}, []
    for c in project.cameras.values():
        nc, nr = c.image_size
        s = c.pixel_size * 1e-3
        cam = Camera(c.id, re.sub(r"\s+", "_", c.name) or c.id, "ccd", c.cc * 1e-3,
                     (c.px - (nc - 1) / 2.0 * c.pixel_size) * 1e-3, ((nr - 1) / 2.0 * c.pixel_size - c.py) * 1e-3,
                     pixels=(nc, nr), pixel_size=(s, s), format=(nc * s, nr * s), line=c.line)
        cams[c.id] = cam
        vals = [0.0, 0.0, 0.0, c.K[0] * 1e6, c.K[1] * 1e12, c.K[2] * 1e18, c.P[0] * 1e3, c.P[1] * 1e3,
                c.aspect, c.skew]
        free = [BROWN_FROM_DBAT[n] in c.estimate for n in AP_TYPES["brown"]]
        if any(free) or any(v != 0 for v in vals):
            aps.append(APSet("brown", f"cam{c.id}-brown", c.id, np.array(vals, float),
                             np.array([FREE if f else FIXED for f in free])))
    first = next(iter(project.cameras.values()))
    # convergence on object points, projection centres (m) and angles (rad); not on the APs
    lsp = LspOptions(sigma0=project.sigma0_prior * first.pixel_size * 1e-3, max_iter=20, unit_angle="deg",
                     check=(True, True, True, False), conv=convergence_limits(project))
    images, stations = {}, {}
    for p in project.photos.values():
        images[p.id] = Image(p.id, p.id, p.camera)
        # omega-phi-kappa stations also without an initial EO: the automatic
        # approximations then fill in DBAT's parameterisation
        eo = np.zeros(6) if p.eo is None else np.asarray(p.eo, float)
        sig = np.array([FIXED if f and p.eo is not None else FREE for f in p.fixed], float)
        stations[p.id] = Station(p.id, "ext-ori-opk-rot", "deg", eo[:3].copy(), sig[:3].copy(), eo[3:].copy(),
                                 sig[3:].copy(), s_angles_file=sig[3:].copy())
    ips, names = [], {}
    classes = mark_classes(project)
    for m in project.marks:
        c = cams[project.photos[m.image].camera]
        x, y = c.to_metric(m.col, m.row)
        file_name = names.get(m.file)
        if file_name is None:
            file_name = names[m.file] = Path(m.file).name
        ips.append(ImagePoint(m.image, m.point, x, y, m.sx * c.pixel_size[0], m.sy * c.pixel_size[1],
                              (m.col, m.row, m.sx, m.sy), 1.0, file_name, m.line, mark_class=classes.get(m.file, "")))
    points, cs = {}, []
    for pid, xyz in project.approximations.items():
        points[pid] = ObjectPoint(pid, np.array(xyz, float), np.full(3, FREE))
    for p in project.control.values():
        if p.check:
            points[p.id] = ObjectPoint(p.id, np.array(p.xyz, float), np.full(3, FREE), Path(p.file).name, p.line)
            cs.append(ControlSupport(p.id, "ch", "xyz", line=p.line))
        elif p.sigma is not None:
            s = np.array([FIXED if v == 0 else v for v in p.sigma], float)
            points[p.id] = ObjectPoint(p.id, np.array(p.xyz, float), s, Path(p.file).name, p.line)
    case_name = name or project.name
    missing = [p for p in project.photos.values() if p.eo is None]
    # DBAT keeps control points measured in one image (check_ray_count counts object points)
    case = BundleCase(name=case_name, directory=directory, cfg_path=directory / f"{_stem(case_name)}.cfg",
                      files=[], pr=PrOptions(single_ray=True), lsp=lsp, cameras=cams, images=images, image_points=ips,
                      stations=stations, points=points, control_support=cs, ap_sets=aps,
                      approximations="auto" if missing else "given", warnings=list(project.warnings),
                      origin=project)
    return case


CONVERGENCE = 2e-3     # a step is negligible when it moves no image point by more than this share of its sigma


def convergence_limits(project: CloseRangeProject) -> tuple:
    """DGAP's convergence limits (objects, centres, angles, APs) for a project: the
    steps that move an image point by CONVERGENCE of the smallest image sigma. Angles:
    CONVERGENCE sigma / c (rad); coordinates: that times a typical object distance D,
    the median distance of the initial projection centres from the centroid of the
    known points, or without one of them the largest extent of the other (metres; at
    least 1 m). The APs follow from these and are not checked."""
    sigma = min((m.sx * project.cameras[project.photos[m.image].camera].pixel_size * 1e-3
                 for m in project.marks), default=1e-6)
    c = min(cam.cc for cam in project.cameras.values()) * 1e-3
    centres = np.array([p.eo[:3] for p in project.photos.values() if p.eo is not None]).reshape(-1, 3)
    known = np.array([p.xyz for p in project.control.values()] + list(project.approximations.values()),
                     float).reshape(-1, 3)
    if len(centres) and len(known):
        dist = float(np.median(np.linalg.norm(centres - known.mean(axis=0), axis=1)))
    else:
        pts = centres if len(centres) else known
        dist = float(np.ptp(pts, axis=0).max()) if len(pts) > 1 else 1.0
    angle = CONVERGENCE * sigma / c
    xyz = angle * max(dist, 1.0)
    return (xyz, xyz, angle, 1e-8)


def mark_classes(project: CloseRangeProject) -> dict:
    """How the image points of each table were measured, when a project has several
    tables (DBAT's sxb: ``markpts`` marked by hand, ``smartpts`` PhotoModeler's smart
    points): table -> "manual" (its name has "mark"), "automatic" ("smart", "auto") or
    the table's name; {} for one table (a class that is every point says nothing). The
    screening's hypotheses and variance groups use the classes."""
    files = list(dict.fromkeys(m.file for m in project.marks))
    if len(files) < 2:
        return {}
    out = {}
    for f in files:
        stem = Path(f).stem.lower()
        out[f] = ("automatic" if "smart" in stem or "auto" in stem else "manual" if "mark" in stem else Path(f).stem)
    return out


def _stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "project"


# -- cleaned output ------------------------------------------------------------------------------
def eliminated(case) -> tuple[set, set]:
    """What screening eliminated in a :class:`BundleCase` made by :func:`to_bundle_case`:
    (removed image measurements as (image, point) pairs, control points turned into
    check points)."""
    removed = {(ip.image, ip.point) for ip in case.image_points if ip.removed}
    checks = set(case.check_components)
    return removed, checks


def moved_marks(case) -> dict:
    """The image measurements of a :class:`BundleCase` made by :func:`to_bundle_case`
    whose coordinates screening corrected (an accommodated shift of an image or of a
    class of its marks): (image, point) -> (col, row) in pixels."""
    project = case.origin
    if project is None:
        return {}
    given = {(m.image, m.point): (m.col, m.row) for m in project.marks}
    out = {}
    for ip in case.image_points:
        g = given.get((ip.image, ip.point))
        if g is not None and not ip.removed and (float(ip.raw[0]), float(ip.raw[1])) != (float(g[0]), float(g[1])):
            out[(ip.image, ip.point)] = (float(ip.raw[0]), float(ip.raw[1]))
    return out


def write_cleaned(project: CloseRangeProject, directory, removed=(), to_check=(), moved=None) -> Path:
    """Write ``project`` in its own format into ``directory``, leaving out the image
    measurements ``removed`` ((image, point) pairs), writing the ``moved`` ones
    ((image, point) -> (x, y) pixels) with their corrected coordinates and turning the
    control points ``to_check`` into check points. Returns the main file written (the PhotoModeler
    export, or the DBAT XML). Refuses to write into a directory an input file is in."""
    out = Path(directory)
    for f in project.files:
        if out.exists() and Path(f).resolve().parent == out.resolve():
            raise InputError(out, None, f"will not write into the directory of the input file {Path(f).name} "
                                        "(input files are never modified): choose another directory")
    out.mkdir(parents=True, exist_ok=True)
    removed = {(str(i), str(p)) for i, p in removed}
    to_check = {str(p) for p in to_check}
    unknown = to_check - set(project.control)
    if unknown:
        raise ValueError(f"not control points of the project: {', '.join(sorted(unknown))}")
    moved = {(str(i), str(p)): xy for (i, p), xy in (moved or {}).items()}
    form = PROJECT_FORMATS.get(project.format)
    if form is None:
        raise ValueError(f"no writer for format {project.format!r}")
    return form.write_project(project, out, removed, to_check, moved)


def write_bundle_case(case: BundleCase, directory) -> Path:
    """Write a screened bundle case in its input's own format (``--clean-out``): a
    close-range project (``case.origin``) as its PhotoModeler export or DBAT script
    with the removed image measurements left out, the ones an accommodated shift
    corrected with their corrected coordinates, and the eliminated control points as
    check points, plus a ``case.toml`` that reads it back with the same settings;
    a DGAP project as DGAP files (:func:`snoop.io.dgap.write_dgap_case`). Returns the
    case.toml or the .cfg."""
    if not isinstance(getattr(case, "origin", None), CloseRangeProject):
        return write_dgap_case(case, directory)
    return write_closerange_case(case, directory)


def write_closerange_case(case: BundleCase, directory) -> Path:
    """Write a screened bundle case made from a close-range project (``case.origin``,
    :func:`to_bundle_case`) as that project's format writes it (:func:`write_cleaned`)
    and a ``case.toml`` that reads it back with the same settings; returns the
    case.toml (the writer of the PhotoModeler and DBAT formats, :data:`PROJECT_FORMATS`)."""
    project = getattr(case, "origin", None)
    if not isinstance(project, CloseRangeProject):
        raise ValueError(f"case {case.name!r} was not read from a close-range project")
    form = PROJECT_FORMATS.get(project.format)
    if form is None:
        raise ValueError(f"no writer for format {project.format!r}")
    out = Path(directory)
    removed, checks = eliminated(case)
    main = write_cleaned(project, out, removed, checks, moved_marks(case))
    lines = ["# written by snoop --clean-out: the cleaned project in its own format", "[case]",
             f"name = {_toml_string(project.name + '-cleaned')}", 'model = "bundle"', "", "[files]",
             f'format = "{project.format}"', f"{form.main_key} = {_toml_string(main.name)}", *form.written_files]
    estimates = {frozenset(c.estimate) for c in project.cameras.values()}
    if len(estimates) == 1:
        lines += ["", "[camera]", "estimate = [" + ", ".join(f'"{n}"' for n in sorted(next(iter(estimates)))) + "]"]
    lines += ["", "[stochastic]", f"sigma0 = {project.sigma0_prior!r}"]
    if project.source.get("image_sigma_px") is not None:
        lines.append(f"image_sigma_px = {float(project.source['image_sigma_px'])!r}")
    toml = out / "case.toml"
    toml.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return toml


def _toml_string(text: str) -> str:
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'


def read_closerange_bundle(path, approximations: str | None = None) -> BundleCase:
    """A case.toml naming a PhotoModeler or DBAT project (:func:`read_closerange_case`)
    as the bundle case that snoop adjusts (:func:`to_bundle_case`); ``approximations``
    "auto" asks for PAT-B's automatic EO approximations instead of the project's."""
    project = read_closerange_case(path)
    case = to_bundle_case(project)
    if approximations is not None:
        case.approximations = approximations
    return case


# -- case.toml --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ProjectFormat:
    """A close-range project format (:data:`PROJECT_FORMATS`): the keys of its case.toml's
    ``[files]``, how its project is read from them and written back. Its methods are the
    reader and writer of its :class:`snoop.io.formats.FileFormat` entry
    (``"snoop.io.closerange:DBAT.read_case"``; the entry's inputs are
    :func:`input_files`): a new close-range format is a module with its reader and
    writer, one record here and one entry there.

    ``read_project(toml_path, lines, files, file_key, estimate, image_sigma_px)`` reads the
    project from the ``[files]`` table (``file_key(key, required=True)``: the path a key
    names), after the checks every close-range case.toml gets; ``write_project(project,
    directory, removed, to_check, moved)`` writes it cleaned (:func:`write_cleaned`) and
    returns its main file, which the written case.toml names as ``main_key`` (with the
    further lines ``written_files``); ``named_inputs(named, files, base)`` lists the files
    reading opens (``named``: [files] key -> path)."""

    name: str
    files_keys: frozenset
    main_key: str
    read_project: Callable
    write_project: Callable
    named_inputs: Callable
    written_files: tuple = ()

    def read_case(self, path, spec=None, text="", approximations=None) -> BundleCase:
        """The bundle case of the case.toml ``path`` (:func:`read_closerange_bundle`)."""
        return read_closerange_bundle(path, approximations)

    def write_case(self, case, directory) -> Path:
        """The cleaned project and its case.toml (:func:`write_closerange_case`)."""
        return write_closerange_case(case, directory)


#: the other tables and keys of a close-range case.toml (:func:`snoop.io.keys.check_case_toml`)
CASE_TOML = {"case": CASE_KEYS, "camera": frozenset({"estimate"}),
             "stochastic": frozenset({"sigma0", "image_sigma_px"}), "files.paths": None}


def input_files(path) -> list[Path]:
    """The files that :func:`read_closerange_case` reads for the case.toml ``path`` (or
    its directory): the case.toml, the files of ``[files]`` and, for a DBAT project, every
    file its script names (:func:`snoop.io.dbat.input_files`). Files that are not there
    are left out, as is everything of a case.toml that does not parse (reading the case
    then fails on its own)."""
    path = Path(path)
    toml_path = path / "case.toml" if path.is_dir() else path
    out = [toml_path]
    try:
        spec = tomllib.loads(toml_path.read_text(encoding="utf-8", errors="replace"))
    except (OSError, tomllib.TOMLDecodeError):
        return out
    files = spec.get("files")
    if not isinstance(files, dict):
        return out
    base = toml_path.parent
    named = {k: base / v for k, v in files.items() if isinstance(v, str) and v and k not in ("format",)
             and not k.endswith("_format")}
    form = PROJECT_FORMATS.get(files.get("format")) if isinstance(files.get("format"), str) else None
    out += form.named_inputs(named, files, base) if form is not None else named.values()
    return [p for p in out if p.is_file()]


def read_closerange_case(path) -> CloseRangeProject:
    """Read a case directory or ``case.toml`` whose ``[files]`` table has ``format =
    "photomodeler"`` or ``"dbat"`` (keys in docs/closerange.md) and return the project."""
    path = Path(path)
    toml_path = path / "case.toml" if path.is_dir() else path
    lines = read_text(toml_path)
    text = "\n".join(lines)
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"\(at line (\d+)", str(exc))
        raise InputError(toml_path, int(found.group(1)) if found else None,
                         f"TOML: {str(exc).split(' (at line')[0]}") from None
    files = spec.get("files")
    if not isinstance(files, dict):
        if files is None:            # a misspelt [files] is named as such
            tables = {"files": None, **{k: v for k, v in CASE_TOML.items() if "." not in k}}
            check_tables(toml_path, text, spec, tables, line_of=lambda key: _line_of(lines, key))
        raise InputError(toml_path, None, "missing table [files]")
    fmt = files.get("format")
    if not isinstance(fmt, str) or fmt not in PROJECT_FORMATS:
        every = frozenset().union(*FILES_KEYS.values())
        check_keys(toml_path, text, "files", files, every, line_of=lambda key: _line_of(lines, key))
        raise InputError(toml_path, _line_of(lines, "format"),
                         f"[files] format: want one of {', '.join(FORMATS)}, got {fmt!r}")
    case = spec.get("case", {})
    if not isinstance(case, dict):
        raise InputError(toml_path, _line_of(lines, "[case]"), "[case] must be a table")
    for table in ("camera", "stochastic"):
        if not isinstance(spec.get(table, {}), dict):
            raise InputError(toml_path, _line_of(lines, f"[{table}]") or _line_of(lines, table),
                             f"[{table}] must be a table")
    others = frozenset().union(*(k for f, k in FILES_KEYS.items() if f != fmt)) - FILES_KEYS[fmt]
    check_case_toml(toml_path, text, spec, {**CASE_TOML, "files": FILES_KEYS[fmt]},
                    line_of=lambda key: _line_of(lines, key), context={"files": f" for format '{fmt}'"},
                    suggest={"files": others})
    name = str(case.get("name", toml_path.parent.name))
    base = toml_path.parent

    def file_key(key, required=True):
        v = files.get(key)
        if v is None:
            if required:
                raise InputError(toml_path, None, f"[files] needs '{key}' for format '{fmt}'")
            return None
        if not isinstance(v, str) or not v:
            raise InputError(toml_path, _line_of(lines, key), f"[files] {key}: want a file name (string)")
        return base / v

    camera = spec.get("camera", {})
    estimate = camera.get("estimate")
    if estimate is not None:
        if not isinstance(estimate, list) or not all(isinstance(e, str) for e in estimate):
            raise InputError(toml_path, _line_of(lines, "estimate"), "[camera] estimate: want a list of names")
        bad = [e for e in estimate if e not in DBAT_PARAMETERS]
        if bad:
            raise InputError(toml_path, _line_of(lines, "estimate"),
                             f"[camera] estimate: unknown parameter(s) {', '.join(bad)} "
                             f"(known: {', '.join(DBAT_PARAMETERS)})")
    stoch = spec.get("stochastic", {})
    image_sigma = stoch.get("image_sigma_px")
    if image_sigma is not None and (not isinstance(image_sigma, (int, float)) or isinstance(image_sigma, bool)
                                    or not image_sigma > 0):
        raise InputError(toml_path, _line_of(lines, "image_sigma_px"),
                         "[stochastic] image_sigma_px: want a positive number")
    project = PROJECT_FORMATS[fmt].read_project(toml_path, lines, files, file_key, estimate, image_sigma)
    project.name = name
    project.source["case_toml"] = str(toml_path)
    if "sigma0" in stoch:
        s0 = stoch["sigma0"]
        if not isinstance(s0, (int, float)) or isinstance(s0, bool) or not s0 > 0:
            raise InputError(toml_path, _line_of(lines, "sigma0"), "[stochastic] sigma0: want a positive number")
        project.sigma0_prior = float(s0)
    if image_sigma is not None:
        project.source["image_sigma_px"] = float(image_sigma)
        for m in project.marks:
            m.sx = m.sy = float(image_sigma)
    return project


def _line_of(lines, key: str):
    for i, line in enumerate(lines, 1):
        t = line.strip()
        if t.startswith(key) and (key.startswith("[") or "=" in t):
            return i
    return None


# -- the formats ------------------------------------------------------------------------------------
def _read_photomodeler_files(toml_path, lines, files, file_key, estimate, image_sigma):
    formats = {}
    for key in ("control_format", "check_format"):
        formats[key] = files.get(key, formats.get("control_format", "id,label,x,y,z"))
        if not isinstance(formats[key], str):
            raise InputError(toml_path, _line_of(lines, key), f"[files] {key}: want a string")
    return read_photomodeler(file_key("export"), control=file_key("control", False),
                             control_format=formats["control_format"], check=file_key("check", False),
                             check_format=formats["check_format"],
                             estimate=set(estimate) if estimate is not None else None, image_sigma_px=image_sigma)


def _read_dbat_files(toml_path, lines, files, file_key, estimate, image_sigma):
    paths = files.get("paths", {})
    if not isinstance(paths, dict) or not all(isinstance(v, str) for v in paths.values()):
        raise InputError(toml_path, _line_of(lines, "[files.paths]"),
                         "[files.paths]: want a table of file names (XML path = file)")
    project = read_dbat(file_key("project"), paths={k: toml_path.parent / v for k, v in paths.items()})
    if estimate is not None:
        for c in project.cameras.values():
            c.estimate = set(estimate)
    return project


def _dbat_inputs(named, files, base) -> list:
    """The DBAT script and every file it names (:func:`snoop.io.dbat.input_files`)."""
    paths = files.get("paths", {})
    paths = {k: base / v for k, v in paths.items() if isinstance(v, str)} if isinstance(paths, dict) else {}
    return dbat_input_files(named["project"], paths) if "project" in named else []


#: PhotoModeler: the export (``[files] export``), control and check point tables
PHOTOMODELER = ProjectFormat(
    "photomodeler", frozenset({"format", "export", "control", "control_format", "check", "check_format"}),
    "export", _read_photomodeler_files, write_photomodeler, lambda named, files, base: list(named.values()),
    ('control = "control.txt"', 'control_format = "id,label,x,y,z,sx,sy,sz"', 'check = "check.txt"'))
#: DBAT: the project script (``[files] project``), its files found next to it or by ``[files.paths]``
DBAT = ProjectFormat("dbat", frozenset({"format", "project", "paths"}), "project", _read_dbat_files, write_dbat,
                     _dbat_inputs)
#: the close-range project formats by ``[files] format``
PROJECT_FORMATS = {f.name: f for f in (PHOTOMODELER, DBAT)}
FORMATS = tuple(PROJECT_FORMATS)
#: the keys of [files] per format ("paths": the sub-table [files.paths], any XML path = file)
FILES_KEYS = {f.name: f.files_keys for f in PROJECT_FORMATS.values()}
