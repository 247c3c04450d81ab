"""The reporter (issue 4): PAT-M listing and CHV rule, comparison with the manual
Fehlersuche, the HTML/Markdown report and its rendering in a real browser."""
from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pytest

from snoop.io import read_case
from snoop.report.patm import chv_char, chv_flag, listing_rows, patm_listing, patm_number, patm_statistics
from snoop.strategy import ScreenSettings, screen

ROOT = Path(__file__).resolve().parents[1]
SCHNEIDER = ROOT / "cases" / "schneider"
COMPLETED = SCHNEIDER / "completed"
MANUAL = SCHNEIDER / "manual.toml"

# check values printed in the paper (README table), x / y
PUBLISHED_CHECK = {"run1": (1.955, 6.033), "run2": (0.845, 0.554), "run3": (0.196, 0.174),
                   "final": (0.195, 0.174)}


def _published(name):
    with open(SCHNEIDER / "published" / f"{name}.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def completed_sr():
    return screen(read_case(COMPLETED), ScreenSettings(keep_runs=True))


# -- CHV -----------------------------------------------------------------------
def _reachable(v, check, half=0.0005):
    """CHV characters that true values could give, both printed values being rounded to mm."""
    return {chv_char(abs(v) + dv, check + dc) for dv in (-half, 0.0, half) for dc in (-half, 0.0, half)}


@pytest.mark.parametrize("name", sorted(PUBLISHED_CHECK))
def test_chv_rule_reproduces_every_printed_flag(name):
    cx, cy = PUBLISHED_CHECK[name]
    rows = [r for r in _published(name) if r["section"] == "model"]
    checked = digits = 0
    ties = []
    for r in rows:
        if r["vx"] == "" and r["vy"] == "":
            assert r["flag"] == "..", r          # single points: '..' as printed
            continue
        vx, vy = float(r["vx"]), float(r["vy"])
        got = chv_flag(vx, vy, cx, cy)
        for v, c, g, printed, comp in ((vx, cx, got[0], r["flag"][0], "x"), (vy, cy, got[1], r["flag"][1], "y")):
            reachable = _reachable(v, c)
            where = f"{name} model {r['model']} point {r['point']} {comp}: |v| {abs(v)}, check {c}"
            if len(reachable) == 1:
                assert g == printed, f"{where}: rule gives {g!r}, printed {printed!r}"
            else:
                # |v| and the check value equal at the printed precision: only the unrounded
                # values decide; the printed flag must be one the rule can give
                assert printed in reachable, where
                ties.append(where)
        checked += 1
        digits += sum(ch.isdigit() for ch in r["flag"])
    assert checked > 30
    # the listings that show flags: run1 3142 x, 189 y, 221 y twice; run2 seven
    assert digits == {"run1": 4, "run2": 7, "run3": 0, "final": 0}[name]
    # one tie in all listings: run3 model 25 point 156 x, .196 against the check value .196
    assert len(ties) == (1 if name == "run3" else 0), ties


def test_chv_digits_grow_with_the_exceedance():
    assert chv_char(0.999, 1.0) == "."
    assert chv_char(1.0, 1.0) == "1"           # reached: a digit
    assert chv_char(-2.99, 1.0) == "1"
    assert chv_char(3.0, 1.0) == "2"
    assert chv_char(9.0, 1.0) == "3"
    assert chv_char(1e9, 1.0) == "9"
    digits = [int(chv_char(r, 1.0)) for r in np.geomspace(1, 1e5, 200)]
    assert digits == sorted(digits)


def test_patm_number_format():
    assert patm_number(0.306) == ".306"
    assert patm_number(-0.917) == "-.917"
    assert patm_number(-12.278) == "-12.278"
    assert patm_number(-1e-12) == "0.000"


# -- the PAT-M listing of run 1 of the completed block -----------------------------
def test_patm_listing_run1_check_values_and_statistics(completed_sr):
    rec = completed_sr.runs[0]
    model, result = rec.model, rec.result
    text = patm_listing(model, result)
    # independent: RMS over the active model-point residuals
    obs = result.observations
    sel = (obs.kind == "model-point") & obs.active
    vx = result.v[sel & (obs.component == "x")]
    vy = result.v[sel & (obs.component == "y")]
    cx, cy = 3 * math.sqrt(np.mean(vx ** 2)), 3 * math.sqrt(np.mean(vy ** 2))
    assert 1.8 < cx < 2.2 and 5.8 < cy < 6.4          # the paper: 1.955 / 6.033 on the full block
    line = next(ln for ln in text.splitlines() if ln.startswith("CHECK VALUES FOR THE RESIDUALS"))
    assert line.split()[-2:] == [patm_number(cx), patm_number(cy)]
    assert re.search(r"OBSERVATIONS FOR HORIZONTAL BLOCK =\s+230\b", text)
    assert re.search(r"UNKNOWN FOR HORIZONTAL BLOCK\s+=\s+164\b", text)
    assert re.search(r"REDUNDANCY FOR HORIZONTAL BLOCK\s+=\s+66\b", text)
    assert re.search(rf"RMS MP X =\s+{re.escape(patm_number(cx / 3))}\s+NRES X =\s+{len(vx)}\b", text)
    assert re.search(rf"SIGMA NAUGHT FOR HORIZONTAL BLOCK = {re.escape(patm_number(result.sigma0))}", text)
    # n-fold counts add up to the number of block points, which is the number of point ids
    st = patm_statistics(model, result)
    assert sum(st.nfold.values()) == st.block_points == len({m.point for m in model.case.measurements})
    for n, count in st.nfold.items():
        assert re.search(rf"{n}-FOLD POINTS =\s+{count}\b", text)
    # the three blunders are flagged as the paper flags them
    rows = {(r.model, r.point): r for r in listing_rows(model, result) if r.section == "model"}
    assert rows[("21", "3142")].flag == "1."
    assert rows[("35", "221")].flag == ".1" and rows[("36", "221")].flag == ".1"
    assert rows[("35", "189")].flag == ".1"
    assert rows[("31", "343")].vx is None and rows[("31", "343")].flag == ".."
    # VX of a model row is the residual with adjusted = transformed + v
    adj = model.point_coordinates(result.x)["3142"]
    assert rows[("21", "3142")].X + rows[("21", "3142")].vx == pytest.approx(adj[0], abs=1e-6)
    # control section: weight group 1 everywhere in run 1, equal and opposite v for 3142
    ctl = {r.point: r for r in listing_rows(model, result) if r.section == "control"}
    assert all(r.flag == "1" for r in ctl.values())
    assert ctl["3142"].vx == pytest.approx(-rows[("21", "3142")].vx, abs=1e-9)


def test_patm_listing_final_run_sp_and_weight_group(completed_sr):
    rec = completed_sr.runs[-1]
    rows = listing_rows(rec.model, rec.result)
    detached = [r for r in rows if r.section == "model" and r.point.startswith("1000")]
    assert [(r.model, r.point, r.code, r.vx) for r in detached] == [("35", "1000221", "SP 1", None)]
    ctl = {r.point: r for r in rows if r.section == "control"}
    assert ctl["3142"].flag == "2" and ctl["206"].flag == "2" and ctl["135"].flag == "1"
    # weight 0: the printed v is the discrepancy (paper: -17.976 and -8.889)
    assert ctl["3142"].vx == pytest.approx(-17.976, abs=0.1)
    assert ctl["206"].vx == pytest.approx(-8.889, abs=0.1)
    text = patm_listing(rec.model, rec.result)
    assert "CONTROL POINT COORDINATES IN M" in text and "MM." in text
    assert text.index("MODEL NUMBER     11") < text.index("MODEL NUMBER     21") < text.index("MODEL NUMBER     36")
