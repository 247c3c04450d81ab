"""A DGAP-style listing of a bundle adjustment (layout of seed 000, Anhang A).

Sections in DGAP's order: input data, options, images, cameras, given object points and
exterior orientations, approximations, data defined for the adjustment, the iterations,
residuals of the image coordinates per image, the adjusted unknowns, control point
residuals, check point analysis, precision from Qxx and sigma0 a posteriori, additional
parameters with their t-test and (on request) correlations. GNSS/IMU blocks (seed 000
ch. 12) add the position and attitude corrections (input, adjusted, precision with
their t-test), the time interval with t0, and the residuals of the observed projection
centres and attitudes. Object coordinates in the .lsp unit_objc, angles in unit_angle,
correction coefficients in those units per s^j, image residuals in micrometres.
"""
from __future__ import annotations

import numpy as np

from snoop.data.bundle import CORRECTION_KINDS, EO_KINDS, BundleKind
from snoop.geometry.dgap_tables import ANGLE_UNITS, EO_TYPES, LENGTH_UNITS
from snoop.geometry.rotations import rotation_matrix
from snoop.output.bundle_results import (additional_parameters, check_point_analysis, control_residuals,
                                         correction_results, correlations, image_residuals, iteration_history,
                                         orientation_residuals, point_results, station_results)

RULE = "=" * 40


def _onoff(v):
    return "on" if v else "off"


def _state(s):
    return {"fixed": "eli", "observed": "obs", "unknown": "unk"}[s]


def _type_name(eo_type):
    return f"EO ({EO_TYPES[eo_type][2]})"


def dgap_listing(model, result) -> str:
    case, lsp = model.base_model.case, model.base_model.lsp
    lu = LENGTH_UNITS[lsp.unit_objc]
    ul = lsp.unit_objc
    out = []
    w = out.append

    def angle_f(eo_type):
        return model.base_model.angle_factor(eo_type)

    # -- input ----------------------------------------------------------------------
    w(f"snoop bundle adjustment (DGAP project {case.cfg_path})")
    w("")
    w("Input data")
    w(RULE)
    w("Number of ...")
    w(f"- images           : {len(case.images)}")
    w(f"- cameras          : {len(case.cameras)}")
    w(f"- object points    : {len(case.points)}")
    w(f"- EOs              : {len(case.stations)}")
    w(f"- AP sets          : {len(case.ap_sets)}")
    w(f"- Position corrs.  : {len(case.position_corrections)}")
    w(f"- Attitude corrs.  : {len(case.attitude_corrections)}")
    w("")
    pr = case.pr
    w("Parameters/Options")
    w(RULE)
    w(f"Single ray option           : {_onoff(pr.single_ray)}")
    w(f"Print intersection results  : {_onoff(pr.print_intersection)}")
    w(f"Print image coords.         : {_onoff(pr.print_image_coords)}")
    w("Print unknown parameters")
    for name, v in zip(("object coords.", "exterior orientations", "additional parameter sets",
                        "position corrections", "attitude corrections"), pr.print_unknowns):
        w(f"- {name:<26}: {_onoff(v)}")
    w("")
    w("Least-squares parameters/options")
    w(RULE)
    w(f"Standard deviation of unit weight : {lsp.sigma0:.2e}")
    w(f"Maximum number of iterations      : {lsp.max_iter}")
    w("")
    w("Unknowns used for iteration criterion")
    for name, v in zip(("object point coords.", "perspective centre coords.", "rotation parameters",
                        "image geometry parameters"), lsp.check):
        w(f"- {name:<30}: {_onoff(v)}")
    w("")
    w("Convergence limits")
    w(f"- object point coords.          : {lsp.conv[0]:.4f} m")
    w(f"- perspective centre coords.    : {lsp.conv[1]:.4f} m")
    w(f"- rotation parameters           : {lsp.conv[2]:.2e}")
    w(f"- image geometry parameters     : {lsp.conv[3]:.2e}")
    w("")
    w("Limit of std. dev. to indicate that")
    w(f"- unknown should be eliminated  : {lsp.smin:.2e}")
    w(f"- value is an unknown           : {lsp.smax:.2e}")
    w("Value of std. dev. to indicate that")
    w(f"- unknown is fixed              : {lsp.smin_u:.2e}")
    w(f"- unknown is free               : {lsp.smax_u:.2e}")
    w(f"Weight for constraints             : {lsp.constr_wt:.2e}")
    w(f"Output limit of correlation coeffs : {lsp.ccoef_lim:.2f}")
    w(f"Limit for single significance test : {lsp.t_quantile:.2f}")
    w(f"Limit for printing residuals      : {lsp.res_lim * 1e6:.2f} um")
    w(f"Unit of object space coords.      : {lsp.unit_objc}")
    w(f"Unit of rotation angles           : {lsp.unit_angle}")
    w(f"Derivatives of additional params. : {lsp.ap_derivs}")
    w("")
    # -- images and cameras ------------------------------------------------------------
    w("Images")
    w(RULE)
    by_img = {}
    for ip in case.image_points:
        by_img.setdefault(ip.image, []).append(ip)
    for iid, im in case.images.items():
        pts = by_img.get(iid, [])
        w("")
        w(f"Image ID           : {iid}")
        w(f"Station ID         : {im.station}")
        w(f"Camera ID          : {im.camera}")
        w(f"Number of points   : {len(pts)}")
        if pr.print_image_coords and pts:
            w("")
            w(f"{'ID':>10} {'x/mm':>10} {'y/mm':>10} {'sx/mm':>8} {'sy/mm':>8}")
            for ip in pts:
                w(f"{ip.point:>10} {ip.x * 1e3:10.4f} {ip.y * 1e3:10.4f} {ip.sx * 1e3:8.4f} {ip.sy * 1e3:8.4f}"
                  + ("   (removed)" if ip.removed else ""))
    w("")
    w("Cameras")
    w(RULE)
    for c in case.cameras.values():
        w("")
        w(f"Camera ID          : {c.id}")
        w(f"Camera type        : {c.type}")
        w(f"Comment            : {c.name}")
        w(f"Focal length       : f  = {c.c * 1e3:.4f} mm")
        w(f"Principal point    : xp = {c.xp * 1e3:.4f} mm  yp = {c.yp * 1e3:.4f} mm")
        if c.type == "ccd":
            w(f"Sensor             : {c.pixels[0]} x {c.pixels[1]} pixels of "
              f"{c.pixel_size[0] * 1e6:.3f} x {c.pixel_size[1] * 1e6:.3f} um")
        else:
            w(f"Image format       : sx = {c.format[0] * 1e3:.4f} mm  sy = {c.format[1] * 1e3:.4f} mm")
    w("")
    psig = case.point_sigmas()
    _object_point_heading(w, ul)
    counts = {"in": 0, "co": 0, "ch": 0}
    for p, pt in case.points.items():
        s, checks = psig[p]
        typ = "co" if any(lsp.state(v) != "unknown" for v in s) else ("ch" if checks else "in")
        counts[typ] += 1
        w(_point_row(p, pt.xyz / lu, [f"{v / lu:.1e}" for v in s], typ))
    w("")
    w(_type_counts(counts))
    w("")
    w("Exterior orientations")
    w(RULE)
    for s, st in case.stations.items():
        w("")
        w(f"Station ID    : {s}")
        w(f"Exposure time : {st.time if st.time is not None else 0.0:.4f} s")
        w(f"Type          : {_type_name(st.eo_type)}")
        w("")
        w(f"{'Param.':<8}{'State':<7}{'Value':>14}{'Std.dev.':>12}")
        names = ["Xo", "Yo", "Zo"] + list(EO_TYPES[st.eo_type][1])
        f = angle_f(st.eo_type)
        vals = list(st.X0 / lu) + list(st.angles * f)
        sig = st.file_sigmas()
        for k, (n, v, sg) in enumerate(zip(names, vals, sig)):
            w(f"{n:<8}{_state(lsp.state(sg)):<7}{v:14.3f}{sg:12.1e}" if k < 3 else
              f"{n:<8}{_state(lsp.state(sg)):<7}{v:14.5f}{sg:12.1e}")
        w("")
        w("Rotation matrix:")
        w(_matrix(rotation_matrix(st.eo_type, st.angles)))
    w("")
    _corrections_input(w, case, lsp)
    # -- initialisation ------------------------------------------------------------------
    w("*** Start initialize adjustment")
    w("")
    if case.approximations == "auto":
        w("Automatic approximations (PAT-B: planar similarity block of the images)")
        w(RULE)
        w(f"{'Image':>10} {'scale':>12} {'kappa':>12} {'Xo':>12} {'Yo':>12} {'Zo':>10}")
        for i, rec in model.base_model.approximation_info.get("planar", {}).items():
            w(f"{i:>10} {rec['scale']:12.1f} {rec['kappa_rad'] / ANGLE_UNITS[lsp.unit_angle]:12.5f} "
              f"{rec['X0'][0] / lu:12.3f} {rec['X0'][1] / lu:12.3f} {rec['X0'][2] / lu:10.3f}")
        w("")
    w("Calculate object point approximations")
    w(RULE)
    w("(By spatial intersection)")
    inter = model.base_model.approximation_info["intersected"]
    if pr.print_intersection and inter:
        w(f"{'':>10} {'X/' + ul:>12} {'Y/' + ul:>12} {'Z/' + ul:>10} {'e/' + ul:>8}")
        for p, (v, e) in inter.items():
            w(f"{p:>10} {v[0] / lu:12.3f} {v[1] / lu:12.3f} {v[2] / lu:10.3f} {e / lu:8.3f}")
    w(f"Number of intersection points : {len(inter)}")
    if inter:
        w(f"Total average distance of rays: e_mean = {np.mean([e for _, e in inter.values()]) / lu:.3f} {ul}")
    else:
        w("Total average distance of rays: e_mean = --- m")
    w("")
    w("Clean up")
    w("(Remove unused object points, EOs, Apsets, etc.)")
    w("Number of removed ...")
    w(f"- images           : {len(case.images) - len(model.base_model.image_ids)}")
    w(f"- cameras          : {len(case.cameras) - len(model.base_model.camera_ids)}")
    pts_unused = {case.image_points[k].point for k, _ in model.base_model.unused_rays}
    w(f"- object points    : {len(model.base_model.removed_points) + len(pts_unused & set(case.points))}")
    w(f"- EOs              : {len([s for s in case.stations if s not in model.base_model.station_ids])}")
    w(f"- AP sets          : {len(case.ap_sets) - len(model.base_model.ap_sets)}")
    w(f"- Position corr.   : {model.base_model.removed_corrections['position']}")
    w(f"- Attitude corr.   : {model.base_model.removed_corrections['attitude']}")
    if model.base_model.unused_rays:
        w("")
        w("Rays not used (object point with too few rays, no unknowns):")
        for k, why in model.base_model.unused_rays:
            ip = case.image_points[k]
            w(f"  image {ip.image} point {ip.point}: {why}")
    w("")
    t_min, t_max = model.base_model.time_interval
    w("Time interval")
    w("")
    w(f"t_min       = {t_min:.4f} s")
    w(f"t_max       = {t_max:.4f} s")
    w(f"duration dt = {t_max - t_min:.4f} s")
    w("")
    w(f"Reference time t0 (= t_min) = {model.base_model.t0:.4f} s")
    w("")
    n_ctrl = sum(1 for p in model.base_model.point_ids if model.base_model.point_type(p) == "co")
    n_chk = sum(1 for p in model.base_model.point_ids if model.base_model.point_type(p) == "ch")
    w("Data defined for adjustment")
    w(RULE)
    w(f"Images                    : {len(model.base_model.image_ids)}")
    w(f"Cameras                   : {len(model.base_model.camera_ids)}")
    w(f"Exterior orientations     : {len(model.base_model.station_ids)}")
    w(f"Additional parameter sets : {len(model.base_model.ap_sets)}")
    w(f"Position corrections      : {sum(1 for c in model.base_model.corrections if c.record.kind == 'position')}")
    w(f"Attitude corrections      : {sum(1 for c in model.base_model.corrections if c.record.kind == 'attitude')}")
    w(f"Object points (total)     : {len(model.base_model.point_ids)}")
    w(f"Control points            : {n_ctrl}")
    w(f"Check points              : {n_chk}")
    w("")
    obs = model.observations
    act = result.active
    kinds = obs.kind
    n_img = int(np.sum(act & (kinds == BundleKind.IMAGE_POINT)))
    n_tot = int(act.sum())
    n_con = int(np.sum(act & (kinds == "constraint")))
    w("Number of observations, unknowns and redundancy")
    w(RULE)
    w("Observations:")
    w(f"Image point coordinates      : {n_img // 2}")
    w(f"Observed object coordinates  : {int(np.sum(act & (kinds == 'control')))}")
    w(f"Observed EO parameters       : {int(np.sum(act & np.isin(kinds, EO_KINDS)))}")
    if model.base_model.corrections:
        w(f"Observed correction coefs.   : {int(np.sum(act & np.isin(kinds, CORRECTION_KINDS)))}")
    w(f"Observed additional params.  : {int(np.sum(act & (kinds == 'ap')))}")
    w(f"Total number of observations : {n_tot - n_con}")
    w("")
    w("Unknowns:                      total  thereof")
    w("                                       obs.  eli.")
    pk = model.param_kind
    n_obs_par = {"point": int(np.sum(act & (kinds == BundleKind.CONTROL))),
                 "eo": int(np.sum(act & np.isin(kinds, EO_KINDS))), "ap": int(np.sum(act & (kinds == BundleKind.AP))),
                 "pos-cor": int(np.sum(act & (kinds == BundleKind.POSITION_CORRECTION))),
                 "att-cor": int(np.sum(act & (kinds == BundleKind.ATTITUDE_CORRECTION)))}
    n_fixed_pts = int(np.sum(model.base_model.pt_index < 0))
    n_fixed_eo = int(sum(np.sum(model.base_model.eo_index[s] < 0) for s in model.base_model.station_ids))
    n_fixed_ap = int(sum(np.sum(i < 0) for i in model.base_model.ap_index))
    n_fixed_cor = {k: int(sum(np.sum(c.index < 0) for c in model.base_model.corrections if c.record.kind == kind))
                   for k, kind in (("pos-cor", "position"), ("att-cor", "attitude"))}
    rows = (("Object point coordinates", "point", n_fixed_pts), ("Exterior orientations", "eo", n_fixed_eo),
            ("Additional parameters", "ap", n_fixed_ap), ("Position corrections", "pos-cor", n_fixed_cor["pos-cor"]),
            ("Attitude corrections", "att-cor", n_fixed_cor["att-cor"]))
    for name, k, fixed in rows:
        w(f"{name:<29}: {int(np.sum(pk == k)) + fixed:5d} {n_obs_par[k]:6d} {fixed:5d}")
    tot_fixed = n_fixed_pts + n_fixed_eo + n_fixed_ap + sum(n_fixed_cor.values())
    w(f"{'Total number of unknowns':<29}: {len(pk) + tot_fixed:5d} {sum(n_obs_par.values()):6d} {tot_fixed:5d}")
    w("")
    w(f"Constraints : {n_con}")
    w(f"Redundancy  : {result.redundancy}")
    w("")
    # -- iterations ----------------------------------------------------------------------
    w("*** Start iteration loop")
    hist = iteration_history(model, result)
    steps = [step.step for step in result.iteration_log]
    xs = [model.parameters.initial]
    for dx in steps:
        xs.append(xs[-1] + dx)
    for rec, dx, x_old, x_new in zip(hist, steps, xs, xs[1:]):
        w("")
        w(f"Iteration number {rec['iteration']}")
        w("")
        if pr.print_unknowns[1]:
            eo_old, eo_new = model.base_model.full_eo(x_old), model.base_model.full_eo(x_new)
            w("Exterior orientations")
            w(RULE)
            for s in model.base_model.station_ids:
                st = model.base_model.stations[s]
                f = angle_f(st.eo_type)
                w("")
                w(f"Station ID : {s}")
                w(f"Type       : {_type_name(st.eo_type)}")
                w("")
                w(f"{'Name':<8}{'State':<7}{'Approx.':>14}{'Change':>12}{'Adjusted':>14}")
                for k, n in enumerate(model.base_model.eo_names[s]):
                    sc = 1 / lu if k < 3 else f
                    fmt = "{:14.3f}{:12.3f}{:14.3f}" if k < 3 else "{:14.5f}{:12.5f}{:14.5f}"
                    state = _state(lsp.state(st.file_sigmas()[k]))
                    w(f"{n:<8}{state:<7}" + fmt.format(eo_old[s][k] * sc, (eo_new[s][k] - eo_old[s][k]) * sc,
                                                       eo_new[s][k] * sc))
            w("")
        w("Average change of unknown parameters")
        names = model.parameters.name
        pc = (pk == "eo") & np.isin(names, ["Xo", "Yo", "Zo"])
        ro = (pk == "eo") & ~pc
        for label, sel, unit in (("object point coords.", pk == "point", " m"), ("perspective centre coords.", pc, " m"),
                                 ("rotation parameters", ro, ""), ("geometry parameters", pk == "ap", "")):
            val = f"{np.mean(np.abs(dx[sel])):.3e}{unit}" if sel.any() else "---"
            w(f"- {label:<28}: {val}")
        for label, kind in (("position corrections", "pos-cor"), ("attitude corrections", "att-cor")):
            if np.any(pk == kind):
                w(f"- {label:<28}: {np.mean(np.abs(dx[pk == kind])):.3e}")
        w("")
        w(f"Number of observations : {n_tot - n_con}")
        w(f"Number of unknowns     : {len(pk) + tot_fixed} (thereof: {sum(n_obs_par.values())} obs. "
          f"{tot_fixed} elim.)")
        w(f"Number of constraints  : {n_con}")
        w(f"Redundancy             : {result.redundancy}")
        w(f"vtpv                   : {rec['vtpv']:.2e}")
        w(f"Sigma 0 a posteriori   : {rec['sigma0']:.2e}" if rec["sigma0"] is not None else
          "Sigma 0 a posteriori   : ---")
        if rec["convergence_failed_at"]:
            w("")
            w(f"Convergence check failed at : {rec['convergence_failed_at']}")
    w("")
    if result.converged:
        w("*** Iteration criterion limit has been reached.")
    else:
        w(f"*** NOT CONVERGED: maximum number of iterations ({model.max_iterations}) reached.")
    w("")
    w(f"Number of iterations: {result.iterations}")
    w("")
    # -- residuals -----------------------------------------------------------------------
    res = image_residuals(model, result)
    w("Residuals of image coords.")
    w(RULE)
    w(f"Limit for printing residuals: {lsp.res_lim * 1e6:.2f} um")
    for img, rec in res["images"].items():
        w("")
        w(f"Image ID : {img}")
        w("")
        w(f"{'Point ID':>10} {'vx/um':>9} {'vy/um':>9} {'|v|/um':>9}")
        for p, vx, vy, a, typ in rec["rows"]:
            vv = np.hypot(vx, vy)
            if a and vv < lsp.res_lim:
                continue
            note = ""
            if typ == "co":
                comps = " ".join("XYZ"[k] for k in range(3) if model.base_model.point_state[p][k] != "unknown")
                note = f"  control point for {comps}"
            elif typ == "ch":
                note = "  check point"
            if not a:
                note += "  (removed: discrepancy)"
            w(f"{p:>10} {vx * 1e6:9.2f} {vy * 1e6:9.2f} {vv * 1e6:9.2f}{note}")
        w("")
        w(f"Number of points     : {rec['n']}")
        w(f"RMS of residuals     : {rec['rms'][0] * 1e6:9.2f} {rec['rms'][1] * 1e6:9.2f}")
        w(f"Average of residuals : {rec['mean'][0] * 1e6:9.2f} {rec['mean'][1] * 1e6:9.2f}")
    a = res["all"]
    w("")
    w("Summary for all image points of all images")
    w("-" * 43)
    w(f"{'':23}{'vx/um':>10} {'vy/um':>9}")
    w(f"Total number of points : {a['n']}")
    w(f"RMS of residuals       : {a['rms'][0] * 1e6:9.2f} {a['rms'][1] * 1e6:9.2f}")
    w(f"Average of residuals   : {a['mean'][0] * 1e6:9.2f} {a['mean'][1] * 1e6:9.2f}")
    w("")
    img_rows = (kinds == BundleKind.IMAGE_POINT) & act
    vtpv_img = float(np.sum(result.weights[img_rows] * result.v[img_rows] ** 2))
    s0 = np.sqrt(vtpv_img / result.redundancy) if result.redundancy > 0 else float("nan")
    w(f"Contribution to vtpv and sigma 0: {vtpv_img:.3e} m^2 {s0 * 1e6:.2f} um")
    w(f"Redundancy : {result.redundancy}")
    w(f"vtpv (all observations) : {result.vtpv:.3e}   sigma 0 a posteriori : {result.sigma0:.3e}")
    w("")
    # -- adjusted unknowns -----------------------------------------------------------------
    pres = point_results(model, result)
    sres = station_results(model, result)
    w("*** Final (adjusted) unknown parameters ***")
    w("")
    _object_point_heading(w, ul)
    counts = {"in": 0, "co": 0, "ch": 0}
    for p, r in pres.items():
        counts[r["type"]] += 1
        given = model.base_model.point_sigma[p]
        w(_point_row(p, r["xyz"] / lu, [f"{v / lu:.1e}" for v in given], r["type"]))
    w("")
    w(_type_counts(counts))
    w("")
    w("Exterior orientations")
    w(RULE)
    for s, r in sres.items():
        st = model.base_model.stations[s]
        f = angle_f(r["type"])
        w("")
        w(f"Station ID : {s}")
        w(f"Type       : {_type_name(r['type'])}")
        w("")
        w(f"{'Param.':<8}{'State':<7}{'Initial':>14}{'Adjusted':>14}{'Change':>12}{'Std.dev.':>10}")
        for k, n in enumerate(r["names"]):
            sc = 1 / lu if k < 3 else f
            fmt = "{:14.3f}{:14.3f}{:12.3f}" if k < 3 else "{:14.5f}{:14.5f}{:12.5f}"
            w(f"{n:<8}{_state(r['states'][k]):<7}" + fmt.format(r["initial"][k] * sc, r["values"][k] * sc,
                                                               (r["values"][k] - r["initial"][k]) * sc)
              + f"{st.file_sigmas()[k]:10.1e}")
        w("")
        w("Rotation matrix:")
        w(_matrix(r["R"]))
    w("")
    cres = correction_results(model, result)
    _corrections_adjusted(w, cres, lsp, final=True)
    # -- control and check points ----------------------------------------------------------
    cr = control_residuals(model, result)
    w("Control point residuals")
    w(RULE)
    w(f"{'Point ID':>10} {'X/' + ul:>12} {'Y/' + ul:>12} {'Z/' + ul:>10} {'vX/' + ul:>8} {'vY/' + ul:>8} "
      f"{'vZ/' + ul:>8}")
    for p in model.base_model.point_ids:
        if model.base_model.point_type(p) != "co":
            continue
        d = cr["points"].get(p, [None, None, None])
        xyz = model.base_model.point_given[p] / lu
        w(f"{p:>10} {xyz[0]:12.3f} {xyz[1]:12.3f} {xyz[2]:10.3f} " +
          " ".join(f"{v / lu:8.3f}" if v is not None else f"{'---':>8}" for v in d))
    w("")
    w(_summary_block("Std. dev. from control point residuals", cr["summary"], "v", ul, lu, "residuals"))
    w("")
    _orientation_residuals(w, orientation_residuals(model, result), lsp, model)
    ca = check_point_analysis(model, result)
    w("Check point analysis")
    w(RULE)
    w(f"{'Point ID':>10} {'X-new/' + ul:>12} {'Y-new/' + ul:>12} {'Z-new/' + ul:>10} {'DX/' + ul:>8} "
      f"{'DY/' + ul:>8} {'DZ/' + ul:>8}")
    for p, d in ca["points"].items():
        xyz = pres[p]["xyz"] / lu
        w(f"{p:>10} {xyz[0]:12.3f} {xyz[1]:12.3f} {xyz[2]:10.3f} " +
          " ".join(f"{v / lu:8.3f}" if v is not None else f"{'---':>8}" for v in d))
    w("")
    w("Summary of check point analysis")
    w("Empirical accuracy in object space.")
    w(_summary_block(None, ca["summary"], "D", ul, lu, "differences"))
    w("")
    # -- precision -------------------------------------------------------------------------
    w("*** Precision from Qxx and Sigma 0 a posteriori ***")
    w("")
    w("Object point coordinates")
    w(RULE)
    w(_point_header(ul))
    for p, r in pres.items():
        sg = [f"{v / lu:.3f}" if model.base_model.point_state[p][k] != "fixed" else f"{model.base_model.point_sigma[p][k] / lu:.1e}"
              for k, v in enumerate(r["sigmas"])]
        w(_point_row(p, r["xyz"] / lu, sg, r["type"]))
    w("")
    w("Average precision of object coords.")
    w(RULE)
    w("Derived from std. dev. of coordinates of non-control points.")
    free = [r["sigmas"] for p, r in pres.items() if r["type"] != "co"]
    arr = np.array(free) / lu if free else np.zeros((0, 3))
    w(f"{'':24}{'sX/' + ul:>8} {'sY/' + ul:>8} {'sZ/' + ul:>8}")
    w("Number of std. devs.  : " + " ".join(f"{len(arr):8d}" for _ in range(3)))
    if len(arr):
        w("Maximum of std. devs. : " + " ".join(f"{v:8.3f}" for v in arr.max(axis=0)))
        # seed 000 eq. 13.2: the quadratic mean of the standard deviations
        w("Average of std. devs. : " + " ".join(f"{v:8.3f}" for v in np.sqrt(np.mean(arr ** 2, axis=0))))
    w("")
    w("Exterior orientations")
    w(RULE)
    for s, r in sres.items():
        f = angle_f(r["type"])
        w("")
        w(f"Station ID : {s}")
        w(f"Exposure time : {model.base_model.stations[s].time or 0.0:.4f} s")
        w(f"Type       : {_type_name(r['type'])}")
        w("")
        w(f"{'Param.':<8}{'State':<7}{'Value':>14}{'Std.dev.':>12}")
        for k, n in enumerate(r["names"]):
            sc = 1 / lu if k < 3 else f
            if k < 3:
                w(f"{n:<8}{_state(r['states'][k]):<7}{r['values'][k] * sc:14.3f}{r['sigmas'][k] * sc:12.3f}")
            else:
                w(f"{n:<8}{_state(r['states'][k]):<7}{r['values'][k] * sc:14.5f}{r['sigmas'][k] * sc:12.5f}")
        w("")
        w("Rotation matrix:")
        w(_matrix(r["R"]))
    aps = additional_parameters(model, result)
    if aps:
        w("")
        w("Additional parameters")
        w(RULE)
        w(f"t-test: |t| > {lsp.t_quantile:.2f} significant")
        w(f"{'Set':>10} {'Param.':>7} {'Value':>14} {'Std.dev.':>12} {'t':>8}  State")
        for a in aps:
            t = "---" if a["t"] is None else f"{a['t']:8.2f}"
            w(f"{a['set']:>10} {a['parameter']:>7} {a['value']:14.6e} {a['sigma']:12.4e} {t:>8}  {a['state']}")
    _corrections_adjusted(w, cres, lsp, final=False)
    if case.correlations:
        cor = correlations(model, result)
        w("")
        w(f"Correlation coefficients |r| > {lsp.ccoef_lim:.2f}")
        w(RULE)
        for c in cor:
            w(f"{c['a']:>28} {c['b']:>28} {c['r']:8.3f}")
        if not cor:
            w("none")
    w("")
    w("*** Processing completed ***")
    return "\n".join(out) + "\n"


def _matrix(r):
    return "\n".join("  " + "  ".join(f"{v:10.7f}" for v in row) for row in r)


def _object_point_heading(w, ul) -> None:
    """The heading of DGAP's object point tables (input and adjusted)."""
    w("Object point coordinates")
    w(RULE)
    w("Object point type:")
    w("in=intersection, co=control point, ch=check point")
    w("")
    w(_point_header(ul))


def _point_header(ul):
    return (f"{'Point ID':>10} {'X/' + ul:>12} {'Y/' + ul:>12} {'Z/' + ul:>10} {'sX/' + ul:>8} {'sY/' + ul:>8} "
            f"{'sZ/' + ul:>8}")


def _point_row(p, xyz, sig, typ):
    return f"{p:>10} {xyz[0]:12.3f} {xyz[1]:12.3f} {xyz[2]:10.3f} {sig[0]:>8} {sig[1]:>8} {sig[2]:>8}  {typ}"


def _type_counts(c):
    return ("Number of object points with type\n"
            f"intersection : {c['in']}\ncontrol      : {c['co']}\ncheck        : {c['ch']}\n"
            f"total        : {sum(c.values())}")


def _summary_block(title, s, prefix, ul, lu, what):
    lines = [title] if title else []
    lines.append(f"{'':30}{prefix + 'X/' + ul:>8} {prefix + 'Y/' + ul:>8} {prefix + 'Z/' + ul:>8}")
    lines.append(f"{'Number of ' + what:<28}: " + " ".join(f"{s[c]['n']:8d}" for c in "XYZ"))
    lines.append(f"{'Maximum of abs. ' + what:<28}: " + " ".join(f"{s[c]['max_abs'] / lu:8.3f}" for c in "XYZ"))
    lines.append(f"{'Average of ' + what:<28}: " + " ".join(f"{s[c]['mean'] / lu:8.3f}" for c in "XYZ"))
    lines.append(f"{'RMS of ' + what:<28}: " + " ".join(f"{s[c]['rms'] / lu:8.3f}" for c in "XYZ"))
    return "\n".join(lines)


# -- GNSS/IMU: corrections and observed orientations (seed 000 ch. 12) -------------------------
def _cor_unit(kind, lsp):
    """Unit factor and name of correction coefficients (per s^j): unit_objc or unit_angle."""
    if kind == "position":
        return 1.0 / LENGTH_UNITS[lsp.unit_objc], lsp.unit_objc
    return 1.0 / ANGLE_UNITS[lsp.unit_angle], lsp.unit_angle


def _per_s(j: int) -> str:
    return "" if j == 0 else "/s" if j == 1 else f"/s^{j}"


def _corrections_input(w, case, lsp) -> None:
    for title, pool in (("Position corrections", case.position_corrections),
                        ("Attitude corrections", case.attitude_corrections)):
        if not pool:
            continue
        w(title)
        w(RULE)
        for c in pool:
            f, unit = _cor_unit(c.kind, lsp)
            w("")
            w(f"{c.kind.capitalize()} correction ID : {c.id}")
            w(f"Images           : {len(c.images)} ({' '.join(c.images[:8])}{' ...' if len(c.images) > 8 else ''})")
            w(f"Number of coeffs : {c.degree + 1} (degree {c.degree}) per component")
            w("")
            w(f"{'Param.':<12}{'State':<7}{'Value':>14}{'Std.dev.':>12}  Unit")
            for n, v, sg, j in zip(c.names, c.values.ravel(), c.sigmas.ravel(),
                                   np.tile(np.arange(c.degree + 1), 3)):
                w(f"{n:<12}{_state(lsp.state(sg)):<7}{v * f:14.6e}{sg:12.1e}  {unit}{_per_s(j)}")
        w("")


def _corrections_adjusted(w, cres, lsp, final: bool) -> None:
    """The adjusted corrections (``final``: initial, adjusted, change and the given
    sigmas, as DGAP prints the unknowns) or their precision with the t-test (11.10)."""
    for kind, title in (("position", "Position corrections"), ("attitude", "Attitude corrections")):
        mine = [r for r in cres if r["kind"] == kind]
        if not mine:
            continue
        w(title)
        w(RULE)
        if not final:
            w(f"t-test: |t| > {lsp.t_quantile:.2f} significant")
        for r in mine:
            f, unit = _cor_unit(kind, lsp)
            w("")
            w(f"{kind.capitalize()} correction ID : {r['id']}")
            w(f"Images                 : {len(r['images'])}")
            w(f"Reference time t0      : {r['t0']:.4f} s (dt {r['dt'].min():.1f} .. {r['dt'].max():.1f} s)")
            w(f"Degree                 : {r['degree']}")
            w("")
            if final:
                w(f"{'Param.':<12}{'State':<7}{'Initial':>14}{'Adjusted':>14}{'Change':>14}{'Std.dev.':>10}")
            else:
                w(f"{'Param.':<12}{'State':<7}{'Value':>14}{'Std.dev.':>12}{'t':>9}  Significance")
            n1 = r["degree"] + 1
            for k, name in enumerate(r["names"]):
                i, j = divmod(k, n1)
                state = _state(r["states"][i][j])
                v, g, sg = r["values"][i, j] * f, r["given"][i, j] * f, r["sigmas"][i, j] * f
                if final:
                    w(f"{name:<12}{state:<7}{g:14.6e}{v:14.6e}{v - g:14.6e}{r['given_sigmas'][i, j]:10.1e}")
                else:
                    t = r["t"][i, j]
                    tt = f"{t:9.2f}" if np.isfinite(t) else f"{'---':>9}"
                    w(f"{name:<12}{state:<7}{v:14.6e}{sg:12.4e}{tt}  {r['significance'][i][j]}")
            w(f"(unit: {unit}/s^j for coefficient a_j)")
        w("")


def _orientation_residuals(w, rows, lsp, model) -> None:
    """Residuals v = adjusted - observed of the observed projection centres (in
    unit_objc) and attitudes (unit_angle); eliminated ones (weight 0) with their
    discrepancy."""
    lu = LENGTH_UNITS[lsp.unit_objc]
    for part, title in (("position", "Observed projection centre residuals"),
                        ("attitude", "Observed attitude residuals")):
        mine = [r for r in rows if r["part"] == part]
        if not mine:
            continue
        w(title)
        w(RULE)
        f = 1 / lu if part == "position" else None
        unit = lsp.unit_objc if part == "position" else lsp.unit_angle
        w(f"{'Station ID':>10} {'Image':>10} {'time/s':>12}  residuals v/{unit}")
        vs = []
        for r in mine:
            k = f if f is not None else model.base_model.angle_factor(model.base_model.stations[r["station"]].eo_type)
            vals = " ".join(f"{n}={v * k:10.4f}" if part == "position" else f"{n}={v * k:10.6f}"
                            for n, v in zip(r["names"], r["v"]))
            t = f"{r['time']:12.2f}" if r["time"] is not None else f"{'---':>12}"
            note = "" if r["active"] else "  (eliminated: discrepancy)"
            w(f"{r['station']:>10} {r['image']:>10} {t}  {vals}{note}")
            if r["active"]:
                vs.append(np.array(r["v"]) * k)
        if vs and len({len(v) for v in vs}) == 1:
            arr = np.array(vs)
            w(f"RMS of residuals ({len(arr)} in the adjustment): " + " ".join(f"{v:10.4f}" if part == "position" else
                                                                              f"{v:10.6f}"
                                                                              for v in np.sqrt(np.mean(arr ** 2, 0))))
        w("")
