"""A user's first hour, the output (issue 23, items 10 and 12): ``snoop report`` without
arguments reproduces the committed report of the default case, with the comparison with
the manual Fehlersuche (found as ``compare`` finds it); messages in the terminal's tables
are folded, never cut, and ``COLUMNS`` sets the width when the output is not a terminal."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from rich.console import Console

from snoop.cli import DEFAULT_REPORT_DIR, main
from snoop.output.batch import summary_table
from snoop.output.history import elimination_table, judgement_table

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "reports" / "schneider-completed" / "report.md"
COMPARISON = "## Comparison with the manual Fehlersuche"

LONG_REASON = ("the block would be left undetermined: " + ", ".join(
    f"station {i} {c}o" for i in range(1, 12) for c in "XYZ") + " (no other observation fixes them)")


def _section(text: str, title: str) -> list:
    """The lines of the Markdown section ``title`` (up to the next "## ")."""
    lines = text.splitlines()
    start = lines.index(title)
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    return lines[start:end]


# -- item 10: snoop report without arguments --------------------------------------------
@pytest.mark.skipif(not COMMITTED.exists(), reason="the committed reports are not in this tree")
def test_report_without_arguments_compares_with_the_manual_like_the_committed_report(tmp_path, monkeypatch,
                                                                                     capsys):
    pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)
    assert main(["report", "--quiet"]) == 1
    written = tmp_path / DEFAULT_REPORT_DIR / "schneider-completed" / "report.md"
    assert "report of schneider-completed written to" in capsys.readouterr().out
    committed = COMMITTED.read_text(encoding="utf-8")
    text = written.read_text(encoding="utf-8")
    assert COMPARISON in committed
    assert _section(text, COMPARISON) == _section(committed, COMPARISON)
    assert len(text.splitlines()) == len(committed.splitlines())


def test_report_of_a_case_without_a_manual_log_has_no_comparison(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from snoop.io.case import DEFAULT_CASE
    import shutil
    case = tmp_path / "solo" / "case"
    shutil.copytree(DEFAULT_CASE, case)
    assert main(["report", str(case), "--report", str(tmp_path / "out"), "--quiet"]) == 1
    text = (tmp_path / "out" / "schneider-completed" / "report.md").read_text(encoding="utf-8")
    assert COMPARISON not in text


# -- item 12: messages are folded, never cut ----------------------------------------------
def _column(text: str, index: int) -> str:
    """Column ``index`` of a rich table's body, every line's cell joined, without any
    whitespace (folded words break anywhere)."""
    cells = [line.split("│")[index + 1] for line in text.splitlines() if line.startswith("│")]
    return "".join("".join(cells).split())


def _render(table, width: int) -> str:
    console = Console(width=width, record=True, force_terminal=False, color_system=None)
    console.print(table)
    return console.export_text()


def _squeeze(text: str) -> str:
    return "".join(text.split())


@pytest.mark.parametrize("width", [80, 250])
def test_a_refused_elimination_reason_is_shown_whole(width):
    assert len(LONG_REASON) > 200
    rec = SimpleNamespace(run=2, reinstated=[], eliminated=[], refused=[("station 7 Xo (datum)", LONG_REASON)])
    sr = SimpleNamespace(runs=[rec], final_model=None)
    assert _squeeze("refused: " + LONG_REASON) in _column(_render(elimination_table(sr), width), 8)


@pytest.mark.parametrize("width", [80, 250])
def test_a_judgement_reason_is_shown_whole(width):
    j = SimpleNamespace(unit=None, after_run=3, elimination=SimpleNamespace(label="control 206 xy"), back=False,
                        reason=LONG_REASON + " [see run 2]")
    out = _render(judgement_table(SimpleNamespace(judgements=[j])), width)
    assert _squeeze("out: " + LONG_REASON + " [see run 2]") in _column(out, 3)


def _long_path(root: Path) -> Path:
    return root.joinpath(*[f"a_rather_long_directory_name_{i}_for_the_batch_summary" for i in range(4)], "bad")


@pytest.mark.parametrize("width", [80, 250])
def test_the_batch_summary_shows_a_failure_reason_and_its_path_whole(tmp_path, width):
    path = str(_long_path(tmp_path))
    reason = f"{path}/case.toml: [case] needs 'model' (one of: planar-block, bundle, network)"
    assert len(reason) > 200
    records = [{"path": path, "slug": "bad", "reason": reason, "exit_code": 2, "seconds": 0.01}]
    out = _render(summary_table(records), width)
    assert _squeeze(path) == _column(out, 0)
    assert _squeeze(reason) == _column(out, 2)
    assert "time [s]" in out


def test_columns_sets_the_width_and_the_batch_reason_is_not_cut(tmp_path):
    from snoop.io.case import DEFAULT_CASE
    bad = _long_path(tmp_path)
    bad.mkdir(parents=True)
    (bad / "case.toml").write_text("[case]\nname = 'bad'\n", encoding="utf-8")
    env = {**os.environ, "COLUMNS": "250"}
    p = subprocess.run([sys.executable, "-m", "snoop.cli", "screen", str(bad), str(DEFAULT_CASE), "--quiet"],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert p.returncode == 2, p.stderr
    reason = next(line for line in p.stderr.splitlines() if line.startswith("snoop: error: "))
    reason = reason[len("snoop: error: "):]
    assert len(reason) > 200 and str(bad) in reason            # the one-line error: never shortened
    assert "…" not in p.stdout
    table = [line for line in p.stdout.splitlines() if line.startswith(("│", "┃", "┏"))]
    assert max(len(line) for line in table) > 150              # COLUMNS, not the fixed 150
    assert _squeeze(reason) in _column("\n".join(table), 2)


REAL = Path(__file__).resolve().parents[2] / "shared" / "cases" / "real"


def test_an_accommodated_shift_reads_in_pixels_in_the_report_and_a_freed_point_in_significant_digits():
    """Issue 23 item 11: the sxb report said 'estimated error nan in dx; r nan' for an
    accommodated shift, camcal's freed control point 'X 0.00 +- 0.00 m'."""
    import snoop
    from rich.console import Console
    from snoop.output.history import hypothesis_table
    from snoop.output.html import kept_out_text
    if not (REAL / "dbat-sxb").is_dir():
        pytest.skip(f"{REAL} is absent (the real projects stay in ../shared)")
    root = Path(__file__).resolve().parents[1] / "cases" / "real"
    sr = snoop.screen(snoop.read_case(root / "dbat-sxb"))
    e = next(e for e in sr.kept_out if e.hypothesis is not None and "image 5" in e.hypothesis.label)
    rt = next(r for r in sr.retests if r.elimination is e)
    text = kept_out_text(sr, e)
    k, unit = e.hypothesis.display
    assert "nan" not in text and f"estimated error {k * rt.unit.estimate[0]:.2f} +- " in text and f" {unit} in dx" in text
    assert f"r {e.hypothesis.redundancy_number:.2f}" in text
    cam = snoop.screen(snoop.read_case(root / "dbat-camcal"))
    console = Console(width=400, record=True, file=__import__("io").StringIO())
    console.print(hypothesis_table(cam))
    out = console.export_text()
    assert "0.00 +- 0.00" not in out
    h = next(e.hypothesis for e in cam.kept_out if e.hypothesis is not None and e.hypothesis.type == "control-point")
    assert f"{h.estimate[2]:.6f}" in out          # Z to two significant digits of its sigma (about 1e-4 m)
