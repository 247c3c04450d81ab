"""Plain input records (dataclasses) of the functional-model families."""
