"""One row per observation (``--table FILE``), for pandas and the rest of the data world.

``.csv`` (the csv module, a header line of column names) or ``.parquet`` (pyarrow, the
extra ``snoop-qa[table]``; each column's unit and meaning in its field metadata). The
columns (:data:`COLUMNS`) are those of the JSON's OBSERVATION records that a table
wants, plus the outcome of the screening: the action that took the observation out
and the run after which it was decided. Values are in the units of the observation as
the JSON has them (:func:`internal_unit`: metres, radians; image coordinates in metres
after the file's scale); ``display_factor`` times a value gives it in
``display_unit``, the unit the listings use. Rows in the model's order.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import orjson

from snoop.errors import UsageError
from snoop.output.format import display_scale_of
from snoop.statistics import BMethod, observation_statistics

# name: what it is and its unit ("unit" column: the unit of the observation on that row)
COLUMNS = {
    "kind": "observation kind (model-point, control, image-point, distance, ...)",
    "group": "model, image or station the observation belongs to",
    "point": "point id",
    "label": "the observation as the listings name it",
    "component": "coordinate or part of the observation (x, y, z, Xo, ...)",
    "unit": "the unit of observed, computed, v, sigma, nabla and mdb on this row",
    "observed": "observed value [unit]",
    "computed": "adjusted (computed) value [unit]",
    "v": "residual v = computed - observed [unit]",
    "sigma": "a priori standard deviation [unit]",
    "redundancy_number": "redundancy number r [1]",
    "w": "Baarda's w (a priori sigma0) [1]",
    "tau": "Pope's tau (a posteriori sigma0) [1]",
    "nabla": "estimated gross error -v/r (weight 0: -v) [unit]",
    "mdb": "minimal detectable bias, B-method [unit]",
    "in_adjustment": "the observation is in the final adjustment (weight above 0)",
    "action": "how the screening took it out (remove, weight-0, detach, accommodate), empty when it stays in",
    "eliminated_after_run": "the run after which it was taken out (0: stays in)",
    "part": "connected part of the block (1, 2, ...)",
    "display_factor": "display_factor x value = the value in display_unit [1]",
    "display_unit": "the unit the listings show v, nabla and mdb of this kind in",
}

_INTERNAL = {"mm": "m", "um": "m", "px": "m", "mrad": "rad", "cc": "rad", "mgon": "rad"}


def internal_unit(display_factor: float, display_unit: str) -> str:
    """The unit a value is held in, from the unit the listings show it in: the display
    unit itself when its factor is 1 (control coordinates in m), else its base (mm, um,
    px: m; mrad: rad); "" where it does not say (the model's ``observation_unit`` then,
    "" where a kind has no single unit: an exterior orientation's positions and angles)."""
    if display_factor == 1.0:
        return display_unit
    return _INTERNAL.get(display_unit, "")


def observation_table(model, result, sr=None, bmethod: BMethod = BMethod()) -> dict:
    """The columns of the table (name -> list, one entry per observation) of the
    adjustment ``result`` of ``model``; ``sr``: the screening it is the clean solution
    of (for the action and the run of each elimination). Constraint rows (datum
    conditions, a quaternion's unit norm) are left out, as in the JSON."""
    n = len(result.observations)
    obs = result.observations
    st = observation_statistics(result, bmethod)
    keep = np.flatnonzero(~np.asarray(obs.constraint, bool))    # constraint rows are no observations
    kinds = [str(k) for k in obs.kind]
    scales = {k: display_scale_of(model, k) for k in dict.fromkeys(obs.kind)}
    factor = np.array([scales[k][0] for k in obs.kind], float)
    disp = [scales[k][1] for k in obs.kind]
    units = {k: internal_unit(*scales[k]) or model.observation_unit for k in scales}
    action, after = [""] * n, np.zeros(n, np.int64)
    if sr is not None:
        where = {(str(obs.kind[i]), str(obs.group[i]), str(obs.point[i]), str(obs.component[i])): i
                 for i in range(n)}
        for e in sr.kept_out:
            made = e if e.edit is None else e.edit
            for comp in made.component:
                i = where.get((str(made.kind), str(made.group), str(made.listed_point), comp))
                if i is not None:
                    action[i], after[i] = str(e.action), e.run
    table = {
        "kind": kinds, "group": [str(g) for g in obs.group], "point": [str(p) for p in obs.point],
        "label": [obs.label(i) for i in range(n)], "component": [str(c) for c in obs.component],
        "unit": [units[k] for k in obs.kind],
        "observed": np.asarray(obs.observed, float), "computed": np.asarray(result.computed, float),
        "v": np.asarray(result.v, float), "sigma": np.asarray(st.sigma, float),
        "redundancy_number": np.asarray(st.redundancy_numbers, float), "w": np.asarray(st.w, float),
        "tau": np.asarray(st.tau, float), "nabla": np.asarray(st.nabla, float), "mdb": np.asarray(st.mdb, float),
        "in_adjustment": np.asarray(result.active, bool), "action": action, "eliminated_after_run": after,
        "part": np.asarray(result.part_of_observation, np.int64) + 1, "display_factor": factor,
        "display_unit": disp}
    if len(keep) == len(obs):
        return table
    return {name: col[keep] if isinstance(col, np.ndarray) else [col[i] for i in keep] for name, col in table.items()}


def write_table(table: dict, path) -> Path:
    """Write ``table`` (:func:`observation_table`) by the suffix of ``path``: .csv or
    .parquet. UsageError for another suffix, or .parquet without pyarrow."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise UsageError(f"--table {path}: give a .csv or .parquet file")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".parquet":
        _write_parquet(table, path)
    else:
        _write_csv(table, path)
    return path


def _write_csv(table: dict, path: Path) -> None:
    names = list(table)
    cols = []
    for name in names:
        col = table[name]
        if isinstance(col, np.ndarray) and col.dtype.kind == "f":
            col = _numbers(col)
        elif isinstance(col, np.ndarray) and col.dtype == bool:
            col = ["true" if x else "false" for x in col.tolist()]
        elif isinstance(col, np.ndarray):
            col = col.tolist()
        cols.append(col)
    with path.open("w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(names)
        out.writerows(zip(*cols))


def _numbers(col: np.ndarray) -> list:
    """The shortest text that reads back to the same float (orjson's, in C), "" for nan."""
    if not len(col):
        return []
    text = orjson.dumps(np.ascontiguousarray(col, float), option=orjson.OPT_SERIALIZE_NUMPY).decode()
    return ["" if t == "null" else t for t in text[1:-1].split(",")]


def _write_parquet(table: dict, path: Path) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise UsageError(f"--table {path}: Parquet needs pyarrow (pip install 'snoop-qa[table]'); "
                         f"or give a .csv file") from None
    fields, arrays = [], []
    for name, col in table.items():
        arr = pa.array(col, from_pandas=True) if not isinstance(col, np.ndarray) or col.dtype.kind != "f" \
            else pa.array(col, mask=~np.isfinite(col))
        fields.append(pa.field(name, arr.type, metadata={"description": COLUMNS[name]}))
        arrays.append(arr)
    pq.write_table(pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata={
        "schema": "snoop.table/1", "rows": "one per observation, in the model's order"})), path)
