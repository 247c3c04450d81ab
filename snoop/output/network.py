"""The geodetic network's presenter: its JSON (adjusted points, orientations, per
observation row Gama's element, from / to / bs / fs and input line), the listing of
one adjustment, the listing in GNU Gama's conventions beside snoop's (``snoop adjust
--gama``), the per-run view of reports and the network plot.

Gama's conventions (gama-local's XML and text output):

* f = 100 (1 - sqrt(1 - r)) in percent (not the redundancy number r);
* std-residual = |v| / (m0 sqrt(qvv)), no sign, with the m0 that Gama uses
  (``sigma-act``: the a posteriori m0 by default, then compared with Student's t(f);
  the a priori one compared with N(0, 1)) -- with the a priori m0 that is snoop's |w|;
* err-obs = v / r in mm or cc with Gama's sign (v = adjusted - observed), i.e. minus
  snoop's nabla; printed where f >= 5 % or the residual is critical;
* f < 0.1 %: the observation is uncontrolled (no std-residual), f < 5 %: weak.

For correlated clusters (GNSS vectors) Gama whitens each cluster by Cholesky, so its
f and std-residual differ from snoop's textbook r_i = (Qvv P)_ii and w_i = (P v)_i /
(s0 sqrt((P Qvv P)_ii)); the listing prints snoop's and says so.
"""
from __future__ import annotations

import numpy as np
from scipy import special

from snoop.data.network import GON, Kind, json_component
from snoop.output.presenter import Presenter, RunView, critical_w
from snoop.statistics import POORLY_CONTROLLED, observation_statistics

GAMA_UNCONTROLLED = 0.1    # f in percent below which Gama calls an observation uncontrolled
GAMA_WEAK = 5.0            # f in percent below which Gama calls it weak (and prints no err-obs)


# -- Gama's numbers ---------------------------------------------------------------------
def gama_m0(model, result) -> tuple[float, str]:
    """The m0 of Gama's std-residuals (``sigma-act``) and its name."""
    if model.base_model.network.parameters.sigma_act == "apriori" or not np.isfinite(result.sigma0):
        return result.sigma0_prior, "apriori"
    return float(result.sigma0), "aposteriori"


def gama_critical(model, result) -> float:
    """Gama's critical std-residual: two-sided at conf-pr, N(0, 1) with the a priori m0,
    Student's t(f) with the a posteriori one."""
    p = model.base_model.network.parameters.conf_pr
    _, which = gama_m0(model, result)
    q = 1 - (1 - p) / 2
    if which == "apriori" or result.redundancy <= 0:
        return float(special.ndtri(q))                  # scipy.stats.norm.ppf
    return float(special.stdtrit(result.redundancy, q))  # scipy.stats.t.ppf


def gama_numbers(model, result, st=None) -> dict:
    """Per row, Gama's f (percent), std-residual, err-obs (mm / cc) and its flag
    ("uncontrolled", "weak", ""), with the m0 used."""
    st = st or observation_statistics(result)
    r = np.clip(st.redundancy_numbers, 0.0, 1.0)
    f = 100.0 * (1.0 - np.sqrt(1.0 - r))
    m0, which = gama_m0(model, result)
    with np.errstate(invalid="ignore", divide="ignore"):
        # |v| / (m0 sqrt(qvv)): for uncorrelated observations |w| s0 / m0 (Gama's definition
        # for correlated ones too; its whitened values differ by the correlations)
        std_res = np.abs(result.v) / (m0 * np.sqrt(result.qvv))
        err_obs = np.where(r > 1e-9, -st.nabla * model.base_model.gama_units(), np.nan)
    std_res = np.where(f < GAMA_UNCONTROLLED, np.nan, std_res)
    crit = gama_critical(model, result)
    flag = np.where(f < GAMA_UNCONTROLLED, "uncontrolled", np.where(f < GAMA_WEAK, "weak", ""))
    shown = (f >= GAMA_WEAK) | (np.nan_to_num(std_res) > crit)
    err_obs = np.where(shown, err_obs, np.nan)
    return {"f": f, "std_residual": std_res, "err_obs": err_obs, "flag": flag, "m0": m0, "m0_name": which,
            "critical": crit}


def _ends(model, i) -> dict:
    if model.observations.kind[i] == Kind.ANGLE:
        return {"from": model.base_model.obs_from[i], "left": model.base_model.obs_left[i], "right": model.base_model.obs_right[i]}
    return {"from": model.base_model.obs_from[i], "to": model.base_model.obs_to[i]}


def _gama_value(model, i, value) -> float:
    """An observed or adjusted value in Gama's printed unit (m, or gon)."""
    return value / GON % 400.0 if model.base_model.angular[i] else value


def datum_record(model) -> dict:
    """``final.datum``: how the network is placed. A free network (datum defect d > 0):
    the motions its d conditions fix (minimum norm of the corrections) and the
    constrained points with their coordinates; else the fixed points."""
    base = model.base_model
    net = base.network
    coords = {}
    for k, pid in enumerate(base.point_ids):
        p = net.points[pid]
        if base.defect:
            which = [c for c, comp in enumerate("xyz") if base.coordinate_parameter[k, c] >= 0
                     and (p.constrained_xy if c < 2 else p.constrained_z)]
        else:
            which = [c for c, comp in enumerate("xyz") if (p.fixed_xy if c < 2 else p.fixed_z)
                     and getattr(p, comp) is not None]
        if which:
            coords[pid] = "".join("xyz"[c] for c in which)
    return {"type": "free" if base.defect else "fixed", "defect": int(base.defect),
            "motions": list(base.defect_names), "conditions": int(len(base.constraint_rows)),
            "points": list(coords), "coordinates": coords}


# -- the presenter ------------------------------------------------------------------------
class NetworkPresenter(Presenter):
    def model_json(self, model, result) -> dict:
        sig = result.parameter_sigmas()
        xyz = model.base_model.coordinates(result.x)
        points = {}
        for k, pid in enumerate(model.base_model.point_ids):
            p = model.base_model.network.points[pid]
            rec = {}
            for c, comp in enumerate("xyz"):
                if np.isfinite(xyz[k, c]):
                    rec[comp.upper()] = float(xyz[k, c])
                    j = model.base_model.coordinate_parameter[k, c]
                    rec["s" + comp.upper()] = float(sig[j]) if j >= 0 else 0.0
            rec["fix"], rec["adj"] = p.fix, p.adj
            points[pid] = rec
        orient = {}
        for cl, j in model.base_model.orientation_parameter.items():
            orient[model.base_model.network.clusters[cl].label] = {"orientation_gon": model.base_model.gama_orientation(result.x[j]),
                                                        "s_cc": float(sig[j] / GON * 1e4)}
        return {"points": points, "orientations": orient, "datum": datum_record(model),
                "network": {"datum_defect": int(model.base_model.defect), "datum": list(model.base_model.defect_names),
                            "axes_xy": model.base_model.network.axes_xy, "angles": model.base_model.network.angles,
                            "sigma_apr": model.base_model.sigma0_apriori,
                            "passive": [{"line": model.base_model.network.observations[k].line, "reason": why}
                                        for k, why in model.base_model.removed]}}

    def observation_fields(self, model, result) -> list:
        obs = model.observations
        st = observation_statistics(result)
        g = gama_numbers(model, result, st)
        out = []
        for i in range(len(obs)):
            rec = {"kind": str(obs.kind[i]), **_ends(model, i),
                   "line": int(model.base_model.obs_line[i]) if model.base_model.obs_line[i] >= 0 else None,
                   "component": json_component(obs.kind[i], obs.component[i])}
            if obs.constraint[i]:
                rec["component"] = obs.component[i]
            elif not result.active[i]:
                rec["gama"] = None         # Gama would not list an observation left out
            else:
                rec["gama"] = {"f": g["f"][i], "std_residual": g["std_residual"][i], "err_obs": g["err_obs"][i]}
            out.append(rec)
        return out

    def elimination_fields(self, model, elimination) -> dict:
        case = model.base_model.case
        ks = case.records_of(elimination.kind, elimination.group, elimination.point)
        if not ks:
            return {}
        o = case.network.observations[ks[0]]
        rec = {"from": o.from_id, "line": o.line, "element": o.element,
               "components": [json_component(o.kind, c) for c in elimination.component]}
        if o.kind == Kind.ANGLE:
            rec.update(left=o.left_id, right=o.right_id)
        else:
            rec["to"] = o.to_id
        return rec

    def adjust_tables(self, model, result) -> list:
        return [adjusted_points_table(model, result)]

    def listing(self, model, result) -> str:
        return network_listing(model, result)

    def gama_listing(self, model, result) -> str:
        return gama_listing(model, result)

    def run_view(self, model, result, title: str, settings=None, alpha: float | None = None) -> RunView:
        """The run's Gama listing and its suspects: |w| above the run's critical value
        (:func:`~snoop.output.presenter.critical_w`: the screening's level, not the
        default)."""
        st = observation_statistics(result, *([settings.bmethod()] if settings is not None else []))
        crit = critical_w(settings, alpha)
        flagged, seen = [], set()
        obs = model.observations
        for i in np.flatnonzero(result.active & (np.nan_to_num(np.abs(st.w)) > crit) & ~obs.constraint):
            key = (obs.kind[i], obs.group[i], obs.point[i])
            if key not in seen:
                seen.add(key)
                comps = "".join(obs.component[j] for j in np.flatnonzero(obs.test_unit == obs.test_unit[i]))
                flagged.append((*key, comps))
        return RunView(f"{title}\n\n{gama_listing(model, result, st)}", flagged)

    def run_listing_text(self) -> str:
        return ("Every observation of every adjustment run in GNU Gama's conventions beside snoop's (f in percent, "
                "std-residual, err-obs; as snoop adjust --gama prints them)")

    def overview(self, model, result, title: str, flagged=(), eliminated=(), settings=None,
                 alpha: float | None = None):
        from snoop.output.network_figure import network_overview   # matplotlib: the optional extra "report"
        return network_overview(model, result, title, flagged, eliminated, critical=critical_w(settings, alpha))

    def overview_caption(self, title: str, clean: bool, settings=None, alpha: float | None = None) -> str:
        return (f"Network plot, {title}. Grey lines: observations; blue bars: residuals to scale (along the line "
                f"for distances, across it at the target for directions and angles, as vectors for GNSS vectors "
                f"and coordinates); orange: |w| above the run's critical value {critical_w(settings, alpha):.2f}; "
                f"red dashed: {'eliminated (kept out)' if clean else 'eliminated after this run'}; triangles: fixed "
                f"points.")


# -- listings -------------------------------------------------------------------------------
COORDINATE_DIGITS = 5        # adjusted coordinates [m] in snoop adjust's table, as Gama prints them
SIGMA_DIGITS = 1             # their standard deviations [mm]


def adjusted_points(model, result) -> list:
    """The adjusted coordinates: per point with at least one (input order) its id and,
    per column shown (x, y, z), (value m, standard deviation mm), None where that
    coordinate is not adjusted; and the columns shown (``H`` for the z of a levelling
    network)."""
    base = model.base_model
    sig = result.parameter_sigmas()
    xyz = base.coordinates(result.x)
    par = base.coordinate_parameter
    used = [c for c in range(3) if (par[:, c] >= 0).any()] if len(par) else []
    rows = []
    for k, pid in enumerate(base.point_ids):
        if not (par[k] >= 0).any():
            continue
        rows.append((pid, [(float(xyz[k, c]), float(sig[par[k, c]]) * 1e3) if par[k, c] >= 0 else None
                           for c in used]))
    names = ["H"] if used == [2] else ["xyz"[c] for c in used]
    return rows, names


def adjusted_points_table(model, result):
    """``snoop adjust``'s table of the adjusted points: id, the adjusted coordinates [m]
    and their a posteriori standard deviations [mm] (fixed coordinates not shown)."""
    from rich.markup import escape
    from rich.table import Table
    rows, names = adjusted_points(model, result)
    table = Table(title="adjusted coordinates")      # units in the headers: m, mm (a posteriori)
    table.add_column("point", justify="left")
    for nm in names:
        table.add_column(escape(f"{nm} [m]"), justify="right")
    for nm in names:
        table.add_column(escape(f"s{nm} [mm]"), justify="right")
    for pid, vals in rows:
        table.add_row(str(pid), *[("" if v is None else f"{v[0]:.{COORDINATE_DIGITS}f}") for v in vals],
                      *[("" if v is None else f"{v[1]:.{SIGMA_DIGITS}f}") for v in vals])
    return table


def _num(x, width, digits) -> str:
    if x is None or not np.isfinite(x):
        return " " * (width - 1) + "-"
    return f"{x:{width}.{digits}f}"


def _who(model, i) -> str:
    e = _ends(model, i)
    if "left" in e:
        return f"{e['from']:>8} {e['left'] + '-' + e['right']:<15}"
    return f"{e['from']:>8} {e['to'] or '':<15}"


def _head(model, result) -> list:
    net = model.base_model.network
    real = ~model.observations.constraint
    n = int(np.sum(result.active & real))
    lines = [f"network {model.base_model.case.name}: {net.axes_xy} axes, {net.angles} angles",
             f"observations n = {n}, unknowns u = {result.u}, datum defect d = {model.base_model.defect}"
             + (f" ({', '.join(model.base_model.defect_names)}; minimum norm over the constrained points)"
                if model.base_model.defect else "") + f", degrees of freedom f = {result.redundancy}",
             f"sigma0 a priori {result.sigma0_prior:.6g}, a posteriori {result.sigma0:.7g}, "
             f"vtPv {result.vtpv:.6g}, {result.iterations} iteration(s)"]
    if model.base_model.removed:
        lines.append(f"passive (as Gama): {len(model.base_model.removed)} observation(s): "
                     + "; ".join(f"line {net.observations[k].line}: {why}" for k, why in model.base_model.removed[:5]))
    return lines


def gama_listing(model, result, st=None) -> str:
    """Every observation in Gama's conventions beside snoop's (module doc)."""
    st = st or observation_statistics(result)
    g = gama_numbers(model, result, st)
    units = model.base_model.gama_units()
    obs = model.observations
    out = _head(model, result)
    out.append(f"Gama's std-residuals with the {g['m0_name']} m0 = {g['m0']:.7g} (sigma-act), critical "
               f"{g['critical']:.3f} ({'N(0,1)' if g['m0_name'] == 'apriori' else f't({result.redundancy})'}, "
               f"conf-pr {model.base_model.network.parameters.conf_pr:g});")
    out.append("f = 100 (1 - sqrt(1 - r)) [%]; std-res = |v| / (m0 sqrt(qvv)); err-obs = v / r [mm|cc] "
               "(Gama's sign, v = adj - obs); snoop: r, w = v / (s0 sqrt(qvv)), nabla = -v / r")
    if result.correlated:
        out.append("correlated clusters: snoop's r = (Qvv P)_ii and w = (Pv)_i / (s0 sqrt((PQvvP)_ii)); Gama whitens "
                   "each cluster by Cholesky, so its f, std-residual and err-obs there differ by the correlations "
                   "(docs/networks.md)")
    out.append("")
    out.append(f"{'i':>4} {'line':>5} {'kind':<11} {'from':>8} {'to':<15} {'observed':>15} {'v':>10} "
               f"{'r':>7} {'w':>8} {'f[%]':>7} {'std-res':>8} {'err-obs':>9}  status")
    for i in range(len(obs)):
        if obs.constraint[i]:
            continue
        status = []
        if not result.active[i]:
            status.append("eliminated")
        if g["flag"][i]:
            status.append(g["flag"][i])
        if result.active[i] and np.nan_to_num(g["std_residual"][i]) > g["critical"]:
            status.append("critical")
        kind = obs.kind[i] + ("" if obs.component[i] == "l" else f" {json_component(obs.kind[i], obs.component[i])}")
        out.append(f"{i + 1:>4} {model.base_model.obs_line[i]:>5} {kind:<11} {_who(model, i)} "
                   f"{_gama_value(model, i, obs.observed[i]):15.6f} {_num(result.v[i] * units[i], 10, 3)} "
                   f"{_num(st.redundancy_numbers[i], 7, 4)} {_num(st.w[i], 8, 3)} {_num(g['f'][i], 7, 3)} "
                   f"{_num(g['std_residual'][i], 8, 3)} {_num(g['err_obs'][i], 9, 3)}  {' '.join(status)}")
    return "\n".join(out)


def network_listing(model, result) -> str:
    """snoop's listing of one adjustment: adjusted coordinates with their standard
    deviations, orientations, and every observation with v, r, w, nabla and MDB in
    mm / cc."""
    st = observation_statistics(result)
    sig = result.parameter_sigmas()
    xyz = model.base_model.coordinates(result.x)
    out = _head(model, result)
    out += ["", "adjusted coordinates [m], standard deviations [mm]",
            f"{'point':>10} {'x':>15} {'y':>15} {'z':>12} {'sx':>7} {'sy':>7} {'sz':>7}  status"]
    for k, pid in enumerate(model.base_model.point_ids):
        if not np.isfinite(xyz[k]).any():
            continue
        s = [sig[j] * 1e3 if j >= 0 else np.nan for j in model.base_model.coordinate_parameter[k]]
        p = model.base_model.network.points[pid]
        status = "fixed " + p.fix if p.fix else ("adjusted " + p.adj if p.adj else "")
        out.append(f"{pid:>10} {_num(xyz[k, 0], 15, 4)} {_num(xyz[k, 1], 15, 4)} {_num(xyz[k, 2], 12, 4)} "
                   f"{_num(s[0], 7, 2)} {_num(s[1], 7, 2)} {_num(s[2], 7, 2)}  {status}")
    if model.base_model.orientation_parameter:
        out += ["", "orientations [gon] (Gama's frame), standard deviations [cc]"]
        for cl, j in model.base_model.orientation_parameter.items():
            out.append(f"{model.base_model.network.clusters[cl].label:>10} {model.base_model.gama_orientation(result.x[j]):15.6f} "
                       f"{sig[j] / GON * 1e4:7.2f}")
    units = model.base_model.gama_units()
    obs = model.observations
    out += ["", "observations: v = computed - observed, nabla = -v / r, MDB [mm|cc]",
            f"{'i':>4} {'line':>5} {'kind':<11} {'from':>8} {'to':<15} {'sigma':>7} {'v':>10} {'r':>7} "
            f"{'w':>8} {'nabla':>9} {'MDB':>9}  status"]
    for i in range(len(obs)):
        if obs.constraint[i]:
            continue
        status = "weight 0" if not result.active[i] else (
            f"r<{POORLY_CONTROLLED:g}" if st.redundancy_numbers[i] < POORLY_CONTROLLED else "")
        kind = obs.kind[i] + ("" if obs.component[i] == "l" else f" {json_component(obs.kind[i], obs.component[i])}")
        out.append(f"{i + 1:>4} {model.base_model.obs_line[i]:>5} {kind:<11} {_who(model, i)} {_num(obs.sigma[i] * units[i], 7, 2)} "
                   f"{_num(result.v[i] * units[i], 10, 3)} {_num(st.redundancy_numbers[i], 7, 4)} "
                   f"{_num(st.w[i], 8, 3)} {_num(st.nabla[i] * units[i], 9, 2)} {_num(st.mdb[i] * units[i], 9, 2)}"
                   f"  {status}")
    return "\n".join(out)
