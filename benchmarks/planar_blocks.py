"""Benchmark: adjusting regular horizontal blocks and computing every redundancy number.

    python benchmarks/planar_blocks.py            # 1 000 and 10 000 models
    python benchmarks/planar_blocks.py 100 1000   # other sizes (number of models)

Prints, per block size: observations, unknowns, time to build the model, time to adjust
(factorisation and solve), time for all redundancy numbers r_i (selected inversion),
peak memory of the process (each size runs in its own process), and the same for a dense
computation (numpy: N^-1 and diag(A N^-1 A')) where it fits in memory, with the ratio.
Target on the 2-core machine: 10 000 models with all r_i in under 10 s.
"""
from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DENSE_LIMIT_GB = 8.0


def shape_for(models: int) -> tuple[int, int]:
    """Strips x models per strip for a block of about ``models`` models (1 : 4)."""
    strips = max(1, int(round((models / 4) ** 0.5)))
    return strips, max(1, round(models / strips))


def one(models: int, dense: bool) -> dict:
    import numpy as np
    from snoop.adjustment import adjust
    from snoop.models.planar import PlanarBlockModel
    from snoop.solver import ReducedNormalEquations
    from snoop.synthetic.planar import make_planar_block

    strips, per = shape_for(models)
    block = make_planar_block(strips, per, seed=1)
    t0 = time.perf_counter()
    model = PlanarBlockModel(block.case)
    t1 = time.perf_counter()
    res = adjust(model, block.case.sigma0)
    t2 = time.perf_counter()
    # the redundancy numbers alone (selected inversion and the grouped quadratic forms)
    rne = ReducedNormalEquations(res.jacobian, res.weights, model.parameters.point_blocks)
    t3 = time.perf_counter()
    h = rne.hat_diagonal()
    t4 = time.perf_counter()
    out = {"models": strips * per, "strips": strips, "per_strip": per, "observations": int(res.n),
           "unknowns": int(res.u), "build_s": t1 - t0, "adjust_with_all_r_s": t2 - t1,
           "factorise_s": t3 - t2, "all_r_s": t4 - t3, "sum_r_minus_f": float(res.redundancy_numbers[res.active].sum() - res.redundancy),
           "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if dense:
        need_gb = 8 * (res.u ** 2 * 2 + res.jacobian.shape[0] * res.u * 2) / 1e9
        out["dense_need_gb"] = need_gb
        if need_gb <= DENSE_LIMIT_GB:
            t5 = time.perf_counter()
            a = res.jacobian.toarray()
            n_mat = a.T @ (res.weights[:, None] * a)
            q = np.linalg.inv(n_mat)
            hd = np.einsum("ij,ij->i", a @ q, a)
            t6 = time.perf_counter()
            out["dense_s"] = t6 - t5
            out["dense_max_diff"] = float(np.abs(hd - h).max())
            out["peak_mb_with_dense"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(argv):
    if argv[:1] == ["--one"]:
        print(json.dumps(one(int(argv[1]), dense=True)))
        return 0
    sizes = [int(a) for a in argv] or [1000, 10000]
    print(f"{'models':>7} {'obs':>8} {'unknowns':>8} {'build s':>8} {'adjust s':>9} {'all r s':>8} "
          f"{'peak MB':>8} {'dense s':>8} {'ratio':>7}  note")
    for m in sizes:
        p = subprocess.run([sys.executable, __file__, "--one", str(m)], capture_output=True, text=True)
        if p.returncode:
            print(f"{m:>7} failed: {p.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(p.stdout)
        dense = r.get("dense_s")
        ratio = f"{dense / r['adjust_with_all_r_s']:7.1f}" if dense else "      -"
        note = (f"dense agrees to {r['dense_max_diff']:.1e}" if dense else
                f"dense would need {r['dense_need_gb']:.0f} GB")
        print(f"{r['models']:>7} {r['observations']:>8} {r['unknowns']:>8} {r['build_s']:8.2f} "
              f"{r['adjust_with_all_r_s']:9.2f} {r['all_r_s']:8.2f} {r['peak_mb']:8.0f} "
              f"{'-' if not dense else f'{dense:.2f}':>8} {ratio}  {note}")
        if r["models"] >= 10000:
            total = r["build_s"] + r["adjust_with_all_r_s"]
            print(f"        target: 10 000 models with all r_i under 10 s: {total:.1f} s "
                  f"({'met' if total < 10 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
