"""The testing loop: Schneider's block, every strategy and unit, safeguards, reinstatement,
cleaned output, synthetic blocks with injected blunders."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from snoop.adjustment import adjust
from snoop.cli import main
from snoop.data.planar import PlanarCase
from snoop.registry import build_model, read_case, screen
from snoop.screening import ScreenSettings
from snoop.synthetic.planar import inject_blunders, make_planar_block, mdb_sizes, score


CASES = Path(__file__).resolve().parents[1] / "cases"


@pytest.fixture(scope="module")
def completed():
    return read_case(CASES / "schneider" / "completed")


@pytest.fixture(scope="module")
def published():
    return read_case(CASES / "schneider")


def points(sr):
    return [(e.point, e.kind) for e in sr.kept_out]


def test_defaults_find_schneiders_three_errors_in_order(completed):
    sr = screen(completed)
    assert points(sr) == [("221", "model-point"), ("3142", "control"), ("206", "control")]
    assert [e.action for e in sr.kept_out] == ["detach", "weight-0", "weight-0"]
    assert sr.exit_code == 1
    assert abs(sr.runs[0].sigma0 - 2.82) < 0.01
    assert 0.09 < sr.final_result.sigma0 < 0.12            # the paper: 0.114, 0.110
    assert sr.runs[-1].global_test["passed"]
    e221, e3142, e206 = sr.kept_out
    assert e221.dominant_component == "y" and abs(e221.redundancy_number - 0.344) < 0.01
    assert abs(abs(e221.nabla) - 35.7) < 0.3
    assert e206.dominant_component == "x" and abs(e206.redundancy_number - 0.214) < 0.02
    # the tie in two models and the control measured once cannot be told apart
    assert any(a["point"] == "221" and a["group"] == "36" for a in e221.ambiguous_with)
    assert any(a["kind"] == "model-point" and a["point"] == "3142" for a in e3142.ambiguous_with)
    # re-tests in the clean solution: the paper reads 3142 x -17.976, 206 x -8.889, 221 y 35.84
    rt = {r.elimination.point: r for r in sr.retests}
    assert all(r.significant and not r.reinstated for r in rt.values())
    assert abs(rt["3142"].nabla - 17.976) < 0.1 and rt["3142"].unit.dominant == "x"
    assert abs(rt["206"].nabla - 8.889) < 0.1
    assert abs(abs(rt["221"].nabla) - 35.84) < 0.1 and rt["221"].unit.point == "1000221"


def test_history_records_every_run(completed):
    sr = screen(completed)
    assert [len(r.eliminated) for r in sr.runs] == [1, 1, 1, 0]
    assert [r.n for r in sr.runs] == [230, 228, 226, 224]
    assert all(r.u == 164 for r in sr.runs)
    s = [r.sigma0 for r in sr.runs]
    assert s == sorted(s, reverse=True)
    for r in sr.runs[:-1]:
        assert not r.global_test["passed"] and r.largest.significant


def test_schneider_strategy_needs_three_runs_like_the_paper(completed):
    sr = screen(completed, ScreenSettings(strategy="schneider"))
    assert [sorted(e.point for e in r.eliminated) for r in sr.runs] == [["221", "3142"], ["206"], []]
    assert abs(sr.runs[1].sigma0 - 0.514) < 0.05          # the paper's run 2: 0.514
    assert any("189" in w for w in sr.runs[0].waiting)     # judged a consequence of 221
    assert sr.exit_code == 1


@pytest.mark.parametrize("kw", [dict(test="tau"), dict(unit="component"), dict(unit="component", test="tau"),
                                dict(strategy="danish")])
def test_every_strategy_and_unit_finds_the_three(completed, kw):
    sr = screen(completed, ScreenSettings(**kw))
    assert sorted(p for p, _ in points(sr)) == ["206", "221", "3142"]
    assert 0.09 < sr.final_result.sigma0 < 0.12
    if kw.get("unit") == "component":
        comps = {e.point: e.component for e in sr.kept_out}
        assert comps == {"221": "y", "3142": "x", "206": "x"}
    if kw.get("strategy") == "danish":
        w = {(d["kind"], d["group"], d["point"]): d["weight_factor"] for d in sr.danish_weights}
        assert w[("model-point", "35", "221")] < 0.1 and w[("control", "control", "3142")] < 0.1
        assert np.median(list(w.values())) == 1.0
        assert len(sr.runs[0].eliminated) == 3 and not any(e.reinstated for e in sr.eliminations)


def test_without_familywise_level_a_good_point_can_go(completed):
    """alpha0 = 0.1 % on each of about 115 tests per run: the same three come first, and
    what follows is a near miss of the kind the family-wise default keeps out."""
    sr = screen(completed, ScreenSettings(familywise=None))
    assert [p for p, _ in points(sr)][:3] == ["221", "3142", "206"]
    assert all(e.ratio < 1.2 for e in sr.kept_out[3:])
    assert all(r.alpha == 0.001 for r in sr.runs)
    sr_fw = screen(completed)
    assert all(r.alpha < 0.001 for r in sr_fw.runs)


def test_published_block(published):
    sr = screen(published)
    found = [p for p, _ in points(sr)]
    assert found[:2] == ["221", "3142"]
    assert len(sr.final_result.parts) == 2
    # nothing with r < 0.1 is eliminated
    assert all(e.redundancy_number >= 0.1 for e in sr.kept_out)
    # 206 and 3141 cannot be separated without the east half that fixed the scale
    e206 = next(e for e in sr.kept_out if e.point == "206")
    assert any(a["point"] == "3141" and a["rho"] > 0.95 for a in e206.ambiguous_with)
    assert any(u.point == "214" for u in sr.runs[-1].not_checkable)


def test_min_redundancy_safeguard(published):
    """A gross error on control 214 X (r about 0.03) is never eliminated: not checkable."""
    control = [c if c.point != "214" else type(c)(**{**c.__dict__, "X": c.X + 5.0}) for c in published.control]
    case = published.copy(control=control)
    sr = screen(case)
    assert "214" not in [p for p, _ in points(sr)]
    nc = sr.runs[0].not_checkable
    assert any(u.point == "214" and u.kind == "control" for u in nc)
    # without the safeguard the test sees it
    sr0 = screen(case, ScreenSettings(min_redundancy=0.0))
    assert "214" in [p for p, _ in points(sr0)] or any("214" in str(e.ambiguous_with) for e in sr0.kept_out)


class BrittleCase(PlanarCase):
    """A case whose elimination of control 3142 would break the datum."""

    def apply(self, elimination):
        new, made = super().apply(elimination)
        if elimination.point == "3142":
            new = new.copy(control=[c for c in new.control if c.point == "135"])
        return BrittleCase(**_fields(new)), made


def _fields(case) -> dict:
    """The dataclass fields of a case (not the attributes a reader adds, such as file_format)."""
    return {f.name: getattr(case, f.name) for f in dataclasses.fields(case)}


def test_refused_elimination_is_reported(completed):
    case = BrittleCase(**_fields(completed))
    sr = screen(case, ScreenSettings(max_eliminations=2))
    refused = [label for r in sr.runs for label, _ in r.refused]
    assert any("3142" in label for label in refused)
    assert "3142" not in [p for p, _ in points(sr)]
    reasons = [reason for r in sr.runs for _, reason in r.refused]
    assert all("undetermined" in reason for reason in reasons)


def test_reinstatement_puts_back_innocent_observations(completed):
    # eliminate everything significant in run 1: 189, the paper's "consequence of 221",
    # goes too; the clean solution no longer rejects it, so it is put back
    sr = screen(completed, ScreenSettings(strategy="schneider", correlation_limit=1.01, run_fraction=0.0))
    assert len(sr.runs[0].eliminated) > 3
    assert {p for p, _ in points(sr)} >= {"221", "3142"}
    back = {(e.group, e.point) for e in sr.eliminations if e.reinstated}
    assert ("35", "189") in back
    rt189 = next(r for r in sr.retests if r.elimination.point == "189")
    assert rt189.significant is False and rt189.reinstated is True
    # after putting back, the loop ran again and ended clean
    assert any(getattr(r, "reinstated", None) for r in sr.runs)
    assert sr.runs[-1].significant == 0
    # with --keep-out nothing is put back
    sr2 = screen(completed, ScreenSettings(strategy="schneider", correlation_limit=1.01, run_fraction=0.0,
                                           reinstate=False))
    assert not any(e.reinstated for e in sr2.eliminations)
    assert ("35", "189") in {(e.group, e.point) for e in sr2.kept_out}


def test_reinstatement_of_a_false_elimination_on_a_synthetic_block():
    """Good points eliminated with everything else that is significant in run 1 (the
    smearing of two large blunders) are put back once the blunders are gone."""
    block = make_planar_block(4, 8, seed=4)
    bad = inject_blunders(block, 2, mdb_sizes(block, 8.0), seed=4)
    loose = ScreenSettings(strategy="schneider", correlation_limit=1.01, run_fraction=0.0)
    sr = screen(bad.case, loose)
    sc = score(sr, bad.blunders)
    assert sc["found"] == 2
    assert any(e.reinstated for e in sr.eliminations)
    assert sc["false"] <= 1


def test_max_eliminations(completed):
    sr = screen(completed, ScreenSettings(max_eliminations=1))
    assert points(sr) == [("221", "model-point")]


def test_clean_out_round_trip(completed, tmp_path, capsys):
    out = tmp_path / "clean"
    js = tmp_path / "r.json"
    code = main(["screen", str(completed.directory), "--clean-out", str(out), "--json", str(js)])
    assert code == 1
    cleaned = read_case(out)
    ctrl = {c.point: c.group for c in cleaned.control}
    assert ctrl["3142"] == 2 and ctrl["206"] == 2 and ctrl["135"] == 1
    det = [m for m in cleaned.measurements if m.original_point == "221"]
    assert len(det) == 1 and det[0].point == "1000221" and det[0].model == "35"
    res = adjust(build_model(cleaned), cleaned.sigma0)
    doc = json.loads(js.read_text())
    assert abs(res.sigma0 - doc["final"]["sigma0"]) < 1e-9
    assert doc["exit_code"] == 1 and len(doc["eliminations"]) == 3
    elim_obs = [o for o in doc["final"]["observations"] if o["status"] == "eliminated"]
    assert {(o["point"], o["component"]) for o in elim_obs} == {
        ("1000221", "x"), ("1000221", "y"), ("3142", "x"), ("3142", "y"), ("206", "x"), ("206", "y")}
    # screening the cleaned case finds nothing more
    assert main(["screen", str(out), "--quiet"]) == 0


def test_several_cases_summary_and_worst_exit_code(completed, tmp_path, capsys):
    clean = tmp_path / "clean"
    main(["screen", str(completed.directory), "--clean-out", str(clean), "--quiet"])
    capsys.readouterr()
    js = tmp_path / "batch.json"
    code = main(["screen", str(clean), str(completed.directory), str(tmp_path / "missing"), "--quiet",
                 "--json", str(js)])
    out = capsys.readouterr().out
    assert code == 2                     # the worst: bad input
    assert "screening summary" in out
    doc = json.loads(js.read_text())
    assert doc["schema"] == "snoop.batch/1" and len(doc["results"]) == 2 and len(doc["errors"]) == 1
    assert main(["screen", str(clean), str(completed.directory), "--quiet"]) == 1


def test_default_case_without_path(monkeypatch, completed, tmp_path):
    monkeypatch.chdir(completed.directory.parent.parent.parent)
    assert main(["screen", "--quiet", "--json", str(tmp_path / "r.json")]) == 1
    assert json.loads((tmp_path / "r.json").read_text())["case"] == "schneider-completed"


@pytest.mark.parametrize("strategy", ["schneider", "danish"])
def test_other_strategies_on_synthetic_blocks(strategy):
    t = _synthetic_scores(range(10), strategy=strategy)
    assert t["found"] / t["blunders"] >= 0.9, t
    assert t["false"] / 10 <= 0.5, t


def _synthetic_scores(seeds, strategy="iterative", lo=3.0, hi=6.0):
    totals = {"blunders": 0, "found": 0, "false": 0}
    for seed in seeds:
        block = make_planar_block(4, 8, seed=seed)
        rng = np.random.default_rng(seed)
        factors = {}
        size = mdb_sizes(block, lambda kind, k: factors.setdefault((kind, k), rng.uniform(lo, hi)))
        bad = inject_blunders(block, 3, size, seed=seed, control_share=0.2)
        sc = score(screen(bad.case, ScreenSettings(strategy=strategy)), bad.blunders)
        for k in totals:
            totals[k] += sc[k]
    return totals


def test_synthetic_blocks_recall_and_false_eliminations():
    """20 seeds, 3 blunders of 3 to 6 MDB each (made in the model frames, some on
    control): recall >= 95 %, at most 0.5 false eliminations per block."""
    t = _synthetic_scores(range(20))
    assert t["blunders"] == 60
    assert t["found"] / t["blunders"] >= 0.95, t
    assert t["false"] / 20 <= 0.5, t


def test_synthetic_clean_blocks_lose_few_good_points():
    false = 0
    for seed in range(20):
        block = make_planar_block(4, 8, seed=100 + seed)
        false += len(screen(block.case).kept_out)
    assert false / 20 <= 0.25


def test_detach_format_option(completed, tmp_path, capsys):
    out = tmp_path / "clean"
    assert main(["screen", str(completed.directory), "--quiet", "--detach-format", "{point}-{k}",
                 "--clean-out", str(out)]) == 1
    det = [m for m in read_case(out).measurements if m.original_point == "221"]
    assert [m.point for m in det] == ["221-1"]
    assert main(["screen", str(completed.directory), "--quiet", "--detach-format", "{pt}"]) == 2
    assert "detach-format" in capsys.readouterr().err


def test_divergence_is_reported_with_exit_3(monkeypatch, tmp_path):
    """PAT-B's rule: stop when the RMS of the residuals grows between iterations."""
    from snoop.errors import AdjustmentError
    cfg = CASES / "dgap-schw-ack-dpe" / "test.cfg"
    case = read_case(cfg)
    model = build_model(case)
    model.update = lambda x, dx: x - 3.0 * dx          # a step in the wrong direction
    with pytest.raises(AdjustmentError) as err:
        adjust(model, case.sigma0)
    assert "diverges" in str(err.value) and err.value.exit_code == 3


def test_max_runs_stops_with_a_warning_and_the_loop_ends_by_itself_without_it(completed, capsys):
    """No silent safety stop: without --max-runs the loop runs until nothing is
    significant (the completed block: 4 runs); with it, it stops there and says so."""
    full = screen(completed)
    assert len(full.runs) == 4 and not [w for w in full.warnings if "--max-runs" in w]
    cut = screen(completed, ScreenSettings(max_runs=2))
    assert len(cut.runs) == 2 and [e.point for e in cut.eliminations] == ["221", "3142"]
    assert [w for w in cut.warnings if "stopped after 2 runs (--max-runs)" in w]
    assert main(["screen", str(Path(__file__).parents[1] / "cases" / "schneider" / "completed"),
                 "--max-runs", "0"]) == 2
    assert "--max-runs" in capsys.readouterr().err
