"""Benchmark: how well ``snoop screen`` finds blunders of a given size in synthetic blocks.

    python benchmarks/screening_power.py [--seeds 20] [--strategy iterative] [--blunders 3]
    python benchmarks/screening_power.py --multi [--seeds 40]
    python benchmarks/screening_power.py --multi-aerial [--seeds 8]

For blunder sizes of 1 to 6 MDB (the MDB of the hit point in the clean block, B-method
with alpha0 0.1 % and power 80 %), made in the model frames of 4 x 8 model blocks (20 %
of them on control points), prints recall, false eliminations per block and the mean
number of runs. The acceptance figure is recall >= 95 % at 3 MDB and more with at most
0.5 false eliminations per block; smaller blunders show where the power runs out.

``--multi`` (issue 21: what the systematic-error hypotheses cost on blocks that hold
only blunders): ``--seeds`` blocks of 4 x 8 models (sigma 0.1 m) with 5 or 6 blunders
(alternating by seed) of 1-3 m, some models with two of them
(``inject_multi_blunders``), each screened with the default settings and with
``ScreenSettings(hypotheses=False)``. Per setting: recall of the blunders of at least
``--mdb`` MDBs (the MDB of the hit point in the clean block, the larger of x and y) and
of all, false eliminations (kept-out units that hit no blunder; accepted hypotheses
not counted) in all and per block, accepted hypotheses (kind ``hypothesis``, kept out),
blunders missed in a model or image that an accepted hypothesis names, mean runs and
seconds per block. ``--multi-aerial``: the same columns on 3 x 8 image aerial blocks
with ``--pairs`` pairs of image-point blunders of 8-12 sigma (``--aerial-sigmas``), two
in one image (``inject_image_pair_blunders``); recall and false eliminations per image
point. The MDB of a 3-ray image point (the larger of x and y) is about 6.5 sigma, so 8-12
sigma are 1-2 MDB.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from snoop.problem import HypothesisKind  # noqa: E402
from snoop.registry import screen  # noqa: E402
from snoop.screening import ScreenSettings  # noqa: E402
from snoop.synthetic.planar import (blunder_mdb_factors, inject_blunders, inject_multi_blunders,  # noqa: E402
                                    make_planar_block, mdb_sizes, score)

SETTINGS = (("default", {}), ("--no-hypotheses", {"hypotheses": False}))


def _subject(e) -> str:
    """The model or image an accepted hypothesis names ("model 304" -> "304")."""
    parts = str(e.point).split()
    return parts[1] if len(parts) >= 2 and parts[0] in ("model", "image") else ""


def _false_label(f) -> str:
    """An elimination (or score()'s (kind, group, point)) as group/point."""
    kind, group, point = (f.kind, f.group, f.point) if hasattr(f, "kind") else f[:3]
    return f"{'control ' if str(kind) == 'control' else ''}{group}/{point}"


class Tally:
    """The figures of one setting over the blocks."""

    def __init__(self, name):
        self.name = name
        self.total = self.found = self.big = self.big_found = 0
        self.false = self.hyp = self.in_hyp = self.runs = self.blocks = 0
        self.seconds = 0.0
        self.notes = []

    def add(self, seed, sr, seconds, blunders, found, factors, mdb, false_items):
        """``blunders``: [(key, group)], ``found``: set of keys, ``factors``: MDBs per blunder."""
        hyps = [e for e in sr.kept_out if e.kind == HypothesisKind.HYPOTHESIS]
        named = {_subject(e) for e in hyps}
        self.blocks += 1
        self.runs += len(sr.runs)
        self.seconds += seconds
        self.total += len(blunders)
        self.found += sum(key in found for key, _ in blunders)
        for (key, group), f in zip(blunders, factors):
            if f >= mdb:
                self.big += 1
                self.big_found += key in found
                if key not in found:
                    self.notes.append(f"seed {seed}: missed {key[1]}/{key[2]} ({f:.1f} MDB)")
            if key not in found and str(group) in named:
                self.in_hyp += 1
        self.false += len(false_items)
        self.notes += [f"seed {seed}: false {_false_label(f)}" for f in false_items]
        self.hyp += len(hyps)
        self.notes += [f"seed {seed}: hypothesis {e.label} accepted in run {e.run} (ratio {e.ratio:.2f})" for e in hyps]

    def row(self) -> str:
        n = max(self.blocks, 1)
        big = f"{self.big_found / self.big:7.1%}" if self.big else f"{'-':>7}"
        return (f"{self.name:<16} {f'{self.big_found}/{self.big}':>9} {big} "
                f"{f'{self.found}/{self.total}':>9} {self.found / max(self.total, 1):7.1%} {self.false:>6} "
                f"{self.false / n:7.2f} {self.hyp:>4} {self.in_hyp:>6} {self.runs / n:5.1f} {self.seconds / n:8.3f}")


def _head(mdb: float) -> str:
    return (f"{'setting':<16} {f'>={mdb:g} MDB':>9} {'recall':>7} {'all':>9} {'recall':>7} {'false':>6} "
            f"{'f/block':>7} {'hyp':>4} {'in hyp':>6} {'runs':>5} {'s/block':>8}")


def _report(tallies, mdb, verbose):
    head = _head(mdb)
    print(head)
    print("-" * len(head))
    for t in tallies:
        print(t.row())
    for t in tallies:
        if t.notes and verbose:
            print(f"\n{t.name}:")
            for line in t.notes:
                print(f"  {line}")


def multi_planar(a):
    """Issue 21: blocks with blunders only, some models with two; hypotheses on and off."""
    tallies = [Tally(name) for name, _ in SETTINGS]
    total_pairs = 0
    for seed in range(a.seeds):
        block = make_planar_block(4, 8, seed=seed, sigma=0.1)
        count = 5 + seed % 2
        bad = inject_multi_blunders(block, count, 1.0, 3.0, seed=seed, pair_share=a.pair_share)
        models = [b[1] for b in bad.blunders if b[0] == "model-point"]
        total_pairs += len(models) - len(set(models))
        factors = blunder_mdb_factors(block, bad)
        keys = [(("control" if k == "control" else "model-point"), str(g), str(p)) for k, g, p, *_ in bad.blunders]
        blunders = [(key, b[1]) for key, b in zip(keys, bad.blunders)]
        for tally, (_, kw) in zip(tallies, SETTINGS):
            t0 = time.perf_counter()
            sr = screen(bad.case, ScreenSettings(**kw))
            dt = time.perf_counter() - t0
            sc = score(sr, bad.blunders)
            missed = set(sc["missed"])
            false_units = [f for f in sc["false_items"] if f[0] != HypothesisKind.HYPOTHESIS]
            tally.add(seed, sr, dt, blunders, {k for k in keys if k not in missed}, factors, a.mdb, false_units)
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')}: {a.seeds} blocks of 4 x 8 models, sigma 0.1 m, 5 or 6 blunders "
          f"of 1-3 m (alternating by seed), {total_pairs} models with two (pair share {a.pair_share:g})")
    _report(tallies, a.mdb, a.verbose)


def multi_aerial(a):
    """Pairs of image-point blunders in one image on small aerial blocks; hypotheses on and off."""
    from snoop.io.dgap import read_dgap_case
    from snoop.synthetic.aerial import image_blunder_mdb_factors, inject_image_pair_blunders, make_aerial_block

    lo, hi = (float(v) for v in a.aerial_sigmas.split(","))
    tallies = [Tally(name) for name, _ in SETTINGS]
    tmp = Path(tempfile.mkdtemp(prefix="snoop-power-"))
    n_ips = 0
    for seed in range(a.seeds):
        blk = make_aerial_block(3, 8, seed=seed, directory=tmp / f"aerial-{seed}")
        clean = read_dgap_case(blk["cfg"])
        n_ips += len(clean.image_points)
        case, bad = inject_image_pair_blunders(clean, 2 * a.pairs, seed=seed, lo=lo, hi=hi)
        fac = image_blunder_mdb_factors(clean, case, bad)
        order = sorted(bad)
        blunders = [(("image-point", im, p), im) for im, p in order]
        factors = [fac[k] for k in order]
        for tally, (_, kw) in zip(tallies, SETTINGS):
            t0 = time.perf_counter()
            sr = screen(case, ScreenSettings(**kw))
            dt = time.perf_counter() - t0
            found, false_units = set(), []
            for e in sr.kept_out:
                if e.kind == HypothesisKind.HYPOTHESIS:
                    continue
                hit = ({(e.group, e.point)} | {(x["group"], x["point"]) for x in e.ambiguous_with}) & bad
                if hit:
                    found |= hit
                else:
                    false_units.append(e)
            tally.add(seed, sr, dt, blunders, {("image-point", im, p) for im, p in found}, factors, a.mdb,
                      false_units)
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')}: {a.seeds} aerial blocks of 3 x 8 images "
          f"({n_ips / max(a.seeds, 1):.0f} image points each), {a.pairs} pairs of image-point blunders "
          f"of {lo:g}-{hi:g} sigma "
          f"(two points of one image, >= 3 rays)")
    _report(tallies, a.mdb, a.verbose)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=None, help="blocks (default 20; --multi 40, --multi-aerial 8)")
    ap.add_argument("--strategy", default="iterative")
    ap.add_argument("--blunders", type=int, default=3)
    ap.add_argument("--sizes", default="1,1.5,2,3,4,6")
    ap.add_argument("--multi", action="store_true", help="issue 21: 5-6 blunders of 1-3 m, some two in a model; "
                                                         "hypotheses on and off")
    ap.add_argument("--multi-aerial", action="store_true", help="pairs of image-point blunders in one image; "
                                                                "hypotheses on and off")
    ap.add_argument("--pair-share", type=float, default=0.4, help="--multi: share of the blunders in pairs")
    ap.add_argument("--pairs", type=int, default=2, help="--multi-aerial: pairs per block")
    ap.add_argument("--aerial-sigmas", default="8,12", metavar="LO,HI",
                    help="--multi-aerial: blunder sizes in sigmas of the image point")
    ap.add_argument("--mdb", type=float, default=2.0,
                    help="--multi*: recall of the blunders of at least this many MDBs")
    ap.add_argument("--verbose", "-v", action="store_true", help="--multi*: list the misses and accepted hypotheses")
    a = ap.parse_args()
    if a.multi or a.multi_aerial:
        given = a.seeds
        if a.multi:
            a.seeds = 40 if given is None else given
            multi_planar(a)
        if a.multi_aerial:
            if a.multi:
                print()
            a.seeds = 8 if given is None else given
            multi_aerial(a)
        return
    a.seeds = 20 if a.seeds is None else a.seeds
    print(f"strategy {a.strategy}, {a.seeds} blocks of 4 x 8 models, {a.blunders} blunders each")
    print(f"{'size/MDB':>8} {'recall':>7} {'false/block':>11} {'runs':>5} {'s/block':>8}")
    for factor in [float(s) for s in a.sizes.split(",")]:
        tot = {"blunders": 0, "found": 0, "false": 0}
        runs = 0
        t0 = time.perf_counter()
        for seed in range(a.seeds):
            block = make_planar_block(4, 8, seed=seed)
            bad = inject_blunders(block, a.blunders, mdb_sizes(block, factor), seed=seed, control_share=0.2)
            sr = screen(bad.case, ScreenSettings(strategy=a.strategy))
            sc = score(sr, bad.blunders)
            runs += len(sr.runs)
            for k in tot:
                tot[k] += sc[k]
        dt = (time.perf_counter() - t0) / a.seeds
        print(f"{factor:8.1f} {tot['found'] / tot['blunders']:7.1%} {tot['false'] / a.seeds:11.2f} "
              f"{runs / a.seeds:5.1f} {dt:8.2f}")


if __name__ == "__main__":
    main()
