import os
from pathlib import Path

import pytest

# pytest-xdist's workers (-n N) start with COLUMNS=80 in their environment, which would
# make the command line's tables that narrow (cli._columns); the tests expect a plain
# run's width (no COLUMNS), and those that want a width set it themselves
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.pop("COLUMNS", None)

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"


@pytest.fixture
def cases_dir():
    return CASES
