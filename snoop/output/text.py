"""The terminal tables of one adjustment (``snoop adjust``): the overview and the worst
observations by |w|."""
from __future__ import annotations

import io

import numpy as np
from rich.console import Console
from rich.table import Table

from snoop.numbers import sigma0_ratio, sigma0_text
from snoop.output.format import ScaledColumns, sigma0_scale
from snoop.output.format import fmt as _fmt
from snoop.screening.result import format_factor, sigma_factor
from snoop.statistics import POORLY_CONTROLLED, BMethod, global_test, normal_critical, observation_statistics


def flag_legend(crit: float, alpha0: float) -> str:
    """What the flag column of the worst observations says."""
    return (f"flag: ! |w| above the critical value {crit:.2f} (alpha0 {alpha0:g}); r<{POORLY_CONTROLLED:g} poorly "
            f"controlled (an error there barely shows in v); (weight 0) after a name: the observation is left "
            f"out, v is its discrepancy")


def adjustment_tables(result, bmethod: BMethod = BMethod(), worst: int = 10, alpha_global: float = 0.05):
    """Rich renderables: the overview and the worst observations by |w| (sigma0 in the
    case's unit, :func:`snoop.output.format.sigma0_scale`; a legend of the flag column
    under the table)."""
    gt = global_test(result.vtpv, result.sigma0_prior, result.redundancy, alpha_global)
    scale = sigma0_scale(result.model)
    head = Table(show_header=False, box=None, pad_edge=False)
    head.add_row("observations n", str(result.n))
    head.add_row("unknowns u", str(result.u))
    head.add_row("redundancy f", str(result.redundancy))
    head.add_row("sigma0 a priori", sigma0_text(result.sigma0_prior, scale, ".6g"))
    head.add_row("sigma0 a posteriori", sigma0_text(result.sigma0, scale, ".6g"))
    ratio = sigma0_ratio(result.sigma0, result.sigma0_prior)
    if ratio is not None:
        head.add_row("sigma0 / a priori", f"{ratio:.6g}")
    head.add_row("vtPv", f"{result.vtpv:.6g}")
    head.add_row("global test", f"T = {gt['statistic']:.4g} vs chi2({result.redundancy}, {1 - alpha_global:.2f}) = "
                                f"{gt['critical']:.4g}: {'passed' if gt['passed'] else 'REJECTED'}")
    if not gt["passed"] and result.redundancy > 0:
        head.add_row("", f"gross errors (snoop screen), or a priori sigmas too optimistic by a factor of "
                         f"{format_factor(sigma_factor(gt))} (--variance-components)")
    if len(result.parts) > 1:
        head.add_row("parts", f"{len(result.parts)} unconnected parts, adjusted separately: " + "; ".join(
            f"part {p.index + 1}: n {p.n}, u {p.u}, f {p.redundancy}, sigma0 {_fmt(p.sigma0)}"
            for p in result.parts))
    if not result.converged:
        head.add_row("convergence", f"NOT converged after {result.iterations} iterations")
    st = observation_statistics(result, bmethod)
    obs = result.observations
    weak = np.flatnonzero(result.active & (st.redundancy_numbers < POORLY_CONTROLLED))
    if len(weak):
        order_weak = weak[np.argsort(st.redundancy_numbers[weak])]
        shown = ", ".join(f"{obs.label(i)} ({st.redundancy_numbers[i]:.3f})" for i in order_weak[:8])
        more = f" and {len(weak) - 8} more" if len(weak) > 8 else ""
        head.add_row(f"poorly controlled (r < {POORLY_CONTROLLED})",
                     f"{len(weak)} observations: {shown}{more}; errors there barely show in the residuals")
    crit = normal_critical(bmethod.alpha0)
    table = Table(title=f"worst {worst} observations by |w| (critical {crit:.2f} at alpha0 {bmethod.alpha0:g})",
                  caption=flag_legend(crit, bmethod.alpha0), caption_justify="left")
    order = np.argsort(-np.nan_to_num(np.abs(st.w), nan=-1))[:worst]
    sc = ScaledColumns(result.model, [obs.kind[i] for i in order])
    for col in ("observation", "v", "r", "w", "tau", "nabla", "MDB", "flag"):
        label = sc.header(col) if col in ("v", "nabla", "MDB") else col
        table.add_column(label, justify="left" if col == "observation" else "right")
    for i in order:
        flag = "!" if abs(st.w[i]) > crit else ""
        if st.redundancy_numbers[i] < POORLY_CONTROLLED:
            flag += f" r<{POORLY_CONTROLLED:g}"
        kind = obs.kind[i]
        table.add_row(obs.label(i) + ("" if result.active[i] else " (weight 0)"), sc.value(kind, result.v[i]),
                      _fmt(st.redundancy_numbers[i], 2), _fmt(st.w[i], 2), _fmt(st.tau[i], 2),
                      sc.value(kind, st.nabla[i]), sc.value(kind, st.mdb[i]), flag)
    return head, table


def adjustment_summary(result, bmethod: BMethod = BMethod(), worst: int = 10) -> str:
    buf = io.StringIO()
    console = Console(file=buf, width=120, force_terminal=False)
    for item in adjustment_tables(result, bmethod, worst):
        console.print(item)
    return buf.getvalue()
