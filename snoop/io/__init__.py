"""Reading cases: ``read_case(path)`` dispatches on the case's model type."""
from snoop.io.case import read_case, DEFAULT_CASE

__all__ = ["read_case", "DEFAULT_CASE"]
