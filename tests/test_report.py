"""The reporter (issue 4): PAT-M listing and CHV rule, comparison with the manual
Fehlersuche, the HTML/Markdown report and its rendering in a real browser."""
from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import browser as chromium
import numpy as np
import pytest

from snoop.output.patm import chv_char, chv_flag, listing_rows, patm_listing, patm_number, patm_statistics
from snoop.registry import presenter_for, read_case, screen
from snoop.screening import ScreenSettings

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


# -- comparison with the manual Fehlersuche ----------------------------------------
def test_compare_completed_block_agrees_with_the_paper(completed_sr):
    from snoop.io.manual import read_manual_log
    from snoop.output.compare import compare

    log = read_manual_log(MANUAL)
    assert [r.sigma0 for r in log.runs] == [2.741, 0.514, 0.114]
    c = compare(completed_sr, log, presenter_for("planar-block"))
    assert sorted(c.agree) == ["206", "221", "3142"]
    assert c.manual_only == [] and c.auto_only == []
    assert c.verdict.startswith("agreement")
    rn = c.runs_needed
    assert (rn["auto_eliminations"], rn["auto_eliminating"], rn["auto"]) == (3, 3, 4)   # 3 in 3 runs + final
    assert (rn["manual"], rn["manual_eliminating"]) == (3, 2)
    assert "3 elimination(s) in 3 run(s) + final" in rn["text_auto"]
    # each manual run beside snoop's run with the same points out: 1-1, 2-3, 3-4
    assert [(r["manual"].run if r["manual"] else None, r["auto"]["run"]) for r in c.runs] == \
        [(1, 1), (None, 2), (2, 3), (3, 4)]
    est = {e["item"]: e for e in c.estimates}
    # errors as observed - true: the paper prints -17.976 / -8.889 as residuals, 35.84 as dy
    for item, want, fraction in (("control 3142 x", 17.976, 0.27), ("control 206 x", 8.889, 0.20),
                                 ("model 35 point 221 y", 35.84, 0.35)):
        e = est[item]
        assert e["manual_error"] == pytest.approx(want)
        assert e["auto_error"] == pytest.approx(want, abs=0.1)
        assert e["manual_fraction"] == fraction
        assert e["auto_fraction"] == pytest.approx(fraction, abs=0.03)
        assert e["auto_r_clean"] == pytest.approx(fraction, abs=0.03)
    # the operator's "consequences" (189 y in run 1, ...) are not eliminated by snoop either
    assert all(f["agrees"] for f in c.flagged)
    assert any(f["item"] == "model 35 point 189 y" and f["judged"] == "consequence" for f in c.flagged)


BAD_LOGS = [
    ('[[runs]]\nrun = 1\nsigma0 = -2\n', 3, "sigma0 must be positive"),
    ('[[runs]]\nrun = 1\nsigma0 = 2 x\n', 3, "TOML"),
    ('[log]\ntitle = "t"\n\n[[runs]]\nrun = 2\nsigma0 = 2\n', 5, "numbered 1, 2"),
    ('[[runs]]\nrun = 1\nsigma0 = 2\nsigmo = 3\n', 4, "unknown key 'sigmo'"),
    ('[[runs]]\nrun = 1\nsigma0 = 2\n\n  [[runs.flagged]]\n  point = "3"\n  component = "x"\n', 5, "needs 'model'"),
    ('[[runs]]\nrun = 1\nsigma0 = 2\n\n  [[runs.actions]]\n  point = "3"\n  action = "delete"\n', 7,
     "action must be one of"),
    ('[[runs]]\nrun = 1\nsigma0 = 2\n[[estimates]]\nkind = "control"\npoint = "1"\ncomponent = "x"\n'
     'estimate = 1.0\nfraction = 27\n', 9, "fraction must be between 0 and 1"),
    ('[[runs]]\nrun = 1\nsigma0 = 2\ncheck_values = [1.0]\n', 4, "check_values"),
    ('[log]\ntitle = "no runs"\n', None, "no [[runs]]"),
]


@pytest.mark.parametrize("text,line,message", BAD_LOGS)
def test_manual_log_rejects_malformed_input_with_file_and_line(tmp_path, text, line, message):
    from snoop.errors import InputError
    from snoop.io.manual import read_manual_log

    path = tmp_path / "manual.toml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        read_manual_log(path)
    assert exc.value.line == line, str(exc.value)
    assert message in exc.value.message
    assert str(exc.value).startswith(f"{path}:{line}:" if line else f"{path}:")


def test_compare_verb_bad_log_is_one_line_exit_2(tmp_path, capsys):
    from snoop.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text('[[runs]]\nrun = 1\nsigma0 = "big"\n')
    assert main(["compare", str(COMPLETED), "--manual", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"snoop: error: {bad}:3: run 1: sigma0 must be a number, got 'big'"]


def test_compare_verb_prints_the_comparison(capsys):
    from snoop.cli import main

    # the manual log is found next to the case (cases/schneider/manual.toml); exit 1 as
    # for screen: gross errors were found
    assert main(["compare", str(COMPLETED)]) == 1
    out = capsys.readouterr().out
    assert "verdict: agreement" in out and "17.976" in out and "35.840" in out


# -- the report -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def report_page(completed_sr, tmp_path_factory):
    from snoop.output.html import write_report

    out = tmp_path_factory.mktemp("report")
    return write_report(completed_sr, out, presenter_for("planar-block"), manual=MANUAL)


def test_report_files_are_self_contained(report_page):
    d = report_page.parent
    assert report_page.name == "index.html" and d.name == "schneider-completed"
    page = report_page.read_text()
    imgs = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(imgs) == 4 and all(s.startswith("data:image/png;base64,") for s in imgs)
    assert not re.search(r'(src|href)="(https?:|//|[^#"][^"]*\.(css|js|png))', page)   # nothing external
    for needed in ("TRANSFORMED PHOTOGRAMMETRIC MODEL COORDINATES", "CHECK VALUES FOR THE RESIDUALS",
                   "CONTROL POINT COORDINATES IN M", "SIGMA NAUGHT FOR HORIZONTAL BLOCK", "elimination history",
                   "re-test of the eliminated", "Comparison with the manual Fehlersuche", "1000221"):
        assert needed in page, needed
    md = (d / "report.md").read_text()
    pngs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert len(pngs) == 4 and all((d / p).stat().st_size > 5000 for p in pngs)
    assert "| point | manual | snoop |" in md
    import json
    doc = json.loads((d / "result.json").read_text())
    assert doc["runs"][0]["observations"] == 230 and len(doc["runs"]) == 4
    assert "OBSERVATIONS FOR HORIZONTAL BLOCK =    230" in (d / "listings.txt").read_text()


def test_report_degrades_for_a_bundle_block(tmp_path):
    from snoop.output.html import write_report

    cfg = ROOT / "cases" / "dgap-schw-ack-dpe" / "test.cfg"
    sr = screen(read_case(cfg), ScreenSettings(keep_runs=True))
    assert sr.model_type == "bundle"
    page = write_report(sr, tmp_path, presenter_for("bundle"))
    text = page.read_text()
    assert "elimination history" in text and "Distribution of Baarda's w" in text.replace("&#x27;", "'")
    assert len(re.findall(r'<img [^>]*src="data:image/png;base64,', text)) >= 2   # sigma0 and w
    assert "TRANSFORMED PHOTOGRAMMETRIC" not in text          # no PAT-M listing for a bundle
    assert not (page.parent / "overview-run1.png").exists()                # no overview figure yet


def test_report_renders_in_headless_chromium(report_page, tmp_path):
    import subprocess

    browser, flags, url = chromium.browser(), chromium.flags(tmp_path / "profile"), report_page.resolve().as_uri()
    dom = chromium.dump_dom(browser, flags, url)
    m = re.search(r'<div id="render-check" data-images="(\d+)" data-ok="(\d+)" data-widths="([^"]*)"', dom)
    assert m, "the page's load-time script did not run"
    assert int(m.group(1)) == 4 and int(m.group(2)) == 4        # every figure decoded
    assert all(int(w) > 300 for w in m.group(3).split(","))
    assert "CHECK VALUES FOR THE RESIDUALS" in dom
    shot = tmp_path / "shot.png"
    subprocess.run([browser, *flags, f"--screenshot={shot}", "--window-size=1200,1600", url],
                   capture_output=True, timeout=90)
    assert shot.exists() and shot.stat().st_size > 20000
    from matplotlib.image import imread
    px = imread(shot)[..., :3]
    assert px.std() > 0.05                                      # not a blank page
    assert (px.reshape(-1, 3).std(axis=1) > 0.1).mean() > 0.002  # coloured pixels: the figures
