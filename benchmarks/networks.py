"""Benchmark: geodetic networks adjusted with every redundancy number.

    python benchmarks/networks.py                 # 10 000-point levelling, 2 000-point direction/distance
    python benchmarks/networks.py level 2500      # one network of another size
    python benchmarks/networks.py grid 500
    python benchmarks/networks.py grid0 500       # without approximate coordinates in the input

Each network is generated as gama-local XML (snoop.synthetic.network), read by the
real reader, built (approximate coordinates, datum analysis) and adjusted with all
r_i; each runs in its own process so the peak memory is its own. Prints points,
observations, unknowns, the times of reading, building and adjusting, sum r - f (0
up to rounding) and the peak memory.
"""
from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def one(kind: str, points: int) -> dict:
    from snoop.adjustment import adjust
    from snoop.io.network import read_gama_case
    from snoop.models.network import NetworkModel
    from snoop.synthetic.network import direction_distance_network, levelling_network

    side = max(2, round(points ** 0.5))
    if kind == "level":
        net = levelling_network(side, side, seed=1)
    elif kind == "grid":
        # approximate coordinates given (off by 5 cm), as a surveyor's project has them
        net = direction_distance_network(side, side, seed=1, approximate=0.05)
    else:
        # "grid0": no approximate coordinates, only the four corners known: snoop computes them
        net = direction_distance_network(side, side, seed=1)
    with tempfile.TemporaryDirectory() as d:
        path = net.write(Path(d) / f"{kind}.gkf")
        t0 = time.perf_counter()
        case = read_gama_case(path)
        t1 = time.perf_counter()
        model = NetworkModel(case)
        t2 = time.perf_counter()
        res = adjust(model, case.sigma0)
        t3 = time.perf_counter()
    act = res.active & ~model.observations.constraint
    return {"network": kind, "points": side * side, "observations": int(res.n), "unknowns": int(res.u),
            "redundancy": int(res.redundancy), "iterations": int(res.iterations), "read_s": t1 - t0,
            "build_s": t2 - t1, "adjust_with_all_r_s": t3 - t2,
            "sum_r_minus_f": float(res.redundancy_numbers[act].sum() - res.redundancy),
            "sigma0": float(res.sigma0), "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main(argv):
    if len(argv) >= 2 and argv[0] == "--one":
        print(json.dumps(one(argv[1], int(argv[2]))))
        return 0
    jobs = [(argv[0], int(argv[1]))] if len(argv) == 2 else [("level", 10_000), ("grid", 2_000), ("grid0", 2_000)]
    print(f"{'network':>8} {'points':>7} {'obs':>7} {'unknowns':>8} {'f':>7} {'it':>3} {'read s':>7} "
          f"{'build s':>8} {'adjust+r s':>10} {'sum r - f':>10} {'peak MB':>8}")
    for kind, n in jobs:
        out = subprocess.run([sys.executable, __file__, "--one", kind, str(n)], capture_output=True, text=True,
                             check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"{r['network']:>8} {r['points']:>7} {r['observations']:>7} {r['unknowns']:>8} {r['redundancy']:>7} "
              f"{r['iterations']:>3} {r['read_s']:7.2f} {r['build_s']:8.2f} {r['adjust_with_all_r_s']:10.2f} "
              f"{r['sum_r_minus_f']:10.2e} {r['peak_mb']:8.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
