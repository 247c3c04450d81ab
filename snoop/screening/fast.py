"""The screening engine at the cost of about one adjustment: eliminations as weight
edits on one persistent functional model, warm starts, low-rank updates.

The model is built once, with its approximations; the solver's ordering is computed
once. A *base* factorisation of N_0 = A_0' P_0 A_0 (and its selected inverse) is made
at x_0; every later weight edit of k rows (elimination: the weight goes to 0; putting
back: it returns) is a rank-k change N = N_0 + A_R' dP_R A_R on the set R of rows whose
weights differ from the base. With Z_0 = Qxx_0 A_R' and H_0 = A_R Qxx_0 A_R':

    Qxx = Qxx_0 - Z_0 dP (I + H_0 dP)^-1 Z_0'        (Woodbury; k solves with the factor)

The reduced part of Z_0, Y_R = (Qxx_0 A_R')_r = S_0^-1 T_R' (u_r x |R|, S_0 the reduced
normals), is kept: the columns of the rows an edit adds follow from their current
columns, Z_0 = Z + Z_0R K (A_R Z_0), with no solve. So a solve costs one solve with the
base factor and a product with Y_R (the point unknowns by back-substitution), and the
step of one edit of rows k
(Z = Qxx A_k', H = A_k Z, v_k their residuals) is

    x  <- x - Z (I + dP H)^-1 dP v_k
    h  <- h - rowwise((A Z) M (A Z)'),  M = dP (I + H dP)^-1       (all hat values)

and the same for the Qvv blocks of every test unit and correlated cluster. For a
nonlinear model the step is then corrected by simplified Gauss-Newton with the exact
gradient J(x)' P v and the updated Qxx (the fixed point is the least-squares solution
of the edited problem); the statistics keep the base Jacobian.

When to refactorise (a documented rule, :data:`MAX_RANK` and :data:`JACOBIAN_CHANGE`):
- the rows changed since the base exceed MAX_RANK (the Woodbury terms are |R| x |R|
  and the rounding of the chained updates grows with |R|), or the kept columns Y_R
  would hold more numbers than the base factor (the memory of a screening stays that
  of about one adjustment); the factorisation is then made once at the polished
  solution;
- for a nonlinear model, some row of the Jacobian at the current x differs from the
  base Jacobian's by more than JACOBIAN_CHANGE of its norm (the hat values, redundancy
  numbers and test statistics, which come from the base Jacobian, are then no longer
  right to about that relative accuracy; the solution itself is always exact);
- an edit changes the structure (the model cannot make it in place, or it would make
  the normal equations singular: a point losing its last redundant rays is dropped,
  a datum defect is refused): the model is built again from the edited case, warm;
- and always for the clean solution that the re-tests and reports use (``finalize``),
  iterated until the last step changes no computed value by more than FINAL_STEP sigmas.
"""
from __future__ import annotations

import weakref
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from snoop.adjust import AdjustmentResult, AdjustOptions, adjust, residual_statistics
from snoop.errors import AdjustmentError, DatumDefect
from snoop.models.augmented import with_hypotheses
from snoop.problem import Elimination, IndexGroups
from snoop.screening.settings import FINAL_STEP
from snoop.weights import Weights

MAX_RANK = 1024             # refactorise when more rows than this differ from the base
JACOBIAN_CHANGE = 1e-3      # refactorise when a Jacobian row has changed by this share of its norm
SINGULAR = 1e-9             # an edit whose (I + H dP) has a smaller singular value changes the rank
CACHED_ENTRIES = 12_000_000  # columns Qxx A_i' kept between edits: at most this many numbers (96 MB)
HAT_CHUNK = 2_000_000       # the hat values' update goes through A Z in chunks of this many numbers
POLISH_ITERATIONS = 20      # simplified Gauss-Newton steps after an edit (nonlinear models)
POLISH_STEP = 1e-3          # ... until a step changes no computed value by more than this many sigmas
                            # (the accuracy of the statistics between refactorisations, JACOBIAN_CHANGE)


def _rowwise(a: np.ndarray, m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a_i M b_i' for every row i (n x k, k x k, n x k): one matrix product, then rowwise
    sums (a three-operand einsum loops over k^2 per row)."""
    return np.einsum("ik,ik->i", a @ m, b)


class _SharedColumns:
    """The base's normal equations as its result hands them out: everything as the
    solver's own, except that ``solve_rows`` (the correlation columns of a run's
    candidates) goes through the engine's column cache, which the edit of the same rows
    then reuses."""

    def __init__(self, engine: "FastEngine", solver):
        self._engine, self._solver = weakref.ref(engine), solver

    def solve_rows(self, rows, jacobian=None):
        engine = self._engine()
        if engine is None or engine.base is None or engine.base.normal_equations is not self._solver \
                or engine.rows.size:
            return self._solver.solve_rows(rows, jacobian)     # the engine has moved on (or is gone)
        return engine._solve_rows(rows)

    def __getattr__(self, name):
        if name.startswith("__") or name in ("_engine", "_solver"):
            raise AttributeError(name)
        return getattr(self._solver, name)

    def __reduce__(self):                     # a pickled result carries the plain solver
        return _itself, (self._solver,)


def _itself(x):
    return x


class _UpdatedNormals:
    """The normal equations of the engine's current state, with the interface of
    :class:`snoop.solver.ReducedNormalEquations` that AdjustmentResult uses."""

    def __init__(self, engine: "FastEngine"):
        self.engine = engine
        self.ordering = engine.base.normal_equations.ordering
        self.u = engine.base.normal_equations.u

    def solve(self, rhs):
        return self.engine._solve(rhs)

    def solve_rows(self, rows, jacobian=None):
        return self.engine._solve_rows(rows)

    def hat_diagonal(self):
        return self.engine.h.copy()

    def hat_pairs(self, i, j):
        return self.engine._pairs(np.asarray(i, np.int64), np.asarray(j, np.int64))

    def qxx_pairs(self, i, j):
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        out = np.empty(len(i))
        cols = {}
        for t, (a, b) in enumerate(zip(i, j)):
            if b not in cols:
                e = np.zeros(self.u)
                e[b] = 1.0
                cols[b] = self.engine._solve(e)
            out[t] = cols[b][a]
        return out

    def qxx_diagonal(self):
        base = self.engine.base.normal_equations
        d = base.qxx_diagonal()
        eng = self.engine
        if eng.rows.size:
            z0 = eng._base_columns_times(np.eye(eng.rows.size))
            d = d - _rowwise(z0, eng.k_r, z0)
        return d


class FastEngine:
    """Eliminations as weight edits on one persistent model (see the module doc). The
    same interface as :class:`snoop.screening.engine.ExactEngine`: ``case``, ``model``,
    ``result``, ``eliminate``, ``reinstate``, ``reweighted``, ``refresh``, ``finalize``."""

    def __init__(self, case, build_model, options: AdjustOptions | None = None):
        self.build_model = build_model
        self.options = options or AdjustOptions()
        self.case = case
        self.model = build_model(case)
        self.ordering = None
        self.refactorisations = 0
        self._refactor(None)

    # -- the base ------------------------------------------------------------------
    def _refactor(self, x0, step_tolerance: float | None = None, max_iterations: int | None = None) -> None:
        opts = replace(self.options, step_tolerance=step_tolerance,
                       max_iterations=self.options.max_iterations if max_iterations is None else max_iterations)
        # the old factorisation goes before the new one is made (the peak memory of a
        # screening stays that of one adjustment)
        self.base = self._result = None
        self._cache, self._reduced_cache = {}, {}
        base = adjust(self.model, self.case.sigma0, opts, x0=x0, ordering=self.ordering)
        self.refactorisations += 1
        self.base = base
        self.ordering = base.normal_equations.ordering
        self.x = base.x.copy()
        self.computed = base.computed.copy()
        self.jac = base.jacobian
        self.h = base.hat.copy()
        self.rows = np.zeros(0, np.int64)             # R: rows whose weights differ from the base
        self.a_rows = sp.csr_matrix((0, self.jac.shape[1]))
        self.dp = np.zeros((0, 0))                    # P - P_0 on R
        self.h0_rr = np.zeros((0, 0))                 # A_R Qxx_0 A_R'
        self.k_r = np.zeros((0, 0))                   # dP (I + H_0 dP)^-1
        self._dp_diagonal = True
        self.y_blocks = []                            # Y_R = (Qxx_0 A_R')_r, by edit (_base_columns_times)
        self.pair_h = None                            # made by the first edit (_pair_values)
        self._result = replace(base, normal_equations=_SharedColumns(self, base.normal_equations))

    def _pair_values(self) -> None:
        """Hat values h_ij = a_i Qxx a_j' of every pair inside a test unit or a correlated
        cluster, kept up to date by every edit (the group tests need them). Made from the
        base before the first edit after a refactorisation; until then the base itself
        gives them (a clean solution that is not edited again never needs the table)."""
        if self.pair_h is not None:
            return
        if getattr(self, "_pair_model", None) is not self.model:
            self._pair_structure()
            self._pair_model = self.model
        self.pair_h = (self.base.normal_equations.hat_pairs(self.pair_i, self.pair_j) if len(self.pair_keys)
                       else np.zeros(0))

    def _pair_structure(self) -> None:
        """The pairs of the table (they depend on the model only)."""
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
        self.pair_keys = keys
        self.pair_i, self.pair_j = i[first], j[first]

    # -- solves with the updated normals --------------------------------------------
    def _solve_rows(self, rows) -> np.ndarray:
        """Qxx A_rows' (u x k) at the current state. The columns are kept per row until
        the next edit (at most CACHED_ENTRIES numbers): the correlations of a run's
        candidates, the ambiguity check and the elimination of the same rows share
        them; the missing ones come from one multi-column solve."""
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

    def _solve(self, rhs):
        """Qxx rhs at the current state (Woodbury: one solve with the base factor)."""
        w = self.base.normal_equations.solve(rhs)
        if not self.rows.size:
            return w
        corr = self._base_columns_times(self.k_r @ (self.a_rows @ w).reshape(self.rows.size, -1))
        return w - (corr[:, 0] if w.ndim == 1 else corr)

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

    def _pairs(self, i, j):
        if self.pair_h is None:                       # not edited since the base
            return self.base.normal_equations.hat_pairs(i, j)
        n = len(self.h)
        out = np.empty(len(i))
        same = i == j
        out[same] = self.h[i[same]]
        rest = np.flatnonzero(~same)
        if len(rest):
            keys = np.minimum(i[rest], j[rest]) * n + np.maximum(i[rest], j[rest])
            pos = np.searchsorted(self.pair_keys, keys)
            ok = (pos < len(self.pair_keys)) & (self.pair_keys[np.minimum(pos, len(self.pair_keys) - 1)] == keys)
            out[rest[ok]] = self.pair_h[pos[ok]]
            for t in rest[~ok]:          # a pair outside the table: one solve
                e = self.jac[j[t]].toarray().ravel()
                out[t] = float(self.jac[i[t]] @ self._solve(e))
        return out

    # -- edits ------------------------------------------------------------------------
    def _weights(self) -> Weights:
        obs = self.model.observations
        return Weights(obs.sigma, obs.active, self.case.sigma0, self.model.covariance_blocks)

    def _changed_rows(self, rows: np.ndarray) -> np.ndarray:
        """The edited rows and, for a correlated cluster, all its rows (the weights of
        the rest of a cluster change with it)."""
        cov = self.model.covariance_blocks
        if not cov:
            return np.unique(rows)
        extra = [np.asarray(idx, np.int64) for idx, _ in cov if np.isin(rows, idx).any()]
        return np.unique(np.concatenate([rows] + extra))

    def _weight_step(self, rows: np.ndarray, p_old: Weights, p_new: Weights) -> None:
        """The low-rank step of a weight change on ``rows`` (module doc). DatumDefect when
        it would make the normal equations singular (nothing is changed then)."""
        from snoop.adjust import _dense_weights
        rows = np.unique(rows)
        dp = _dense_weights(p_new, rows) - _dense_weights(p_old, rows)
        a_k = self.jac[rows]
        z = self._solve_rows(rows)                                # Qxx A_k' (u x k)
        hk = np.asarray(a_k @ z)                                  # A_k Qxx A_k'
        k = len(rows)
        core = np.eye(k) + hk @ dp
        if np.linalg.svd(core, compute_uv=False).min() < SINGULAR:
            raise DatumDefect("the edit would leave the block undetermined", [])
        m = dp @ np.linalg.inv(core)                              # dP (I + H dP)^-1
        self._pair_values()                                       # at the state before this edit
        self._hat_step(z, m)
        v_k = (self.computed - self.model.observations.observed)[rows]
        self.x = self.x - z @ np.linalg.solve(np.eye(k) + dp @ hk, dp @ v_k)
        self._extend_rows(rows, dp, z)
        self._cache, self._reduced_cache = {}, {}

    def _hat_step(self, z: np.ndarray, m: np.ndarray) -> None:
        """h_ij <- h_ij - (A Z)_i M (A Z)_j' for the hat diagonal and the pair table, in
        chunks of rows of A (A Z is n x k: whole, it and (A Z) M would be the largest
        arrays of a screening). The pair table is sorted by its first row; a pair whose
        second row lies beyond the chunk takes that row's product again."""
        n, k = self.jac.shape[0], z.shape[1]
        step = max(1, HAT_CHUNK // max(k, 1))
        pair_i, pair_j = self.pair_i, self.pair_j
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

    def _after_edit(self) -> None:
        """Polish the solution of a nonlinear model, refactorise when the rule asks."""
        model = self.model
        if model.linear:
            self.computed = model.evaluate(self.x)[0]
        else:
            self._polish()
        if self.rows.size > MAX_RANK or self._kept_entries() > self._factor_entries() \
                or (not model.linear and self._jacobian_change() > JACOBIAN_CHANGE):
            # at the polished solution: one factorisation, no Gauss-Newton step (the
            # polish has converged it to POLISH_STEP; finalize converges it further)
            self._refactor(self.x, max_iterations=0)
        self._result = None

    def _kept_entries(self) -> int:
        return sum(y.size for y in self.y_blocks)

    def _factor_entries(self) -> int:
        factor = self.base.normal_equations.factor
        return factor.entries if factor is not None else 0

    def _polish(self, step: float = None) -> None:
        step = POLISH_STEP if step is None else step
        model, obs = self.model, self.model.observations
        w = self._weights()
        x = self.x
        computed, jac = model.evaluate(x)
        previous = np.inf
        for _ in range(POLISH_ITERATIONS):
            dx = self._solve(jac.T @ w.times(obs.observed - computed))
            jdx = jac @ dx
            effect = float(np.max(np.abs(jdx) / obs.sigma))
            x = model.update(x, dx)
            if effect <= step and step >= POLISH_STEP:
                # a last step this small: its linear prediction is right to ~effect^2,
                # no evaluation needed
                computed = computed + jdx
                break
            computed, jac = model.evaluate(x)
            if effect <= step or effect >= 0.5 * previous:      # converged, or at the rounding floor
                break
            previous = effect
        self.x, self.computed, self.jac_now = x, computed, sp.csr_matrix(jac)

    def _jacobian_change(self) -> float:
        """max over the rows of |J_i(x) - J0_i| / |J0_i|."""
        d = self.jac_now - self.jac
        num = np.sqrt(np.asarray(d.multiply(d).sum(axis=1)).ravel())
        den = np.sqrt(np.asarray(self.jac.multiply(self.jac).sum(axis=1)).ravel())
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.where(den > 0, num / den, 0.0)
        return float(rel.max(initial=0.0))

    def _edit(self, case, elimination: Elimination, undo: bool) -> None:
        """Make an edit in place with a low-rank step, or rebuild when the structure
        changes; DatumDefect (state unchanged) when it would leave the block undetermined."""
        if not self._in_place(case, [elimination], undo):
            self._rebuild(case)        # the exact path decides: a new structure, or a datum defect

    def _in_place(self, case, edits: list, undo: bool) -> bool:
        """Bring the model to ``case`` = the current case with ``edits`` made (``undo``:
        put back) by one low-rank step and one polish. False (nothing changed) when an
        edit changes the structure or the step would make the normal equations
        singular. DatumDefect when the model's datum rules fail, AdjustmentError when
        the refactorisation after the step fails: in both, everything is as before."""
        old_case, x_old = self.case, self.x.copy()
        p_old = self._weights()
        applied, rows = [], []

        def undo_applied():
            for e in reversed(applied):
                self.model.apply_edit(old_case, e, not undo)

        for e in edits:
            r = self.model.apply_edit(case, e, undo)
            if r is None:
                undo_applied()
                return False
            applied.append(e)
            rows.append(np.asarray(r, np.int64))
        if not undo:
            try:
                self.model.check_edits()        # the model's datum rules (the step may not see them)
            except DatumDefect:
                undo_applied()
                raise                           # as the build would: nothing changed
        try:
            self._weight_step(self._changed_rows(np.concatenate(rows)), p_old, self._weights())
        except DatumDefect:
            undo_applied()
            return False
        self.case = case
        try:
            self._after_edit()
        except AdjustmentError:
            # the refactorisation found what the low-rank step did not (a datum defect, a
            # diverging Gauss-Newton): undo, as before the edit
            undo_applied()
            self.case = old_case
            self._refactor(x_old)
            raise
        return True

    def _rebuild(self, case) -> None:
        """Build the model again from ``case``, warm-started from the current solution
        (unknowns matched by their labels)."""
        model = self.build_model(case)
        if self.model.accepted:                           # accommodated hypotheses stay
            keys = [h.key for h in self.model.accepted]
            available = {h.key: h for h in model.hypotheses(model.parameters.initial)}
            model = with_hypotheses(model, [available[k] for k in keys if k in available])
        labels = {self.model.parameters.label(j): j for j in range(len(self.model.parameters))}
        x0 = np.asarray(model.parameters.initial, float).copy()
        for j in range(len(model.parameters)):
            k = labels.get(model.parameters.label(j))
            if k is not None:
                x0[j] = self.x[k]
        old = (self.model, self.case, self.ordering)
        self.model, self.case, self.ordering = model, case, None
        try:
            self._refactor(x0)
        except AdjustmentError:
            self.model, self.case, self.ordering = old
            self._refactor(self.x)       # the failed attempt freed the base: make it again, as before the edit
            raise

    def accommodate(self, hypothesis) -> None:
        """Add the parameters of ``hypothesis`` to the model (a structure change: the
        model is wrapped anew and refactorised, warm; AdjustmentError: nothing changes)."""
        old = (self.model, self.ordering, self.x)
        x0 = np.concatenate([self.x, np.zeros(hypothesis.dimension)])
        self.model, self.ordering = with_hypotheses(self.model, list(self.model.accepted) + [hypothesis]), None
        try:
            self._refactor(x0)
        except AdjustmentError:
            self.model, self.ordering, self.x = old
            self._refactor(self.x)
            raise

    def release(self, hypothesis) -> None:
        """Take the parameters of an accommodated ``hypothesis`` out of the model again
        (a structure change: refactorised, warm from the current solution)."""
        model = self.model
        keep, x0, k = [], [self.x[:model.u_base]], model.u_base
        for h in model.accepted:
            b = h.dimension
            if h.key != hypothesis.key:
                keep.append(h)
                x0.append(self.x[k:k + b])
            k += b
        self.model = with_hypotheses(model, keep)
        self.ordering = None
        self._refactor(np.concatenate(x0))

    def eliminate(self, elimination: Elimination) -> Elimination:
        case, made = self.case.apply(elimination)
        self._edit(case, made, undo=False)
        return made

    def eliminate_together(self, eliminations: list) -> list | None:
        """Make all of ``eliminations`` as one rank-k step (one polish); returns them as
        made, or None (and no change) when one of them changes the structure or the block
        cannot be adjusted without all of them (the caller then makes them one by one)."""
        case, made = self.case, []
        for e in eliminations:
            case, m = case.apply(e)
            made.append(m)
        return made if self._together(case, made, undo=False) else None

    def _together(self, case, edits: list, undo: bool) -> bool:
        """Bring the model to ``case`` (the current case with all of ``edits`` made) as
        one edit: one low-rank step where the model can make them in place, else one
        rebuild (an edit that changes the structure: a point losing or regaining its
        second ray). False, and nothing changed, when the block cannot be adjusted so."""
        try:
            if self._in_place(case, edits, undo):
                return True
            self._rebuild(case)
            return True
        except AdjustmentError:                 # DatumDefect included
            return False

    def reinstate(self, eliminations: list) -> list:
        """Put back those of ``eliminations`` that leave the block determined: all of
        them as one edit where the block allows it, else one by one."""
        if len(eliminations) > 1:
            case = self.case
            for e in eliminations:
                case = case.revert(e)
            if self._together(case, list(eliminations), undo=True):
                return list(eliminations)
        put_back = []
        for e in eliminations:
            try:
                self._edit(self.case.revert(e), e, undo=True)
            except DatumDefect:
                continue
            put_back.append(e)
        return put_back

    def reweighted(self, sigma: np.ndarray) -> AdjustmentResult:
        """A temporary adjustment with the a priori sigmas ``sigma`` (Danish reweighting),
        warm from the current solution; the engine's state is not changed."""
        obs = self.model.observations
        original = obs.sigma.copy()
        obs.sigma[:] = sigma
        try:
            return adjust(self.model, self.case.sigma0, self.options, x0=self.x, ordering=self.ordering)
        finally:
            obs.sigma[:] = original

    def refresh(self) -> None:
        """Nothing to do: ``reweighted`` leaves the state as it was."""

    def finalize(self) -> None:
        """Refactorise for the clean solution: a linear model from scratch (the same
        numbers as the exact loop's); a nonlinear one is first converged with the updated
        normals (simplified Gauss-Newton until a step changes no computed value by more
        than FINAL_STEP sigmas: solves, not factorisations), then factorised once at its
        solution for the statistics."""
        if self.model.linear:
            # from scratch, as the exact loop's last adjustment: the same arithmetic, so the
            # same numbers to the last bit (observations like 2 048 000 m leave residuals
            # only ~5e-10 m of float64 resolution, and a warm start would change those bits)
            self.ordering = None
            self._refactor(None)
            return
        self._polish(FINAL_STEP)
        self._refactor(self.x, max_iterations=0)

    def snapshot_model(self):
        return self.model.snapshot()

    # -- the current adjustment -----------------------------------------------------------
    @property
    def result(self) -> AdjustmentResult:
        if self._result is None:
            self._result = self._current_result()
        return self._result

    def _current_result(self) -> AdjustmentResult:
        model, obs = self.model, self.model.observations
        active = obs.active.copy()
        weighting = self._weights()
        nominal, p = weighting.nominal, weighting.diagonal
        v = self.computed - obs.observed
        vtpv = weighting.quadratic(v)
        n = int(np.sum(active & ~obs.constraint))
        n_eq = int(active.sum())
        u = len(model.parameters)
        f = n_eq - u
        h = self.h
        normals = _UpdatedNormals(self)
        qvv, r, test_vector, test_cofactor, parts, obs_part, par_part = residual_statistics(
            weighting, normals, v, h, active, self.jac, model.parameters, obs.constraint)
        return AdjustmentResult(
            model=model, x=self.x.copy(), computed=self.computed.copy(), v=v, weights=p, nominal_weights=nominal,
            sigma0_prior=self.case.sigma0, n=n, u=u, redundancy=f, vtpv=vtpv,
            sigma0=np.sqrt(vtpv / f) if f > 0 else np.nan, iterations=0, converged=True, rms_history=[],
            hat=h.copy(), qvv=qvv, redundancy_numbers=r, parts=parts, part_of_observation=obs_part,
            part_of_parameter=par_part, normal_equations=normals, jacobian=self.jac, active=active,
            constraints=n_eq - n, iteration_log=[], weighting=weighting, test_vector=test_vector,
            test_cofactor=test_cofactor)
