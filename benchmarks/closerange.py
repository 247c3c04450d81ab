"""Time and memory of snoop on DBAT's three close-range projects (../shared/cases/real).

    .venv/bin/python benchmarks/closerange.py [camcal sxb roma] [--dgap] [--cli]

Each project runs in a fresh process (its peak memory is that process's maximum
resident set): reading the case (PhotoModeler / DBAT files), building the bundle model
(set-up and approximations), the adjustment with every redundancy number (Gauss-Newton,
reduced normal equations, hat values), wall clock and CPU seconds of each step, and
sigma0 against DBAT's printed value. ``--dgap`` adds the shared DGAP conversions (the
australis AP set, not DBAT's model); ``--cli`` times ``snoop adjust`` end to end (with
the import of the package and the terminal tables).

Figures on the 2-core machine (CPU seconds; wall seconds equal them when the machine is
otherwise idle; other jobs on it stretch wall time and move CPU time by 20-30 %), roma,
26 321 points, 181 122 observations, 79 321 unknowns:

| state | snoop adjust | peak memory |
|---|---|---|
| the issue's report (DGAP conversion, before the vectorised intersection) | 71 s | 2 GB |
| DGAP conversion, at the start of this work | 33 s wall | 1.26 GB |
| close-range reader + Brown model, before tuning (7 iterations) | 36 s wall, 17 s CPU | 1.22 GB |
| after tuning (5 iterations) | 9-11 s CPU (import 1.0-1.5, read 1.0-1.4, build 1.0-1.1, adjust 5.3-6.3) | 0.69-0.76 GB |

What the tuning did: the solver builds T = A_r - A_e M, A_e N_ee^-1 and the row groups'
supports only for the statistics, not in every iteration; the ordering's structure is
the union of the groups' supports (not |T|'|T|, 113 M products); P A by scaling rows
instead of products with diag(p); the point blocks' 3 x 3 inverses gathered from the
COO entries and checked by a bound on the smallest eigenvalue; the reduced system
(358 orientation and camera unknowns) keeps its dense inverse, from which the row
groups' Qrr blocks are gathered when they are used instead of being stored (162 MB);
the previous factorisation is released before the next one is built; the model's
set-up (points, unknowns, image rows, intersection) is vectorised; ids and file names
are converted once per distinct text; and the close-range convergence limit is a step
that moves no image point by more than 1/500 of its sigma (DBAT's 5 iterations; the
printed camera digits of camcal need that much).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "cases" / "real"
PROJECTS = {"camcal": ROOT / "cases" / "real" / "dbat-camcal", "sxb": ROOT / "cases" / "real" / "dbat-sxb",
            "roma": ROOT / "cases" / "real" / "dbat-roma"}
DGAP = {name: DATA / f"dbat-{name}" / "dgap" / "project.cfg" for name in PROJECTS}
DBAT_SIGMA0 = {"camcal": "1.6148", "sxb": "1.1786", "roma": "0.582769"}

CHILD = r"""
import json, sys, time
t = (time.perf_counter(), time.process_time())
out = {}
def lap(name):
    global t
    now = (time.perf_counter(), time.process_time())
    out[name] = (now[0] - t[0], now[1] - t[1]); t = now
from snoop import registry
from snoop.adjustment import adjust
lap("import")
case = registry.read_case(sys.argv[1]); lap("read")
model = registry.build_model(case); lap("build")
res = adjust(model, case.sigma0); lap("adjust")
out["sigma0"] = res.sigma0 / res.sigma0_prior
out["iterations"] = res.iterations
out["n"], out["u"] = res.n, res.u
print(json.dumps(out))
"""


def run_child(args) -> tuple[dict | None, float, float, float, str]:
    """Run ``args`` in a fresh process: (its JSON output or None, wall seconds, CPU
    seconds, peak memory in MB, stderr)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    out, err = proc.stdout.read(), proc.stderr.read()
    peak = usage.ru_maxrss / 1024.0                    # KB on Linux
    try:
        data = json.loads(out.strip().splitlines()[-1]) if out.strip() else None
    except json.JSONDecodeError:
        data = None
    data = data if isinstance(data, dict) else None
    return data, wall, usage.ru_utime + usage.ru_stime, peak, err


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("projects", nargs="*", default=list(PROJECTS), metavar="PROJECT",
                    help=f"some of {', '.join(PROJECTS)} (default: all)")
    ap.add_argument("--dgap", action="store_true", help="also the shared DGAP conversions")
    ap.add_argument("--cli", action="store_true", help="also time `snoop adjust` end to end")
    args = ap.parse_args(argv)
    if not DATA.exists():
        print(f"DBAT's data not found in {DATA} (../shared/cases/real): nothing to measure")
        return 0
    print(f"{'project':<14}{'import':>14}{'read':>14}{'build':>14}{'adjust':>14}{'total cpu':>11}{'peak MB':>9}"
          f"{'iter':>6}  sigma0 (DBAT)")
    print(f"{'':<14}{'wall / cpu s':>14}{'wall / cpu s':>14}{'wall / cpu s':>14}{'wall / cpu s':>14}")
    runs = [(name, str(PROJECTS[name])) for name in args.projects]
    if args.dgap:
        runs += [(f"{name} (dgap)", str(DGAP[name])) for name in args.projects]
    for label, path in runs:
        data, wall, cpu, peak, err = run_child([sys.executable, "-c", CHILD, path])
        if data is None:
            print(f"{label:<14} failed: {err.strip().splitlines()[-1] if err.strip() else '?'}")
            continue
        name = label.split()[0]
        cols = "".join(f"{data[k][0]:>7.2f} /{data[k][1]:>5.2f}" for k in ("import", "read", "build", "adjust"))
        print(f"{label:<14}{cols}{cpu:>11.2f}{peak:>9.0f}{data['iterations']:>6}  "
              f"{data['sigma0']:.6f} ({DBAT_SIGMA0[name]})")
    if args.cli:
        for name in args.projects:
            _, wall, cpu, peak, err = run_child([sys.executable, "-m", "snoop", "adjust", str(PROJECTS[name])])
            print(f"snoop adjust {name}: {wall:.2f} s wall, {cpu:.2f} s CPU, {peak:.0f} MB peak")
    return 0


if __name__ == "__main__":
    sys.exit(main())
