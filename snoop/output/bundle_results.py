"""The bundle block's results in its own terms, for the JSON and the DGAP listing:
adjusted points and stations with their sigmas, control residuals, the check point
analysis, the additional parameters with their t-test, the position and attitude
corrections (seed 000 ch. 12) with their t-test, the residuals of observed projection
centres and attitudes, image residuals per image, correlations on request, and the
iteration history (from the adjuster's log). Lengths in metres, angles in radians,
times in seconds unless a function says otherwise."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snoop.data.bundle import CORRECTION_KINDS, EO_KINDS, BundleKind
from snoop.geometry.brown import PARAMETERS as BROWN_NAMES
from snoop.geometry.brown import UNIT_POWER
from snoop.geometry.rotations import QUAT, rotation_matrix
from snoop.models.bundle import BROWN_PARAMETERS as BROWN_COLUMNS


def station_results(model, result) -> dict:
    """Adjusted EO per station: values and sigmas (metres, radians), rotation matrix,
    state of each parameter."""
    sig = result.parameter_sigmas()
    eo = model.base_model.full_eo(result.x)
    initial = model.base_model.full_eo(model.base_model.parameters.initial)      # once, not once per station
    out = {}
    for s in model.base_model.station_ids:
        st = model.base_model.stations[s]
        idx = model.base_model.eo_index[s]
        sg = np.where(idx >= 0, sig[np.maximum(idx, 0)], 0.0)
        states = [model.base_model.lsp.state(v) for v in st.file_sigmas()]
        out[s] = {"values": eo[s], "sigmas": sg, "states": states, "names": model.base_model.eo_names[s],
                  "initial": initial[s], "R": rotation_matrix(st.eo_type, eo[s][3:]),
                  "type": st.eo_type}
    return out


def point_results(model, result) -> dict:
    sig = result.parameter_sigmas()
    pts = model.base_model.full_points(result.x)
    out = {}
    for j, p in enumerate(model.base_model.point_ids):
        idx = model.base_model.pt_index[j]
        out[p] = {"xyz": pts[j], "sigmas": np.where(idx >= 0, sig[np.maximum(idx, 0)], 0.0),
                  "states": model.base_model.point_state[p], "checks": model.base_model.point_checks[p],
                  "type": model.base_model.point_type(p)}
    return out



def given_point_type(sigmas, checks, lsp) -> str:
    """DGAP's type of a point as the case's files give it (its effective ``sigmas`` and
    check components, :meth:`BundleCase.point_sigmas`): co when a coordinate is not an
    unknown by the .lsp's sigma rule, else ch with check components, else in."""
    if any(lsp.state(v) != "unknown" for v in sigmas):
        return "co"
    return "ch" if checks else "in"


def point_type_counts(types) -> dict:
    """How many points of each DGAP type (in, co, ch) ``types`` names."""
    counts = {"in": 0, "co": 0, "ch": 0}
    for t in types:
        counts[t] += 1
    return counts


@dataclass(frozen=True)
class UnknownCount:
    """Unknowns of one class as DGAP counts them: ``total`` with the eliminated
    (fixed) ones, of them ``observed`` and ``fixed``."""

    total: int
    observed: int
    fixed: int


@dataclass(frozen=True)
class AdjustmentCounts:
    """What DGAP's listing counts of an adjustment (observations in the adjustment)."""

    image_points: int               # image points (x and y: two observations each)
    object_coordinates: int         # observed object coordinates
    eo_parameters: int              # observed EO parameters
    correction_coefficients: int    # observed coefficients of the corrections
    additional_parameters: int      # observed APs
    observations: int               # all of them, constraints not counted
    constraints: int
    unknowns: dict                  # class (point, eo, ap, pos-cor, att-cor) -> UnknownCount
    total_unknowns: UnknownCount


def adjustment_counts(model, result) -> AdjustmentCounts:
    """The observations and unknowns of ``model`` adjusted to ``result`` (the active
    observations; the unknowns with the coordinates, EO parameters, APs and
    coefficients that DGAP's sigma rule eliminates)."""
    base = model.base_model
    kinds, act = model.observations.kind, result.active

    def active(sel) -> int:
        return int(np.sum(act & sel))

    observed = {"point": active(kinds == BundleKind.CONTROL), "eo": active(np.isin(kinds, EO_KINDS)),
                "ap": active(kinds == BundleKind.AP), "pos-cor": active(kinds == BundleKind.POSITION_CORRECTION),
                "att-cor": active(kinds == BundleKind.ATTITUDE_CORRECTION)}
    fixed = {"point": int(np.sum(base.pt_index < 0)),
             "eo": int(sum(np.sum(base.eo_index[s] < 0) for s in base.station_ids)),
             "ap": int(sum(np.sum(i < 0) for i in base.ap_index))}
    for k, kind in (("pos-cor", "position"), ("att-cor", "attitude")):
        fixed[k] = int(sum(np.sum(c.index < 0) for c in base.corrections if c.record.kind == kind))
    pk = model.param_kind
    n_fixed = sum(fixed.values())
    n_constraints = active(kinds == "constraint")
    return AdjustmentCounts(
        image_points=active(kinds == BundleKind.IMAGE_POINT) // 2, object_coordinates=active(kinds == "control"),
        eo_parameters=observed["eo"], correction_coefficients=active(np.isin(kinds, CORRECTION_KINDS)),
        additional_parameters=active(kinds == "ap"), observations=int(act.sum()) - n_constraints,
        constraints=n_constraints,
        unknowns={k: UnknownCount(int(np.sum(pk == k)) + fixed[k], observed[k], fixed[k]) for k in observed},
        total_unknowns=UnknownCount(len(pk) + n_fixed, sum(observed.values()), n_fixed))

def points_json(model, result) -> dict:
    """Adjusted coordinates and a posteriori sigmas in metres; fixed coordinates carry
    their given values and sigma 0. Column by column (a block has 100 000 points)."""
    base = model.base_model
    sig = result.parameter_sigmas()
    xyz = np.asarray(base.full_points(result.x), float).reshape(-1, 3)
    idx = np.asarray(base.pt_index, np.int64).reshape(-1, 3)
    sigmas = np.where(idx >= 0, sig[np.maximum(idx, 0)], 0.0)
    types = [base.point_type(p) for p in base.point_ids]
    cols = [xyz[:, 0].tolist(), xyz[:, 1].tolist(), xyz[:, 2].tolist(), sigmas[:, 0].tolist(),
            sigmas[:, 1].tolist(), sigmas[:, 2].tolist(), types]
    keys = ("X", "Y", "Z", "sX", "sY", "sZ", "type")
    return {p: dict(zip(keys, row)) for p, row in zip(base.point_ids, zip(*cols))}


def stations_json(model, result) -> dict:
    """Xo, Yo, Zo (m) and a1.. (the file's parameterisation, in the .lsp angle unit)."""
    out = {}
    for s, r in station_results(model, result).items():
        f = model.base_model.angle_factor(r["type"])
        v, sg = r["values"], r["sigmas"]
        rec = {"Xo": v[0], "Yo": v[1], "Zo": v[2], "sXo": sg[0], "sYo": sg[1], "sZo": sg[2]}
        for k in range(3, len(v)):
            rec[f"a{k - 2}"] = v[k] * f
            rec[f"sa{k - 2}"] = sg[k] * f
        rec["rotation_matrix"] = r["R"].tolist()
        if model.base_model.stations[s].time is not None:
            rec["time"] = model.base_model.stations[s].time
        rec["type"] = r["type"]
        rec["parameters"] = r["names"][3:]
        rec["unit_angle"] = "1" if r["type"] == QUAT else model.base_model.lsp.unit_angle
        out[s] = rec
    return out


def check_point_analysis(model, result) -> dict:
    """Differences DX = X* - X (given minus adjusted, seed 000 eq. 13.3) at check
    coordinates, with count, maximum of |D|, mean and RMS per component (metres)."""
    pts = model.base_model.full_points(result.x)
    rows = []
    for row, j, k, ui in model.base_model.coord_rows:
        p = model.base_model.point_ids[j]
        if k in model.base_model.point_checks[p]:
            rows.append((p, k, model.base_model.point_given[p][k] - pts[j, k]))
    return _difference_summary(rows, "check")


def control_residuals(model, result) -> dict:
    """Residuals v = adjusted - given of observed control coordinates (metres)."""
    rows = []
    for row, j, k, ui in model.base_model.coord_rows:
        p = model.base_model.point_ids[j]
        if k not in model.base_model.point_checks[p]:
            rows.append((p, k, result.v[row]))
    return _difference_summary(rows, "control")


def additional_parameters(model, result) -> list:
    """Adjusted AP values, sigmas and the t-test of seed 000 11.10: t = (X - X0)/s with
    X0 the file's value; |t| > t_quantile: significant."""
    sig = result.parameter_sigmas()
    vals = model.base_model.full_aps(result.x)
    out = []
    for a, v, idx in zip(model.base_model.ap_sets, vals, model.base_model.ap_index):
        for k, n in enumerate(a.names):
            rec = {"set": a.id, "type": a.type, "camera": a.camera, "parameter": n, "value": v[k],
                   "given": a.values[k]}
            if idx[k] < 0:
                rec.update(sigma=0.0, t=None, state="eliminated")
            else:
                s = sig[idx[k]]
                t = (v[k] - a.values[k]) / s if s > 0 else np.inf
                rec.update(sigma=s, t=t, state="significant" if abs(t) > model.base_model.lsp.t_quantile
                           else "not significant")
            out.append(rec)
    return out


DBAT_NAMES = {"c": "cc", "xp": "px", "yp": "py", "K1": "K1", "K2": "K2", "K3": "K3", "P1": "P1", "P2": "P2",
              "aspect": "as", "skew": "sk"}


def brown_cameras(model, result) -> list:
    """The Brown cameras (``brown`` AP sets) at the solution, one record per set: ``set``,
    ``camera``; ``values`` and a posteriori ``sigmas`` by parameter name
    (:data:`snoop.geometry.brown.PARAMETERS`) in metres in the camera's image system
    (c, xp, yp = the camera file's plus the set's dc, dxp, dyp; K1 m^-2, K2 m^-4,
    K3 m^-6, P1 P2 m^-1; sigmas only of the estimated ones); ``estimated`` (names, in
    that order) and their ``correlations`` (matrix, rows and columns in that order);
    for CCD cameras the same as DBAT prints them, ``dbat`` and ``dbat_sigmas``: cc, px,
    py in mm with px, py from the top-left corner of the sensor and py downwards, K1
    mm^-2, K2 mm^-4, K3 mm^-6, P1 P2 mm^-1, as, sk."""
    out = []
    if not getattr(model, "brown_sets", None):
        return out
    sig = result.parameter_sigmas()
    aps = model.base_model.full_aps(result.x)
    for k in model.base_model.brown_sets:
        a, idx = model.base_model.ap_sets[k], model.base_model.ap_index[k]
        cam = model.base_model.brown_camera(k, aps[k])
        values = dict(zip(BROWN_NAMES, cam.vector()))
        by_name = {BROWN_NAMES[q]: j for j, q in enumerate(BROWN_COLUMNS)}      # parameter -> set position
        estimated = [n for n in BROWN_NAMES if idx[by_name[n]] >= 0]
        cols = np.array([idx[by_name[n]] for n in estimated], np.int64)
        sigmas = {n: float(sig[c]) for n, c in zip(estimated, cols)}
        corr = np.zeros((0, 0))
        if len(cols):
            q = result.qxx_block(cols)
            d = np.sqrt(np.maximum(np.diag(q), 1e-300))
            corr = q / np.outer(d, d)
        rec = {"set": a.id, "camera": a.camera, "values": values, "sigmas": sigmas, "estimated": estimated,
               "correlations": corr}
        dcam = model.base_model.case.cameras[a.camera]
        if dcam.type == "ccd":
            (nc, nr), (sc, sr) = dcam.pixels, dcam.pixel_size
            mm = {n: v * 1e3 ** UNIT_POWER[n] for n, v in values.items()}
            mm["xp"] += (nc - 1) / 2.0 * sc * 1e3
            mm["yp"] = (nr - 1) / 2.0 * sr * 1e3 - mm["yp"]
            rec["dbat"] = {DBAT_NAMES[n]: v for n, v in mm.items()}
            rec["dbat_sigmas"] = {DBAT_NAMES[n]: s * 1e3 ** UNIT_POWER[n] for n, s in sigmas.items()}
        out.append(rec)
    return out


def correction_results(model, result) -> list:
    """Per correction in the adjustment (position first): kind, id, images, t0 (s),
    degree, component and coefficient names, adjusted ``values``, a posteriori
    ``sigmas`` (0 for fixed coefficients), the file's ``given`` values and
    ``given_sigmas``, the states by
    DGAP's sigma rule, and the t-test of seed 000 11.10 like the APs': t = (X - X0)/s,
    |t| > t_quantile significant (None and "eliminated" for fixed coefficients).
    Arrays (3, n+1): row = component, column = power of dt; metres (radians) per s^j."""
    sig = result.parameter_sigmas()
    out = []
    for cor, vals in zip(model.base_model.corrections, model.base_model.full_corrections(result.x)):
        c = cor.record
        sg = np.where(cor.index >= 0, sig[np.maximum(cor.index, 0)], 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(cor.index >= 0, (vals - c.values) / np.where(sg > 0, sg, np.nan), np.nan)
        states = [[model.base_model.lsp.state(v) for v in row] for row in c.sigmas]
        significance = [["eliminated" if cor.index[i, j] < 0 else
                         ("significant" if abs(t[i, j]) > model.base_model.lsp.t_quantile else "not significant")
                         for j in range(c.degree + 1)] for i in range(3)]
        out.append({"kind": c.kind, "id": c.id, "images": list(c.images), "t0": model.base_model.t0, "degree": c.degree,
                    "components": list(c.components), "names": c.names, "values": vals, "sigmas": sg,
                    "given": c.values, "given_sigmas": c.sigmas, "states": states, "t": t, "significance": significance,
                    "index": cor.index, "stations": [model.base_model.station_ids[j] for j in cor.stations],
                    "dt": cor.dt})
    return out


def corrections_json(model, result) -> dict:
    """``position_corrections`` and ``attitude_corrections``: correction id ->
    coefficients and sigmas in the file's order (X a0..an, Y .., Z ..; attitudes a1,
    a2, a3), t0 in seconds, and the t-test (``docs/result-json.md``)."""
    out = {"position_corrections": {}, "attitude_corrections": {}}
    for r in correction_results(model, result):
        t = [None if not np.isfinite(v) else float(v) for v in r["t"].ravel()]
        out[f"{r['kind']}_corrections"][r["id"]] = {
            "coefficients": r["values"].ravel().tolist(), "sigmas": r["sigmas"].ravel().tolist(), "t0": r["t0"],
            "names": r["names"], "components": r["components"], "degree": r["degree"], "images": r["images"],
            "given": r["given"].ravel().tolist(), "states": sum(r["states"], []), "t": t,
            "significance": sum(r["significance"], []),
            "unit": "m, m/s, m/s^2, ..." if r["kind"] == "position" else "rad, rad/s, rad/s^2, ..."}
    return out


def orientation_residuals(model, result) -> list:
    """The observed projection centres and attitudes (kinds projection-centre,
    attitude, eo) per station: observed values, residuals v = adjusted - observed
    (metres, radians; for eliminated ones, weight 0, the discrepancy) and whether they
    take part in the adjustment."""
    obs = model.observations
    out = {}
    for row, _ in model.base_model.param_rows:
        if obs.kind[row] not in EO_KINDS:
            continue
        s = str(obs.point[row])
        part = "position" if obs.component[row] in ("Xo", "Yo", "Zo") else "attitude"
        rec = out.setdefault((s, part), {"station": s, "image": model.base_model.station_image.get(s, s), "part": part,
                                         "kind": obs.kind[row], "names": [], "observed": [], "v": [],
                                         "active": True, "time": model.base_model.stations[s].time})
        rec["names"].append(obs.component[row])
        rec["observed"].append(obs.observed[row])
        rec["v"].append(result.v[row])
        rec["active"] = rec["active"] and bool(result.active[row])
    return list(out.values())


def image_residuals(model, result, rows: bool = True) -> dict:
    """Per image: RMS and mean (metres) of the active residuals, their count, and with
    ``rows`` the (point, vx, vy, active, control flag) rows; 'all' summarises every
    image. Images in the order of their first row."""
    obs = model.observations
    base = model.base_model
    n_pairs = base.n_image_rows // 2
    first = 2 * np.arange(n_pairs)
    groups = obs.group[first]
    act = np.asarray(obs.active[first], bool)
    vx, vy = result.v[first], result.v[first + 1]
    order = list(dict.fromkeys(groups.tolist()))
    by_image = {img: [] for img in order}
    for t, img in enumerate(groups.tolist()):
        by_image[img].append(t)
    out, allx, ally = {}, [], []
    for img in order:
        ts = np.asarray(by_image[img], np.int64)
        rec = {}
        if rows:
            rec["rows"] = [(obs.point[2 * t], vx[t], vy[t], bool(act[t]), base.point_type(obs.point[2 * t]))
                           for t in ts.tolist()]
        sel = ts[act[ts]]
        arr = np.column_stack([vx[sel], vy[sel]]) if len(sel) else np.zeros((0, 2))
        rec["n"] = len(arr)
        rec["rms"] = np.sqrt(np.mean(arr ** 2, axis=0)) if len(arr) else np.array([np.nan, np.nan])
        rec["mean"] = np.mean(arr, axis=0) if len(arr) else np.array([np.nan, np.nan])
        allx += list(arr[:, 0])
        ally += list(arr[:, 1])
        out[img] = rec
    arr = np.column_stack([allx, ally]) if allx else np.zeros((0, 2))
    summary = {"n": len(arr), "rms": np.sqrt(np.mean(arr ** 2, axis=0)) if len(arr) else [np.nan] * 2,
               "mean": np.mean(arr, axis=0) if len(arr) else [np.nan] * 2}
    return {"images": out, "all": summary}


def correlations(model, result, limit=None) -> list:
    """Correlation coefficients r_ij = q_ij / sqrt(q_ii q_jj) (seed 000 eq. 14.1) above
    ``limit`` (default ccoef_lim) within each station, each point, each AP set, and
    between AP sets and the stations of their camera; within each correction, between
    a correction and the stations of its images, and between the position and attitude
    corrections that share images."""
    limit = model.base_model.lsp.ccoef_lim if limit is None else limit
    groups = []
    for s in model.base_model.station_ids:
        idx = model.base_model.eo_index[s]
        groups.append(idx[idx >= 0])
    for j in range(len(model.base_model.point_ids)):
        idx = model.base_model.pt_index[j]
        groups.append(idx[idx >= 0])
    for a, idx in zip(model.base_model.ap_sets, model.base_model.ap_index):
        own = idx[idx >= 0]
        for s in model.base_model.station_ids:
            imgs = [i for i in model.base_model.image_ids if model.base_model.case.images[i].station == s
                    and model.base_model.case.images[i].camera == a.camera]
            if imgs:
                e = model.base_model.eo_index[s]
                groups.append(np.concatenate([own, e[e >= 0]]))
        groups.append(own)
    cors = getattr(model, "corrections", [])
    for k, cor in enumerate(cors):
        own = cor.index[cor.index >= 0]
        groups.append(own)
        for j in cor.stations:
            e = model.base_model.eo_index[model.base_model.station_ids[j]]
            groups.append(np.concatenate([own, e[e >= 0]]))
        for other in cors[k + 1:]:
            if other.record.kind != cor.record.kind and np.intersect1d(other.stations, cor.stations).size:
                groups.append(np.concatenate([own, other.index[other.index >= 0]]))
    ii, jj = [], []
    seen = set()
    for g in groups:
        for a_ in range(len(g)):
            for b_ in range(a_ + 1, len(g)):
                key = (min(g[a_], g[b_]), max(g[a_], g[b_]))
                if key not in seen:
                    seen.add(key)
                    ii.append(key[0])
                    jj.append(key[1])
    if not ii:
        return []
    ii, jj = np.array(ii), np.array(jj)
    q = result.qxx_pairs(ii, jj)
    d = result.qxx_diagonal()
    r = q / np.sqrt(d[ii] * d[jj])
    par = model.parameters
    sel = np.flatnonzero(np.abs(r) > limit)
    return [{"a": par.label(ii[k]), "b": par.label(jj[k]), "r": float(r[k])} for k in sel]


def iteration_history(model, result) -> list:
    """Per iteration: vtPv of the linearised system and sigma0 a posteriori (as DGAP
    prints them), vtPv at the new values, the largest changes of the unknowns per
    class (metres; rotations radians) and the first unknown that failed the
    convergence check."""
    out = []
    f = result.redundancy
    for step in result.iteration_log:
        lin, dx = step.vtpv_linearised, step.step
        rec = {"iteration": step.iteration, "vtpv": lin, "sigma0": np.sqrt(lin / f) if f > 0 else None,
               "vtpv_at_new_values": step.vtpv_after}
        for cls, sel in (("object_points", model.param_kind == "point"), ("eo", model.param_kind == "eo"),
                         ("ap", model.param_kind == "ap")):
            rec[f"max_change_{cls}"] = float(np.abs(dx[sel]).max()) if sel.any() else None
        for cls, kind in (("position_corrections", "pos-cor"), ("attitude_corrections", "att-cor")):
            sel = model.param_kind == kind
            if sel.any():
                rec[f"max_change_{cls}"] = float(np.abs(dx[sel]).max())
        failed = np.flatnonzero(np.abs(dx) > model.convergence_tolerance)
        rec["convergence_failed_at"] = model.parameters.label(failed[0]) if len(failed) else None
        out.append(rec)
    return out


def model_json(model, result) -> dict:
    """The bundle block's part of the JSON's ``final``: points, stations and the rest."""
    res = image_residuals(model, result, rows=False)
    out = {
        "points": points_json(model, result),
        "stations": stations_json(model, result),
        "check_point_analysis": _jsonable_summary(check_point_analysis(model, result)),
        "control_point_residuals": _jsonable_summary(control_residuals(model, result)),
        "additional_parameters": additional_parameters(model, result),
        "brown_cameras": brown_cameras(model, result),
        "iteration_history": iteration_history(model, result),
        "image_residuals_rms": {img: {"n": r["n"], "rms_x": r["rms"][0], "rms_y": r["rms"][1],
                                      "mean_x": r["mean"][0], "mean_y": r["mean"][1]}
                                for img, r in res["images"].items()},
        "image_residuals_rms_all": {"n": res["all"]["n"], "rms_x": res["all"]["rms"][0],
                                    "rms_y": res["all"]["rms"][1]},
        "unused_rays": [{"image": model.base_model.case.image_points[k].image, "point": model.base_model.case.image_points[k].point,
                         "reason": why} for k, why in model.base_model.unused_rays],
        "intersected_points": {p: {"X": v[0], "Y": v[1], "Z": v[2], "e": e}
                               for p, (v, e) in model.base_model.approximation_info["intersected"].items()},
        "approximations": model.base_model.case.approximations,
        "unit_objc": model.base_model.lsp.unit_objc, "unit_angle": model.base_model.lsp.unit_angle,
        **corrections_json(model, result),
        "time_interval": {"t_min": model.base_model.time_interval[0], "t_max": model.base_model.time_interval[1], "t0": model.base_model.t0},
    }
    if model.base_model.case.correlations:
        out["correlations"] = correlations(model, result)
    return out


def _difference_summary(rows, what) -> dict:
    per = {}
    for p, k, d in rows:
        per.setdefault(p, [None, None, None])[k] = d
    stats = {}
    for k, c in enumerate("XYZ"):
        v = np.array([d for p, kk, d in rows if kk == k])
        stats[c] = {"n": len(v), "max_abs": float(np.abs(v).max()) if len(v) else 0.0,
                    "mean": float(v.mean()) if len(v) else 0.0,
                    "rms": float(np.sqrt(np.mean(v ** 2))) if len(v) else 0.0}
    return {"points": per, "summary": stats, "what": what}


def _jsonable_summary(s):
    return {"points": {p: {"XYZ"[k]: v for k, v in enumerate(d) if v is not None} for p, d in s["points"].items()},
            "summary": s["summary"]}

