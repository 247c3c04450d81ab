"""*Edits*: how the loop makes an elimination and gets the next adjustment.

An engine holds the current case, its functional model and its adjustment, and makes
eliminations and reinstatements on them (:class:`Engine`, the protocol the loop and
the decisions use). Two engines declare it: :class:`snoop.screening.fast.FastEngine`,
the default (weight edits with low-rank updates on one model, about the cost of one
adjustment), and :class:`ExactEngine`, the reference (``--exact``): every
edit goes to the case (``case.apply`` / ``case.revert``, :mod:`snoop.data`), the
functional model is rebuilt from the edited case and adjusted from a cold start.
An edit that leaves part of the block undetermined raises DatumDefect and changes
nothing.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Protocol

import numpy as np

from snoop.adjustment import AdjustmentResult, AdjustOptions, adjust
from snoop.errors import AdjustmentError, DatumDefect
from snoop.models.augmented import with_hypotheses
from snoop.problem import Elimination
from snoop.screening.settings import FINAL_STEP


class Engine(Protocol):
    """What the screening loop needs of an engine. ``case``: the current case (with
    every edit made); ``model``: its functional model; ``result``: its adjustment. An
    edit that would leave part of the block undetermined raises DatumDefect (or
    AdjustmentError) and changes nothing."""

    case: object
    model: object
    result: AdjustmentResult      # an attribute, or a property computed on demand

    def eliminate(self, elimination: Elimination) -> Elimination:
        """Make ``elimination``; returns it as made (a detached point's new number)."""

    def eliminate_together(self, eliminations: list) -> list | None:
        """Make all of ``eliminations`` as one edit; returns them as made, or None (and
        no change) when the block cannot be adjusted without all of them."""

    def reinstate(self, eliminations: list) -> list:
        """Put back those of ``eliminations`` that leave the block determined; returns
        them (in order)."""

    def accommodate(self, hypothesis) -> None:
        """Add the parameters of ``hypothesis`` to the model."""

    def release(self, hypothesis) -> None:
        """Take the parameters of an accommodated ``hypothesis`` out again."""

    def reweighted(self, sigma: np.ndarray) -> AdjustmentResult:
        """A temporary adjustment with the a priori sigmas ``sigma``; the state is kept."""

    def refresh(self) -> None:
        """Bring the state back after temporary changes."""

    def finalize(self) -> None:
        """The clean solution (the statistics of the re-tests and the reports)."""

    def snapshot_model(self):
        """The model as it is now, unaffected by later edits."""


class ExactEngine(Engine):
    """Rebuild and re-adjust after every edit (see the module doc).

    ``build_model``: case -> functional model (the registry's factory for the case's
    model type); ``options``: how the adjuster iterates."""

    def __init__(self, case, build_model, options: AdjustOptions | None = None):
        self.build_model = build_model
        self.options = options
        self.case = case
        self.accepted = []               # keys of accommodated hypotheses
        self.model, self.result = self._adjust(case)

    def _adjust(self, case, accepted=None):
        model = self.build_model(case)
        keys = self.accepted if accepted is None else accepted
        if keys:
            available = {h.key: h for h in model.hypotheses(model.parameters.initial)}
            model = with_hypotheses(model, [available[k] for k in keys if k in available])
        return model, adjust(model, case.sigma0, self.options)

    def accommodate(self, hypothesis) -> None:
        """Add the parameters of ``hypothesis`` to the model (AdjustmentError: nothing changes)."""
        keys = self.accepted + [hypothesis.key]
        self.model, self.result = self._adjust(self.case, keys)
        self.accepted = keys

    def release(self, hypothesis) -> None:
        """Take the parameters of an accommodated ``hypothesis`` out of the model again."""
        keys = [k for k in self.accepted if k != hypothesis.key]
        self.model, self.result = self._adjust(self.case, keys)
        self.accepted = keys

    def eliminate(self, elimination: Elimination) -> Elimination:
        """Make ``elimination``; returns it as made (a detached point's new number).
        DatumDefect (and no change) when the result cannot be adjusted."""
        case, made = self.case.apply(elimination)
        model, result = self._adjust(case)
        self.case, self.model, self.result = case, model, result
        return made

    def eliminate_together(self, eliminations: list) -> list | None:
        """Make all of ``eliminations`` with one adjustment; returns them as made, or None
        (and no change) when the block cannot be adjusted without all of them."""
        case, made = self.case, []
        for e in eliminations:
            case, m = case.apply(e)
            made.append(m)
        try:
            model, result = self._adjust(case)
        except AdjustmentError:
            return None
        self.case, self.model, self.result = case, model, result
        return made

    def reinstate(self, eliminations: list) -> list:
        """Put back those of ``eliminations`` that leave the block determined, then adjust
        once; returns the ones put back (in order)."""
        case, put_back = self.case, []
        for e in eliminations:
            trial = case.revert(e)
            try:
                self._adjust(trial)
            except DatumDefect:
                continue
            case = trial
            put_back.append(e)
        if put_back:
            self.case = case
            self.model, self.result = self._adjust(case)
        return put_back

    def reweighted(self, sigma: np.ndarray):
        """The adjustment of the current model with the a priori sigmas ``sigma``
        (Danish reweighting); the model's own sigmas are restored afterwards."""
        obs = self.model.observations
        original = obs.sigma.copy()
        obs.sigma[:] = sigma
        try:
            return adjust(self.model, self.case.sigma0, self.options)
        finally:
            obs.sigma[:] = original

    def refresh(self) -> None:
        """Rebuild and re-adjust the current case (after temporary changes)."""
        self.model, self.result = self._adjust(self.case)

    def finalize(self) -> None:
        """The clean solution: a nonlinear model is iterated on from its solution until
        the last step changes no computed value by more than FINAL_STEP sigmas (a linear
        one is exact already)."""
        if not self.model.linear:
            opts = replace(self.options or AdjustOptions(), step_tolerance=FINAL_STEP)
            self.result = adjust(self.model, self.case.sigma0, opts, x0=self.result.x)

    def snapshot_model(self):
        return self.model
