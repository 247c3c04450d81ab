"""The planar block's presenter: its JSON (adjusted points, the models' similarities,
single points), the PAT-M 4 listing per run with its CHV flags, and the block
overview figure."""
from __future__ import annotations

from snoop.models.planar import PlanarKind
from snoop.output.patm import listing_rows, patm_listing, patm_statistics, patm_text
from snoop.output.presenter import Presenter, RunView


def points_json(model, result) -> dict:
    """Adjusted coordinates and their a posteriori sigmas (metres)."""
    sig = result.parameter_sigmas()
    out = {}
    for p, (X, Y) in model.base_model.point_coordinates(result.x).items():
        j = model.base_model.u_models + 2 * model.base_model.point_index[p]
        out[p] = {"X": X, "Y": Y, "sX": sig[j], "sY": sig[j + 1]}
    return out


class PlanarPresenter(Presenter):
    def model_json(self, model, result) -> dict:
        parts = model.base_model.model_parts()
        return {"points": points_json(model, result),
                "models": {m: {**model.base_model.transformation(result.x, m), "part": int(parts[k]) + 1}
                           for k, m in enumerate(model.base_model.model_ids)},
                "single_points": [{"model": model.base_model.case.measurements[k].model,
                                   "point": model.base_model.case.measurements[k].point}
                                  for k in model.base_model.single_points]}

    def listing(self, model, result) -> str:
        return patm_listing(model, result)

    def run_view(self, model, result, title: str, settings=None, alpha: float | None = None) -> RunView:
        """PAT-M's listing of the run; its flags are the CHV digits (check values, not
        a level: ``settings`` and ``alpha`` do not change them)."""
        st = patm_statistics(model, result)
        rows = listing_rows(model, result, st.check_values)
        flagged = [(PlanarKind.MODEL_POINT, r.model, r.point, "".join(c for c, ch in zip("xy", r.flag) if ch.isdigit()))
                   for r in rows if r.section == "model" and any(ch.isdigit() for ch in r.flag)]
        return RunView(patm_text(st, rows, title), flagged, st.check_values)

    def run_listing_text(self) -> str:
        return ("PAT-M 4 listing of every adjustment run, laid out as the PAT-M 4 block adjustment prints it (CHV: "
                "'.' below the check value 3 x RMS MP, else 1 + floor(log3(|v| / check value)), at most 9)")

    def overview(self, model, result, title: str, flagged=(), eliminated=(), settings=None,
                 alpha: float | None = None):
        from snoop.output.figures import block_overview   # matplotlib: the optional extra "report"
        return block_overview(model, result, title, [(g, p) for _, g, p, _ in flagged], eliminated)
