"""Reading and writing planar-block cases (PAT-M 4 style): ``models.csv`` and ``control.csv``.

models.csv:  ``model,point,x,y[,code][,sx,sy]``  model coordinates in metres; ``code`` is
             PAT-M's (TP tie point, HO control point, SP single point, then the number of
             models); optional sigmas in metres (default: the case's sigma0, weight 1).
control.csv: ``point,X,Y[,sx,sy][,group]``  given ground coordinates; ``group`` is PAT-M's
             weight group: 1 normal weight, 2 weight 0 (check point, carried along).
Other columns are kept and written back unchanged by :func:`write_planar_case`, unless
their name is close to one of these that the file lacks (``orig_point``: a misspelling,
exit 2 on line 1, :mod:`snoop.io.csvfile`). case.toml: [case] name, model, description;
[files] models, control; [stochastic] sigma0; anything else is an error with a "did you
mean" (:mod:`snoop.io.keys`).
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

from snoop.data.planar import ControlPoint, Measurement, PlanarCase
from snoop.errors import InputError
from snoop.io.case import line_of
from snoop.io.csvfile import csv_rows
from snoop.io.fields import number
from snoop.io.keys import CASE_KEYS, check_case_toml, key_line
from snoop.io.limits import COORDINATE, SIGMA, SIGMA0, Range, as_float


#: the tables and keys of a planar case.toml (:func:`snoop.io.keys.check_case_toml`)
CASE_TOML = {"case": CASE_KEYS, "files": frozenset({"models", "control"}), "stochastic": frozenset({"sigma0"})}
MODEL_COLUMNS = (["model", "point", "x", "y"], ["code", "sx", "sy", "use", "original_point"])
CONTROL_COLUMNS = (["point", "X", "Y"], ["sx", "sy", "group", "use"])


def _number(path, line, field_name, text, required=True, plausible: Range | None = None):
    text = (text or "").strip()
    if text == "":
        if required:
            raise InputError(path, line, f"field '{field_name}' is empty")
        return None
    return number(path, line, field_name, text, plausible, label=f"field '{field_name}'")


def _coordinate(path, line, name, text):
    return _number(path, line, name, text, plausible=COORDINATE)


def _sigma(path, line, name, text):
    value = _number(path, line, name, text, required=False)
    if value is not None and value <= 0:
        raise InputError(path, line, f"field '{name}': sigma must be positive, got {text.strip()}")
    if value is not None:
        SIGMA.check(path, line, name, value, unit="m")
    return value


def _rows(path: Path, required: list, optional: list):
    known = list(required) + list(optional)
    _, header, rows = csv_rows(path, required, known)
    return header, rows, [h for h in header if h not in known]


def read_models(path: Path) -> tuple[list, list]:
    header, rows, extra_cols = _rows(path, *MODEL_COLUMNS)
    out, seen = [], {}
    for line, r in rows:
        if not r["model"]:
            raise InputError(path, line, "field 'model' is empty")
        if not r["point"]:
            raise InputError(path, line, "field 'point' is empty")
        key = (r["model"], r["point"])
        if key in seen:
            raise InputError(path, line, f"point {r['point']} measured twice in model {r['model']} "
                                         f"(first on line {seen[key]})")
        seen[key] = line
        out.append(Measurement(
            model=r["model"], point=r["point"],
            x=_coordinate(path, line, "x", r["x"]), y=_coordinate(path, line, "y", r["y"]),
            code=r.get("code", ""),
            sx=_sigma(path, line, "sx", r.get("sx", "")), sy=_sigma(path, line, "sy", r.get("sy", "")),
            line=line, extra=tuple((c, r[c]) for c in extra_cols),
            original_point=r.get("original_point") or None, use=_use(path, line, r)))
    if not out:
        raise InputError(path, None, "no measurements")
    return out, header


def read_control(path: Path) -> tuple[list, list]:
    header, rows, extra_cols = _rows(path, *CONTROL_COLUMNS)
    out, seen = [], {}
    for line, r in rows:
        if not r["point"]:
            raise InputError(path, line, "field 'point' is empty")
        if r["point"] in seen:
            raise InputError(path, line, f"control point {r['point']} given twice (first on line {seen[r['point']]})")
        seen[r["point"]] = line
        group = 1
        if r.get("group", ""):
            g = _number(path, line, "group", r["group"])
            if g not in (1.0, 2.0):
                raise InputError(path, line, f"field 'group': weight group must be 1 (normal) or 2 (weight 0), "
                                             f"got {r['group']}")
            group = int(g)
        out.append(ControlPoint(
            point=r["point"], X=_coordinate(path, line, "X", r["X"]), Y=_coordinate(path, line, "Y", r["Y"]),
            sx=_sigma(path, line, "sx", r.get("sx", "")), sy=_sigma(path, line, "sy", r.get("sy", "")),
            group=group, line=line, extra=tuple((c, r[c]) for c in extra_cols), use=_use(path, line, r)))
    return out, header


def _use(path, line, row) -> str:
    """The optional ``use`` column: which components take part (xy, x, y, or - for none)."""
    text = row.get("use", "").strip().lower()
    if text == "":
        return "xy"
    if text == "-":
        return ""
    if text not in ("xy", "x", "y", "yx"):
        raise InputError(path, line, f"field 'use': '{text}' is not one of xy, x, y, -")
    return "".join(sorted(text))


def read_planar_case(directory: Path, spec: dict, toml_path: Path, toml_text: str) -> PlanarCase:
    files = spec.get("files", {})
    if not isinstance(files, dict):
        raise InputError(toml_path, None, "'files' must be a table [files]")
    stoch = spec.get("stochastic", {})
    if not isinstance(stoch, dict):
        raise InputError(toml_path, None, "'stochastic' must be a table [stochastic]")
    check_case_toml(toml_path, toml_text, spec, CASE_TOML, line_of=lambda key: line_of(toml_text, key),
                    context={"files": " for model 'planar-block'"})
    for key in ("models", "control"):
        if key not in files:
            raise InputError(toml_path, None, f"[files] needs '{key}'")
        if not isinstance(files[key], str) or not files[key].strip():
            raise InputError(toml_path, None, f"[files] {key} must be a file name (a string), got {files[key]!r}")
    if not isinstance(spec["case"].get("name", ""), str):
        raise InputError(toml_path, None, f"[case] name must be a string, got {spec['case']['name']!r}")
    sigma0 = stoch.get("sigma0", 1.0)
    line = key_line(toml_text, "stochastic", "sigma0") or line_of(toml_text, "sigma0")
    value = as_float(sigma0)
    if value is None or not value > 0:
        raise InputError(toml_path, line, f"[stochastic] sigma0 must be a positive number, got {sigma0!r}")
    sigma0 = SIGMA0.check(toml_path, line, "sigma0", value, unit="m")
    measurements, mcols = read_models(directory / files["models"])
    control, ccols = read_control(directory / files["control"])
    return PlanarCase(
        name=spec["case"].get("name", directory.name), directory=directory, sigma0=sigma0,
        measurements=measurements, control=control, description=spec["case"].get("description", ""),
        models_file=files["models"], control_file=files["control"], toml_text=toml_text,
        model_columns=mcols, control_columns=ccols)


def _fmt(value: float) -> str:
    return f"{value:.6f}".rstrip("0").rstrip(".") if abs(value) < 1e12 else repr(value)


def write_planar_case(case: PlanarCase, directory: Path) -> Path:
    """Write ``case`` as a new case directory (models.csv, control.csv, case.toml).

    Control points get a ``group`` column; detached measurements carry their new number
    and keep the old one in ``original_point``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if directory.resolve() == Path(case.directory).resolve():
        raise InputError(directory, None, "refusing to overwrite the input case: choose another directory")
    mcols = list(case.model_columns) or ["model", "point", "x", "y", "code"]
    if any(m.original_point for m in case.measurements) and "original_point" not in mcols:
        mcols.append("original_point")
    if any(m.use != "xy" for m in case.measurements) and "use" not in mcols:
        mcols.append("use")
    with open(directory / "models.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(mcols)
        for m in case.measurements:
            values = {"model": m.model, "point": m.point, "x": _fmt(m.x), "y": _fmt(m.y), "code": m.code,
                      "sx": "" if m.sx is None else _fmt(m.sx), "sy": "" if m.sy is None else _fmt(m.sy),
                      "original_point": m.original_point or "", "use": m.use or "-"}
            values.update(dict(m.extra))
            w.writerow([values.get(c, "") for c in mcols])
    ccols = list(case.control_columns) or ["point", "X", "Y"]
    if "group" not in ccols:
        ccols.append("group")
    if any(c.use != "xy" for c in case.control) and "use" not in ccols:
        ccols.append("use")
    with open(directory / "control.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(ccols)
        for c in case.control:
            values = {"point": c.point, "X": _fmt(c.X), "Y": _fmt(c.Y), "group": str(c.group),
                      "sx": "" if c.sx is None else _fmt(c.sx), "sy": "" if c.sy is None else _fmt(c.sy),
                      "use": c.use or "-"}
            values.update(dict(c.extra))
            w.writerow([values.get(col, "") for col in ccols])
    name = f"{case.name}-cleaned"
    (directory / "case.toml").write_text(
        "[case]\n"
        f"name = {json.dumps(name)}\n"
        "model = \"planar-block\"\n"
        f"description = {json.dumps(case.description + ' (cleaned by snoop screen)')}\n\n"
        "[files]\nmodels = \"models.csv\"\ncontrol = \"control.csv\"\n\n"
        f"[stochastic]\nsigma0 = {case.sigma0!r}\n")
    return directory
