"""Variance components (``--variance-components``): the table and the JSON record,
read from a :class:`snoop.variance.VarianceComponents`."""
from __future__ import annotations

from rich.table import Table

from snoop.output.format import fmt as _f


def variance_table(vc, title: str = "variance components") -> Table:
    """One row per observation group: its size, redundancy, the estimated factor on its
    a priori sigmas with the factor's standard deviation."""
    t = Table(title=f"{title} (Foerstner, {'converged' if vc.converged else 'NOT converged'} after "
                    f"{vc.iterations} iteration(s); factor on the a priori sigmas)")
    for col in ("group", "n", "r", "factor", "sigma", "a priori sigma (median)", "estimated sigma"):
        t.add_column(col, justify="left" if col == "group" else "right")
    for c in vc.components:
        t.add_row(c.group, str(c.observations), _f(c.redundancy, 1),
                  _f(c.factor, 4) if c.estimable else "- (r too small)", _f(c.sigma, 4),
                  f"{c.prior_sigma:.4g}", f"{c.factor * c.prior_sigma:.4g}" if c.estimable else "-")
    return t


def variance_record(vc) -> dict:
    """``final.variance_components`` of the JSON document."""
    return {"method": "foerstner", "iterations": vc.iterations, "converged": vc.converged,
            "sigma0": vc.result.sigma0,
            "groups": [{"group": c.group, "observations": c.observations, "redundancy": c.redundancy,
                        "vtpv": c.vtpv, "factor": c.factor, "sigma": c.sigma, "estimable": c.estimable,
                        "prior_sigma": c.prior_sigma} for c in vc.components]}
