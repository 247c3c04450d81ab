"""DGAP's GNSS/IMU files (seed 000 ch. 12, 15.1, 15.7, 15.11, 15.12): position and
attitude corrections, time-flagged EO records, the project keywords; every error one
InputError naming file, line and field; written cases read back the same."""
from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from snoop.cli import main
from snoop.errors import InputError
from snoop.io.dgap import read_dgap_case, write_dgap_case

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "cases" / "dgap-schw-ack-dpe"
GON = np.pi / 200

# the example's two stations with GPS times (time flag 1, 15.7)
EO_TIMED = """indiv-type
ext-ori-pok-rot 1 gon 1 0
1000.5 5000.765 5027.343 1997.357
0.1 0.1 0.2
0.00000 0.00000 6.56071
1e+31 1e+31 1e+31

ext-ori-pok-rot 2 gon 1 0
1004.0 5918.253 5134.023 2022.014
0.1 0.1 0.2
0.00000 0.00000 6.89616
1e+31 1e+31 1e+31
stop-dep
"""
# 15.11: <pos_cor_id> <image_id> ... stop-dep <num_coeff> 3 x num_coeff lines <coeff> <sdev>
PCOR = """pc1
1
2
stop-dep
2
0.10 1e+31
0.01 1e+31
-0.20 1e+31
0.00 1e-31
0.30 0.5
0.02 1e+31
stop-dep
"""
ACOR = """ac1
1 2
stop-dep
1
0.001 1e+31
0.002 1e+31
-0.003 1e+31
"""


@pytest.fixture
def project(tmp_path):
    d = tmp_path / "p"
    shutil.copytree(EXAMPLE, d)
    for f in d.iterdir():
        f.chmod(0o644)
    (d / "test.eo").write_text(EO_TIMED)
    (d / "test.pcor").write_text(PCOR)
    (d / "test.acor").write_text(ACOR)
    cfg = (d / "test.cfg").read_text().replace("stop-dep", "pos-cor test.pcor\natt-cor test.acor\nstop-dep")
    (d / "test.cfg").write_text(cfg)
    return d


def test_corrections_and_times_as_seed_000_specifies(project):
    case = read_dgap_case(project / "test.cfg")
    assert [s.time for s in case.stations.values()] == [1000.5, 1004.0]
    (p,) = case.position_corrections
    assert (p.kind, p.id, p.images, p.degree) == ("position", "pc1", ["1", "2"], 1)
    # the file's order: X a0 a1, Y a0 a1, Z a0 a1
    np.testing.assert_array_equal(p.values, [[0.10, 0.01], [-0.20, 0.0], [0.30, 0.02]])
    np.testing.assert_array_equal(p.sigmas, [[1e31, 1e31], [1e31, 1e-31], [0.5, 1e31]])
    assert p.names == ["X.a0", "X.a1", "Y.a0", "Y.a1", "Z.a0", "Z.a1"]
    (a,) = case.attitude_corrections
    assert a.degree == 0 and a.components == ("phi", "omega", "kappa")     # ext-ori-pok-rot, file order
    np.testing.assert_array_equal(a.values[:, 0], [0.001, 0.002, -0.003])  # radians (15.12)
    assert [case.lsp.state(s) for s in p.sigmas.ravel()] == ["unknown", "unknown", "unknown", "fixed",
                                                              "observed", "unknown"]


def test_several_corrections_in_one_file_and_several_files(project):
    (project / "test.pcor").write_text("s1\n1\nstop-dep\n1\n0 1e31\n0 1e31\n0 1e31\n"
                                       "s2\n2\nstop-dep\n1\n0 1e31\n0 1e31\n0 1e31\nstop-dep\n")
    (project / "more.acor").write_text("ac2\n2\nstop-dep\n1\n0 1e31\n0 1e31\n0 1e31\n")
    (project / "test.acor").write_text("ac1\n1\nstop-dep\n1\n0 1e31\n0 1e31\n0 1e31\n")
    cfg = (project / "test.cfg").read_text().replace("stop-dep", "att-cor more.acor\nstop-dep")
    (project / "test.cfg").write_text(cfg)
    case = read_dgap_case(project / "test.cfg")
    assert [(c.id, c.images) for c in case.position_corrections] == [("s1", ["1"]), ("s2", ["2"])]
    assert [(c.id, c.images) for c in case.attitude_corrections] == [("ac1", ["1"]), ("ac2", ["2"])]


def test_common_type_eo_with_times(project):
    (project / "test.eo").write_text("common-type\next-ori-opk-fix deg 1 0\n0.1 0.1 0.2\n1e31 1e31 1e31\n\n"
                                     "1 7.25 5000.0 5027.0 1997.0 0 0 5.9\n2 -3.5 5918.0 5134.0 2022.0 0 0 6.2\n")
    case = read_dgap_case(project / "test.cfg")
    assert case.stations["1"].time == 7.25 and case.stations["2"].time == -3.5
    assert case.attitude_corrections[0].components == ("omega", "phi", "kappa")


def test_degree_above_three_is_read_with_a_warning(project):
    lines = "\n".join(["0 1e31"] * 15)
    (project / "test.pcor").write_text(f"pc1\n1 2\nstop-dep\n5\n{lines}\n")
    case = read_dgap_case(project / "test.cfg")
    assert case.position_corrections[0].degree == 4
    (w,) = case.warnings
    assert "test.pcor:1" in w and "degree 4 > 3" in w


def _expect(project, name, text, line, field, file=None):
    (project / name).write_text(text)
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    e = exc.value
    assert Path(e.path).name == (file or name), str(e)
    assert e.line == line, str(e)
    assert field in e.message, str(e)
    assert "\n" not in str(e)


BAD = [
    ("test.pcor", "pc1\n1\n2\n", 3, "missing 'stop-dep'"),
    ("test.pcor", "pc1\n1\n7\nstop-dep\n1\n", 3, "image 7 of position correction pc1 is not defined"),
    ("test.pcor", "pc1\n1\n1\nstop-dep\n", 3, "image 1 listed twice"),
    ("test.pcor", "pc1\nstop-dep\n1\n0 1\n0 1\n0 1\n", 1, "no image ids"),
    ("test.pcor", "pc1\n1\nstop-dep\ntwo\n", 4, "num_coeff: 'two' is not an integer"),
    ("test.pcor", "pc1\n1\nstop-dep\n0\n", 4, "at least 1"),
    ("test.pcor", "pc1\n1\nstop-dep\n2\n0 1\n0 1\n0 1\n0 1\n0 1\nstop-dep\n", 9, "Z a1 (line 6 of 3 x num_coeff = 6)"),
    ("test.pcor", "pc1\n1\nstop-dep\n1\n0 1\nx 1\n0 1\n", 6, "Y a0 (line 2 of 3 x num_coeff = 3): coeff"),
    ("test.pcor", "pc1\n1\nstop-dep\n1\n0 1\n0 -1\n0 1\n", 6, "standard deviation must be positive"),
    ("test.pcor", "pc1\n1\nstop-dep\n1\n0 1\n0 1\n0 1\npc1\n2\nstop-dep\n1\n0 1\n0 1\n0 1\n", 8, "defined twice"),
    ("test.pcor", "pc1\n1\nstop-dep\n1\n0 1\n0 1\n0 1\npc2\n1\nstop-dep\n1\n0 1\n0 1\n0 1\n", 9,
     "image 1 is in position corrections pc1 and pc2"),
    ("test.acor", "ac1\n1 2\nstop-dep\n1\n0 1\n0 1\n", 6, "a3 a0 (line 3 of 3 x num_coeff = 3): coeff: missing"),
]


@pytest.mark.parametrize("name,text,line,field", BAD)
def test_correction_file_errors_name_file_line_field(project, name, text, line, field):
    _expect(project, name, text, line, field)


def test_correction_needs_the_exposure_time(project):
    """The polynomials are functions of the GPS time (eq. 12.2-12.4): a station without
    one (time flag 0) is refused on the line of its image in the correction file."""
    untimed = EO_TIMED.replace("ext-ori-pok-rot 2 gon 1 0\n1004.0 ", "ext-ori-pok-rot 2 gon 0 0\n")
    (project / "test.eo").write_text(untimed)
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    assert (Path(exc.value.path).name, exc.value.line) == ("test.pcor", 3)
    assert "station 2 has no exposure time (EO time_flag 0)" in exc.value.message


def test_attitude_corrections_refuse_quaternions_and_mixed_parameterisations(project):
    q = EO_TIMED.replace("ext-ori-pok-rot 2 gon 1 0", "ext-ori-quaternion 2 rad 1 0").replace(
        "0.00000 0.00000 6.89616\n1e+31 1e+31 1e+31", "1 0 0 0\n1e+31 1e+31 1e+31 1e+31")
    (project / "test.eo").write_text(q)
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    assert (Path(exc.value.path).name, exc.value.line) == ("test.acor", 2)
    assert "4 rotation parameters" in exc.value.message and "need a parameterisation with 3" in exc.value.message
    # position corrections are fine with quaternions
    (project / "test.acor").write_text("ac1\n1\nstop-dep\n1\n0 1e31\n0 1e31\n0 1e31\n")
    assert read_dgap_case(project / "test.cfg").stations["2"].eo_type == "ext-ori-quaternion"
    (project / "test.eo").write_text(EO_TIMED.replace("ext-ori-pok-rot 2 gon 1 0", "ext-ori-opk-rot 2 gon 1 0"))
    (project / "test.acor").write_text(ACOR)
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    assert exc.value.line == 2 and "mixes parameterisations" in exc.value.message


def test_cli_bad_correction_file_exit_2_one_line(project, capsys):
    (project / "test.pcor").write_text("pc1\n1\nstop-dep\n1\n0 1\n0 1\n")
    code = main(["adjust", str(project / "test.cfg")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "Traceback" not in err
    assert "test.pcor:6" in err and "Z a0" in err


def test_written_project_reads_back_the_same(project, tmp_path):
    case = read_dgap_case(project / "test.cfg")
    before = {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in project.iterdir()}
    again = read_dgap_case(write_dgap_case(case, tmp_path / "w"))
    assert {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in project.iterdir()} == before
    for a, b in zip(case.position_corrections + case.attitude_corrections,
                    again.position_corrections + again.attitude_corrections):
        assert (a.kind, a.id, a.images, a.components) == (b.kind, b.id, b.images, b.components)
        np.testing.assert_array_equal(a.values, b.values)
        np.testing.assert_array_equal(a.sigmas, b.sigmas)
    assert [s.time for s in again.stations.values()] == [1000.5, 1004.0]


def test_mutated_gnss_files_fail_cleanly(project):
    """Mutations of the .pcor, .acor and time-flagged .eo: every one reads and adjusts
    or fails with a one-line SnoopError (exit 2 bad input, 3 not determined)."""
    import random

    from snoop.adjustment import adjust
    from snoop.errors import SnoopError
    from snoop.models.bundle import BundleBlockModel
    from test_fuzz import mutate

    rng = random.Random(12)
    (project / "test.eo").write_text(EO_TIMED.replace("1e+31 1e+31 1e+31", "0.01 0.01 0.01"))    # IMU angles
    texts = {n: (project / n).read_text() for n in ("test.pcor", "test.acor", "test.eo")}
    case = read_dgap_case(project / "test.cfg")
    assert adjust(BundleBlockModel(case), case.sigma0).converged        # the unmutated project adjusts
    outcomes = {"ok": 0, "error": 0}
    for _ in range(60):
        for n, t in texts.items():
            (project / n).write_text(t)
        name = rng.choice(sorted(texts))
        (project / name).write_text(mutate(texts[name], rng))
        try:
            case = read_dgap_case(project / "test.cfg")
            adjust(BundleBlockModel(case), case.sigma0)
            outcomes["ok"] += 1
        except SnoopError as exc:
            assert "\n" not in str(exc) and exc.exit_code in (2, 3), str(exc)
            outcomes["error"] += 1
    assert outcomes["error"] > 10 and outcomes["ok"] > 5, outcomes
