"""Functional models: ``build_model(case)`` turns a case into its functional model."""


def build_model(case):
    if case.model_type == "planar-block":
        from snoop.models.planar import PlanarBlockModel
        return PlanarBlockModel(case)
    if case.model_type == "bundle":
        from snoop.models.bundle import BundleBlockModel
        return BundleBlockModel(case)
    raise ValueError(f"no functional model for {case.model_type!r}")
