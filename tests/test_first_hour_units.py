"""A user's first hour, units (issue 23, item 11): a bundle block's sigma0 is printed in
the case's unit, px for a pixel project (the display unit of image points), with
sigma0/prior beside it, where it was printed in metres of the image plane ("a priori
6e-06" for a case that says ``sigma0 = 1.0``); the batch's summary, index and
summary.md show sigma0/prior for every case (they mixed 5.6e-06 and 9.636 in one
column) and sigma0 in the case's unit where the record names it. ``snoop adjust``'s
unlabelled flag column, the re-test's ``(l)`` and its ``listed as`` column are
explained or gone."""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from rich.console import Console

import snoop
from snoop import registry
from snoop.cli import main
from snoop.data.bundle import BundleKind
from snoop.io.case import DEFAULT_CASE
from snoop.output.batch import index_html, summary_markdown, summary_table
from snoop.output.history import history_table, retest_table
from snoop.output.text import adjustment_summary

from realdata import SXB, need_sxb

ROOT = Path(__file__).resolve().parents[1]
CAMCAL = ROOT / "cases" / "real" / "dbat-camcal"
NETWORKS = ROOT.parent / "shared" / "cases" / "networks"
NIEMEIER = NETWORKS / "niemeier-levelling-free" / "Niemeier_Height_fix1.gkf"
need_networks = pytest.mark.skipif(not NIEMEIER.exists(), reason=f"{NIEMEIER} is absent (the shared networks)")


def sigma0_scale(model) -> tuple:
    from snoop.output.format import sigma0_scale
    return sigma0_scale(model)


def _text(renderable, width: int = 250) -> str:
    console = Console(width=width, record=True, force_terminal=False, color_system=None, file=__import__("io").StringIO())
    console.print(renderable)
    return console.export_text()


def _pixel(model) -> float:
    """The square pixel size [m] of the block's one camera, from the case itself."""
    base = model.base_model
    (size,) = {tuple(base.case.cameras[c].pixel_size) for c in base.camera_ids}
    assert math.isclose(size[0], size[1], rel_tol=1e-12)
    return size[0]


@pytest.fixture(scope="module")
def sxb():
    return snoop.screen(snoop.read_case(SXB))


# -- snoop adjust ----------------------------------------------------------------------
@need_sxb
@pytest.mark.parametrize("case, published", [(SXB, "1.1786"), (CAMCAL, "1.6148")])
def test_adjust_prints_sigma0_in_pixels_as_dbat_publishes_it(case, published):
    """DBAT's published sigma0 (docs/closerange.md: sxb 1.1786, camcal 1.6148, a priori
    1) is the a posteriori sigma0 in px: snoop printed 7.07159e-06 (metres)."""
    model, res = registry.adjust_case(registry.read_case(case))
    text = adjustment_summary(res)
    px = _pixel(model)
    assert math.isclose(res.sigma0_prior / px, 1.0, rel_tol=1e-9)      # the case's sigma0 = 1.0 (px)
    assert re.search(r"sigma0 a priori\s+1 px\b", text)
    shown = f"{res.sigma0 / px:.6g}"
    assert re.search(rf"sigma0 a posteriori\s+{re.escape(shown)} px\b", text) and shown.startswith(published)
    assert re.search(rf"sigma0 / a priori\s+{re.escape(f'{res.sigma0 / res.sigma0_prior:.6g}')}\b", text)
    assert "e-06" not in text.split("vtPv")[0]                         # no metres of the image plane


def test_adjust_of_a_planar_block_keeps_its_plain_sigma0(capsys):
    assert main(["adjust"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"sigma0 a priori\s+0\.1\s", out) and re.search(r"sigma0 a posteriori\s+2\.81997\s", out)


def test_adjust_explains_its_flag_column(capsys):
    """The last column of the worst observations had no header and no legend."""
    assert main(["adjust"]) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if "observation" in line and "MDB" in line)
    assert header.rstrip().rstrip("┃").rstrip().endswith("flag")
    squeezed = " ".join(out.split())
    assert "flag: ! |w| above the critical value 3.29 (alpha0 0.001)" in squeezed
    assert "r<0.1 poorly controlled" in squeezed and "(weight 0)" in squeezed


# -- snoop screen: the history, the verdict --------------------------------------------
@need_sxb
def test_the_verdict_and_the_history_give_sigma0_in_pixels(sxb, capsys):
    px = _pixel(sxb.final_model)
    fin, prior = sxb.runs[-1], sxb.final_result.sigma0_prior
    assert sigma0_scale(sxb.final_model) == (pytest.approx(1 / px), "px")
    expected = (f"final sigma0 {fin.sigma0 / px:.4g} px (a priori {prior / px:.4g} px; sigma0/prior "
                f"{fin.sigma0 / prior:.4g})")
    assert expected in sxb.verdict() and "e-06" not in sxb.verdict()
    # the JSON's verdict line is the same line (its numbers stay in model units)
    from snoop.output.json import screening_document
    doc = screening_document(sxb, registry.presenter_for("bundle"))
    assert doc["verdict"]["text"] == sxb.verdict() and expected in doc["verdict"]["text"]
    assert expected.startswith("final sigma0 1.064 px (a priori 1 px; sigma0/prior 1.064)")
    hist = _text(history_table(sxb))
    assert "sigma0 [px]" in hist
    for rec in sxb.runs:
        assert f"{rec.sigma0 / px:.4g}" in hist
    # the command line: the verdict line of --quiet and the last line of the history
    for extra in (["--quiet"], []):
        assert main(["screen", str(SXB), *extra]) == 1
        out = capsys.readouterr().out
        assert expected in out.splitlines()[-1]


def test_a_planar_verdict_is_unchanged():
    sr = snoop.screen(snoop.read_case(DEFAULT_CASE))
    fin, prior = sr.runs[-1], sr.final_result.sigma0_prior
    assert sigma0_scale(sr.final_model) == (1.0, "")
    assert f"; final sigma0 {fin.sigma0:.4g} (a priori {prior:.4g}), global test " in sr.verdict()
    assert "sigma0/prior" not in sr.verdict() and "sigma0 [" not in _text(history_table(sr))


def test_a_dgap_verdict_gives_sigma0_in_micrometres_in_the_text_and_the_json():
    """The bundled DGAP case (film camera: image points in um): the verdict line, which
    the JSON's verdict.text repeats, in um with sigma0/prior; the JSON's numbers in m."""
    from snoop.output.json import screening_document
    case = snoop.read_case(ROOT / "cases" / "dgap-schw-ack-dpe" / "test.cfg")
    sr = snoop.screen(case)
    fin, prior = sr.runs[-1], sr.final_result.sigma0_prior
    assert sigma0_scale(sr.final_model) == (1e6, "um") and prior < 1e-4          # metres of the image plane
    expected = (f"final sigma0 {fin.sigma0 * 1e6:.4g} um (a priori {prior * 1e6:.4g} um; "
                f"sigma0/prior {fin.sigma0 / prior:.4g})")
    assert expected in sr.verdict()
    doc = screening_document(sr, registry.presenter_for("bundle"))
    assert doc["verdict"]["text"] == sr.verdict()


# -- the re-test table: (l) and "listed as" --------------------------------------------
@need_networks
def test_a_scalar_observation_is_retested_without_l_and_without_listed_as():
    sr = snoop.screen(snoop.read_case(NIEMEIER))
    (e,) = sr.kept_out
    assert e.label == "height-diff 2-3"
    out = _text(retest_table(sr))
    row = next(line for line in out.splitlines() if line.startswith("│ height-diff 2-3"))
    nabla = next(rt for rt in sr.retests if rt.elimination is e).unit.nabla
    k, _ = sr.final_model.display_scales.get(e.kind, sr.final_model.display_scale)
    assert f"{k * nabla:.3f} │" in row and "(l)" not in out
    assert "listed as" not in out                    # the point "3" said nothing
    assert "estimated error: the clean solution's estimate" in " ".join(out.split())


def test_a_detached_tie_measurement_is_listed_as_its_new_number():
    sr = snoop.screen(snoop.read_case(DEFAULT_CASE))
    out = _text(retest_table(sr))
    assert "listed as" in out and "1000221" in out and "35.827 (y)" in out
    assert "a detached tie measurement gets a new number" in " ".join(out.split())


# -- the report -------------------------------------------------------------------------
@need_sxb
def test_the_report_gives_sigma0_in_pixels(tmp_path):
    from snoop.output.html import build_sections
    sr = snoop.screen(snoop.read_case(SXB), snoop.ScreenSettings(keep_runs=True))
    px = _pixel(sr.final_model)
    sections, _, _ = build_sections(sr, registry.presenter_for("bundle"))
    summary = sections[0]
    key = next(b for b in summary.blocks if getattr(b, "title", "") == "key figures")
    rows = {r[0]: r[1] for r in key.rows}
    assert rows["sigma0 a priori"] == "1 px"
    assert rows["sigma0 first run / final run"] == f"{sr.runs[0].sigma0 / px:.4g} px / {sr.runs[-1].sigma0 / px:.4g} px"
    assert rows["sigma0 / a priori (final run)"] == f"{sr.runs[-1].sigma0 / sr.final_result.sigma0_prior:.4g}"
    assert summary.blocks[0][1] == sr.verdict()


# -- the batch: terminal summary, index.html, summary.md --------------------------------
def _records():
    """A bundle case as batch.jsonl records it (sigma0 in metres of the image plane),
    with the unit a batch line names, and a network's (a plain number)."""
    bundle = {"path": "cases/real/dbat-sxb", "slug": "dbat-sxb", "case": "dbat-sxb", "model": "bundle",
              "observations": 2434, "runs": 4, "eliminated": ["control 492 XYZ"], "sigma0": 6.385e-06,
              "sigma0_prior": 6e-06, "sigma0_factor": 1 / 6e-06, "sigma0_unit": "px", "global_test_passed": False,
              "exit_code": 1, "status": "done", "seconds": 1.0, "files": []}
    network = {"path": "gama-local.gkf", "slug": "gama-local", "case": "gama-local", "model": "network",
               "observations": 69, "runs": 1, "eliminated": [], "sigma0": 9.63606, "sigma0_prior": 10.0,
               "global_test_passed": True, "exit_code": 0, "status": "done", "seconds": 0.5, "files": []}
    return [bundle, network]


def test_the_batch_shows_sigma0_in_the_cases_unit_and_sigma0_over_prior():
    records = _records()
    table = " ".join(_text(summary_table(records)).split())
    assert "1.064 px (1.064 x prior)" in table and "9.636 (0.9636 x prior)" in table
    assert "6.385e-06" not in table
    page = index_html(records, {"title": "t"})
    assert 'data-col="ratio"' in page and ">1.064 px<" in page and ">1.064<" in page and ">0.9636<" in page
    md = summary_markdown(records, {"title": "t"})
    head = next(line for line in md.splitlines() if line.startswith("| case"))
    assert "final sigma0 | sigma0/prior" in head
    assert "| 1.064 px | 1.064 |" in md and "| 9.636 | 0.9636 |" in md


def test_a_batch_record_without_a_unit_still_compares_by_sigma0_over_prior():
    bundle = {k: v for k, v in _records()[0].items() if k not in ("sigma0_factor", "sigma0_unit")}
    md = summary_markdown([bundle], {"title": "t"})
    assert "| 6.385e-06 | 1.064 |" in md


def test_the_line_of_a_case_in_a_batch():
    from snoop.output.batch import case_line
    bundle, network = _records()
    assert case_line(bundle) == ("dbat-sxb: 1 eliminated (control 492 XYZ); sigma0 1.064 px = 1.064 x a priori; "
                                 "global test rejected; exit 1")
    assert case_line(network) == ("gama-local: nothing eliminated; sigma0 9.636 = 0.9636 x a priori; global test "
                                  "passed; exit 0")
    bad = {"path": "x/case.toml", "slug": "x", "reason": "x/case.toml: missing table [case]", "exit_code": 2,
           "status": "done"}
    assert case_line(bad) == "x/case.toml: failed (exit 2): x/case.toml: missing table [case]"


@need_sxb
def test_the_scale_of_a_bundle_case_is_its_image_points_display_scale(sxb):
    model = sxb.final_model
    assert sigma0_scale(model) == model.display_scales[BundleKind.IMAGE_POINT]


@need_sxb
def test_a_freed_control_point_is_retested_in_significant_digits():
    """camcal's control point 1004 (freed, a hypothesis): the re-test table printed its
    estimated error as "0.00 m (Z)"."""
    sr = snoop.screen(snoop.read_case(CAMCAL))
    e = next(e for e in sr.kept_out if e.hypothesis is not None and e.hypothesis.type == "control-point")
    u = next(rt for rt in sr.retests if rt.elimination is e).unit
    j = list(e.hypothesis.parameters).index(u.dominant)
    k, unit = e.hypothesis.display
    digits = max(2, 1 - math.floor(math.log10(k * u.estimate_sigma[j])))
    out = _text(retest_table(sr))
    row = next(line for line in out.splitlines() if line.startswith(f"│ {e.label}"))
    assert f"{k * u.estimate[j]:.{digits}f} {unit} ({u.dominant})" in row and " 0.00 m" not in row


@need_sxb
def test_the_live_line_gives_a_bundles_sigma0_over_its_prior():
    import io
    from snoop.output.progress import RunLine
    case = registry.read_case(SXB)
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=250)
    with RunLine(console, case.name, prior=case.sigma0, plain=case.model_type != "bundle") as line:
        sr = registry.screen(case, progress=line)
    text = buf.getvalue()
    first = sr.runs[0].sigma0 / sr.final_result.sigma0_prior
    assert f"run 1: n 2434, f 1261, sigma0 {first:.4g} x a priori, largest" in text
    assert f"{first:.4g}" == "1.179" and "e-06" not in text


def test_the_live_line_of_a_planar_block_keeps_sigma0_and_adds_the_ratio():
    import io
    from snoop.output.progress import RunLine
    case = registry.read_case(DEFAULT_CASE)
    buf = io.StringIO()
    with RunLine(Console(file=buf, force_terminal=True, width=250), case.name, prior=case.sigma0) as line:
        registry.screen(case, progress=line)
    assert "run 1: n 230, f 66, sigma0 2.82 (28.2 x a priori), largest model 35 point 221 xy" in buf.getvalue()
