"""gama-local XML reader and writer: malformed input names file, line, element and
attribute; the writer leaves out observations and keeps the rest exactly."""
from __future__ import annotations

import hashlib

import numpy as np
import pytest

from network_reference import CASES, case_paths, load
from snoop.adjustment import adjust
from snoop.errors import InputError
from snoop.io.gama import read_gama, write_gama
from snoop.models.network import NetworkModel


def variant(tmp_path, case, old, new, count=1):
    text = case_paths(case)[0].read_text()
    assert text.count(old) >= count, old
    path = tmp_path / "bad.gkf"
    path.write_text(text.replace(old, new, count))
    return path, text


def line_of(text, needle):
    return text[:text.index(needle)].count("\n") + 1


BAD = [
    # (case, old, new, needle for the expected line (in the original text), message parts)
    ("gama-local", '<distance to="422" val= "493.793" />', '<distance to="422" val= "493.793" >',
     None, ["malformed XML"]),
    ("gama-local", '<point id="403" adj="xy" />', '<point id="403" adj="xy" colour="red" />',
     '<point id="403"', ["<point>", "unknown attribute 'colour'"]),
    ("gama-local", '<direction  to="422" val= "28.2057" />', '<direction  to="422" />',
     '<direction  to="422" val= "28.2057" />', ["<direction>", "missing attribute 'val'"]),
    ("gama-local", '<distance to="424" val= "288.301" />', '<distance to="424" val= "288.3o1" />',
     '<distance to="424" val= "288.301" />', ["<distance>", "val=", "not a number"]),
    ("gama-local", '<distance to="424" val= "288.301" />', '<distance to="424" val= "1e999" />',
     '<distance to="424" val= "288.301" />', ["<distance>", "not a finite number"]),
    ("gama-local", '<distance to="424" val= "288.301" />', '<distance to="424" val= "nan" />',
     '<distance to="424" val= "288.301" />', ["<distance>", "not a number"]),
    ("gama-local", '<obs from="413">', '<obs from="413"> <bearing to="411" val="1" />',
     '<obs from="413">', ["<bearing>", "unknown element"]),
    ("gama-local", '<direction  to="422" val= "28.2057" />', '<direction  to="999" val= "28.2057" />',
     '<direction  to="422" val= "28.2057" />', ["<direction>", "'999'", "not defined"]),
    ("gama-local", 'sigma-apr = "   10 "', 'sigma-apr = " -10 "', '<parameters', ["<parameters>", "sigma-apr", "positive"]),
    ("gama-local", "distance-stdev='5.0'", "distance-stdev='5 1 1 1'", "distance-stdev", ["distance-stdev", "a [b [c]]"]),
    ("gama-local", " direction-stdev=\"10.0\"", "", '<direction  to=  "2" val=  "0.0000" />',
     ["<direction>", "no standard deviation"]),
    ("ghilani16-1-traverse", 'val="240-0-0"', 'val="240-75-0"', 'val="240-0-0"', ["<angle>", "below 60"]),
    ("ghilani16-1-traverse", 'bs="Q"', 'bx="Q"', 'bs="Q"', ["<angle>", "unknown attribute 'bx'"]),
    ("ghilani-gnss", "988.4 -9.58 9.52", "988.4 -9.58", '<cov-mat dim="3" band="2">',
     ["<cov-mat", "has 5 numbers, want 6"]),
    ("ghilani-gnss", "988.4 -9.58 9.52", "-988.4 -9.58 9.52", '<cov-mat dim="3" band="2">',
     ["<cov-mat>", "not positive"]),
    ("ghilani-12-6-levelling", "<dh from='A' to='B' val='10.509' stdev='6.000000' />",
     "<dh from='A' to='B' val='10.509' />", "<dh from='A' to='B'", ["<dh>", "no standard deviation"]),
    ("wolf-free", "adj='XY'", "adj='XQ'", "adj='XY'", ["<point id='1'>", "adj="]),
    ("wolf-3d", 'axes-xy="en"', 'axes-xy="ez"', 'axes-xy="en"', ["<network>", "axes-xy"]),
]


@pytest.mark.parametrize("case,old,new,needle,parts", BAD, ids=[f"{b[0]}-{k}" for k, b in enumerate(BAD)])
def test_input_errors_name_file_line_and_attribute(tmp_path, case, old, new, needle, parts):
    path, text = variant(tmp_path, case, old, new)
    with pytest.raises(InputError) as exc:
        NetworkModel(read_gama(path))
    err = exc.value
    assert err.path == str(path)
    if needle is not None:
        assert err.line == line_of(text, needle)
    else:
        assert err.line is not None and err.line > line_of(text, old)
    assert str(err).startswith(f"{path}:{err.line}: ")
    for part in parts:
        assert part in err.message, (part, err.message)


def test_missing_file_and_wrong_root(tmp_path):
    with pytest.raises(InputError) as exc:
        read_gama(tmp_path / "none.gkf")
    assert "cannot read" in str(exc.value)
    path = tmp_path / "root.gkf"
    path.write_text('<?xml version="1.0"?>\n<gama-local-adjustment/>\n')
    with pytest.raises(InputError) as exc:
        read_gama(path)
    assert exc.value.line == 2 and "<gama-local>" in exc.value.message
    path.write_text('<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY a "b">]>\n<gama-local/>\n')
    with pytest.raises(InputError) as exc:
        read_gama(path)
    assert "DOCTYPE" in exc.value.message


@pytest.mark.parametrize("name", list(CASES))
def test_input_never_modified_and_rewrite_is_identical(tmp_path, name):
    gkf, _ = case_paths(name)
    digest = hashlib.sha256(gkf.read_bytes()).hexdigest()
    net, model, _ = load(name)
    out = tmp_path / "same.gkf"
    write_gama(net, out)
    assert hashlib.sha256(gkf.read_bytes()).hexdigest() == digest
    again = NetworkModel(read_gama(out))
    np.testing.assert_array_equal(again.observations.observed, model.observations.observed)
    np.testing.assert_array_equal(again.observations.sigma, model.observations.sigma)
    assert list(again.observations.kind) == list(model.observations.kind)
    for (r1, c1), (r2, c2) in zip(model.covariance_blocks, again.covariance_blocks):
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_allclose(c1, c2, rtol=1e-15)
    assert again.network.parameters == net.parameters
    assert (again.network.axes_xy, again.network.angles) == (net.axes_xy, net.angles)


def test_writer_leaves_out_observations(tmp_path):
    """The cleaned network of a screening: observations left out, cov-mats cut down."""
    net, model, _ = load("ghilani-gnss")
    keep = np.ones(len(net.observations), bool)
    keep[[0, 5]] = False                   # the vectors A->C and D->E
    out = tmp_path / "clean.gkf"
    write_gama(net, out, keep=keep)
    clean = read_gama(out)
    assert len(clean.observations) == len(net.observations) - 2
    kept = [o for o, k in zip(net.observations, keep) if k]
    for a, b in zip(kept, clean.observations):
        assert (a.kind, a.from_id, a.to_id) == (b.kind, b.from_id, b.to_id)
        np.testing.assert_array_equal(a.value, b.value)
        np.testing.assert_allclose(a.sigma, b.sigma, rtol=1e-15)
    m2 = NetworkModel(clean)
    assert len(m2.observations) == len(model.observations) - 6
    assert len(m2.covariance_blocks) == 11

    # inside one <obs>: a direction and a distance of gama-local left out by index
    net, model, _ = load("gama-local")
    drop = [1, 6]
    out = tmp_path / "clean2.gkf"
    write_gama(net, out, keep=[k for k in range(len(net.observations)) if k not in drop])
    m3 = NetworkModel(read_gama(out))
    rows = [r for r in range(len(model.observations)) if model.obs_record[r] not in drop]
    np.testing.assert_array_equal(m3.observations.observed, model.observations.observed[rows])
    res = adjust(m3, m3.sigma0_apriori)
    assert res.redundancy == 37 - 2


def test_writer_cuts_a_correlated_obs_cluster(tmp_path):
    """A <cov-mat> in an <obs> set: the kept rows keep their variances and covariances."""
    body = """<?xml version="1.0" ?>
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network>
<points-observations>
<point id="A" x="0" y="0" fix="xy" /> <point id="B" x="100" y="0" fix="xy" /> <point id="C" x="0" y="100" adj="xy" />
<obs from="A"> <direction to="B" val="0" /> <direction to="C" val="100" /> <distance to="C" val="100.01" />
<cov-mat dim="3" band="1"> 100 20 90 1 4 </cov-mat> </obs>
<obs from="B"> <distance to="C" val="141.42" stdev="2" /> </obs>
</points-observations>
</network>
</gama-local>
"""
    src = tmp_path / "cov.gkf"
    src.write_text(body)
    net = read_gama(src)
    model = NetworkModel(net)
    (rows, cov), = model.covariance_blocks
    cc = (np.pi / 200) * 1e-4
    np.testing.assert_allclose(cov, [[100 * cc ** 2, 20 * cc ** 2, 0], [20 * cc ** 2, 90 * cc ** 2, 1 * cc * 1e-3],
                                     [0, 1 * cc * 1e-3, 4e-6]])
    out = tmp_path / "cut.gkf"
    write_gama(net, out, keep=[0, 1, 3])          # the correlated distance left out
    (rows2, cov2), = NetworkModel(read_gama(out)).covariance_blocks
    np.testing.assert_array_equal(rows2, [0, 1])
    np.testing.assert_allclose(cov2, cov[:2, :2], rtol=1e-15)
