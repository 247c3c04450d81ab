"""The records of a planar independent-model block (PAT-M 4 style) and its edits.

A :class:`PlanarCase` is what ``io.planar`` reads from ``models.csv`` and
``control.csv`` and what ``models.planar`` adjusts. Eliminations are made on a copy
(:meth:`PlanarCase.apply`, :meth:`PlanarCase.revert`): inputs are never changed.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from snoop.problem import Action, Elimination, ObservationKind


class PlanarKind(ObservationKind):
    """The observations of a planar block."""

    CONTROL = ("control", 0, "control {point} {component}")            # given X, Y of a control point
    MODEL_POINT = ("model-point", 1, "model {group} point {point} {component}")   # transformed x, y


@dataclass(frozen=True)
class Measurement:
    """A point measured in one model: model coordinates x, y (metres)."""

    model: str
    point: str
    x: float
    y: float
    code: str = ""
    sx: float | None = None
    sy: float | None = None
    line: int | None = None
    extra: tuple = ()          # other columns of the input row, (name, value) pairs
    original_point: str | None = None   # detached from this tie point (PAT-M renumbering)
    use: str = "xy"            # components that take part in the adjustment

    @property
    def observes(self) -> str:
        """The point this measurement observes: the original one when detached."""
        return self.original_point or self.point


@dataclass(frozen=True)
class ControlPoint:
    """Given ground coordinates X, Y (metres) with PAT-M weight group (1 normal, 2 weight 0)."""

    point: str
    X: float
    Y: float
    sx: float | None = None
    sy: float | None = None
    group: int = 1
    line: int | None = None
    extra: tuple = ()
    use: str = "xy"            # components with normal weight (group 1 only)


DEFAULT_DETACH_FORMAT = "{k}{point:0>6}"   # PAT-M: 221 -> 1000221, 2000221, ...


@dataclass
class PlanarCase:
    name: str
    directory: Path
    sigma0: float
    measurements: list
    control: list
    description: str = ""
    models_file: str = "models.csv"
    control_file: str = "control.csv"
    toml_text: str = ""
    model_columns: list = field(default_factory=list)
    control_columns: list = field(default_factory=list)
    model_type: str = "planar-block"
    detach_format: str = DEFAULT_DETACH_FORMAT

    def copy(self, **changes) -> "PlanarCase":
        new = replace(self, **changes)
        new.measurements = list(changes.get("measurements", self.measurements))
        new.control = list(changes.get("control", self.control))
        return new

    @property
    def model_ids(self) -> list:
        return list(dict.fromkeys(m.model for m in self.measurements))

    # -- edits ---------------------------------------------------------------------
    def apply(self, e: Elimination) -> tuple["PlanarCase", Elimination]:
        """A new case with ``e`` made (seed 002): a control point goes to weight group 2,
        a detached tie measurement is renumbered (``detach_format``), a removed
        component leaves the ``use`` column. Returns the case and ``e`` with the new
        number of a detached measurement."""
        comps = set(e.component)
        if e.kind == PlanarKind.CONTROL:
            return self.copy(control=[self._control_use(c, e.point, comps, undo=False) for c in self.control]), e
        measurements, made = [], e
        taken = {m.point for m in self.measurements}
        for m in self.measurements:
            if m.model == str(e.group) and m.point == e.point:
                if e.action == Action.DETACH:
                    new_number = self._new_number(m.point, taken)
                    made = replace(e, new_point=new_number, code=m.code)
                    m = replace(m, point=new_number, original_point=m.point, code="SP 1")
                else:
                    m = replace(m, use="".join(sorted(set(m.use) - comps)))
            measurements.append(m)
        return self.copy(measurements=measurements), made

    def revert(self, e: Elimination) -> "PlanarCase":
        """A new case with ``e`` undone (the observation is put back)."""
        comps = set(e.component)
        if e.kind == PlanarKind.CONTROL:
            return self.copy(control=[self._control_use(c, e.point, comps, undo=True) for c in self.control])
        measurements = []
        for m in self.measurements:
            if e.action == Action.DETACH:
                if m.model == str(e.group) and m.point == e.new_point:
                    m = replace(m, point=m.original_point, original_point=None, code=m.code if e.code is None else e.code)
            elif m.model == str(e.group) and m.point == e.point:
                m = replace(m, use="".join(sorted(set(m.use) | comps)))
            measurements.append(m)
        return self.copy(measurements=measurements)

    @staticmethod
    def _control_use(c: ControlPoint, point: str, comps: set, undo: bool) -> ControlPoint:
        if c.point != point:
            return c
        use = set(c.use) | comps if undo else set(c.use) - comps
        return replace(c, use="".join(sorted(use)) if use else "xy", group=1 if use else 2)

    def _new_number(self, point: str, taken: set) -> str:
        k = 1
        while True:
            new = self.detach_format.format(k=k, point=point)
            if new not in taken:
                return new
            k += 1
