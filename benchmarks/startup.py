"""Benchmark: start-up of the command line, whole processes (issue 22).

    python benchmarks/startup.py                  # best of 5 runs each, and the import-time offenders
    python benchmarks/startup.py --runs 10 --top 20
    python benchmarks/startup.py --root DIR       # another checkout (e.g. a `git archive` of an older commit)

Times, each the best of --runs whole processes (subprocess, wall clock):

* ``snoop --help``
* ``snoop adjust NET.gkf`` of a generated 100-point levelling network (10 x 10 grid,
  180 height differences: :func:`snoop.synthetic.network.levelling_network`)
* ``python -c "import snoop"``, and for scale the numpy and scipy modules every
  adjustment needs (``FLOOR``) and ``python -c pass`` (the interpreter)

twice: as the environment is (with ``PYTHONDONTWRITEBYTECODE`` set, snoop's own modules
are compiled from source in every process) and with a bytecode cache (a fresh
``PYTHONPYCACHEPREFIX``, warmed by one run first), as an installed package has it.
Then the top offenders of ``python -X importtime`` for ``snoop --help`` and ``snoop
adjust``: the imports with the largest cumulative time among the direct imports of
snoop's modules and of the top level, and the largest self times.

With ``--instructions`` it also counts the instructions of ``snoop adjust``, of the
numpy and scipy floor and of the interpreter under valgrind's callgrind (about 30 s
each): unlike wall times, these counts repeat from run to run whatever else the machine
is doing, so they tell how much of the start-up is snoop's own (its modules, reading,
adjusting, printing) and how much is the floor's.

The aims of issue 22: ``snoop --help`` <= 0.3 s and the 100-point adjustment <= 0.5 s
(GNU Gama: 0.01 s). The command line imports only what a verb needs (snoop.registry
resolves the model plug-ins on first use; the output modules are imported by the
verbs and options that write them).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# what any adjustment imports from numpy and scipy (the solver's): the floor of snoop adjust
FLOOR = "import numpy, scipy.sparse, scipy.sparse.csgraph, scipy.linalg, scipy.special, threadpoolctl"

# the command line without the console script, so that --root can point at another checkout
_SNOOP = "import sys; sys.argv[0] = 'snoop'; from snoop.cli import main; raise SystemExit(main())"


def _env(root: Path, pycache: str | None) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if pycache:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def best_of(cmd: list, env: dict, runs: int, expect: int | None = 0, cwd: Path = ROOT) -> tuple[float, float]:
    """(best, median) wall time of ``runs`` processes of ``cmd``."""
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=cwd)
        times.append(time.perf_counter() - t0)
        if expect is not None and p.returncode != expect:
            raise SystemExit(f"{' '.join(cmd)}: exit code {p.returncode}\n{p.stderr.decode()[-2000:]}")
    times.sort()
    return times[0], times[len(times) // 2]


def importtime(cmd_args: list, env: dict, cwd: Path = ROOT) -> list:
    """[(self us, cumulative us, depth, module)] of ``python -X importtime`` running the command line."""
    p = subprocess.run([sys.executable, "-X", "importtime", "-c", _SNOOP, *cmd_args], env=env, cwd=cwd,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rows = []
    for line in p.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)", line)
        if m:
            rows.append((int(m.group(1)), int(m.group(2)), (len(m.group(3)) - 1) // 2, m.group(4)))
    return rows


def instructions(cmd: list, env: dict, cwd: Path = ROOT) -> int | None:
    """Instructions executed by ``cmd`` (valgrind --tool=callgrind), None without valgrind.
    OpenBLAS runs one thread, so that its idle threads add nothing to the count."""
    if not shutil.which("valgrind"):
        return None
    env = dict(env, OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        p = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/out", *cmd], env=env,
                           cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    m = re.search(r"Collected : (\d+)", p.stderr)
    return int(m.group(1)) if m else None


def offenders(rows: list, top: int) -> list:
    """What the imports cost: the non-snoop modules that snoop's modules (or the top
    level) import directly, by package (two dotted components: scipy.stats, rich.console)
    and importer, with their cumulative times summed."""
    cost, stack = {}, []
    for _, cum_us, depth, name in reversed(rows):        # parents come after their children
        del stack[depth:]
        parent = stack[-1] if stack else None
        stack.append(name)
        if not name.startswith("snoop") and (parent is None or parent.startswith("snoop")):
            key = (".".join(name.split(".")[:2]), parent or "(top level)")
            cost[key] = cost.get(key, 0) + cum_us
    return sorted(((us, name, parent) for (name, parent), us in cost.items()), reverse=True)[:top]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="processes per command, the best counts (default 5)")
    ap.add_argument("--top", type=int, default=12, help="import-time offenders to list (default 12)")
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout to time (default this one)")
    ap.add_argument("--instructions", action="store_true",
                    help="also count instructions under valgrind's callgrind (repeatable; about 30 s per command)")
    args = ap.parse_args(argv)
    root = args.root.resolve()
    sys.path.insert(0, str(ROOT))
    from snoop.synthetic.network import levelling_network

    with tempfile.TemporaryDirectory() as tmp:
        net = levelling_network(10, 10, seed=1).write(Path(tmp) / "level100.gkf")
        commands = [("snoop --help", [sys.executable, "-c", _SNOOP, "--help"], 0),
                    ("snoop adjust (100-point levelling)", [sys.executable, "-c", _SNOOP, "adjust", str(net)], 0),
                    ('python -c "import snoop"', [sys.executable, "-c", "import snoop"], 0),
                    ("numpy + scipy as adjust needs them", [sys.executable, "-c", FLOOR], 0),
                    ("python -c pass (the interpreter)", [sys.executable, "-c", "pass"], 0)]
        plain = _env(root, None)
        cached = _env(root, str(Path(tmp) / "pycache"))
        print(f"{root}: best (median) of {args.runs} processes, seconds; python {sys.version.split()[0]}")
        print(f"{'command':<38} {'as the environment is':>22} {'with a .pyc cache':>20}")
        for label, cmd, code in commands:
            best_of(cmd, cached, 1, code, root)                  # warm the bytecode cache
            b1, m1 = best_of(cmd, plain, args.runs, code, root)
            b2, m2 = best_of(cmd, cached, args.runs, code, root)
            print(f"{label:<38} {b1:>12.3f} ({m1:.3f}) {b2:>10.3f} ({m2:.3f})")
        print("aims (issue 22): snoop --help <= 0.3 s, snoop adjust of 100 points <= 0.5 s; GNU Gama 0.01 s")
        if args.instructions:
            # the real interpreter, not a shell shim in front of it: valgrind counts what it runs
            exe = os.path.realpath(sys.executable)
            counts = {label: instructions([exe, *cmd[1:]], cached, root) for label, cmd, _ in commands}
            if None in counts.values():
                print("instructions: valgrind is not available")
            else:
                ours = counts["snoop adjust (100-point levelling)"] - counts["numpy + scipy as adjust needs them"]
                print("\ninstructions (callgrind, .pyc cached), 1e9:")
                for label, n in counts.items():
                    print(f"  {label:<38} {n / 1e9:>7.3f}")
                floor = counts["numpy + scipy as adjust needs them"]
                print(f"  snoop adjust beyond the floor (snoop's modules, reading, adjusting, printing): "
                      f"{ours / 1e9:.3f}, {ours / floor:.0%} of the floor; adjust / floor {(ours + floor) / floor:.2f}")

        for label, cmd_args in (("snoop --help", ["--help"]), ("snoop adjust", ["adjust", str(net)])):
            rows = importtime(cmd_args, cached, root)
            total = sum(r[0] for r in rows)
            loaded = {r[3] for r in rows}
            heavy = [m for m in ("numpy", "scipy", "scipy.sparse", "scipy.linalg", "scipy.special", "scipy.stats",
                                 "matplotlib", "rich", "snoop.screening", "snoop.output.json", "snoop.output.html")
                     if m in loaded]
            print(f"\n-X importtime, {label} (.pyc cached): {len(rows)} modules, {total / 1e6:.3f} s of imports; "
                  f"loads {', '.join(heavy) or 'none of numpy, scipy, rich'}")
            print(f"  {'cumulative s':>12}  module  (imported by)")
            for cum, name, parent in offenders(rows, args.top):
                print(f"  {cum / 1e6:>12.3f}  {name}  ({parent})")
            own = sorted((r for r in rows if r[3].startswith("snoop")), reverse=True)[:5]
            print("  snoop's own modules, self time: " + ", ".join(f"{n} {s / 1e3:.1f} ms" for s, _, _, n in own))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
