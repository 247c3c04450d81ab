"""The bundle block's presenter: its JSON parts, DGAP's listing and, for GNSS/IMU
blocks, the drift of the correction polynomials against time (no per-run listing, no
overview figure yet)."""
from __future__ import annotations

from snoop.output.bundle_results import model_json
from snoop.output.dgap_listing import dgap_listing
from snoop.output.gnss_figure import DRIFT_CAPTION, drift_figures
from snoop.output.presenter import Presenter


class BundlePresenter(Presenter):
    def model_json(self, model, result) -> dict:
        return model_json(model, result)

    def listing(self, model, result) -> str:
        return dgap_listing(model, result)

    def figures(self, model, result) -> list:
        return [(name, fig, DRIFT_CAPTION[kind]) for name, kind, fig in drift_figures(model, result)]
