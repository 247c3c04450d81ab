"""Test helpers for the geodetic networks: where the cases are, reading a case, and a
small *dense* reference least-squares adjustment (full weight matrix
P = sigma0^2 C^-1 with the clusters' covariance blocks, datum constraints as exact
conditions), independent of snoop's sparse adjuster."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from gama_output import read_gama_adjustment
from snoop.io.gama import read_gama
from snoop.models.network import NetworkModel

NETWORKS = Path(__file__).resolve().parents[1].parent / "shared" / "cases" / "networks"

CASES = {
    "ghilani-12-6-levelling": "Ghilani12_6_Height_fix",
    "niemeier-fix1": ("niemeier-levelling-free", "Niemeier_Height_fix1"),
    "niemeier-free": ("niemeier-levelling-free", "Niemeier_Height_free"),
    "gama-local": "gama-local",
    "benning83": ("benning83-distancedirection-fix", "Benning83_DistanceDirection_fix"),
    "carosio": ("carosio-distancedirection-fix", "Carosio_DistanceDirection_fix"),
    "wolf-free": ("wolf-distancedirectionangle-free", "Wolf_DistanceDirectionAngle_free"),
    "ghilani16-1-traverse": "Ghilani16_1_Traverse",
    "baumann-3d": ("baumann-3d-free-station", "Baumann23_3_4_fix"),
    "wolf-3d": ("wolf-3d-distanceverticalangle-fix", "Wolf_3D_DistanceVerticalAngle_fix"),
    "ghilani-gnss": ("ghilani-gnss-baselines", "Ghilani_GNSS_Baselines"),
}
for _k, _v in list(CASES.items()):
    if isinstance(_v, str):
        CASES[_k] = (_k, _v)


def case_paths(name):
    folder, stem = CASES[name]
    gkf = NETWORKS / folder / f"{stem}.gkf"
    if not gkf.exists():
        pytest.skip(f"network case {name!r} not found: {gkf} (the shared networks of GNU Gama's tests "
                    f"are expected in ../shared/cases/networks next to the repository)")
    return gkf, gkf.with_suffix(".xml")


def load(name):
    gkf, out = case_paths(name)
    net = read_gama(gkf)
    return net, NetworkModel(net), read_gama_adjustment(out)


@dataclass
class Dense:
    x: np.ndarray          # parameters after the step (linearisation point + dx)
    v: np.ndarray          # linearised residuals A dx - l of the real rows (internal units)
    vtpv: float
    f: int
    sigma0: float
    qvv: np.ndarray        # full Qvv of the real rows (internal units^2, per unit weight)
    p: np.ndarray          # full weight matrix of the real rows
    r: np.ndarray          # textbook redundancy numbers diag(Qvv P)


def dense_adjustment(model: NetworkModel, x_lin=None, correlated=True, iterations=1) -> Dense:
    """Least squares with the full weight matrix P = s0^2 C^-1 (C block diagonal from
    ``model.covariance_blocks`` when ``correlated``, else diagonal), linearised at
    ``x_lin`` (default: the model's initial values) and iterated ``iterations`` times;
    the datum constraint rows are exact conditions on the step (E' dx = E'(x_S0 - x_S))."""
    obs = model.observations
    s0 = model.sigma0_apriori
    real = np.setdiff1d(np.arange(len(obs)), model.constraint_rows)
    cov = np.diag(obs.sigma[real] ** 2)
    if correlated:
        pos = {r: k for k, r in enumerate(real)}
        for rows, c in model.covariance_blocks:
            idx = [pos[r] for r in rows]
            cov[np.ix_(idx, idx)] = c
    p = s0 ** 2 * np.linalg.inv(cov)
    x = np.array(model.parameters.initial if x_lin is None else x_lin, float)
    u = len(x)
    for _ in range(iterations):
        f, jac = model.evaluate(x)
        a = jac.toarray()
        ar, l = a[real], (obs.observed - f)[real]
        n = ar.T @ p @ ar
        rhs = ar.T @ p @ l
        c = model.constraint_rows
        if len(c):
            e = a[c]
            k = len(c)
            big = np.block([[n, e.T], [e, np.zeros((k, k))]])
            sol = np.linalg.solve(big, np.concatenate([rhs, (obs.observed - f)[c]]))
            dx = sol[:u]
            qxx = np.linalg.inv(big)[:u, :u]
        else:
            dx = np.linalg.solve(n, rhs)
            qxx = np.linalg.inv(n)
        x = x + dx
    v = ar @ dx - l
    vtpv = float(v @ p @ v)
    dof = len(real) - u + len(model.constraint_rows)
    qvv = np.linalg.inv(p) - ar @ qxx @ ar.T
    return Dense(x=x, v=v, vtpv=vtpv, f=dof, sigma0=np.sqrt(vtpv / dof), qvv=qvv, p=p,
                 r=np.diag(qvv @ p))


def gama_linearisation_point(model: NetworkModel, gama) -> np.ndarray:
    """The model's parameter vector at gama-local's printed approximate coordinates (its
    last linearisation point); orientations as the model has them (directions are linear
    in the orientation, so its start value does not change the linearised step)."""
    x = model.parameters.initial.copy()
    for pid, d in gama.approximate.items():
        i = model.point_index[pid]
        for comp, val in d.items():
            j = model.coordinate_parameter[i, "xyz".index(comp)]
            if j >= 0:
                x[j] = val
    return x
