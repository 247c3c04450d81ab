"""The weight edits made since a base factorisation, as low-rank updates of its normal
equations (:class:`LowRankState`; the engine that drives them is
:class:`snoop.screening.fast.FastEngine`).

A *base* factorisation of N_0 = A_0' P_0 A_0 (and its selected inverse) is made at x_0;
every later weight edit of k rows (elimination: the weight goes to 0; putting back: it
returns) is a rank-k change N = N_0 + A_R' dP_R A_R on the set R of rows whose weights
differ from the base. With Z_0 = Qxx_0 A_R' and H_0 = A_R Qxx_0 A_R':

    Qxx = Qxx_0 - Z_0 dP (I + H_0 dP)^-1 Z_0'        (Woodbury; k solves with the factor)

The reduced part of Z_0, Y_R = (Qxx_0 A_R')_r = S_0^-1 T_R' (u_r x |R|, S_0 the reduced
normals), is kept: the columns of the rows an edit adds follow from their current
columns, Z_0 = Z + Z_0R K (A_R Z_0), with no solve. So a solve costs one solve with the
base factor and a product with Y_R (the point unknowns by back-substitution), and the
step of one edit of rows k
(Z = Qxx A_k', H = A_k Z, v_k their residuals) is

    x  <- x - Z (I + dP H)^-1 dP v_k
    h  <- h - rowwise((A Z) M (A Z)'),  M = dP (I + H dP)^-1       (all hat values)

and the same for the hat values h_ij of the pairs inside every test unit and correlated
cluster (the pair table, made from the base before the first edit). The columns
Qxx A_i' of the rows asked for are kept until the next edit (CACHED_ENTRIES): the
correlations of a run's candidates and the edit of the same rows share them. All of it
keeps the base Jacobian A_0; an edit that would make the normal equations singular
(SINGULAR) is refused.
"""
from __future__ import annotations

import weakref
from dataclasses import replace
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from snoop.adjustment import AdjustmentResult, dense_weights
from snoop.errors import DatumDefect
from snoop.problem import IndexGroups
from snoop.weights import Weights

SINGULAR = 1e-9             # an edit whose (I + H dP) has a smaller singular value changes the rank
CACHED_ENTRIES = 12_000_000  # columns Qxx A_i' kept between edits: at most this many numbers (96 MB)
HAT_CHUNK = 2_000_000       # the hat values' update goes through A Z in chunks of this many numbers


def _rowwise(a: np.ndarray, m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a_i M b_i' for every row i (n x k, k x k, n x k): one matrix product, then rowwise
    sums (a three-operand einsum loops over k^2 per row)."""
    return np.einsum("ik,ik->i", a @ m, b)


class PairStructure:
    """The row pairs (i < j) inside a test unit or a correlated cluster of ``model``,
    whose hat values h_ij the group tests need: ``i``, ``j`` and their sorted keys
    ``keys`` = i n + j (n rows). They depend on the model only; made on first use."""

    def __init__(self, model):
        self.model = model

    @property
    def keys(self) -> np.ndarray:
        return self._table[0]

    @property
    def i(self) -> np.ndarray:
        return self._table[1]

    @property
    def j(self) -> np.ndarray:
        return self._table[2]

    @cached_property
    def _table(self) -> tuple:
        obs = self.model.observations
        tu = obs.test_unit
        order = np.argsort(tu, kind="stable")
        starts = np.concatenate([[0], np.flatnonzero(np.diff(tu[order])) + 1, [len(order)]])
        units = IndexGroups(order, starts)
        sizes = units.sizes
        ii, jj = [], []
        for b in np.unique(sizes[sizes > 1]):
            idx = units.padded(np.flatnonzero(sizes == b), int(b))
            ii.append(np.repeat(idx, b, axis=1).ravel())
            jj.append(np.tile(idx, (1, b)).ravel())
        for idx, _ in self.model.covariance_blocks:
            idx = np.asarray(idx, np.int64)
            ii.append(np.repeat(idx, len(idx)))
            jj.append(np.tile(idx, len(idx)))
        n = len(obs)
        i = np.concatenate(ii) if ii else np.zeros(0, np.int64)
        j = np.concatenate(jj) if jj else np.zeros(0, np.int64)
        upper = i < j                         # h is symmetric, and h_ii is the hat diagonal
        i, j = i[upper], j[upper]
        keys, first = np.unique(i * n + j, return_index=True)
        return keys, i[first], j[first]


class LowRankState:
    """The weight edits made since the base adjustment ``base`` (module doc), and the
    solves, hat values and columns of the normal equations with them. ``pairs``: the
    pair table's structure (of the base's model). Everything in the units of the base:
    unknowns as its parameters, weights as its (P = sigma0^2 / sigma^2), hat values h_ij
    = a_i Qxx a_j' with the base Jacobian.

    State (R the rows whose weights differ from the base): ``rows`` (R, in the order
    they were added), ``a_rows`` (A_R), ``dp`` (P - P_0 on R), ``h0_rr`` (A_R Qxx_0
    A_R'), ``k_r`` (dP (I + H_0 dP)^-1), ``y_blocks`` (Y_R by the edit that added them),
    ``h`` (the hat diagonal of every row), ``pair_h`` (the pair table's hat values; None
    until the first edit)."""

    def __init__(self, base: AdjustmentResult, pairs: PairStructure):
        self.base = base
        self.jac = base.jacobian
        self.h = base.hat.copy()
        self.pairs = pairs
        self.rows = np.zeros(0, np.int64)
        self.a_rows = sp.csr_matrix((0, self.jac.shape[1]))
        self.dp = np.zeros((0, 0))
        self.h0_rr = np.zeros((0, 0))
        self.k_r = np.zeros((0, 0))
        self._dp_diagonal = True
        self.y_blocks = []
        self.pair_h = None
        self._cache, self._reduced_cache = {}, {}       # row -> its column Qxx A_i' / (Qxx_0 A_i')_r

    def base_result(self) -> AdjustmentResult:
        """The base adjustment, its ``solve_rows`` through this state's column cache while
        nothing is edited (:class:`_SharedColumns`)."""
        return replace(self.base, normal_equations=_SharedColumns(self, self.base.normal_equations))

    def kept_entries(self) -> int:
        """The numbers held by the kept columns Y_R."""
        return sum(y.size for y in self.y_blocks)

    # -- solves with the updated normals --------------------------------------------
    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Qxx rhs (a vector, or u x k) with the current weights (Woodbury: one solve with
        the base factor)."""
        w = self.base.normal_equations.solve(rhs)
        if not self.rows.size:
            return w
        corr = self._base_columns_times(self.k_r @ (self.a_rows @ w).reshape(self.rows.size, -1))
        return w - (corr[:, 0] if w.ndim == 1 else corr)

    def solve_rows(self, rows, jacobian=None) -> np.ndarray:
        """Qxx A_rows' (u x k) with the current weights (``jacobian`` is ignored: always
        the base's). The columns are kept per row until the next edit (at most
        CACHED_ENTRIES numbers): the correlations of a run's candidates, the ambiguity
        check and the elimination of the same rows share them; the missing ones come
        from one multi-column solve."""
        rows = [int(r) for r in rows]
        missing = list(dict.fromkeys(r for r in rows if r not in self._cache))
        if missing:
            per_row = self.jac.shape[1]
            if (len(self._cache) + len(missing)) * per_row > CACHED_ENTRIES:
                self._cache, self._reduced_cache = {}, {}
                missing = list(dict.fromkeys(rows))
            z = self._columns(missing)
            if len(missing) * per_row > CACHED_ENTRIES:       # too wide to keep
                if missing == rows:
                    return z
                pos = {r: t for t, r in enumerate(missing)}
                return np.ascontiguousarray(z[:, [pos[r] for r in rows]])
            z.flags.writeable = False                         # the cache refers to it
            for t, r in enumerate(missing):
                self._cache[r] = (z, t)
            if missing == rows:                               # all new, in order: no gather
                return z
        # the columns by runs of consecutive columns of one solve: block copies (a
        # column at a time is a strided gather, several times slower)
        runs = []
        for r in rows:
            z, t = self._cache[r]
            if runs and runs[-1][0] is z and runs[-1][2] == t:
                runs[-1][2] = t + 1
            else:
                runs.append([z, t, t + 1])
        return np.hstack([z[:, a:b] for z, a, b in runs])

    def _columns(self, rows: list) -> np.ndarray:
        """Qxx A_rows' = Z0 - Z0_R K A_R Z0 (Woodbury), Z0 = Qxx_0 A_rows'."""
        base = self.base.normal_equations
        z0 = base.solve(self.jac[rows].T.toarray())
        if not self.rows.size:
            return z0
        if len(base.r) and len(rows) * len(base.r) <= CACHED_ENTRIES:
            # their reduced base columns, for Y_R should these rows be edited next
            y0 = np.asfortranarray(z0[base.r])
            for t, r in enumerate(rows):
                self._reduced_cache[r] = y0[:, t]
        z0 -= self._base_columns_times(self.k_r @ (self.a_rows @ z0))
        return z0

    def _base_columns_times(self, c: np.ndarray) -> np.ndarray:
        """Z0_R c = Qxx_0 A_R' c (u x k, ``c``: |R| x k) without a solve with the factor:
        its reduced part is Y_R c with the kept columns Y_R = (Qxx_0 A_R')_r = S_0^-1 T_R'
        (u_r x |R|), the point unknowns follow by back-substitution. A product of
        u_r |R| k flops against a solve's 2 nnz(L) k at a BLAS-3 rate a few times lower."""
        return self.base.normal_equations.complete(np.asarray(self.a_rows.T @ c), self._reduced_times(c))

    def _reduced_times(self, c: np.ndarray) -> np.ndarray | None:
        """Y_R c (u_r x k), the kept columns by the blocks they were added in."""
        y_c, k0 = None, 0
        for y in self.y_blocks:
            part = y @ c[k0:k0 + y.shape[1]]
            k0 += y.shape[1]
            if y_c is None:
                y_c = part
            else:
                y_c += part
        return y_c

    def qxx_pairs(self, i, j) -> np.ndarray:
        """Entries Qxx[i, j] (unknowns i, j) with the current weights: a solve per column j."""
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        out = np.empty(len(i))
        cols = {}
        for t, (a, b) in enumerate(zip(i, j)):
            if b not in cols:
                e = np.zeros(self.base.normal_equations.u)
                e[b] = 1.0
                cols[b] = self.solve(e)
            out[t] = cols[b][a]
        return out

    def qxx_diagonal(self) -> np.ndarray:
        """diag(Qxx) with the current weights: the base's less the Woodbury term's."""
        d = self.base.normal_equations.qxx_diagonal()
        if self.rows.size:
            z0 = self._base_columns_times(np.eye(self.rows.size))
            d = d - _rowwise(z0, self.k_r, z0)
        return d

    # -- hat values ---------------------------------------------------------------------
    def hat_diagonal(self) -> np.ndarray:
        """h_i = a_i Qxx a_i' of every row (a copy)."""
        return self.h.copy()

    def hat_pairs(self, i, j) -> np.ndarray:
        """h_ij = a_i Qxx a_j' with the current weights: from the pair table (a pair
        outside it costs a solve); the base's own before the first edit."""
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        if self.pair_h is None:                       # not edited since the base
            return self.base.normal_equations.hat_pairs(i, j)
        n = len(self.h)
        keys_all = self.pairs.keys
        out = np.empty(len(i))
        same = i == j
        out[same] = self.h[i[same]]
        rest = np.flatnonzero(~same)
        if len(rest):
            keys = np.minimum(i[rest], j[rest]) * n + np.maximum(i[rest], j[rest])
            pos = np.searchsorted(keys_all, keys)
            ok = (pos < len(keys_all)) & (keys_all[np.minimum(pos, len(keys_all) - 1)] == keys)
            out[rest[ok]] = self.pair_h[pos[ok]]
            for t in rest[~ok]:          # a pair outside the table: one solve
                e = self.jac[j[t]].toarray().ravel()
                out[t] = float(self.jac[i[t]] @ self.solve(e))
        return out

    def _pair_values(self) -> None:
        """The pair table's hat values h_ij = a_i Qxx a_j', kept up to date by every edit
        (the group tests need them). Made from the base before the first edit; until then
        the base itself gives them (a clean solution that is not edited again never needs
        the table)."""
        if self.pair_h is not None:
            return
        self.pair_h = (self.base.normal_equations.hat_pairs(self.pairs.i, self.pairs.j) if len(self.pairs.keys)
                       else np.zeros(0))

    # -- edits ------------------------------------------------------------------------
    def weight_step(self, rows: np.ndarray, p_old: Weights, p_new: Weights, v: np.ndarray) -> np.ndarray:
        """Make the weight change from ``p_old`` to ``p_new`` on ``rows`` (all rows whose
        weights change, a correlated cluster whole) with the residuals ``v`` = computed -
        observed (every row) at the current solution; returns the step dx of the solution
        (x <- x + dx, exact for a linear model). DatumDefect when the edit would make the
        normal equations singular (nothing is changed then)."""
        rows = np.unique(rows)
        dp = dense_weights(p_new, rows) - dense_weights(p_old, rows)
        a_k = self.jac[rows]
        z = self.solve_rows(rows)                                 # Qxx A_k' (u x k)
        hk = np.asarray(a_k @ z)                                  # A_k Qxx A_k'
        k = len(rows)
        core = np.eye(k) + hk @ dp
        if np.linalg.svd(core, compute_uv=False).min() < SINGULAR:
            raise DatumDefect("the edit would leave the block undetermined", [])
        m = dp @ np.linalg.inv(core)                              # dP (I + H dP)^-1
        self._pair_values()                                       # at the state before this edit
        self._hat_step(z, m)
        dx = -(z @ np.linalg.solve(np.eye(k) + dp @ hk, dp @ v[rows]))
        self._extend_rows(rows, dp, z)
        self._cache, self._reduced_cache = {}, {}
        return dx

    def _hat_step(self, z: np.ndarray, m: np.ndarray) -> None:
        """h_ij <- h_ij - (A Z)_i M (A Z)_j' for the hat diagonal and the pair table, in
        chunks of rows of A (A Z is n x k: whole, it and (A Z) M would be the largest
        arrays of a screening). The pair table is sorted by its first row; a pair whose
        second row lies beyond the chunk takes that row's product again."""
        n, k = self.jac.shape[0], z.shape[1]
        step = max(1, HAT_CHUNK // max(k, 1))
        pair_i, pair_j = self.pairs.i, self.pairs.j
        for start in range(0, n, step):
            stop = min(start + step, n)
            az = np.asarray(self.jac[start:stop] @ z)             # (A Z) on the chunk's rows
            azm = az @ m                                          # (M is symmetric)
            self.h[start:stop] -= np.einsum("ik,ik->i", azm, az)
            if not len(pair_i):
                continue
            lo, hi = np.searchsorted(pair_i, [start, stop])
            if lo == hi:
                continue
            pi, pj = pair_i[lo:hi] - start, pair_j[lo:hi]
            inside = pj < stop
            sel = np.flatnonzero(inside)
            self.pair_h[lo + sel] -= np.einsum("ik,ik->i", azm[pi[sel]], az[pj[sel] - start])
            sel = np.flatnonzero(~inside)
            if len(sel):
                az_j = np.asarray(self.jac[pj[sel]] @ z)
                self.pair_h[lo + sel] -= np.einsum("ik,ik->i", azm[pi[sel]], az_j)

    def _extend_rows(self, rows: np.ndarray, dp: np.ndarray, z_rows: np.ndarray) -> None:
        """Add ``rows`` (weight change ``dp``; Qxx A_rows' = ``z_rows`` before the edit)
        to R; recompute dP (I + H_0 dP)^-1. The base's A_R Qxx_0 A_new' follows from the
        current columns: A_R Z0 = (I + H_0 dP) A_R Z and A_new Z0 = A_new Z +
        (A_R Z0)' K (A_R Z0), so no column of the base is solved for or kept."""
        old, new = self.rows, np.setdiff1d(rows, self.rows)
        all_rows = np.concatenate([old, new])
        if len(new):
            a_new = self.jac[new]
            # (a column subset is not C-contiguous: the sparse products would copy it)
            z = z_rows if len(new) == len(rows) else np.ascontiguousarray(z_rows[:, np.searchsorted(rows, new)])
            a_all = sp.vstack([self.a_rows, a_new]).tocsr()
            a_r_z = np.asarray(self.a_rows @ z)
            r_z0 = a_r_z + self._times_dp(self.h0_rr) @ a_r_z
            new_z0 = np.asarray(a_new @ z) + r_z0.T @ self.k_r @ r_z0
            # the new rows' base columns, reduced part: Z0 = Z + Z0_R K (A_R Z0)
            base = self.base.normal_equations
            if not len(base.r):
                y_new = np.zeros((0, len(new)))
            elif all(int(r) in self._reduced_cache for r in new):      # solved for as base columns
                y_new = np.column_stack([self._reduced_cache[int(r)] for r in new])
            else:
                y_new = np.ascontiguousarray(z[base.r])
                if len(old):
                    y_new += self._reduced_times(self.k_r @ r_z0)
            self.y_blocks.append(y_new)
            h_cross = np.vstack([r_z0, new_z0])                   # (|R| + k) x k: A_all Qxx_0 A_new'
            h0 = np.zeros((len(all_rows), len(all_rows)))
            h0[:len(old), :len(old)] = self.h0_rr
            h0[:, len(old):] = h_cross
            h0[len(old):, :len(old)] = h_cross[:len(old)].T
            self.h0_rr, self.a_rows = h0, a_all
            dpr = np.zeros((len(all_rows), len(all_rows)))
            dpr[:len(old), :len(old)] = self.dp
            self.dp = dpr
        self.rows = all_rows
        pos = {int(r): t for t, r in enumerate(all_rows)}
        idx = np.array([pos[int(r)] for r in rows])
        self.dp[np.ix_(idx, idx)] += dp
        n = len(all_rows)
        off = self.dp.copy()
        off.flat[::n + 1] = 0.0
        self._dp_diagonal = not off.any()         # uncorrelated observations: dP is diagonal
        core = self._times_dp(self.h0_rr)
        core.flat[::n + 1] += 1.0
        inv = np.linalg.inv(core)
        self.k_r = inv * np.diag(self.dp)[:, None] if self._dp_diagonal else self.dp @ inv

    def _times_dp(self, m: np.ndarray) -> np.ndarray:
        """m dP (dP diagonal: a scaling of the columns, not a product)."""
        if self._dp_diagonal:
            return m * np.diag(self.dp)[None, :]
        return m @ self.dp


class _SharedColumns:
    """The base's normal equations as its result hands them out: everything as the
    solver's own, except that ``solve_rows`` (the correlation columns of a run's
    candidates) goes through the state's column cache while the state has no edit; the
    edit of the same rows then reuses them. Without a state (``state`` None: the state
    has gone, or a pickled result's copy, which carries the solver alone) all of it is
    the solver's."""

    def __init__(self, state: LowRankState | None, solver):
        self._state = weakref.ref(state) if state is not None else None
        self._solver = solver

    def solve_rows(self, rows, jacobian=None):
        state = self._state() if self._state is not None else None
        if state is None or state.rows.size:
            return self._solver.solve_rows(rows, jacobian)     # the state has moved on (or is gone)
        return state.solve_rows(rows)

    def __getattr__(self, name):
        if name.startswith("__") or name in ("_state", "_solver"):
            raise AttributeError(name)
        return getattr(self._solver, name)

    def __reduce__(self):                     # a weak reference does not pickle: the copy has no state
        return _SharedColumns, (None, self._solver)
