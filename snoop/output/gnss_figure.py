"""The drift of a GNSS/IMU-supported block against time (seed 000 ch. 12): per
component, every correction polynomial dXo(t) (da(t)) of the clean solution with its
1-sigma band, and at every exposure the drift its observation shows: the camera's
adjusted position minus the GNSS position, dXo(t_i) + v_i (attitudes the same with the
IMU angles). Eliminated observations (weight 0) are marked: their discrepancy is the
blunder plus the drift. matplotlib is imported only when a figure is drawn (the
optional extra "report")."""
from __future__ import annotations

import numpy as np

from snoop.geometry.dgap_tables import ANGLE_UNITS, LENGTH_UNITS
from snoop.output.bundle_results import correction_results, orientation_residuals

DRIFT_CAPTION = {
    "position": "GNSS drift per correction (usually a strip) against the time since t0: lines the adjusted "
                "position-correction polynomials dXo(t) with their 1-sigma band, dots the drift each GNSS "
                "observation shows (adjusted camera position minus GNSS position, dXo(t_i) + v_i), red crosses "
                "the eliminated projection centres (weight 0).",
    "attitude": "IMU drift per correction against the time since t0: lines the adjusted attitude-correction "
                "polynomials da(t) with their 1-sigma band, dots the drift each IMU attitude shows "
                "(da(t_i) + v_i), red crosses the eliminated attitudes (weight 0).",
}
RED = "#c0392b"
SAMPLES = 60


def drift_figures(model, result) -> list:
    """[(file name, "position" | "attitude", Figure)] for the corrections of the block
    (none without corrections)."""
    cres = correction_results(model, result)
    if not cres:
        return []
    from matplotlib.figure import Figure

    observed = {(r["station"], r["part"]): r for r in orientation_residuals(model, result)}
    s0 = result.sigma0_or_prior
    out = []
    for kind in ("position", "attitude"):
        mine = [r for r in cres if r["kind"] == kind]
        if not mine:
            continue
        if kind == "position":
            factor, unit = 1.0 / LENGTH_UNITS[model.base_model.lsp.unit_objc], model.base_model.lsp.unit_objc
        else:
            factor, unit = 1.0 / ANGLE_UNITS[model.base_model.lsp.unit_angle], model.base_model.lsp.unit_angle
        fig = Figure(figsize=(7.5, 6.4))
        axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
        for n, r in enumerate(mine):
            colour = f"C{n % 10}"
            n1 = r["degree"] + 1
            dt = np.linspace(r["dt"].min(), r["dt"].max(), SAMPLES)
            powers = dt[:, None] ** np.arange(n1)[None, :]
            for i, ax in enumerate(axes):
                curve = powers @ r["values"][i]
                idx = r["index"][i]
                free = idx >= 0
                band = np.zeros(len(dt))
                if free.any():
                    q = result.qxx_block(idx[free])
                    band = s0 * np.sqrt(np.maximum(np.einsum("tj,jk,tk->t", powers[:, free], q, powers[:, free]), 0))
                ax.plot(dt, curve * factor, "-", color=colour, lw=1.4, label=r["id"] if i == 0 else None)
                ax.fill_between(dt, (curve - band) * factor, (curve + band) * factor, color=colour, alpha=0.15, lw=0)
                for s, t in zip(r["stations"], r["dt"]):
                    rec = observed.get((s, kind))
                    name = r["components"][i] if kind == "attitude" else ("Xo", "Yo", "Zo")[i]
                    if rec is None or name not in rec["names"]:
                        continue
                    v = rec["v"][rec["names"].index(name)]
                    y = (np.polyval(r["values"][i][::-1], t) + v) * factor
                    if rec["active"]:
                        ax.plot([t], [y], ".", color=colour, ms=5)
                    else:
                        ax.plot([t], [y], "x", color=RED, ms=8, mew=2)
        for i, ax in enumerate(axes):
            comp = ("X", "Y", "Z")[i] if kind == "position" else "/".join(sorted({r["components"][i] for r in mine}))
            ax.set_ylabel(f"d{comp} [{unit}]", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.2)
        axes[-1].set_xlabel(f"time since t0 = {model.base_model.t0:.3f} s [s]", fontsize=8)
        axes[0].set_title(f"{kind} corrections against time", fontsize=10)
        axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        out.append((f"drift-{kind}.png", kind, fig))
    return out
