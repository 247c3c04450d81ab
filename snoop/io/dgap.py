"""Reading and writing DGAP projects (seed 000, section 15.1-15.12).

``read_dgap_case(cfg_path)`` reads the project file (``.cfg``/``.prj``) and every file it
names, and returns a :class:`snoop.data.bundle.BundleCase` (units and conventions: see
:mod:`snoop.data.bundle`).

Every file's data ends at end of file or at the keyword ``stop-dep``; text after the
final ``stop-dep`` is ignored, as in DGAP (in the image coordinate file one ``stop-dep``
or ``-1`` ends each image and a second one ends the file). Text following ``stop-dep``
on its own line is ignored too. Errors raise :class:`snoop.errors.InputError` naming the
file, the line and the field. Input files are never modified; :func:`write_dgap_case`
writes a (cleaned) copy of the project into another directory.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from snoop.data.bundle import (APSet, BundleCase, Camera, ControlSupport, Correction, Image, ImagePoint,
                               LspOptions, ObjectPoint, PrOptions, Station)
from snoop.errors import InputError
from snoop.geometry.dgap_tables import (ANGLE_UNITS, AP_DERIVS, AP_TYPES, AP_WITH_BASE, CS_TYPES, EO_TYPES,
                                        LENGTH_UNITS)
from snoop.geometry.rotations import angles_from_matrix, rotation_matrix
from snoop.io import limits
from snoop.io.fields import number
from snoop.io.limits import check_length
from snoop.io.text import file_name_problem, read_text, split_lines

STOP = "stop-dep"
MAX_USEFUL_DEGREE = 3     # seed 000 ch. 12: polynomials of higher degree tend to oscillate
CFG_KEYWORDS = ("params", "ls-params", "camera", "image", "ext-ori", "image-crds", "obj-crds",
                "ctrl-supp", "ap-set", "pos-cor", "att-cor")


# -- tokens ---------------------------------------------------------------------------
class Tokens:
    """Whitespace-separated fields of a DGAP text file with their line numbers.

    ``stop-dep`` is returned as a token; the rest of its line is dropped. With
    ``comments`` a line whose first character is ``#`` is skipped (control support).
    Numbers can be checked against a plausible range (:mod:`snoop.io.limits`).
    """

    def __init__(self, path: Path, comments: bool = False):
        self.path = Path(path)
        text = read_text(self.path)
        self.items: list[tuple[str, int]] = []
        self.by_line: dict[int, list[str]] = {}
        self.n_lines = 0
        for lineno, line in enumerate(split_lines(text), 1):
            self.n_lines = lineno
            if comments and line.startswith("#"):
                continue
            for tok in line.split():
                check_length(self.path, lineno, "token", tok)
                self.items.append((tok, lineno))
                self.by_line.setdefault(lineno, []).append(tok)
                if tok == STOP:
                    break
        self.pos = 0

    # basic access
    def at_end(self) -> bool:
        return self.pos >= len(self.items)

    def peek(self):
        return None if self.at_end() else self.items[self.pos][0]

    def line(self):
        """Line of the next token (or of the last line at end of file)."""
        if self.at_end():
            return self.items[-1][1] if self.items else max(self.n_lines, 1)
        return self.items[self.pos][1]

    def error(self, message, line=None):
        return InputError(self.path, line if line is not None else self.line(), message)

    def _previous_line(self):
        return self.items[self.pos - 1][1] if self.pos > 0 else self.line()

    def string(self, what: str, allow_stop=False) -> tuple[str, int]:
        """The next field; a missing field is reported on the line of the record it ends."""
        if self.at_end():
            raise self.error(f"{what}: missing (unexpected end of file)", self._previous_line())
        tok, line = self.items[self.pos]
        if tok == STOP and not allow_stop:
            raise self.error(f"{what}: missing (unexpected '{STOP}' on line {line})", self._previous_line())
        self.pos += 1
        return tok, line

    def number(self, what: str, plausible: limits.Range | None = None, factor: float = 1.0,
               unit: str | None = None, hint: str = "") -> float:
        """The next field as a finite number, in the ``plausible`` range if one is given
        (its limits times ``factor``: the file's unit ``unit``)."""
        tok, line = self.string(what)
        return number(self.path, line, what, tok, plausible, factor, unit, hint)

    def sigma(self, what: str, plausible: limits.Range | None = None, unit: str | None = None) -> float:
        line = self.line()
        value = self.number(what)
        if value <= 0:
            raise InputError(self.path, line, f"{what}: a standard deviation must be positive, got {value:g}")
        if plausible is not None:
            plausible.check(self.path, line, what, value, unit=unit)
        return value

    def state_sigma(self, what: str, lsp: LspOptions, unit: str = "") -> float:
        """A parameter's sigma, which is also its state (seed 000 ch. 8): below smin
        fixed, above smax free, in between observed, and then a standard deviation in
        the plausible range."""
        line = self.line()
        value = self.sigma(what)
        if lsp.state(value) == "observed" and not limits.SIGMA.contains(value):
            limits.SIGMA.check(self.path, line, what, value, unit=unit,
                               hint=f"; it is between smin {lsp.smin:g} and smax {lsp.smax:g} of the .lsp, "
                                    f"so an observation: a sigma below smin fixes the value, above smax frees it")
        return value

    def record(self, fields: str, terminators=(STOP,)) -> None:
        """The record starting at the next field must be on one line with exactly the
        fields ``fields`` names (a terminator such as ``stop-dep`` at its end not counted): a
        missing or an extra field is reported on its own line, before the numbers are
        read."""
        line = self.line()
        found = list(self.by_line.get(line, []))
        names = fields.split()
        if found and found[-1] == STOP:
            found.pop()
        if len(found) > len(names) and found[-1] in terminators:
            found.pop()
        if len(found) != len(names):
            what = (f"missing: {' '.join(names[len(found):])}" if len(found) < len(names) else
                    f"extra: {' '.join(tok[:20] for tok in found[len(names):][:3])}")
            raise InputError(self.path, line, f"record '{fields}': {len(found)} field(s) on this line, want "
                                              f"{len(names)} ({what})")

    def integer(self, what: str) -> int:
        tok, line = self.string(what)
        value = limits.parse_integer(tok)
        if value is None:
            raise InputError(self.path, line, f"{what}: '{tok}' is not an integer")
        return value

    def flag(self, what: str) -> bool:
        tok, line = self.string(what)
        if tok not in ("0", "1"):
            raise InputError(self.path, line, f"{what}: '{tok}' is not a flag (0 or 1)")
        return tok == "1"

    def keyword(self, what: str, choices) -> str:
        tok, line = self.string(what)
        if tok not in choices:
            raise InputError(self.path, line, f"{what}: unknown keyword '{tok}' (known: {', '.join(choices)})")
        return tok

    def end_of_data(self) -> bool:
        """True at end of file or at ``stop-dep`` (consumed)."""
        if self.at_end():
            return True
        if self.peek() == STOP:
            self.pos += 1
            return True
        return False


# -- readers of the single files -----------------------------------------------------------
def read_pr(path) -> PrOptions:
    t = Tokens(path)
    o = PrOptions()
    if t.end_of_data():
        return o
    o.single_ray = t.flag("rray_opt (single ray option)")
    o.print_check_approx = t.flag("pr_chk_appr")
    o.print_check_rays = t.flag("pr_chk_rays")
    o.print_intersection = t.flag("pr_inter")
    o.print_image_coords = t.flag("pr_ic")
    o.print_unknowns = tuple(t.flag(n) for n in ("pr_obj_crds", "pr_ext_ori", "pr_ap_sets", "pr_pos_cor",
                                                 "pr_att_cor"))
    o.debug_upari = t.flag("db_upari")
    o.debug_intersection = t.flag("db_inter")
    line = t.line()
    nx = t.integer("pr_aps_nx")
    ny = t.integer("pr_aps_ny")
    if nx < 0 or ny < 0:
        raise t.error("pr_aps_nx/pr_aps_ny: number of grid points must not be negative", line)
    o.ap_grid = (nx, ny)
    names = []
    for what in ("fname_normal_matrix_struct", "fname_normal_matrix", "fname_right_side_vector",
                 "fname_solution_vector"):
        if t.end_of_data():
            break
        names.append(t.string(what)[0])
    o.files = tuple(names + ["none"] * (4 - len(names)))
    return o


def read_lsp(path) -> LspOptions:
    t = Tokens(path)
    o = LspOptions()
    line = t.line()
    o.sigma0 = t.number("sigma0")
    if o.sigma0 <= 0:
        raise InputError(t.path, line, f"sigma0: must be positive, got {o.sigma0:g}")
    limits.SIGMA0.check(t.path, line, "sigma0", o.sigma0, unit="m")
    line = t.line()
    o.max_iter = t.integer("max_iter")
    if o.max_iter < 1:
        raise InputError(t.path, line, f"max_iter: must be at least 1, got {o.max_iter}")
    o.check = tuple(t.flag(n) for n in ("chk_obj", "chk_pcc", "chk_rot", "chk_geo"))
    conv = []
    for n in ("conv_obj", "conv_pcc", "conv_rot", "conv_geo"):
        line = t.line()
        v = t.number(n)
        if v <= 0:
            raise InputError(t.path, line, f"{n}: convergence limit must be positive, got {v:g}")
        conv.append(v)
    o.conv = tuple(conv)
    line = t.line()
    o.smin, o.smax = t.sigma("smin"), t.sigma("smax")
    if not o.smin < o.smax:
        raise InputError(t.path, line, f"smin/smax: want smin < smax, got {o.smin:g} {o.smax:g}")
    line = t.line()
    o.smin_u, o.smax_u = t.sigma("smin_u"), t.sigma("smax_u")
    if not (o.smin_u < o.smin and o.smax_u > o.smax):
        raise InputError(t.path, line, f"smin_u/smax_u: want smin_u < smin and smax_u > smax, got "
                                       f"{o.smin_u:g} {o.smax_u:g}")
    o.unksup_wt, o.constr_wt = t.sigma("unksup_wt", limits.WEIGHT), t.sigma("constr_wt", limits.WEIGHT)
    o.ccoef_lim = t.number("ccoef_lim")
    o.incr_crd, o.incr_rot = t.number("incr_crd"), t.number("incr_rot")
    line = t.line()
    o.t_quantile = t.number("t_quantil")
    if o.t_quantile <= 0:
        raise InputError(t.path, line, f"t_quantil: must be positive, got {o.t_quantile:g}")
    o.atpv_lim = t.number("atpv_lim")
    o.res_lim = t.number("res_lim")
    o.unit_objc = t.keyword("unit_objc", tuple(LENGTH_UNITS))
    o.unit_angle = t.keyword("unit_angle", tuple(ANGLE_UNITS))
    if not t.end_of_data():
        o.adj_interface = t.keyword("adj_interface", ("native", "lapack"))
        if not t.end_of_data():
            o.ap_derivs = t.keyword("ap_derivs", AP_DERIVS)
    return o


def read_cameras(path, cameras: dict) -> None:
    t = Tokens(path)
    while not t.end_of_data():
        line = t.line()
        typ = t.keyword("camera type", ("camera-frame", "camera-ccd"))
        cid, _ = t.string("camera_id")
        name, _ = t.string("camera_name")
        if cid in cameras:
            raise InputError(t.path, line, f"camera_id: camera {cid} defined twice")
        lc = t.line()
        c = t.number("focal_len (mm)")
        if c == 0:
            raise InputError(t.path, lc, "focal_len: the camera constant must not be 0")
        limits.CAMERA_CONSTANT.check(t.path, lc, "focal_len (mm)", c)
        xp, yp = t.number("xp (mm)", limits.PRINCIPAL_POINT), t.number("yp (mm)", limits.PRINCIPAL_POINT)
        cam = Camera(cid, name, "frame" if typ == "camera-frame" else "ccd", c * 1e-3, xp * 1e-3, yp * 1e-3,
                     line=line)
        if typ == "camera-frame":
            cam.format = (t.number("sx (image format, mm)", limits.PRINCIPAL_POINT) * 1e-3,
                          t.number("sy (image format, mm)", limits.PRINCIPAL_POINT) * 1e-3)
        else:
            ln = t.line()
            nc, nr = t.integer("nc (columns)"), t.integer("nr (rows)")
            if nc <= 0 or nr <= 0:
                raise InputError(t.path, ln, f"nc/nr: number of pixels must be positive, got {nc} {nr}")
            limits.PIXEL_COUNT.check(t.path, ln, "nc (columns)", nc)
            limits.PIXEL_COUNT.check(t.path, ln, "nr (rows)", nr)
            ln = t.line()
            sc, sr = t.number("sc (pixel size, um)"), t.number("sr (pixel size, um)")
            if sc <= 0 or sr <= 0:
                raise InputError(t.path, ln, f"sc/sr: pixel size must be positive, got {sc:g} {sr:g}")
            limits.PIXEL_SIZE.check(t.path, ln, "sc (pixel size, um)", sc)
            limits.PIXEL_SIZE.check(t.path, ln, "sr (pixel size, um)", sr)
            cam.pixels = (nc, nr)
            cam.pixel_size = (sc * 1e-6, sr * 1e-6)
            cam.format = (nc * sc * 1e-6, nr * sr * 1e-6)
        cameras[cid] = cam


def read_images(path, images: dict) -> None:
    t = Tokens(path)
    while not t.end_of_data():
        line = t.line()
        typ = t.keyword("image_type", ("image-frame",))
        iid, _ = t.string("image_id")
        sid, _ = t.string("station_id")
        cid, _ = t.string("camera_id")
        if iid in images:
            raise InputError(t.path, line, f"image_id: image {iid} defined twice")
        images[iid] = Image(iid, sid, cid, typ, line)


def read_image_coords(path, images: dict, cameras: dict, out: list) -> None:
    t = Tokens(path)
    seen = {(ip.image, ip.point) for ip in out}
    while not t.end_of_data():
        iid, line = t.string("image_id")
        if iid == "-1":
            continue
        if iid not in images:
            raise InputError(t.path, line, f"image_id: image {iid} is not defined in the image file")
        cam = cameras.get(images[iid].camera)
        if cam is None:
            raise InputError(t.path, line, f"image_id: camera {images[iid].camera} of image {iid} is not defined")
        ls = t.line()
        scale = t.number("scale")
        if scale <= 0:
            raise InputError(t.path, ls, f"scale: must be positive, got {scale:g}")
        limits.SCALE_FACTOR.check(t.path, ls, "scale", scale)
        if cam.type == "ccd":
            plausible, unit = limits.PIXEL_COORDINATE, "px"
        else:
            plausible, unit = limits.IMAGE_COORDINATE, "m"
        shown_unit = unit if scale == 1 else f"x scale {scale:g} = {plausible.high:g} {unit}"
        hint = "; is the scale factor right?"
        while True:
            if t.at_end():
                break
            if t.peek() == STOP or t.peek() == "-1":
                t.pos += 1
                break
            t.record("point_id x y sx sy", (STOP, "-1"))
            pid, lp = t.string("point_id")
            x = t.number("x", plausible, 1.0 / scale, shown_unit, hint)
            y = t.number("y", plausible, 1.0 / scale, shown_unit, hint)
            sx, sy = t.sigma("sx", limits.SIGMA), t.sigma("sy", limits.SIGMA)
            if (iid, pid) in seen:
                raise InputError(t.path, lp, f"point_id: point {pid} measured twice in image {iid}")
            seen.add((iid, pid))
            xm, ym = cam.to_metric(x * scale, y * scale)
            if cam.type == "ccd":
                ssx, ssy = sx * scale * cam.pixel_size[0], sy * scale * cam.pixel_size[1]
            else:
                ssx, ssy = sx * scale, sy * scale
            out.append(ImagePoint(iid, pid, xm, ym, ssx, ssy, (x, y, sx, sy), scale, t.path.name, lp))


def _rotation_params(t: Tokens, eo_type: str, unit: str, matrix_flag: bool, what="") -> tuple:
    """Rotation parameters of one EO record in radians (quaternion: as given, normalised)."""
    n = EO_TYPES[eo_type][0]
    if matrix_flag:
        line = t.line()
        r = np.array([t.number(f"r{i + 1}{j + 1}", limits.ROTATION_ELEMENT)
                      for i in range(3) for j in range(3)]).reshape(3, 3)
        if np.abs(r @ r.T - np.eye(3)).max() > 1e-5 or np.linalg.det(r) < 0:
            raise InputError(t.path, line, "rotation matrix: not a proper orthogonal matrix")
        return angles_from_matrix(eo_type, r)
    line = t.line()
    if eo_type == "ext-ori-quaternion":
        plausible, factor = limits.QUATERNION, 1.0
    else:
        plausible, factor = limits.ANGLE, ANGLE_UNITS["gon"] / ANGLE_UNITS[unit]
    vals = np.array([t.number(f"a{k + 1} ({EO_TYPES[eo_type][1][k]})", plausible, factor,
                              None if eo_type == "ext-ori-quaternion" else unit) for k in range(n)])
    if eo_type == "ext-ori-quaternion":
        norm = np.linalg.norm(vals)
        if norm == 0:
            raise InputError(t.path, line, "quaternion: all four elements are 0")
        return vals / norm
    return vals * ANGLE_UNITS[unit]


def _angle_sigmas(t: Tokens, eo_type: str, unit: str, lsp: LspOptions) -> np.ndarray:
    n = EO_TYPES[eo_type][0]
    quaternion = eo_type == "ext-ori-quaternion"
    s = np.array([t.state_sigma(f"sa{k + 1}", lsp, "" if quaternion else unit) for k in range(n)])
    return s if quaternion else s * ANGLE_UNITS[unit]


def _position(t: Tokens, names, lsp: LspOptions) -> np.ndarray:
    """Three coordinates (object point, projection centre) in the .lsp's length unit."""
    factor = 1.0 / LENGTH_UNITS[lsp.unit_objc]
    return np.array([t.number(n, limits.COORDINATE, factor, lsp.unit_objc) for n in names])


def _position_sigmas(t: Tokens, names, lsp: LspOptions) -> np.ndarray:
    return np.array([t.state_sigma(n, lsp, lsp.unit_objc) for n in names])


def read_ext_ori(path, stations: dict, lsp: LspOptions | None = None) -> None:
    lsp = lsp or LspOptions()
    t = Tokens(path)
    if t.end_of_data():
        return
    sdev = t.keyword("sdev_type", ("indiv-type", "common-type"))
    if sdev == "indiv-type":
        while not t.end_of_data():
            line = t.line()
            eo_type = t.keyword("eo_type", tuple(EO_TYPES))
            sid, _ = t.string("station_id")
            unit = t.keyword("unit_angle", tuple(ANGLE_UNITS))
            time_flag = t.flag("time_flag")
            matrix_flag = t.flag("matrix_flag")
            if sid in stations:
                raise InputError(t.path, line, f"station_id: station {sid} given twice")
            time = t.number("time") if time_flag else None
            x0 = _position(t, ("Xo", "Yo", "Zo"), lsp)
            sx0 = _position_sigmas(t, ("sXo", "sYo", "sZo"), lsp)
            ang = _rotation_params(t, eo_type, unit, matrix_flag)
            sang = _angle_sigmas(t, eo_type, unit, lsp)
            stations[sid] = Station(sid, eo_type, unit, x0, sx0, ang, sang, time, matrix_flag, t.path.name, line)
    else:
        eo_type = t.keyword("eo_type", tuple(EO_TYPES))
        unit = t.keyword("unit_angle", tuple(ANGLE_UNITS))
        time_flag = t.flag("time_flag")
        matrix_flag = t.flag("matrix_flag")
        sx0 = _position_sigmas(t, ("sXo", "sYo", "sZo"), lsp)
        sang = _angle_sigmas(t, eo_type, unit, lsp)
        while not t.end_of_data():
            sid, line = t.string("station_id")
            if sid in stations:
                raise InputError(t.path, line, f"station_id: station {sid} given twice")
            time = t.number("time") if time_flag else None
            x0 = _position(t, ("Xo", "Yo", "Zo"), lsp)
            ang = _rotation_params(t, eo_type, unit, matrix_flag)
            stations[sid] = Station(sid, eo_type, unit, x0, sx0.copy(), ang, sang.copy(), time, matrix_flag,
                                    t.path.name, line)


def read_obj_crds(path, points: dict, lsp: LspOptions | None = None) -> None:
    lsp = lsp or LspOptions()
    t = Tokens(path)
    if t.end_of_data():
        return
    typ = t.keyword("sdev type", ("indiv-sdev", "common-sdev"))
    common = None
    if typ == "common-sdev":
        common = _position_sigmas(t, ("sX", "sY", "sZ"), lsp)
    while not t.end_of_data():
        t.record("point_id X Y Z" + ("" if common is not None else " sX sY sZ"))
        pid, line = t.string("point_id")
        xyz = _position(t, ("X", "Y", "Z"), lsp)
        s = common.copy() if common is not None else _position_sigmas(t, ("sX", "sY", "sZ"), lsp)
        if pid in points:
            raise InputError(t.path, line, f"point_id: object point {pid} given twice")
        points[pid] = ObjectPoint(pid, xyz, s, t.path.name, line)


def read_ctrl_supp(path, out: list) -> None:
    t = Tokens(path, comments=True)
    while not t.end_of_data():
        pid, line = t.string("point_id")
        cs = t.keyword("cs type", CS_TYPES)
        comp = t.keyword("cs_in (coordinates)", ("xyz", "xy", "z"))
        out.append(ControlSupport(pid, cs, comp, line=line))


def read_ap_sets(path, out: list, cameras: dict, lsp: LspOptions | None = None) -> None:
    lsp = lsp or LspOptions()
    t = Tokens(path)
    while not t.end_of_data():
        line = t.line()
        typ = t.keyword("ap_set_type", tuple(AP_TYPES))
        sid, _ = t.string("ap_set_id")
        cam, lc = t.string("camera_id")
        if cam not in cameras:
            raise InputError(t.path, lc, f"camera_id: camera {cam} of AP set {sid} is not defined")
        if any(s.id == sid for s in out):
            raise InputError(t.path, line, f"ap_set_id: AP set {sid} defined twice")
        if typ == "brown" and any(s.type == "brown" and s.camera == cam for s in out):
            raise InputError(t.path, line, f"ap_set_type: camera {cam} has a brown set already (one per camera)")
        base = None
        if typ in AP_WITH_BASE:
            lb = t.line()
            base = t.number("b (image base, mm)") * 1e-3
            if base <= 0:
                raise InputError(t.path, lb, "b: the image base must be positive")
            limits.PRINCIPAL_POINT.check(t.path, lb, "b (image base, mm)", base * 1e3)
        names = AP_TYPES[typ]
        vals, sig = [], []
        for n in names:
            vals.append(t.number(f"{n} (value)"))
            sig.append(t.state_sigma(f"{n} (sdev)", lsp))
        out.append(APSet(typ, sid, cam, np.array(vals), np.array(sig), base, line))


def read_corrections(path, kind: str, out: list, images: dict) -> None:
    """Position (15.11) or attitude corrections (15.12): records of

        <cor_id>  <image_id> ... stop-dep  <num_coeff>  3 x num_coeff lines <coeff> <sdev>

    one after the other. ``num_coeff`` is the number of coefficients a0..an of one
    polynomial (eq. 12.2); the three polynomials follow each other (X a0..an, Y a0..an,
    Z a0..an; attitudes a1, a2, a3). Coefficients and sigmas in metres (radians) per s^j.
    The rotation parameters' names are set once the EO file is read."""
    t = Tokens(path)
    what = "position correction" if kind == "position" else "attitude correction"
    key = "pos_cor_id" if kind == "position" else "att_cor_id"
    while not t.end_of_data():
        cid, line = t.string(key)
        if any(c.id == cid for c in out):
            raise InputError(t.path, line, f"{key}: {what} {cid} defined twice")
        imgs, lines = [], {}
        while True:
            if t.at_end():
                raise t.error(f"image_id list of {what} {cid}: missing '{STOP}' (unexpected end of file)",
                              t._previous_line())
            if t.peek() == STOP:
                t.pos += 1
                break
            iid, li = t.string("image_id")
            if iid not in images:
                raise InputError(t.path, li, f"image_id: image {iid} of {what} {cid} is not defined in the image "
                                             f"file")
            if iid in lines:
                raise InputError(t.path, li, f"image_id: image {iid} listed twice in {what} {cid}")
            imgs.append(iid)
            lines[iid] = li
        if not imgs:
            raise InputError(t.path, line, f"{what} {cid}: no image ids before '{STOP}'")
        ln = t.line()
        n = t.integer("num_coeff")
        if n < 1:
            raise InputError(t.path, ln, f"num_coeff: number of polynomial coefficients must be at least 1, got {n}")
        comps = ("X", "Y", "Z") if kind == "position" else ("a1", "a2", "a3")
        vals, sig = np.zeros((3, n)), np.zeros((3, n))
        for i, c in enumerate(comps):
            for j in range(n):
                k = i * n + j + 1
                f = f"{c} a{j} (line {k} of 3 x num_coeff = {3 * n})"
                vals[i, j] = t.number(f"{f}: coeff")
                sig[i, j] = t.sigma(f"{f}: sdev")
        out.append(Correction(kind, cid, imgs, vals, sig, comps, t.path.name, line, lines))


def _check_corrections(directory: Path, images: dict, stations: dict, corrections: dict, warnings: list) -> None:
    """The corrections ({"position": [...], "attitude": [...]}) against the images and
    stations: every image in at most one correction of a kind, its station given with
    an exposure time (the time flag, 15.7), attitude corrections only for
    parameterisations with 3 rotation parameters and one parameterisation per attitude
    correction (seed 000 ch. 12). Sets the attitude corrections' component names."""
    for kind, pool in corrections.items():
        what = f"{kind} correction"
        seen, station_of = {}, {}
        for c in pool:
            path = directory / c.file
            if c.degree > MAX_USEFUL_DEGREE:
                warnings.append(f"{path}:{c.line}: {what} {c.id}: degree {c.degree} > {MAX_USEFUL_DEGREE} "
                                f"(seed 000 ch. 12: such polynomials tend to oscillate)")
            types = set()
            for iid in c.images:
                li = c.image_lines[iid]
                if iid in seen:
                    raise InputError(path, li, f"image_id: image {iid} is in {what}s {seen[iid]} and {c.id}")
                seen[iid] = c.id
                sid = images[iid].station
                if station_of.setdefault(sid, c.id) != c.id:
                    raise InputError(path, li, f"image_id: image {iid} of {what} {c.id} has station {sid}, whose "
                                               f"other image is in {what} {station_of[sid]}")
                st = stations.get(sid)
                if st is None or st.time is None:
                    why = "no exterior orientation" if st is None else "no exposure time (EO time_flag 0)"
                    raise InputError(path, li, f"image_id: image {iid} of {what} {c.id}: its station {sid} has "
                                               f"{why}; the correction polynomials need the GPS time "
                                               f"(seed 000 ch. 12)")
                if kind == "attitude":
                    n_rot = EO_TYPES[st.eo_type][0]
                    if n_rot != 3:
                        raise InputError(path, li, f"image_id: image {iid} of {what} {c.id}: its station {sid} "
                                                   f"has {st.eo_type} with {n_rot} rotation parameters; attitude "
                                                   f"corrections need a parameterisation with 3 (seed 000 ch. 12)")
                    types.add(st.eo_type)
                    if len(types) > 1:
                        raise InputError(path, li, f"image_id: {what} {c.id} mixes parameterisations "
                                                   f"({', '.join(sorted(types))}): its polynomials would correct "
                                                   f"different angles")
            if kind == "attitude":
                c.components = tuple(EO_TYPES[types.pop()][1])


# -- the project ---------------------------------------------------------------------------
def read_dgap_case(cfg_path, approximations: str | None = None) -> BundleCase:
    """Read a DGAP project. ``approximations``: "given" (the EO file's values), "auto"
    (PAT-B's automatic approximations, seed 001 3.3.1) or None: "auto" when the project
    has no EO file or stations without EO, else "given"."""
    cfg = Path(cfg_path)
    t = Tokens(cfg)
    files = []
    while not t.end_of_data():
        kw, line = t.string("keyword")
        if kw not in CFG_KEYWORDS:
            raise InputError(cfg, line, f"keyword: unknown keyword '{kw}' (known: {', '.join(CFG_KEYWORDS)})")
        name, _ = t.string(f"{kw}: file name")
        if kw in ("params", "ls-params") and any(k == kw for k, _, _ in files):
            raise InputError(cfg, line, f"{kw}: given twice")
        problem = file_name_problem(cfg.parent / name)
        if problem:
            raise InputError(cfg, line, f"{kw}: '{name[:80]}' is not a usable file name ({problem})")
        if not (cfg.parent / name).exists():
            raise InputError(cfg, line, f"{kw}: file '{name}' not found")
        files.append((kw, name, line))
    by = {}
    for kw, name, line in files:
        by.setdefault(kw, []).append(cfg.parent / name)
    for kw in ("camera", "image", "image-crds"):
        if kw not in by:
            raise InputError(cfg, None, f"keyword '{kw}' missing (a project needs {kw} data)")
    pr = read_pr(by["params"][0]) if "params" in by else PrOptions()
    lsp = read_lsp(by["ls-params"][0]) if "ls-params" in by else LspOptions()
    cameras, images, ips, stations, points, cs, aps = {}, {}, [], {}, {}, [], []
    for p in by["camera"]:
        read_cameras(p, cameras)
    for p in by["image"]:
        read_images(p, images)
    for im in images.values():
        if im.camera not in cameras:
            raise InputError(by["image"][0], im.line, f"camera_id: camera {im.camera} of image {im.id} is not defined")
    for p in by["image-crds"]:
        read_image_coords(p, images, cameras, ips)
    for p in by.get("ext-ori", []):
        read_ext_ori(p, stations, lsp)
    for p in by.get("obj-crds", []):
        read_obj_crds(p, points, lsp)
    for p in by.get("ctrl-supp", []):
        read_ctrl_supp(p, cs)
    for c in cs:
        if c.point not in points:
            raise InputError(by["ctrl-supp"][0], c.line, f"point_id: object point {c.point} is not in the "
                                                         f"object coordinate file")
    for p in by.get("ap-set", []):
        read_ap_sets(p, aps, cameras, lsp)
    pcor, acor, warnings = [], [], []
    for p in by.get("pos-cor", []):
        read_corrections(p, "position", pcor, images)
    for p in by.get("att-cor", []):
        read_corrections(p, "attitude", acor, images)
    _check_corrections(cfg.parent, images, stations, {"position": pcor, "attitude": acor}, warnings)
    if not ips:
        raise InputError(by["image-crds"][0], None, "no image coordinates")
    missing = sorted({im.station for im in images.values()} - set(stations))
    if approximations is None:
        approximations = "auto" if missing else "given"
    if approximations not in ("given", "auto"):
        raise ValueError(f"approximations must be 'given' or 'auto', not {approximations!r}")
    if missing and approximations == "given":
        where = by["ext-ori"][0] if "ext-ori" in by else cfg
        raise InputError(where, None, f"no exterior orientation for station(s) {', '.join(missing[:10])}")
    name = f"{cfg.resolve().parent.name}/{cfg.stem}"
    return BundleCase(name=name, directory=cfg.parent, cfg_path=cfg, files=files, pr=pr, lsp=lsp,
                      cameras=cameras, images=images, image_points=ips, stations=stations, points=points,
                      control_support=cs, ap_sets=aps, approximations=approximations, warnings=warnings,
                      position_corrections=pcor, attitude_corrections=acor)


# -- writing ---------------------------------------------------------------------------------
def _g(v: float) -> str:
    return repr(float(v))


def _bit(v) -> str:
    return "1" if v else "0"


#: the files of a project as :func:`write_dgap_case` writes them, in the .cfg's order, with
#: the suffix of a file the case did not have
FILE_SUFFIXES = {"params": ".pr", "ls-params": ".lsp", "camera": ".ca", "image": ".im", "image-crds": ".ic",
                 "ext-ori": ".eo", "obj-crds": ".oc", "ctrl-supp": ".cs", "ap-set": ".ap", "pos-cor": ".pcor",
                 "att-cor": ".acor"}


def write_dgap_case(case: BundleCase, directory) -> Path:
    """Write ``case`` as a DGAP project into ``directory``: removed image points left out,
    control points eliminated by screening written as check points (control support
    ``ch``), observed EO parameters and correction coefficients eliminated by screening
    (weight 0) written as free unknowns (sigma smax_u, seed 000 3.3 / ch. 8: a weight-0
    observation of an unknown is the free unknown) with their observed value kept as the
    approximation: the project adjusts to the same solution. Returns the path of the new
    .cfg. Never writes into the input directory."""
    out = Path(directory)
    if out.exists() and out.resolve() == Path(case.directory).resolve():
        raise InputError(out, None, "refusing to write into the input directory (input files are never "
                                    "modified): choose another directory")
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(case.cfg_path).stem
    names = {}
    for kw, name, _ in case.files:
        names.setdefault(kw, Path(name).name)
    released = case.check_parameters
    text = {"params": _pr_text(case.pr), "ls-params": _lsp_text(case.lsp), "camera": _cameras_text(case.cameras),
            "image": "\n".join([f"{im.type} {im.id} {im.station} {im.camera}" for im in case.images.values()]
                               + [STOP]) + "\n",
            "image-crds": _image_coords_text(case.image_points)}
    if case.stations:
        text["ext-ori"] = _ext_ori_text(case.stations, released, case.lsp.smax_u)
    text["obj-crds"] = _obj_crds_text(case.points)
    cs = _ctrl_supp_text(case.control_support, case.check_components)
    if cs is not None:
        text["ctrl-supp"] = cs
    if case.ap_sets:
        text["ap-set"] = _ap_sets_text(case.ap_sets)
    for kw, pool in (("pos-cor", case.position_corrections), ("att-cor", case.attitude_corrections)):
        if pool:
            text[kw] = _corrections_text(pool, released, case.lsp.smax_u)
    cfg_lines = []
    for kw, suffix in FILE_SUFFIXES.items():
        if kw in text:
            fname = names.get(kw) or stem + suffix
            (out / fname).write_text(text[kw])
            cfg_lines.append(f"{kw:<15} {fname}")
    cfg = out / Path(case.cfg_path).name
    cfg.write_text("\n".join(cfg_lines + [STOP]) + "\n")
    return cfg


def _pr_text(pr: PrOptions) -> str:
    return "\n".join([
        _bit(pr.single_ray), " ".join(_bit(v) for v in (pr.print_check_approx, pr.print_check_rays,
                                                        pr.print_intersection, pr.print_image_coords)),
        " ".join(_bit(v) for v in pr.print_unknowns), f"{_bit(pr.debug_upari)} {_bit(pr.debug_intersection)}",
        f"{pr.ap_grid[0]} {pr.ap_grid[1]}", *pr.files]) + "\n"


def _lsp_text(o: LspOptions) -> str:
    return "\n".join([
        _g(o.sigma0), str(o.max_iter), " ".join(_bit(v) for v in o.check), " ".join(_g(v) for v in o.conv),
        f"{_g(o.smin)} {_g(o.smax)}", f"{_g(o.smin_u)} {_g(o.smax_u)}", f"{_g(o.unksup_wt)} {_g(o.constr_wt)}",
        _g(o.ccoef_lim), f"{_g(o.incr_crd)} {_g(o.incr_rot)}", _g(o.t_quantile), _g(o.atpv_lim), _g(o.res_lim),
        f"{o.unit_objc} {o.unit_angle}", o.adj_interface, o.ap_derivs]) + "\n"


def _cameras_text(cameras: dict) -> str:
    lines = []
    for c in cameras.values():
        lines += [f"camera-{c.type}", f"{c.id} {c.name}", f"{_g(c.c * 1e3)} {_g(c.xp * 1e3)} {_g(c.yp * 1e3)}"]
        if c.type == "frame":
            lines.append(f"{_g(c.format[0] * 1e3)} {_g(c.format[1] * 1e3)}")
        else:
            lines += [f"{c.pixels[0]} {c.pixels[1]}", f"{_g(c.pixel_size[0] * 1e6)} {_g(c.pixel_size[1] * 1e6)}"]
    return "\n".join(lines + [STOP]) + "\n"


def _image_coords_text(image_points: list) -> str:
    """The image coordinates as read (``raw``), per image, removed points left out."""
    lines = []
    by_image: dict = {}
    for ip in image_points:
        by_image.setdefault(ip.image, []).append(ip)
    for iid, pts in by_image.items():
        kept = [ip for ip in pts if not ip.removed]
        if not kept:
            continue
        lines.append(f"{iid} {_g(kept[0].scale)}")
        for ip in kept:
            lines.append(f"  {ip.point} " + " ".join(_g(v) for v in ip.raw))
        lines += [STOP, ""]
    return "\n".join(lines + [STOP]) + "\n"


def _ext_ori_text(stations: dict, released: frozenset, free_sigma: float) -> str:
    """The exterior orientations; parameters eliminated by screening free."""
    lines = ["indiv-type", ""]
    for st in stations.values():
        k = 1.0 if st.eo_type == "ext-ori-quaternion" else ANGLE_UNITS[st.unit]
        lines.append(f"{st.eo_type} {st.id} {st.unit} {_bit(st.time is not None)} {_bit(st.matrix_given)}")
        lines.append(("" if st.time is None else _g(st.time) + " ") + " ".join(_g(v) for v in st.X0))
        eo_names = ["Xo", "Yo", "Zo"] + list(EO_TYPES[st.eo_type][1])
        sig = [free_sigma if ("eo", st.id, n) in released else v for n, v in zip(eo_names, st.file_sigmas())]
        lines.append(" ".join(_g(v) for v in sig[:3]))
        if st.matrix_given:
            lines.append(" ".join(_g(v) for v in rotation_matrix(st.eo_type, st.angles).ravel()))
        else:
            lines.append(" ".join(_g(v / k) for v in st.angles))
        lines.append(" ".join(_g(v) for v in sig[3:]))
        lines.append("")
    return "\n".join(lines + [STOP]) + "\n"


def _obj_crds_text(points: dict) -> str:
    lines = ["indiv-sdev"]
    for p in points.values():
        lines.append(f" {p.id} " + " ".join(_g(v) for v in p.xyz) + " " + " ".join(_g(v) for v in p.sxyz))
    return "\n".join(lines + [STOP]) + "\n"


def _ctrl_supp_text(control_support: list, check_components: dict) -> str | None:
    """The control support, with the check points from screening (``ch``); None when
    there is none."""
    cs_lines = [f"{c.point} {c.type} {c.components}" for c in control_support]
    for p, comps in check_components.items():
        comps = set(comps)
        # control support knows xyz, xy and z: a single X or Y check is written as xy
        key = "".join("xyz"[k] for k in sorted(comps))
        cs_lines.append(f"{p} ch {key if key in ('xyz', 'xy', 'z') else ('xy' if 2 not in comps else 'xyz')}")
    if not cs_lines:
        return None
    return "# control support written by snoop (check points from screening: ch)\n" + \
        "\n".join(cs_lines + [STOP]) + "\n"


def _ap_sets_text(ap_sets: list) -> str:
    lines = []
    for s in ap_sets:
        lines += [s.type, s.id, s.camera]
        if s.base is not None:
            lines.append(_g(s.base * 1e3))
        lines += [f"{_g(v)} {_g(sg)}" for v, sg in zip(s.values, s.sigmas)]
        lines.append("")
    return "\n".join(lines + [STOP]) + "\n"


def _corrections_text(pool: list, released: frozenset, free_sigma: float) -> str:
    """A .pcor / .acor file (15.11, 15.12); coefficients eliminated by screening free."""
    lines = []
    for c in pool:
        lines += [c.id, *c.images, STOP, str(c.degree + 1)]
        for name, v, sg in zip(c.names, c.values.ravel(), c.sigmas.ravel()):
            lines.append(f"{_g(v)} {_g(free_sigma if (c.kind, c.id, name) in released else sg)}")
        lines.append("")
    return "\n".join(lines + [STOP]) + "\n"
