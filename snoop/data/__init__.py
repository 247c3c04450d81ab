"""The in-memory records of the cases, one module per model family (planar, bundle,
linear, network). A case record has ``name``, ``model_type``, ``sigma0`` (a priori sigma of unit
weight, units of the observations), ``description``, ``warnings`` (optional), and the
edits of screening: ``apply(elimination) -> (new case, elimination)`` and
``revert(elimination) -> new case``, both without changing the record itself."""
