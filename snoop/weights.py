"""The weights P = sigma0^2 Sigma_ll^-1 of the active observations.

Diagonal for uncorrelated observations (p_i = sigma0^2 / sigma_i^2), a full block for
each correlated cluster (the covariance matrix of a GNSS vector, of a list of
coordinates: ``FunctionalModel.covariance_blocks``). Inactive observations have weight
0; the active rows of a partly inactive cluster get the inverse of their own covariance
sub-block (the marginal distribution of what is left), so eliminating part of a cluster
is exact. ``cofactor_pairs`` gives Q_ll = Sigma_ll / sigma0^2 (all rows, active or
not), the cofactor of the observations themselves.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class Cluster:
    """A correlated cluster: its rows, their covariance (units of the observations
    squared), which rows are active, and the weight block of the active rows."""

    indices: np.ndarray
    covariance: np.ndarray
    active: np.ndarray
    weight: np.ndarray | None        # sigma0^2 inv(C[active, active]); None when no row is active

    @property
    def active_indices(self) -> np.ndarray:
        return self.indices[self.active]


class Weights:
    def __init__(self, sigma: np.ndarray, active: np.ndarray, sigma0: float, covariance_blocks=()):
        self.sigma0 = sigma0
        self.nominal = sigma0 ** 2 / sigma ** 2
        self.diagonal = np.where(active, self.nominal, 0.0)
        n = len(sigma)
        self.cluster_of = np.full(n, -1, np.int64)
        self.clusters = []
        for idx, cov in covariance_blocks:
            idx = np.asarray(idx, np.int64)
            cov = np.asarray(cov, float)
            act = np.asarray(active[idx], bool)
            weight = None
            if act.any():
                weight = sigma0 ** 2 * np.linalg.inv(cov[np.ix_(act, act)])
                self.diagonal[idx[act]] = np.diag(weight)
            self.cluster_of[idx] = len(self.clusters)
            self.clusters.append(Cluster(idx, cov, act, weight))
        self.clustered = self.cluster_of >= 0

    @property
    def correlated(self) -> bool:
        return bool(self.clusters)

    def matrix(self):
        """P: the weight vector when it is diagonal, else a sparse matrix."""
        if not self.correlated:
            return self.diagonal
        rows, cols, vals = [np.flatnonzero(~self.clustered)], [np.flatnonzero(~self.clustered)], []
        vals.append(self.diagonal[rows[0]])
        for c in self.clusters:
            if c.weight is None:
                continue
            ia = c.active_indices
            rows.append(np.repeat(ia, len(ia)))
            cols.append(np.tile(ia, len(ia)))
            vals.append(c.weight.ravel())
        n = len(self.diagonal)
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))

    def times(self, v: np.ndarray) -> np.ndarray:
        """P v."""
        if not self.correlated:
            return self.diagonal * v
        out = np.where(self.clustered, 0.0, self.diagonal * v)
        for c in self.clusters:
            if c.weight is not None:
                ia = c.active_indices
                out[ia] = c.weight @ v[ia]
        return out

    def quadratic(self, v: np.ndarray) -> float:
        """v' P v."""
        if not self.correlated:
            return float(np.sum(self.diagonal * v ** 2))
        return float(v @ self.times(v))

    def cofactor_pairs(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Q_ll[i, j] = Sigma_ll[i, j] / sigma0^2 for pairs of observations."""
        out = np.where(i == j, 1.0 / self.nominal[i], 0.0)
        if self.correlated:
            same = (self.cluster_of[i] >= 0) & (self.cluster_of[i] == self.cluster_of[j]) & (i != j)
            for k in np.flatnonzero(same):
                c = self.clusters[self.cluster_of[i[k]]]
                a = int(np.searchsorted(c.indices, i[k])) if _sorted(c.indices) else int(
                    np.flatnonzero(c.indices == i[k])[0])
                b = int(np.searchsorted(c.indices, j[k])) if _sorted(c.indices) else int(
                    np.flatnonzero(c.indices == j[k])[0])
                out[k] = c.covariance[a, b] / self.sigma0 ** 2
        return out


def _sorted(a: np.ndarray) -> bool:
    return bool(np.all(a[1:] > a[:-1]))
