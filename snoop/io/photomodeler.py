"""PhotoModeler's text export ("Export Text File"), as DBAT reads it.

The file, line by line (blank lines end the blocks):

1. the project title;
2. tolerance, maximum iterations, image width and height in pixels (DBAT's extension:
   the last two are appended by hand, see DBAT's manual);
3. default sigmas (photo coordinates, control, object points, camera position x y z,
   angles kappa phi omega): 9 numbers, kept for information;
4. the camera: focal length c, principal point xp, yp (mm, from the top-left corner,
   yp downwards), format width and height (mm), K1, K2, K3, P1, P2;
5. the sigmas of line 4;

then one block per photo (N = zero-based photo number; snoop's image id is N + 1, as
DBAT numbers its photos):

    N file name
    N X Y Z kappa phi omega          (m, degrees)
    N sX sY sZ skappa sphi somega
    [N cXY cXZ cYZ]                  (may be an empty line)
    N c xp yp xs ys K1 K2 K3 P1 P2   (the photo's camera)
    N sigmas of that line

a blank line, the control points (``id X Y Z sX sY sZ``, usually none), a blank line,
the object points (``id X Y Z sX sY sZ``, m; approximations), a blank line, the marked
points (``photo id x y sx sy``: zero-based photo, pixels), a blank line, and
optionally the features and the feature visibility (integers; copied, not used).

The camera of the project is line 4 (more digits than the photo blocks). DBAT's pixel
size is square, from the format height: s = ys / height_px; the format width gives
the initial aspect, as = (xs / width_px) / s - 1. The marked points' sigmas are pixels
(DBAT's reports give sigma0 "in pixels" with them). Control points come from a DBAT
table (``camcal-fixed.txt``: ``id,label,x,y,z``; ``camcal-1mm.txt``:
``id,label,x,y,z,sxyz``), see :func:`snoop.io.dbat.read_points_table`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from snoop.data.closerange import CloseRangeProject, CRCamera, CRMark, CRPhoto, CRPoint
from snoop.errors import InputError
from snoop.io.dbat import read_points_table, write_points_table
from snoop.io.fields import number, point_id, read_text
from snoop.io.limits import ANGLE, CAMERA_CONSTANT, COORDINATE, PIXEL_COORDINATE, PIXEL_COUNT, PRINCIPAL_POINT, SIGMA

ALL_IO = {"cc", "px", "py", "as", "K1", "K2", "K3", "P1", "P2"}
CAMERA_FIELDS = ("c", "xp", "yp", "xs", "ys", "K1", "K2", "K3", "P1", "P2")    # lines 4 and 5, each photo's


class _Lines:
    def __init__(self, path):
        self.path = Path(path)
        self.lines = read_text(path)
        self.i = 0

    def at_end(self):
        return self.i >= len(self.lines)

    def peek_blank(self):
        return self.at_end() or not self.lines[self.i].strip()

    def next(self, what):
        if self.at_end():
            raise InputError(self.path, len(self.lines), f"{what}: missing (unexpected end of file)")
        self.i += 1
        return self.i, self.lines[self.i - 1]

    def numbers(self, what, names, allow_more=0):
        line, text = self.next(what)
        toks = text.split()
        if not (len(names) <= len(toks) <= len(names) + allow_more):
            want = f"{len(names)}" + (f" to {len(names) + allow_more}" if allow_more else "")
            raise InputError(self.path, line, f"{what}: {len(toks)} field(s), want {want} ({' '.join(names)})")
        return line, [number(self.path, line, f"{what} {n}", t) for n, t in zip(list(names) + ["extra"] * 9, toks)]


def read_photomodeler(path, control=None, control_format: str = "id,label,x,y,z", check=None,
                      check_format: str | None = None, estimate: set | None = None,
                      image_sigma_px: float | None = None) -> CloseRangeProject:
    """Read a PhotoModeler text export (module docstring) and, optionally, the control
    (and check) point tables. ``estimate``: the DBAT names of the camera parameters the
    adjustment estimates (default: none, the camera is fixed); ``image_sigma_px``
    replaces marked-point sigmas that are 0 (smart points)."""
    t = _Lines(path)
    p = t.path
    _, title = t.next("title")
    camera = _read_camera(t, estimate)
    photos = _read_photos(t)
    t.next("blank line after the photos")
    pm_control = _points(t, "control point")
    approx = _points(t, "object point")
    marks = _read_marks(t, photos, image_sigma_px)
    _read_features(t)
    files = [str(p)]
    points = {}
    for pid, xyz, sig, line in pm_control:
        points[pid] = CRPoint(pid, xyz, sig, "", False, str(p), line)
    if control is not None:
        files.append(str(control))
        points.update(read_points_table(control, control_format))
    if check is not None:
        files.append(str(check))
        for pid, pt in read_points_table(check, check_format or control_format, check=True).items():
            if pid in points:
                raise InputError(check, pt.line, f"id: point {pid} is a control and a check point")
            points[pid] = pt
    source = {"export": str(p), "directory": str(p.parent), "control": str(control) if control else None,
              "control_format": control_format, "check": str(check) if check else None}
    return CloseRangeProject(title.strip() or p.stem, "photomodeler", {"1": camera}, photos, marks, points,
                             approximations={pid: xyz for pid, xyz, _, _ in approx}, source=source, files=files)


def _read_camera(t: _Lines, estimate: set | None) -> CRCamera:
    """Lines 2 to 5: the image size, the default sigmas, the camera and its sigmas."""
    p = t.path
    line2, head = t.numbers("line 2 (tolerance, iterations, width, height)", ("tol", "max_iter"), allow_more=2)
    if len(head) != 4:
        raise InputError(p, line2, "line 2: the image width and height in pixels are missing "
                                   "(append them to 'tolerance iterations', as DBAT's manual says)")
    w, h = head[2], head[3]
    if w <= 0 or h <= 0 or w != int(w) or h != int(h):
        raise InputError(p, line2, f"line 2: image width/height must be positive integers, got {w:g} {h:g}")
    for name, val in (("width", w), ("height", h)):
        PIXEL_COUNT.check(p, line2, f"line 2 {name}", val)
    t.numbers("line 3 (default sigmas)", ("photo", "control", "object", "sX", "sY", "sZ", "skappa", "sphi",
                                          "somega"))
    line4, cam = t.numbers("line 4 (camera)", CAMERA_FIELDS)
    t.numbers("line 5 (camera sigmas)", CAMERA_FIELDS)
    c, xp, yp, xs, ys = cam[:5]
    if c <= 0 or xs <= 0 or ys <= 0:
        raise InputError(p, line4, "line 4 (camera): focal length and format must be positive")
    CAMERA_CONSTANT.check(p, line4, "line 4 (camera) c", c)
    for name, val in (("xp", xp), ("yp", yp), ("xs", xs), ("ys", ys)):
        PRINCIPAL_POINT.check(p, line4, f"line 4 (camera) {name}", val)
    s = ys / h
    return CRCamera("1", "camera 1 (PhotoModeler export)", (int(w), int(h)), s, c, xp, yp, tuple(cam[5:8]),
                    tuple(cam[8:10]), (xs / w) / s - 1.0, 0.0, set(estimate or ()), focal=c, file=str(p),
                    line=line4)


def _read_photos(t: _Lines) -> dict:
    """The photo blocks up to the blank line: image id (photo number + 1) -> CRPhoto."""
    p = t.path
    photos = {}
    while not t.peek_blank():
        line, text = t.next("photo")
        toks = text.split(None, 1)
        n = _photo_number(p, line, toks[0])
        if len(toks) < 2:
            raise InputError(p, line, "photo: file name missing after the photo number")
        iid = str(n + 1)
        if iid in photos:
            raise InputError(p, line, f"photo: photo {n} given twice")
        lo, outer = _numbered(t, n, "exterior orientation", ("X", "Y", "Z", "kappa", "phi", "omega"))
        for k, v in zip(("X", "Y", "Z"), outer[:3]):
            COORDINATE.check(p, lo, f"exterior orientation {k}", v)
        for k, v in zip(("kappa", "phi", "omega"), outer[3:]):
            ANGLE.check(p, lo, f"exterior orientation {k}", v, 0.9)           # degrees
        _numbered(t, n, "exterior orientation sigmas", ("sX", "sY", "sZ", "skappa", "sphi", "somega"))
        lc, ctext = t.next("covariances")
        if ctext.strip():
            ctoks = ctext.split()
            if len(ctoks) != 4 or _photo_number(p, lc, ctoks[0]) != n:
                raise InputError(p, lc, f"covariances: want 'N cXY cXZ cYZ' for photo {n} or an empty line")
            for k, tok in enumerate(ctoks[1:]):
                number(p, lc, f"covariance {('cXY', 'cXZ', 'cYZ')[k]}", tok)
        _numbered(t, n, "camera", CAMERA_FIELDS)
        _numbered(t, n, "camera sigmas", CAMERA_FIELDS)
        d = math.pi / 180.0
        eo = np.array([outer[0], outer[1], outer[2], outer[5] * d, outer[4] * d, outer[3] * d])
        photos[iid] = CRPhoto(iid, "1", toks[1].strip(), eo, (False,) * 6, str(p), line)
    if not photos:
        raise InputError(p, t.i + 1, "no photo blocks after line 5")
    return photos


def _read_marks(t: _Lines, photos: dict, image_sigma_px: float | None) -> list:
    """The marked points up to the blank line (sigma 0 replaced by ``image_sigma_px``)."""
    p = t.path
    marks, seen = [], set()
    while not t.peek_blank():
        line, text = t.next("marked point")
        toks = text.split()
        if len(toks) != 6:
            raise InputError(p, line, f"marked point: {len(toks)} field(s), want 6 (photo id x y sx sy)")
        n = _photo_number(p, line, toks[0])
        iid = str(n + 1)
        if iid not in photos:
            raise InputError(p, line, f"marked point: photo {n} has no photo block")
        pid = point_id(p, line, "marked point id", toks[1])
        x, y = (number(p, line, f"marked point {k}", v, PIXEL_COORDINATE) for k, v in zip(("x", "y"), toks[2:4]))
        sx, sy = (number(p, line, f"marked point {k}", v) for k, v in zip(("sx", "sy"), toks[4:6]))
        for k, v in (("sx", sx), ("sy", sy)):
            if v > 0:
                SIGMA.check(p, line, f"marked point {k}", v)
        if sx < 0 or sy < 0:
            raise InputError(p, line, "marked point sx/sy: a standard deviation must not be negative")
        if sx == 0 or sy == 0:
            if image_sigma_px is None:
                raise InputError(p, line, "marked point sx/sy: sigma 0 (a smart point?): give "
                                          "[stochastic] image_sigma_px")
            sx = sx or image_sigma_px
            sy = sy or image_sigma_px
        if (iid, pid) in seen:
            raise InputError(p, line, f"marked point: point {pid} marked twice on photo {n}")
        seen.add((iid, pid))
        marks.append(CRMark(iid, pid, x, y, sx, sy, str(p), line))
    if not marks:
        raise InputError(p, t.i + 1, "no marked points")
    return marks


def _read_features(t: _Lines) -> None:
    """The rest: the features and their visibility, integers, checked and not used."""
    while not t.at_end():
        line, text = t.next("features")
        for tok in text.split():
            try:
                int(tok)
            except ValueError:
                raise InputError(t.path, line, f"features: '{tok}' is not an integer") from None


def _photo_number(path, line, tok) -> int:
    try:
        n = int(tok)
    except ValueError:
        raise InputError(path, line, f"photo number: '{tok}' is not an integer") from None
    if n < 0:
        raise InputError(path, line, f"photo number: {n} is negative")
    return n


def _numbered(t: _Lines, n: int, what: str, names):
    line, text = t.next(what)
    toks = text.split()
    if len(toks) != len(names) + 1:
        raise InputError(t.path, line, f"{what} of photo {n}: {len(toks)} field(s), want {len(names) + 1} "
                                       f"(N {' '.join(names)})")
    if _photo_number(t.path, line, toks[0]) != n:
        raise InputError(t.path, line, f"{what}: photo number {toks[0]}, want {n} (the block's photo)")
    return line, [number(t.path, line, f"{what} {k}", v) for k, v in zip(names, toks[1:])]


def _points(t: _Lines, what: str) -> list:
    out, seen = [], set()
    while not t.peek_blank():
        line, text = t.next(what)
        toks = text.split()
        if len(toks) != 7:
            raise InputError(t.path, line, f"{what}: {len(toks)} field(s), want 7 (id X Y Z sX sY sZ)")
        pid = point_id(t.path, line, f"{what} id", toks[0])
        if pid in seen:
            raise InputError(t.path, line, f"{what}: point {pid} given twice")
        seen.add(pid)
        vals = [number(t.path, line, f"{what} {k}", v, COORDINATE if k in "XYZ" else None)
                for k, v in zip(("X", "Y", "Z", "sX", "sY", "sZ"), toks[1:])]
        out.append((pid, np.array(vals[:3]), tuple(vals[3:]), line))
    if not t.at_end():
        t.next("blank line")
    return out


# -- writer -------------------------------------------------------------------------------------
def write_photomodeler(project: CloseRangeProject, out: Path, removed: set, to_check: set,
                       moved: dict | None = None) -> Path:
    """Write the export with the removed marked points' lines left out and the
    ``moved`` ones ((image, point) -> (x, y) pixels: corrected by an accommodated shift)
    with their new coordinates, the control points in ``control.txt`` and the check
    points (given ones and ``to_check``) in ``check.txt`` (both id,label,x,y,z,sx,sy,sz),
    and a ``case.toml`` that reads them. Returns the export's path."""
    src = project.source
    export = Path(src["export"])
    drop = {m.line for m in project.marks if (m.image, m.point) in removed and m.file == str(export)}
    moved = moved or {}
    new_xy = {m.line: moved[(m.image, m.point)] for m in project.marks
              if (m.image, m.point) in moved and m.file == str(export)}
    lines = read_text(export)
    for i, xy in new_xy.items():                # "photo id x y sx sy"
        tokens = lines[i - 1].split()
        tokens[2], tokens[3] = repr(float(xy[0])), repr(float(xy[1]))
        lines[i - 1] = " ".join(tokens)
    target = out / export.name
    target.write_text("\n".join(ln for i, ln in enumerate(lines, 1) if i not in drop) + "\n", encoding="utf-8")
    from_files = [p for p in project.control.values() if p.file != str(export)]
    ctrl = [p for p in from_files if not p.check and p.id not in to_check]
    chk = [p for p in from_files if p.check or p.id in to_check]
    for fname, pts in (("control.txt", ctrl), ("check.txt", chk)):
        write_points_table(out / fname, pts)
    est = sorted(next(iter(project.cameras.values())).estimate)
    (out / "case.toml").write_text(
        f'[case]\nname = "{project.name}-cleaned"\nmodel = "bundle"\n\n[files]\nformat = "photomodeler"\n'
        f'export = "{export.name}"\ncontrol = "control.txt"\ncontrol_format = "id,label,x,y,z,sx,sy,sz"\n'
        f'check = "check.txt"\n\n[camera]\nestimate = [{", ".join(repr(e).replace(chr(39), chr(34)) for e in est)}]\n',
        encoding="utf-8")
    return target
