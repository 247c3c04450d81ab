"""What a screening costs, against one adjustment and against the exact reference loop.

    python benchmarks/screening_cost.py                 # every block below
    python benchmarks/screening_cost.py aerial-1000 planar-2000
    python benchmarks/screening_cost.py --exact-all     # the exact loop on the big blocks too

Per block, measured in this one process: one adjustment (model build + adjust with all
r_i, as ``snoop adjust`` does), the whole screening (default: the fast engine), their
ratio, the exact reference loop with the same settings (``--exact``: rebuild and
re-adjust after every edit) and the ratio exact / fast, the exact loop with one
elimination per run (``--exact --bulk-from 0``: the loop before issue 9) and its ratio;
the blunders found and the false eliminations of each; the peak memory (numpy
allocations, tracemalloc) of one adjustment and of the screening, in a second pass.
Then the adjustment of a 10 000-image block with all r_i. Blocks whose adjustment takes
under a second are timed as the best of three runs of the adjustment and of the
screening (the first call of a process pays for imports and caches).

Aims (issue 9): screening <= 3x one adjustment with 20 blunders, <= 5x with 1 %
outliers; >= 10x faster than --exact on the 1 000-image block; peak memory <= 1.5x one
adjustment; recall and false eliminations not worse than --exact.

Then the blocks with outliers on two-ray points (``aerial-300-2ray``: removing a ray of
a two-ray point leaves a point the clean solution cannot test): the put-back judgement
(default) against the reference loop that puts such units back one point per round
(``judge_untestable=False``), runs, time and whether the eliminations are the same; and
``snoop adjust --json`` against ``snoop screen --json`` as whole processes (issue 21:
at most 5 runs and 3x one adjustment, with the same eliminations).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import snoop  # noqa: E402
import snoop.registry  # noqa: E402
from benchmarks.planar_blocks import shape_for  # noqa: E402
from snoop.io.dgap import read_dgap_case  # noqa: E402
from snoop.screening import ScreenSettings  # noqa: E402
from snoop.synthetic.aerial import inject_image_blunders, make_aerial_block  # noqa: E402
from snoop.synthetic.planar import inject_blunders, make_planar_block, score  # noqa: E402

# name: (kind, size, blunders: a count or a share of the image points)
BLOCKS = {
    "aerial-1000": ("aerial", (20, 50), 20),
    "aerial-300": ("aerial", (10, 30), 0.01),
    "aerial-300-2ray": ("aerial", (10, 30), 0.01, 2),       # outliers on two-ray points too
    "aerial-3000": ("aerial", (30, 100), 0.01),
    "planar-2000": ("planar", 2000, 10),
    "planar-10000": ("planar", 10000, 10),
}
EXACT_BY_DEFAULT = {"aerial-1000", "aerial-300", "planar-2000", "planar-10000"}


def make(name: str, directory: Path):
    return make_block(BLOCKS[name], directory / name)


def make_block(spec: tuple, directory: Path):
    """(case, truth) of a block (kind, size, blunders) as in BLOCKS."""
    kind, size, blunders, *rest = spec
    if kind == "aerial":
        blk = make_aerial_block(*size, seed=1, directory=directory)
        case = read_dgap_case(blk["cfg"])
        count = blunders if isinstance(blunders, int) else int(round(blunders * len(case.image_points)))
        case, truth = inject_image_blunders(case, count, seed=1, min_rays=rest[0] if rest else 3)
        return case, ("aerial", truth)
    strips, per = shape_for(size)
    block = make_planar_block(strips, per, seed=2)
    bad = inject_blunders(block, blunders, 4.0, seed=2, control_share=0.2)      # 4 m: about 5 MDB
    return bad.case, ("planar", bad.blunders)


def recall(sr, truth) -> tuple[int, int, int]:
    """(blunders, found, false eliminations)."""
    kind, t = truth
    if kind == "planar":
        sc = score(sr, t)
        return sc["blunders"], sc["found"], sc["false"]
    found, false = set(), 0
    for e in sr.kept_out:
        keys = {(e.group, e.point)} | {(a["group"], a["point"]) for a in e.ambiguous_with}
        if keys & t:
            found |= keys & t
        else:
            false += 1
    return len(t), len(found), false


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def best(fn, repeats: int, t_best: float = float("inf")):
    """(the result, the shortest of ``repeats`` timings and ``t_best``)."""
    out = None
    for _ in range(repeats):
        out, t = timed(fn)
        t_best = min(t_best, t)
    return out, t_best


def peak(fn) -> float:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2 ** 20
    finally:
        tracemalloc.stop()


def warm_up(directory: Path) -> None:
    """One small adjustment and screening of each kind first: the first call of a
    process pays for imports and caches, which would otherwise land on the first
    block's adjustment."""
    for small in (("aerial", (3, 5), 2), ("planar", 30, 2)):
        case, _ = make_block(small, directory / f"warm-{small[0]}")
        snoop.adjust_case(case)
        snoop.screen(case)


def two_ray_section(name: str, tmp: Path) -> None:
    """The put-back judgement against the one-point-per-round reference, in this
    process; then adjust and screen with --json as whole processes."""
    case, truth = make(name, tmp / f"{name}-2")
    (_, res), t_adj = best(lambda: snoop.adjust_case(case), 2)
    sr, t_new = best(lambda: snoop.screen(case), 2)
    ref, t_ref = timed(lambda: snoop.screen(case, ScreenSettings(judge_untestable=False)))
    same = sorted(e.label for e in sr.kept_out) == sorted(e.label for e in ref.kept_out)
    judged = len(sr.judgements)
    print(f"\n{name}: adjust {t_adj:.2f} s; screen (judgement) {t_new:.2f} s = {t_new / t_adj:.1f}x in {len(sr.runs)} "
          f"runs, {judged} judged; one point per round {t_ref:.2f} s = {t_ref / t_adj:.1f}x in {len(ref.runs)} runs; "
          f"the same eliminations: {'yes' if same else 'NO'} ({len(sr.kept_out)})")
    out = tmp / f"{name}-files"
    cfg = snoop.registry.write_case(case, out)
    exe = [sys.executable, "-m", "snoop.cli"]
    times = {}
    for verb in ("adjust", "screen"):
        best_t = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            subprocess.run(exe + [verb, str(cfg), "--json", str(out / f"{verb}.json")],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
            best_t = min(best_t, time.perf_counter() - t0)
        times[verb] = best_t
    print(f"{name}: whole processes with --json: snoop adjust {times['adjust']:.2f} s, snoop screen "
          f"{times['screen']:.2f} s = {times['screen'] / times['adjust']:.1f}x")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("blocks", nargs="*", metavar="BLOCK", help=f"of {', '.join(BLOCKS)} (default: every block)")
    ap.add_argument("--exact-all", action="store_true", help="run the exact loop on every block (hours on 3000 images)")
    ap.add_argument("--no-memory", action="store_true")
    ap.add_argument("--skip-10000", action="store_true", help="skip the 10 000-image adjustment")
    args = ap.parse_args(argv)
    unknown = [b for b in args.blocks if b not in BLOCKS]
    if unknown:
        ap.error(f"unknown block {unknown[0]!r}: choose from {', '.join(BLOCKS)}")
    tmp = Path(tempfile.mkdtemp(prefix="snoop-cost-"))
    warm_up(tmp)
    head = (f"{'block':<13} {'obs':>7} {'blund':>5} {'adjust s':>8} {'screen s':>8} {'ratio':>6} {'runs':>4} "
            f"{'exact s':>8} {'x exact':>7} {'exact1 s':>8} {'x exact1':>8} {'found/false':>11} {'exact f/f':>9} "
            f"{'exact1 f/f':>10} {'mem adj':>8} {'mem scr':>8} {'ratio':>5}")
    print(head)
    print("-" * len(head))
    for name in args.blocks or list(BLOCKS):
        case, truth = make(name, tmp)
        (model, res), t_adj = timed(lambda: snoop.adjust_case(case))
        repeats = 3 if t_adj < 1.0 else 1           # small blocks: the best of three of each
        if repeats > 1:
            (model, res), t_adj = best(lambda: snoop.adjust_case(case), repeats - 1, t_adj)
        sr, t_scr = best(lambda: snoop.screen(case), repeats)
        n_bl, found, false = recall(sr, truth)
        exact = {}
        if args.exact_all or name in EXACT_BY_DEFAULT:
            for label, kw in (("same", {}), ("one", {"bulk_from": 0})):
                sre, t_ex = timed(lambda: snoop.screen(case, ScreenSettings(exact=True, **kw)))
                _, fe, fa = recall(sre, truth)
                exact[label] = (f"{t_ex:.1f}", f"{t_ex / t_scr:.1f}x", f"{fe}/{fa}")
        none = ("-", "-", "-")
        (ex_t, ex_x, ex_ff), (one_t, one_x, one_ff) = exact.get("same", none), exact.get("one", none)
        mem_a = mem_s = float("nan")
        if not args.no_memory:
            mem_a = peak(lambda: snoop.adjust_case(case))
            mem_s = peak(lambda: snoop.screen(case))
        print(f"{name:<13} {len(res.v):>7} {n_bl:>5} {t_adj:8.1f} {t_scr:8.1f} {t_scr / t_adj:5.1f}x {len(sr.runs):>4} "
              f"{ex_t:>8} {ex_x:>7} {one_t:>8} {one_x:>8} {f'{found}/{false}':>11} {ex_ff:>9} {one_ff:>10} "
              f"{mem_a:7.0f}M {mem_s:7.0f}M {mem_s / mem_a:4.2f}x", flush=True)
    for name in [b for b in (args.blocks or list(BLOCKS)) if len(BLOCKS[b]) > 3]:
        two_ray_section(name, tmp)
    if not args.skip_10000:
        (blk, t_gen) = timed(lambda: make_aerial_block(50, 200, seed=1, directory=tmp / "aerial-10000"))
        case = read_dgap_case(blk["cfg"])
        (model, res), t_adj = timed(lambda: snoop.adjust_case(case))
        mem = float("nan") if args.no_memory else peak(lambda: snoop.adjust_case(case))
        print(f"\n10 000 images: generated in {t_gen:.1f} s; {len(case.image_points)} image points, "
              f"{len(res.v)} observations, {res.u} unknowns; build + adjust with all r_i {t_adj:.1f} s, "
              f"peak {mem:.0f} MB; sum r_i - f = {res.redundancy_numbers[res.active].sum() - res.redundancy:.1e}")


if __name__ == "__main__":
    main()
