"""Start-up imports only what a verb needs (issue 22): the command line's module, its
help and usage imports neither numpy nor scipy; no path imports scipy.stats (the
quantiles come from scipy.special, tests/test_quantiles.py); the registry resolves a
model's modules when the model is first used; the output modules are imported by the
verbs and options that write them. Checked on sys.modules of fresh processes, not on
wall time (benchmarks/startup.py measures that)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from snoop import registry
from snoop.synthetic.network import levelling_network

ROOT = Path(__file__).resolve().parents[1]
NUMERICAL = ("numpy", "scipy")
OUTPUTS = ("snoop.output.json", "snoop.output.html", "snoop.output.figures", "snoop.output.compare",
           "snoop.output.history", "snoop.output.patm", "snoop.output.dgap_listing", "matplotlib")


def _modules_after(code: str, *argv: str) -> tuple[int, set]:
    """(exit code of the command line, or 0, and the modules loaded) of ``code`` run in a
    fresh interpreter; ``code`` may set ``rc``."""
    script = ("import json, sys\nrc = 0\n" + code +
              "\nsys.stdout = sys.__stdout__\nprint('\\n' + json.dumps([rc, sorted(sys.modules)]))")
    out = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True, text=True, cwd=ROOT,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    rc, mods = json.loads(out.stdout.strip().splitlines()[-1])
    return rc, set(mods)


def _loaded(mods: set, prefixes) -> list:
    return sorted(m for m in mods if any(m == p or m.startswith(p + ".") for p in prefixes))


_RUN_CLI = "import io\nfrom snoop.cli import main\nsys.stdout = io.StringIO()\nrc = main(sys.argv[1:])"
_RUN_CLI_QUIET = _RUN_CLI.replace("rc =", "sys.stderr = io.StringIO()\nrc =")


def test_importing_the_command_line_loads_no_statistics_no_outputs_no_numpy():
    out = subprocess.run([sys.executable, "-c", "import snoop.cli, sys; print('scipy.stats' in sys.modules, "
                                                "'snoop.output.html' in sys.modules)"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["False", "False"], out.stdout + out.stderr
    _, mods = _modules_after("import snoop.cli")
    assert not _loaded(mods, ("snoop.output", "snoop.screening", "snoop.models", *NUMERICAL))


@pytest.mark.parametrize("argv,code", [(["--help"], 0), ([], 2), (["bogus"], 2)])
def test_help_and_usage_import_neither_numpy_nor_scipy(argv, code):
    rc, mods = _modules_after(_RUN_CLI_QUIET, *argv)
    assert rc == code
    assert not _loaded(mods, NUMERICAL), "snoop " + " ".join(argv)


def test_the_registry_resolves_a_model_when_it_is_first_used():
    _, mods = _modules_after("import snoop, snoop.registry\nsnoop.registry.plugin('network').read")
    assert not _loaded(mods, ("snoop.models", "snoop.output", "snoop.screening", "snoop.io.network", *NUMERICAL))
    _, mods = _modules_after("from snoop import registry\nregistry.plugin('network').build")
    assert "snoop.models.network" in mods and not _loaded(mods, ("snoop.models.bundle", "snoop.models.planar",
                                                                 "snoop.io.dgap", "snoop.output"))


def test_every_plugin_names_objects_that_exist():
    for p in registry.PLUGINS.values():
        assert callable(p.build) and callable(p.sample)
        assert p.read is None or callable(p.read)
        assert p.write is None or callable(p.write)
        assert callable(getattr(p.presenter, "listing", None)), p.model_type
    assert registry.plugin("bundle").presenter is registry.presenter_for("bundle")   # one instance


def test_adjust_and_screen_import_only_the_outputs_they_write(tmp_path):
    net = levelling_network(4, 4, seed=2).write(tmp_path / "level.gkf")
    rc, mods = _modules_after(_RUN_CLI, "adjust", str(net))
    assert rc == 0
    assert "snoop.models.network" in mods and "snoop.output.network" in mods
    assert not _loaded(mods, ("scipy.stats", "snoop.models.bundle", "snoop.models.planar", "snoop.batch.run",
                              *OUTPUTS))
    # nor what only bundles and writers need: the bundle's data records, xml.sax's
    # escaping (which imports urllib.request and http)
    assert not _loaded(mods, ("snoop.data.bundle", "xml.sax", "urllib.request", "http"))
    rc, mods = _modules_after(_RUN_CLI, "adjust", str(net), "--json", str(tmp_path / "a.json"))
    assert rc == 0 and "snoop.output.json" in mods and (tmp_path / "a.json").exists()
    rc, mods = _modules_after(_RUN_CLI, "screen", str(net), "--json", str(tmp_path / "s.json"))
    assert rc in (0, 1) and "snoop.output.json" in mods and "snoop.output.history" in mods
    assert not _loaded(mods, ("scipy.stats", "snoop.output.html", "snoop.output.figures", "snoop.batch.run",
                              "matplotlib"))
