"""The code stays free of what pyflakes finds (unused imports and locals, undefined
names, f-strings without placeholders): issue 24. pyflakes does not honour noqa, so
nothing can hide behind one."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("tree", ["snoop", "tests", "benchmarks"])
def test_pyflakes_finds_nothing(tree):
    api = pytest.importorskip("pyflakes.api")
    from pyflakes.reporter import Reporter
    import io
    out, err = io.StringIO(), io.StringIO()
    count = api.checkRecursive([str(ROOT / tree)], Reporter(out, err))
    assert count == 0, out.getvalue() + err.getvalue()
