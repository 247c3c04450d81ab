"""*Functional models*: set-up (observations, unknowns, approximations) and evaluation
(computed values and Jacobian) of one family each: ``planar`` (PAT-M 4 independent
models), ``bundle`` (collinearity, DGAP / PAT-B), ``linear`` (any l + v = A x),
``network`` (geodetic networks as GNU Gama defines them). The
registry (:mod:`snoop.registry`) says which model adjusts which case."""
