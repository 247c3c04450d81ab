"""Geometry shared by readers, models and listings: rotation matrices, DGAP's tables
of units and parameterisations, the additional-parameter bases. A leaf: imports
nothing of snoop."""
