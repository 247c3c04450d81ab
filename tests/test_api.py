"""The package's public names (snoop/__init__.py): ``__all__``, ``dir(snoop)``, the
imports type checkers see, and that each name resolves to the object its module
defines, on first use (``import snoop`` alone loads no numpy: tests/test_startup.py)."""
import ast
import importlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import snoop
from snoop.synthetic.network import levelling_network

ROOT = Path(__file__).resolve().parents[1]


def test_every_name_of_all_is_listed_by_dir_and_resolves_to_its_module_object():
    assert set(snoop.__all__) == set(snoop._API) and len(snoop.__all__) == len(set(snoop.__all__))
    assert {"adjust", "AdjustOptions", "FunctionalModel"} <= set(snoop.__all__)
    assert set(snoop.__all__) <= set(dir(snoop)) and "__version__" in dir(snoop)
    for name in snoop.__all__:
        value = getattr(snoop, name)
        defined = getattr(importlib.import_module(snoop._API[name]), name)
        assert value is defined, name


def test_the_type_checking_imports_name_exactly_all():
    tree = ast.parse((ROOT / "snoop" / "__init__.py").read_text())
    blocks = [n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING"]
    assert len(blocks) == 1
    imported = {}
    for stmt in blocks[0].body:
        assert isinstance(stmt, ast.ImportFrom)
        imported.update({a.name: stmt.module for a in stmt.names})
    assert imported == snoop._API


def test_dir_imports_nothing_and_a_name_imports_its_module_on_first_use():
    code = ("import json, sys, snoop\nnames = dir(snoop)\nbefore = 'numpy' in sys.modules\n"
            "snoop.FunctionalModel\nprint(json.dumps([before, 'numpy' in sys.modules, 'adjust' in names]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == [False, True, True]


def test_snoop_adjust_adjusts_a_model_as_adjust_case_does(tmp_path):
    case = snoop.read_case(levelling_network(4, 4, seed=2).write(tmp_path / "level.gkf"))
    model, result = snoop.adjust_case(case)
    again = snoop.adjust(snoop.build_model(case), case.sigma0, snoop.AdjustOptions())
    assert isinstance(model, snoop.FunctionalModel) and isinstance(again, snoop.AdjustmentResult)
    np.testing.assert_array_equal(again.x, result.x)
    assert again.sigma0 == result.sigma0
