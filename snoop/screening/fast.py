"""The screening engine at the cost of about one adjustment: eliminations as weight
edits on one persistent functional model, warm starts, low-rank updates.

The model is built once, with its approximations; the solver's ordering is computed
once. A *base* factorisation of N_0 = A_0' P_0 A_0 (and its selected inverse) is made
at x_0; every later weight edit (elimination: the weight goes to 0; putting back: it
returns) is a low-rank change of N_0 on the set R of rows whose weights differ from
the base. A :class:`snoop.screening.lowrank.LowRankState`, made afresh at every
refactorisation, keeps those edits: the solves with the updated normals (Woodbury, with
the kept reduced columns Y_R of the rows in R), and the step of the solution and of all
hat values (and of the pair table of the group tests) that an edit makes. For a nonlinear
model the step is then corrected by simplified Gauss-Newton with the exact gradient
J(x)' P v and the updated Qxx (the fixed point is the least-squares solution of the
edited problem); the statistics keep the base Jacobian.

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

from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from snoop.adjustment import AdjustmentResult, AdjustOptions, adjust, residual_statistics
from snoop.errors import AdjustmentError, DatumDefect
from snoop.models.augmented import with_hypotheses
from snoop.problem import Elimination
from snoop.screening.lowrank import LowRankState, PairStructure
from snoop.screening.settings import FINAL_STEP
from snoop.weights import Weights

MAX_RANK = 1024             # refactorise when more rows than this differ from the base
JACOBIAN_CHANGE = 1e-3      # refactorise when a Jacobian row has changed by this share of its norm
POLISH_ITERATIONS = 20      # simplified Gauss-Newton steps after an edit (nonlinear models)
POLISH_STEP = 1e-3          # ... until a step changes no computed value by more than this many sigmas
                            # (the accuracy of the statistics between refactorisations, JACOBIAN_CHANGE)


class _UpdatedNormals:
    """The normal equations of the engine's current state, with the interface of
    :class:`snoop.solver.ReducedNormalEquations` that AdjustmentResult uses. They follow
    the engine (its low-rank state when asked, a new one after a refactorisation): a
    run's result is asked again after the run's edits."""

    def __init__(self, engine: "FastEngine"):
        self.engine = engine
        self.ordering = engine.base.normal_equations.ordering
        self.u = engine.base.normal_equations.u

    def solve(self, rhs):
        return self.engine.lowrank.solve(rhs)

    def solve_rows(self, rows, jacobian=None):
        return self.engine.lowrank.solve_rows(rows)

    def hat_diagonal(self):
        return self.engine.lowrank.hat_diagonal()

    def hat_pairs(self, i, j):
        return self.engine.lowrank.hat_pairs(i, j)

    def qxx_pairs(self, i, j):
        return self.engine.lowrank.qxx_pairs(i, j)

    def qxx_diagonal(self):
        return self.engine.lowrank.qxx_diagonal()


class FastEngine:
    """Eliminations as weight edits on one persistent model (see the module doc). The
    same interface as :class:`snoop.screening.engine.ExactEngine`: ``case``, ``model``,
    ``result``, ``eliminate``, ``reinstate``, ``reweighted``, ``refresh``, ``finalize``.
    ``base``: the adjustment of the last refactorisation; ``lowrank``: the edits made
    since (:class:`snoop.screening.lowrank.LowRankState`); ``x``, ``computed``: the
    current solution; ``jac``: the base Jacobian (the statistics').

    Inspection (what the tests read of the state between refactorisations):
    ``refactorisations`` (how many so far), :meth:`weights`, :attr:`edited_rows`,
    :attr:`kept_blocks`, :attr:`kept_entries`, :attr:`pair_rows`; the solves and hat
    values with the current weights are those of ``result.normal_equations`` (``solve``,
    ``hat_diagonal``, ``hat_pairs``). ``max_kept_entries``: the bound on the kept
    columns Y_R (None: the base factor's size, the module doc's rule)."""

    def __init__(self, case, build_model, options: AdjustOptions | None = None):
        self.build_model = build_model
        self.options = options or AdjustOptions()
        self.case = case
        self.model = build_model(case)
        self.ordering = None
        self.refactorisations = 0
        self.max_kept_entries: int | None = None
        self._pair_structure = None       # the pairs of the hat values' table, for self.model
        self._refactor(None)

    # -- the base ------------------------------------------------------------------
    def _refactor(self, x0, step_tolerance: float | None = None, max_iterations: int | None = None) -> None:
        opts = replace(self.options, step_tolerance=step_tolerance,
                       max_iterations=self.options.max_iterations if max_iterations is None else max_iterations)
        # the old factorisation goes before the new one is made (the peak memory of a
        # screening stays that of one adjustment)
        self.base = self._result = self.lowrank = None
        base = adjust(self.model, self.case.sigma0, opts, x0=x0, ordering=self.ordering)
        self.refactorisations += 1
        self.base = base
        self.ordering = base.normal_equations.ordering
        self.x = base.x.copy()
        self.computed = base.computed.copy()
        self.jac = base.jacobian
        if self._pair_structure is None or self._pair_structure.model is not self.model:
            self._pair_structure = PairStructure(self.model)
        self.lowrank = LowRankState(base, self._pair_structure)    # the edits since this base
        self._result = self.lowrank.base_result()

    # -- inspection -------------------------------------------------------------------
    def weights(self) -> Weights:
        """The weights P of the current state (the model's sigmas and active rows)."""
        obs = self.model.observations
        return Weights(obs.sigma, obs.active, self.case.sigma0, self.model.covariance_blocks)

    @property
    def edited_rows(self) -> np.ndarray:
        """The rows R whose weights differ from the base, in the order the edits added
        them (empty right after a refactorisation)."""
        return self.lowrank.rows

    @property
    def kept_blocks(self) -> int:
        """How many edits since the base added rows to R: the blocks of the kept columns
        Y_R (one per such edit)."""
        return len(self.lowrank.y_blocks)

    @property
    def kept_entries(self) -> int:
        """The numbers held by the kept columns Y_R."""
        return self.lowrank.kept_entries()

    @property
    def pair_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(i, j): the row pairs (i < j) inside a test unit or a correlated cluster, whose
        hat values h_ij the engine keeps up to date for the group tests."""
        return self.lowrank.pairs.i, self.lowrank.pairs.j

    def kept_limit(self) -> int:
        """The most numbers the kept columns Y_R may hold before an edit refactorises:
        ``max_kept_entries`` when set, else the base factor's (module doc)."""
        if self.max_kept_entries is not None:
            return self.max_kept_entries
        factor = self.base.normal_equations.factor
        return factor.entries if factor is not None else 0

    # -- edits ------------------------------------------------------------------------
    def _changed_rows(self, rows: np.ndarray) -> np.ndarray:
        """The edited rows and, for a correlated cluster, all its rows (the weights of
        the rest of a cluster change with it)."""
        cov = self.model.covariance_blocks
        if not cov:
            return np.unique(rows)
        extra = [np.asarray(idx, np.int64) for idx, _ in cov if np.isin(rows, idx).any()]
        return np.unique(np.concatenate([rows] + extra))

    def _after_edit(self) -> None:
        """Polish the solution of a nonlinear model, refactorise when the rule asks."""
        model = self.model
        if model.linear:
            self.computed = model.evaluate(self.x)[0]
        else:
            self._polish()
        if self.lowrank.rows.size > MAX_RANK or self.lowrank.kept_entries() > self.kept_limit() \
                or (not model.linear and self._jacobian_change() > JACOBIAN_CHANGE):
            # at the polished solution: one factorisation, no Gauss-Newton step (the
            # polish has converged it to POLISH_STEP; finalize converges it further)
            self._refactor(self.x, max_iterations=0)
        self._result = None

    def _polish(self, step: float = None) -> None:
        step = POLISH_STEP if step is None else step
        model, obs = self.model, self.model.observations
        w = self.weights()
        x = self.x
        computed, jac = model.evaluate(x)
        previous = np.inf
        for _ in range(POLISH_ITERATIONS):
            dx = self.lowrank.solve(jac.T @ w.times(obs.observed - computed))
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
        p_old = self.weights()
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
            dx = self.lowrank.weight_step(self._changed_rows(np.concatenate(rows)), p_old, self.weights(),
                                          self.computed - self.model.observations.observed)
        except DatumDefect:
            undo_applied()
            return False
        self.x = self.x + dx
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
        (unknowns matched by their labels). The old factorisation goes first: two
        models and one factorisation at a time, never two factorisations."""
        self.base = self._result = self.lowrank = self.jac = None
        try:
            model = self.build_model(case)
        except Exception:
            self._refactor(self.x)       # as before the edit
            raise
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
        weighting = self.weights()
        nominal, p = weighting.nominal, weighting.diagonal
        v = self.computed - obs.observed
        vtpv = weighting.quadratic(v)
        n = int(np.sum(active & ~obs.constraint))
        n_eq = int(active.sum())
        u = len(model.parameters)
        f = n_eq - u
        h = self.lowrank.h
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
