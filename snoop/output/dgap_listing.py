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

from snoop.data.bundle import BundleKind
from snoop.geometry.dgap_tables import ANGLE_UNITS, EO_TYPES, LENGTH_UNITS
from snoop.geometry.rotations import rotation_matrix
from snoop.output.bundle_results import (additional_parameters, adjustment_counts, check_point_analysis,
                                         control_residuals, correction_results, correlations, given_point_type,
                                         image_residuals, iteration_history, orientation_residuals,
                                         point_results, point_type_counts, station_results)

RULE = "=" * 40


def _onoff(v):
    return "on" if v else "off"


def _state(s):
    return {"fixed": "eli", "observed": "obs", "unknown": "unk"}[s]


def _type_name(eo_type):
    return f"EO ({EO_TYPES[eo_type][2]})"


def dgap_listing(model, result) -> str:
    """The listing of ``model`` adjusted to ``result``, DGAP's sections in DGAP's order
    (module doc)."""
    return _Listing(model, result).text()


class _Listing:
    """The sections of one listing, each a method that writes its lines (``w``), with
    what they share: the model's base (stations, points), the case, the .lsp and its
    object unit (``ul``, ``lu`` metres per unit) and the counts of the adjustment."""

    def __init__(self, model, result):
        self.model, self.result = model, result
        self.base = model.base_model
        self.case, self.lsp = self.base.case, self.base.lsp
        self.pr = self.case.pr
        self.lu = LENGTH_UNITS[self.lsp.unit_objc]
        self.ul = self.lsp.unit_objc
        self.out = []
        self.w = self.out.append
        self.counts = adjustment_counts(model, result)

    def text(self) -> str:
        self.w(f"snoop bundle adjustment (DGAP project {self.case.cfg_path})")
        self.w("")
        self.input_data()
        self.print_options()
        self.least_squares_options()
        self.images()
        self.cameras()
        self.given_points()
        self.given_stations()
        _corrections_input(self.w, self.case, self.lsp)
        self.approximations()
        self.clean_up()
        self.time_interval()
        self.data_defined()
        self.redundancy()
        self.iterations()
        self.residuals_of_image_coordinates()
        points = point_results(self.model, self.result)
        self.adjusted_points(points)
        stations = station_results(self.model, self.result)
        self.adjusted_stations(stations)
        corrections = correction_results(self.model, self.result)
        _corrections_adjusted(self.w, corrections, self.lsp, final=True)
        self.control_points()
        _orientation_residuals(self.w, orientation_residuals(self.model, self.result), self.lsp, self.model)
        self.check_points(points)
        self.precision_of_points(points)
        self.precision_of_stations(stations)
        self.additional_parameter_tests()
        _corrections_adjusted(self.w, corrections, self.lsp, final=False)
        self.correlation_coefficients()
        self.w("")
        self.w("*** Processing completed ***")
        return "\n".join(self.out) + "\n"

    def angle_factor(self, eo_type):
        return self.base.angle_factor(eo_type)

    # -- input ----------------------------------------------------------------------
    def input_data(self):
        w, case = self.w, self.case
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

    def print_options(self):
        w, pr = self.w, self.pr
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

    def least_squares_options(self):
        w, lsp = self.w, self.lsp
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

    def images(self):
        w, case = self.w, self.case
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
            if self.pr.print_image_coords and pts:
                w("")
                w(f"{'ID':>10} {'x/mm':>10} {'y/mm':>10} {'sx/mm':>8} {'sy/mm':>8}")
                for ip in pts:
                    w(f"{ip.point:>10} {ip.x * 1e3:10.4f} {ip.y * 1e3:10.4f} {ip.sx * 1e3:8.4f} {ip.sy * 1e3:8.4f}"
                      + ("   (removed)" if ip.removed else ""))
        w("")

    def cameras(self):
        w = self.w
        w("Cameras")
        w(RULE)
        for c in self.case.cameras.values():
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

    def given_points(self):
        w, lu = self.w, self.lu
        psig = self.case.point_sigmas()
        _object_point_heading(w, self.ul)
        types = {}
        for p, pt in self.case.points.items():
            s, checks = psig[p]
            types[p] = given_point_type(s, checks, self.lsp)
            w(_point_row(p, pt.xyz / lu, [f"{v / lu:.1e}" for v in s], types[p]))
        w("")
        w(_type_counts(point_type_counts(types.values())))
        w("")

    def given_stations(self):
        w, lsp = self.w, self.lsp
        w("Exterior orientations")
        w(RULE)
        for s, st in self.case.stations.items():
            f = self.angle_factor(st.eo_type)
            names = ["Xo", "Yo", "Zo"] + list(EO_TYPES[st.eo_type][1])
            vals = list(st.X0 / self.lu) + list(st.angles * f)
            rows = [(n, _state(lsp.state(sg)), (v, sg)) for n, v, sg in zip(names, vals, st.file_sigmas())]
            _station_table(w, [f"Station ID    : {s}",
                               f"Exposure time : {st.time if st.time is not None else 0.0:.4f} s",
                               f"Type          : {_type_name(st.eo_type)}"],
                           (("Value", 14, "value"), ("Std.dev.", 12, "sigma")), rows,
                           rotation_matrix(st.eo_type, st.angles))
        w("")

    # -- initialisation ------------------------------------------------------------------
    def approximations(self):
        w, lu, ul, base = self.w, self.lu, self.ul, self.base
        w("*** Start initialize adjustment")
        w("")
        if self.case.approximations == "auto":
            w("Automatic approximations (PAT-B: planar similarity block of the images)")
            w(RULE)
            w(f"{'Image':>10} {'scale':>12} {'kappa':>12} {'Xo':>12} {'Yo':>12} {'Zo':>10}")
            for i, rec in base.approximation_info.get("planar", {}).items():
                w(f"{i:>10} {rec['scale']:12.1f} {rec['kappa_rad'] / ANGLE_UNITS[self.lsp.unit_angle]:12.5f} "
                  f"{rec['X0'][0] / lu:12.3f} {rec['X0'][1] / lu:12.3f} {rec['X0'][2] / lu:10.3f}")
            w("")
        w("Calculate object point approximations")
        w(RULE)
        w("(By spatial intersection)")
        inter = base.approximation_info["intersected"]
        if self.pr.print_intersection and inter:
            w(f"{'':>10} {'X/' + ul:>12} {'Y/' + ul:>12} {'Z/' + ul:>10} {'e/' + ul:>8}")
            for p, (v, e) in inter.items():
                w(f"{p:>10} {v[0] / lu:12.3f} {v[1] / lu:12.3f} {v[2] / lu:10.3f} {e / lu:8.3f}")
        w(f"Number of intersection points : {len(inter)}")
        if inter:
            w(f"Total average distance of rays: e_mean = {np.mean([e for _, e in inter.values()]) / lu:.3f} {ul}")
        else:
            w("Total average distance of rays: e_mean = --- m")
        w("")

    def clean_up(self):
        w, case, base = self.w, self.case, self.base
        w("Clean up")
        w("(Remove unused object points, EOs, Apsets, etc.)")
        w("Number of removed ...")
        w(f"- images           : {len(case.images) - len(base.image_ids)}")
        w(f"- cameras          : {len(case.cameras) - len(base.camera_ids)}")
        pts_unused = {case.image_points[k].point for k, _ in base.unused_rays}
        w(f"- object points    : {len(base.removed_points) + len(pts_unused & set(case.points))}")
        w(f"- EOs              : {len([s for s in case.stations if s not in base.station_ids])}")
        w(f"- AP sets          : {len(case.ap_sets) - len(base.ap_sets)}")
        w(f"- Position corr.   : {base.removed_corrections['position']}")
        w(f"- Attitude corr.   : {base.removed_corrections['attitude']}")
        if base.unused_rays:
            w("")
            w("Rays not used (object point with too few rays, no unknowns):")
            for k, why in base.unused_rays:
                ip = case.image_points[k]
                w(f"  image {ip.image} point {ip.point}: {why}")
        w("")

    def time_interval(self):
        w = self.w
        t_min, t_max = self.base.time_interval
        w("Time interval")
        w("")
        w(f"t_min       = {t_min:.4f} s")
        w(f"t_max       = {t_max:.4f} s")
        w(f"duration dt = {t_max - t_min:.4f} s")
        w("")
        w(f"Reference time t0 (= t_min) = {self.base.t0:.4f} s")
        w("")

    def data_defined(self):
        w, base = self.w, self.base
        types = point_type_counts(base.point_type(p) for p in base.point_ids)
        w("Data defined for adjustment")
        w(RULE)
        w(f"Images                    : {len(base.image_ids)}")
        w(f"Cameras                   : {len(base.camera_ids)}")
        w(f"Exterior orientations     : {len(base.station_ids)}")
        w(f"Additional parameter sets : {len(base.ap_sets)}")
        w(f"Position corrections      : {sum(1 for c in base.corrections if c.record.kind == 'position')}")
        w(f"Attitude corrections      : {sum(1 for c in base.corrections if c.record.kind == 'attitude')}")
        w(f"Object points (total)     : {len(base.point_ids)}")
        w(f"Control points            : {types['co']}")
        w(f"Check points              : {types['ch']}")
        w("")

    def redundancy(self):
        w, c = self.w, self.counts
        w("Number of observations, unknowns and redundancy")
        w(RULE)
        w("Observations:")
        w(f"Image point coordinates      : {c.image_points}")
        w(f"Observed object coordinates  : {c.object_coordinates}")
        w(f"Observed EO parameters       : {c.eo_parameters}")
        if self.base.corrections:
            w(f"Observed correction coefs.   : {c.correction_coefficients}")
        w(f"Observed additional params.  : {c.additional_parameters}")
        w(f"Total number of observations : {c.observations}")
        w("")
        w("Unknowns:                      total  thereof")
        w("                                       obs.  eli.")
        for name, k in (("Object point coordinates", "point"), ("Exterior orientations", "eo"),
                        ("Additional parameters", "ap"), ("Position corrections", "pos-cor"),
                        ("Attitude corrections", "att-cor")):
            u = c.unknowns[k]
            w(f"{name:<29}: {u.total:5d} {u.observed:6d} {u.fixed:5d}")
        t = c.total_unknowns
        w(f"{'Total number of unknowns':<29}: {t.total:5d} {t.observed:6d} {t.fixed:5d}")
        w("")
        w(f"Constraints : {c.constraints}")
        w(f"Redundancy  : {self.result.redundancy}")
        w("")

    # -- iterations ----------------------------------------------------------------------
    def iterations(self):
        w, model, result = self.w, self.model, self.result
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
            if self.pr.print_unknowns[1]:
                self.iteration_stations(x_old, x_new)
            self.average_change(dx)
            self.iteration_summary(rec)
        w("")
        if result.converged:
            w("*** Iteration criterion limit has been reached.")
        else:
            w(f"*** NOT CONVERGED: maximum number of iterations ({model.max_iterations}) reached.")
        w("")
        w(f"Number of iterations: {result.iterations}")
        w("")

    def iteration_stations(self, x_old, x_new):
        w, base = self.w, self.base
        eo_old, eo_new = base.full_eo(x_old), base.full_eo(x_new)
        w("Exterior orientations")
        w(RULE)
        for s in base.station_ids:
            st = base.stations[s]
            sigmas = st.file_sigmas()
            rows = []
            for k, n in enumerate(base.eo_names[s]):
                sc = 1 / self.lu if k < 3 else self.angle_factor(st.eo_type)
                rows.append((n, _state(self.lsp.state(sigmas[k])),
                             (eo_old[s][k] * sc, (eo_new[s][k] - eo_old[s][k]) * sc, eo_new[s][k] * sc)))
            _station_table(w, [f"Station ID : {s}", f"Type       : {_type_name(st.eo_type)}"],
                           (("Approx.", 14, "value"), ("Change", 12, "value"), ("Adjusted", 14, "value")),
                           rows, first="Name")
        w("")

    def average_change(self, dx):
        w, pk = self.w, self.model.param_kind
        w("Average change of unknown parameters")
        names = self.model.parameters.name
        pc = (pk == "eo") & np.isin(names, ["Xo", "Yo", "Zo"])
        ro = (pk == "eo") & ~pc
        for label, sel, unit in (("object point coords.", pk == "point", " m"),
                                 ("perspective centre coords.", pc, " m"), ("rotation parameters", ro, ""),
                                 ("geometry parameters", pk == "ap", "")):
            val = f"{np.mean(np.abs(dx[sel])):.3e}{unit}" if sel.any() else "---"
            w(f"- {label:<28}: {val}")
        for label, kind in (("position corrections", "pos-cor"), ("attitude corrections", "att-cor")):
            if np.any(pk == kind):
                w(f"- {label:<28}: {np.mean(np.abs(dx[pk == kind])):.3e}")
        w("")

    def iteration_summary(self, rec):
        w, c = self.w, self.counts
        t = c.total_unknowns
        w(f"Number of observations : {c.observations}")
        w(f"Number of unknowns     : {t.total} (thereof: {t.observed} obs. {t.fixed} elim.)")
        w(f"Number of constraints  : {c.constraints}")
        w(f"Redundancy             : {self.result.redundancy}")
        w(f"vtpv                   : {rec['vtpv']:.2e}")
        w(f"Sigma 0 a posteriori   : {rec['sigma0']:.2e}" if rec["sigma0"] is not None else
          "Sigma 0 a posteriori   : ---")
        if rec["convergence_failed_at"]:
            w("")
            w(f"Convergence check failed at : {rec['convergence_failed_at']}")

    # -- residuals -----------------------------------------------------------------------
    def residuals_of_image_coordinates(self):
        w, lsp, result = self.w, self.lsp, self.result
        res = image_residuals(self.model, result)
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
                    comps = " ".join("XYZ"[k] for k in range(3) if self.base.point_state[p][k] != "unknown")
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
        img_rows = (self.model.observations.kind == BundleKind.IMAGE_POINT) & result.active
        vtpv_img = float(np.sum(result.weights[img_rows] * result.v[img_rows] ** 2))
        s0 = np.sqrt(vtpv_img / result.redundancy) if result.redundancy > 0 else float("nan")
        w(f"Contribution to vtpv and sigma 0: {vtpv_img:.3e} m^2 {s0 * 1e6:.2f} um")
        w(f"Redundancy : {result.redundancy}")
        w(f"vtpv (all observations) : {result.vtpv:.3e}   sigma 0 a posteriori : {result.sigma0:.3e}")
        w("")

    # -- adjusted unknowns -----------------------------------------------------------------
    def adjusted_points(self, pres):
        w, lu = self.w, self.lu
        w("*** Final (adjusted) unknown parameters ***")
        w("")
        _object_point_heading(w, self.ul)
        for p, r in pres.items():
            given = self.base.point_sigma[p]
            w(_point_row(p, r["xyz"] / lu, [f"{v / lu:.1e}" for v in given], r["type"]))
        w("")
        w(_type_counts(point_type_counts(r["type"] for r in pres.values())))
        w("")

    def adjusted_stations(self, sres):
        w = self.w
        w("Exterior orientations")
        w(RULE)
        for s, r in sres.items():
            sigmas = self.base.stations[s].file_sigmas()
            f = self.angle_factor(r["type"])
            rows = []
            for k, n in enumerate(r["names"]):
                sc = 1 / self.lu if k < 3 else f
                rows.append((n, _state(r["states"][k]), (r["initial"][k] * sc, r["values"][k] * sc,
                                                         (r["values"][k] - r["initial"][k]) * sc, sigmas[k])))
            _station_table(w, [f"Station ID : {s}", f"Type       : {_type_name(r['type'])}"],
                           (("Initial", 14, "value"), ("Adjusted", 14, "value"), ("Change", 12, "value"),
                            ("Std.dev.", 10, "sigma")), rows, r["R"])
        w("")

    # -- control and check points ----------------------------------------------------------
    def control_points(self):
        w, lu, ul, base = self.w, self.lu, self.ul, self.base
        cr = control_residuals(self.model, self.result)
        w("Control point residuals")
        w(RULE)
        w(f"{'Point ID':>10} {'X/' + ul:>12} {'Y/' + ul:>12} {'Z/' + ul:>10} {'vX/' + ul:>8} {'vY/' + ul:>8} "
          f"{'vZ/' + ul:>8}")
        for p in base.point_ids:
            if base.point_type(p) != "co":
                continue
            d = cr["points"].get(p, [None, None, None])
            w(_difference_row(p, base.point_given[p] / lu, d, lu))
        w("")
        w(_summary_block("Std. dev. from control point residuals", cr["summary"], "v", ul, lu, "residuals"))
        w("")

    def check_points(self, pres):
        w, lu, ul = self.w, self.lu, self.ul
        ca = check_point_analysis(self.model, self.result)
        w("Check point analysis")
        w(RULE)
        w(f"{'Point ID':>10} {'X-new/' + ul:>12} {'Y-new/' + ul:>12} {'Z-new/' + ul:>10} {'DX/' + ul:>8} "
          f"{'DY/' + ul:>8} {'DZ/' + ul:>8}")
        for p, d in ca["points"].items():
            w(_difference_row(p, pres[p]["xyz"] / lu, d, lu))
        w("")
        w("Summary of check point analysis")
        w("Empirical accuracy in object space.")
        w(_summary_block(None, ca["summary"], "D", ul, lu, "differences"))
        w("")

    # -- precision -------------------------------------------------------------------------
    def precision_of_points(self, pres):
        w, lu, ul, base = self.w, self.lu, self.ul, self.base
        w("*** Precision from Qxx and Sigma 0 a posteriori ***")
        w("")
        w("Object point coordinates")
        w(RULE)
        w(_point_header(ul))
        for p, r in pres.items():
            sg = [f"{v / lu:.3f}" if base.point_state[p][k] != "fixed" else f"{base.point_sigma[p][k] / lu:.1e}"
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

    def precision_of_stations(self, sres):
        w = self.w
        w("Exterior orientations")
        w(RULE)
        for s, r in sres.items():
            f = self.angle_factor(r["type"])
            rows = []
            for k, n in enumerate(r["names"]):
                sc = 1 / self.lu if k < 3 else f
                rows.append((n, _state(r["states"][k]), (r["values"][k] * sc, r["sigmas"][k] * sc)))
            _station_table(w, [f"Station ID : {s}", f"Exposure time : {self.base.stations[s].time or 0.0:.4f} s",
                               f"Type       : {_type_name(r['type'])}"],
                           (("Value", 14, "value"), ("Std.dev.", 12, "value")), rows, r["R"])

    def additional_parameter_tests(self):
        w = self.w
        aps = additional_parameters(self.model, self.result)
        if aps:
            w("")
            w("Additional parameters")
            w(RULE)
            w(f"t-test: |t| > {self.lsp.t_quantile:.2f} significant")
            w(f"{'Set':>10} {'Param.':>7} {'Value':>14} {'Std.dev.':>12} {'t':>8}  State")
            for a in aps:
                t = "---" if a["t"] is None else f"{a['t']:8.2f}"
                w(f"{a['set']:>10} {a['parameter']:>7} {a['value']:14.6e} {a['sigma']:12.4e} {t:>8}  {a['state']}")

    def correlation_coefficients(self):
        w = self.w
        if self.case.correlations:
            cor = correlations(self.model, self.result)
            w("")
            w(f"Correlation coefficients |r| > {self.lsp.ccoef_lim:.2f}")
            w(RULE)
            for c in cor:
                w(f"{c['a']:>28} {c['b']:>28} {c['r']:8.3f}")
            if not cor:
                w("none")


def _station_table(w, head, columns, rows, matrix=None, first="Param.") -> None:
    """One station of an EO table: the ``head`` lines, the parameter column ``first``
    with the state, the ``columns`` (title, width, kind: ``value`` with 3 decimals for
    Xo, Yo, Zo and 5 for the rotation parameters, ``sigma`` a given sigma as .1e) with a
    row (name, state, values) per parameter, and the rotation ``matrix`` when given."""
    w("")
    for line in head:
        w(line)
    w("")
    w(f"{first:<8}{'State':<7}" + "".join(f"{title:>{width}}" for title, width, _ in columns))
    for k, (name, state, values) in enumerate(rows):
        decimals = 3 if k < 3 else 5
        w(f"{name:<8}{state:<7}" + "".join(f"{v:{width}.1e}" if kind == "sigma" else f"{v:{width}.{decimals}f}"
                                           for v, (_, width, kind) in zip(values, columns)))
    if matrix is not None:
        w("")
        w("Rotation matrix:")
        w(_matrix(matrix))


def _difference_row(p, xyz, d, lu) -> str:
    """A point's coordinates and its three differences (residuals), ``---`` where none."""
    return (f"{p:>10} {xyz[0]:12.3f} {xyz[1]:12.3f} {xyz[2]:10.3f} " +
            " ".join(f"{v / lu:8.3f}" if v is not None else f"{'---':>8}" for v in d))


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
