"""The plain network format (case.toml + points.csv + observations.csv): the same
network as gama-local XML gives the same adjustment; screening and --clean-out work
in that format; bad rows name file, line and field."""
from __future__ import annotations

import math

import numpy as np
import pytest

from snoop import registry
from snoop.cli import main
from snoop.data.network import GON, Kind
from snoop.errors import InputError
from snoop.io.network import read_gama_case
from snoop.synthetic.network import Blunder, direction_distance_network, gnss_network, levelling_network

TOML = """[case]
name = "{name}"
model = "network"
description = "plain format"

[files]
points = "points.csv"
observations = "observations.csv"

[network]
axes-xy = "{axes}"
angles = "{angles}"
{extra}
[stochastic]
sigma0 = {sigma0}
"""


def to_plain(case, directory, extra=""):
    """Write the GamaNetwork of ``case`` in the plain format (values in gon / m, sigmas
    in mm / cc, explicit per row)."""
    net = case.network
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "case.toml").write_text(TOML.format(name=case.name, axes=net.axes_xy, angles=net.angles, extra=extra,
                                                     sigma0=net.parameters.sigma_apr))
    rows = ["id,x,y,z,fix,adj"]
    for p in net.points.values():
        f = lambda v: "" if v is None else repr(v)  # noqa: E731
        rows.append(f"{p.id},{f(p.x)},{f(p.y)},{f(p.z)},{p.fix},{p.adj}")
    (directory / "points.csv").write_text("\n".join(rows) + "\n")
    rows = ["kind,from,to,val,stdev,set,bs,fs,dist,dx,dy,dz,sdx,sdy,sdz"]
    for o in net.observations:
        cl = net.clusters[o.cluster]
        s = o.sigma / o.unit_scale
        if o.kind == Kind.VECTOR:
            rows.append(f"vector,{o.from_id},{o.to_id},,,,,,," + ",".join(repr(float(v)) for v in o.value) + ","
                        + ",".join(repr(float(v)) for v in s))
            continue
        val = float(o.value[0] / GON) if o.kind in (Kind.DIRECTION, Kind.ANGLE, Kind.Z_ANGLE, Kind.AZIMUTH) else float(o.value[0])
        kind = {"dh": "height-diff"}.get(o.element, o.element)
        rows.append(f"{kind},{o.from_id},{o.to_id or ''},{val!r},{float(s[0])!r},{cl.label},,,,,,,,,")
    (directory / "observations.csv").write_text("\n".join(rows) + "\n")
    return directory


@pytest.mark.parametrize("make", [
    lambda: direction_distance_network(3, 4, seed=1, blunders=[Blunder("distance", "P5", "P6", 0.05)]),
    lambda: levelling_network(4, 3, seed=2, blunders=[Blunder("height-diff", "5", "6", 0.02)]),
], ids=["grid", "levelling"])
def test_plain_format_gives_the_same_screening(tmp_path, make):
    net = make()
    gcase = read_gama_case(net.write(tmp_path / "net.gkf"))
    plain = to_plain(gcase, tmp_path / "plain")
    pcase = registry.read_case(plain)
    assert pcase.source_format == "csv" and pcase.model_type == "network"
    _, rg = registry.adjust_case(gcase)
    mp, rp = registry.adjust_case(pcase)
    assert rp.n == rg.n and rp.redundancy == rg.redundancy
    assert rp.sigma0 == pytest.approx(rg.sigma0, rel=1e-9)
    np.testing.assert_allclose(rp.v, rg.v, atol=1e-10)
    assert list(mp.obs_line) == list(range(2, 2 + len(gcase.network.observations)))   # CSV lines
    sr = registry.screen(pcase)
    assert {(e.kind, e.group, e.point) for e in sr.kept_out} == net.blunders
    out = registry.write_case(sr.final_case, tmp_path / "clean")
    assert out == tmp_path / "clean" and (out / "case.toml").exists()
    text = (out / "observations.csv").read_text()
    assert len(text.splitlines()) == len((plain / "observations.csv").read_text().splitlines()) - 1
    again = registry.read_case(out)
    _, ra = registry.adjust_case(again)
    assert ra.sigma0 == pytest.approx(sr.final_result.sigma0, rel=1e-9)
    assert (plain / "observations.csv").read_text().count("\n") == len(gcase.network.observations) + 1


def test_plain_vectors_and_defaults(tmp_path):
    """Vectors with per-component sigmas; distance defaults a + b D (mm, D in km) and
    degrees (decimal and d-m-s, sigmas in arc seconds)."""
    g = read_gama_case(gnss_network(6, seed=5, correlation=0.0).write(tmp_path / "g.gkf"))
    plain = to_plain(g, tmp_path / "gp")
    _, r1 = registry.adjust_case(g)
    _, r2 = registry.adjust_case(registry.read_case(plain))
    assert r2.sigma0 == pytest.approx(r1.sigma0, rel=1e-9)
    d = tmp_path / "deg"
    d.mkdir()
    (d / "case.toml").write_text(TOML.format(name="deg", axes="ne", angles="left-handed", sigma0=1.0,
                                             extra='angle-unit = "deg"\ndistance-stdev = "2 2"\n'
                                                   'direction-stdev = 1.0\n'))
    (d / "points.csv").write_text("id,x,y,fix,adj\nA,0,0,xy,\nB,1000,0,xy,\nC,,,,xy\n")
    # C at (500, 500): bearings A->C 45 deg, B->C 135 deg, distances 707.107 m
    (d / "observations.csv").write_text(
        "kind,from,to,val,stdev,set\n"
        "direction,A,B,0,,\ndirection,A,C,45.0,,\ndistance,A,C,707.1068,,\n"
        "direction,B,A,180-0-0,,\ndirection,B,C,135-0-0.0,,\ndistance,B,C,707.1068,,\n")
    case = registry.read_case(d)
    model, res = registry.adjust_case(case)
    obs = case.network.observations
    assert obs[2].sigma[0] == pytest.approx((2 + 2 * 0.7071068) * 1e-3)
    assert obs[1].sigma[0] == pytest.approx(math.pi / 180 / 3600)
    np.testing.assert_allclose(model.coordinates(res.x)[2, :2], [500, 500], atol=2e-4)


BAD_ROWS = [
    ("points.csv", "id,x,y,fix,adj\nA,0,0,xy,\nA,1,1,xy,\n", 3, "point A given twice"),
    ("points.csv", "id,x,y,fix,adj\nA,0,zero,xy,\n", 2, "field 'y'"),
    ("points.csv", "id,x,y,fix,adj\nA,0,0,xq,\n", 2, "field 'fix'"),
    ("points.csv", "name,x,y\nA,0,0\n", 1, "missing column(s) id"),
    ("observations.csv", "kind,from,to,val,stdev\nangel,A,B,1,1\n", 2, "field 'kind'"),
    ("observations.csv", "kind,from,to,val,stdev\ndistance,A,Z,1,1\n", 2, "field 'to'"),
    ("observations.csv", "kind,from,to,val,stdev\ndistance,A,B,-1,1\n", 2, "field 'val'"),
    ("observations.csv", "kind,from,to,val,stdev\ndistance,A,B,1,0\n", 2, "field 'stdev'"),
    ("observations.csv", "kind,from,to,val,stdev\ndistance,A,B,1\n", 2, "4 fields"),
    ("observations.csv", "kind,from,to,val,stdev\ndirection,A,B,100-61-0,1\n", 2, "minutes and seconds"),
    ("observations.csv", "kind,from,to,val,stdev\ndistance,A,B,1,\n", 2, "no distance-stdev"),
    ("observations.csv", "kind,from,to,val,stdev\nangle,A,,1,1\n", 2, "'bs' and 'fs'"),
]


@pytest.mark.parametrize("name,text,line,needle", BAD_ROWS, ids=[f"{b[0]}-{k}" for k, b in enumerate(BAD_ROWS)])
def test_bad_rows_name_file_line_and_field(tmp_path, capsys, name, text, line, needle):
    d = tmp_path / "bad"
    d.mkdir()
    (d / "case.toml").write_text(TOML.format(name="bad", axes="ne", angles="left-handed", extra="", sigma0=1.0))
    (d / "points.csv").write_text("id,x,y,fix,adj\nA,0,0,xy,\nB,100,0,,xy\n")
    (d / "observations.csv").write_text("kind,from,to,val,stdev\ndistance,A,B,100,1\n")
    (d / name).write_text(text)
    with pytest.raises(InputError) as exc:
        registry.read_case(d)
    assert exc.value.path == str(d / name) and exc.value.line == line and needle in exc.value.message
    assert main(["adjust", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"snoop: error: {d / name}:{line}: ")
