"""The bundle block's presenter: its JSON parts and DGAP's listing (no per-run
listing, no overview figure yet)."""
from __future__ import annotations

from snoop.output.bundle_results import model_json
from snoop.output.dgap_listing import dgap_listing
from snoop.output.presenter import Presenter


class BundlePresenter(Presenter):
    def model_json(self, model, result) -> dict:
        return model_json(model, result)

    def listing(self, model, result) -> str:
        return dgap_listing(model, result)
