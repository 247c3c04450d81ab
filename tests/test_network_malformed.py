"""Malformed and unusual gama-local XML, in-process through ``snoop.cli.main``.

Every variant is made from one of three small networks with a planted blunder (the
direction/distance sample, a GNSS network with full covariances, a levelling grid).
A variant that must be rejected exits 2 with one line on stderr naming the file and
the line (``snoop: error: FILE:LINE: ...``) and no traceback; one that must be
accepted gives the same eliminations and sigma0 as its original. The input is
byte-identical afterwards either way.
"""
from __future__ import annotations

import hashlib
import json
import re

import pytest

from snoop.cli import main
from snoop.synthetic.network import Blunder, direction_distance_network, gnss_network, levelling_network

BASES = {
    "grid": lambda: direction_distance_network(3, 3, seed=3, blunders=[Blunder("distance", "P5", "P6", 0.05)]).text,
    "gnss": lambda: gnss_network(6, seed=2, blunders=[Blunder("vector", "G1", "G3", (0.04, -0.03, 0.05))],
                                 neighbours=3).text,
    "level": lambda: levelling_network(3, 3, seed=1, blunders=[Blunder("height-diff", "5", "6", 0.02)]).text,
}


def sub(old, new, count=1):
    def f(text):
        assert old in text, old
        return text.replace(old, new, count)
    return f


def rsub(pattern, repl, count=1):
    def f(text):
        out, k = re.subn(pattern, repl, text, count=count)
        assert k, pattern
        return out
    return f


def chain(*fs):
    def f(text):
        for g in fs:
            text = g(text)
        return text
    return f


# (label, base, transform, where) -- where: the text of the line the message must name
# (its first line containing it in the variant), or "any" for a line that exists
REJECT = [
    ("truncated", "grid", lambda t: t[: len(t) // 2], "any"),
    ("unclosed-obs", "grid", sub("</obs>\n", "\n"), "any"),
    ("mismatched-tag", "grid", sub("</obs>", "</ob>"), "</ob>"),
    ("unquoted-attribute", "grid", sub('to="P2"', "to=P2"), "to=P2"),
    ("unescaped-ampersand", "grid", sub("<description>synthetic", "<description>a & b"), "a & b"),
    ("unknown-element-network", "grid", sub("<points-observations>", "<unknown/>\n<points-observations>"), "<unknown/>"),
    ("unknown-element-po", "grid", sub('<obs from="P1">', '<station id="P1"/>\n<obs from="P1">'), "<station"),
    ("unknown-element-obs", "grid", sub("<distance to=", "<dist to="), "<dist to="),
    ("unknown-attribute-point", "grid", sub('<point id="P2" adj="xy" />', '<point id="P2" adj="xy" h="1" />'), 'h="1"'),
    ("unknown-attribute-direction", "grid", sub('stdev="3.0" />', 'stdev="3.0" weight="2" />'), 'weight="2"'),
    ("missing-to", "grid", rsub(r'<direction to="P2" (val=)', r"<direction \1"), "<direction val="),
    ("missing-val", "grid", rsub(r'(<distance to="P2") val="[^"]*"', r"\1"), '<distance to="P2" stdev'),
    ("missing-point-id", "grid", sub('<point id="P2" adj="xy" />', '<point adj="xy" />'), '<point adj="xy" />'),
    ("val-not-a-number", "grid", rsub(r'(<distance to="P2" val=")[^"]*"', r'\1abc"'), 'val="abc"'),
    ("val-empty", "grid", rsub(r'(<distance to="P2" val=")[^"]*"', r'\1"'), 'val=""'),
    ("val-inf", "grid", rsub(r'(<distance to="P2" val=")[^"]*"', r'\1inf"'), 'val="inf"'),
    ("distance-negative", "grid", rsub(r'(<distance to="P2" val=")[^"]*"', r'\1-5.0"'), 'val="-5.0"'),
    ("stdev-negative", "grid", rsub(r'(<distance to="P2" val="[^"]*" stdev=")[^"]*"', r'\1-1"'), 'stdev="-1"'),
    ("stdev-zero", "grid", rsub(r'(<distance to="P2" val="[^"]*" stdev=")[^"]*"', r'\g<1>0"'), 'stdev="0"'),
    ("stdev-text", "grid", rsub(r'(<distance to="P2" val="[^"]*" stdev=")[^"]*"', r'\1mm"'), 'stdev="mm"'),
    ("dms-minutes-60", "grid", rsub(r'(<direction to="P2" val=")[^"]*"', r'\g<1>100-60-00"'), "100-60-00"),
    ("dms-malformed", "grid", rsub(r'(<direction to="P2" val=")[^"]*"', r'\g<1>100-20"'), "100-20"),
    ("undefined-target", "grid", sub('<distance to="P2"', '<distance to="P99"'), 'to="P99"'),
    ("from-equals-to", "grid", sub('<distance to="P2"', '<distance to="P1"'), '<distance to="P1"'),
    ("axes-invalid", "grid", sub('axes-xy="ne"', 'axes-xy="nn"'), 'axes-xy="nn"'),
    ("angles-invalid", "grid", sub('angles="left-handed"', 'angles="clockwise"'), 'angles="clockwise"'),
    ("sigma-apr-negative", "grid", sub('sigma-apr="1.0"', 'sigma-apr="-1"'), 'sigma-apr="-1"'),
    ("conf-pr-above-1", "grid", sub('conf-pr="0.95"', 'conf-pr="1.5"'), 'conf-pr="1.5"'),
    ("sigma-act-invalid", "grid", sub('sigma-act="apriori"', 'sigma-act="both"'), 'sigma-act="both"'),
    ("unknown-parameter", "grid", sub('tol-abs="1000"', 'tol-abs="1000" iterations="5"'), 'iterations="5"'),
    ("fix-flag-invalid", "grid", sub('fix="xy"', 'fix="xyq"'), 'fix="xyq"'),
    ("adj-flag-invalid", "grid", sub('<point id="P2" adj="xy" />', '<point id="P2" adj="yes" />'), 'adj="yes"'),
    ("x-without-y", "grid", rsub(r'(<point id="P1" x="[^"]*") y="[^"]*"', r"\1"), '<point id="P1"'),
    ("two-networks", "grid", sub("</network>", "</network>\n<network></network>"), "<gama-local"),
    ("wrong-root", "grid", chain(sub("<gama-local ", "<gama-global "), sub("</gama-local>", "</gama-global>")),
     "<gama-global"),
    ("doctype", "grid", sub('<?xml version="1.0" ?>', '<?xml version="1.0" ?>\n<!DOCTYPE gama-local [<!ENTITY x "y">]>'),
     "<!DOCTYPE"),
    ("text-in-point", "grid", sub('<point id="P2" adj="xy" />', '<point id="P2" adj="xy">text</point>'), ">text<"),
    ("element-in-direction", "grid", rsub(r'(<direction to="P2" [^/]*)/>', r"\1><x/></direction>"), "<x/>"),
    ("two-stations-in-a-set", "grid", rsub(r'<direction (to="P4")', r'<direction from="P2" \1'), 'from="P2" to="P4"'),
    ("no-points-observations", "grid", rsub(r"(?s)<points-observations>.*</points-observations>", ""), "<network"),
    ("empty-obs", "grid", sub('<obs from="P1">', '<obs from="P1"></obs>\n<obs from="P1">'), '<obs from="P1"></obs>'),
    ("distance-stdev-4-numbers", "grid", sub("<points-observations>", '<points-observations distance-stdev="1 2 3 4">'),
     "distance-stdev"),
    ("direction-stdev-2-numbers", "grid", chain(sub("<points-observations>", '<points-observations direction-stdev="1 2">')),
     "direction-stdev"),
    ("no-stdev-no-default", "grid", rsub(r'(<distance to="P2" val="[^"]*") stdev="[^"]*"', r"\1"), '<distance to="P2"'),
    ("empty-file", "grid", lambda t: "", None),
    ("declaration-only", "grid", lambda t: '<?xml version="1.0" ?>\n', "any"),
    ("not-utf8", "grid", sub("synthetic", "synth\udcffetic"), None),
    ("cov-dim-mismatch", "gnss", sub('<cov-mat dim="3"', '<cov-mat dim="4"'), '<cov-mat dim="4"'),
    ("cov-too-few-numbers", "gnss", rsub(r"(<cov-mat[^>]*>\n\s*)(\S+ )", r"\1"), "<cov-mat"),
    ("cov-not-positive-definite", "gnss", rsub(r"(<cov-mat[^>]*>\n\s*)(\S+)", r"\g<1>0.001"), "<cov-mat"),
    ("cov-negative-variance", "gnss", rsub(r"(<cov-mat[^>]*>\n\s*)(\S+)", r"\g<1>-25"), "<cov-mat"),
    ("cov-token-not-number", "gnss", rsub(r"(<cov-mat[^>]*>\n\s*)(\S+)", r"\g<1>x25"), "<cov-mat"),
    ("cov-missing-band", "gnss", sub(' band="2">', ">"), '<cov-mat dim="3">'),
    ("cov-two-in-a-cluster", "gnss", sub("  </cov-mat>\n</vectors>", "  </cov-mat>\n  <cov-mat dim='3' band='0'>1 1 1</cov-mat>\n</vectors>"),
     "<cov-mat dim='3'"),
    ("vec-after-cov", "gnss", sub("  </cov-mat>\n</vectors>", '  </cov-mat>\n  <vec from="G1" to="G2" dx="1" dy="1" dz="1" />\n</vectors>'),
     '<vec from="G1" to="G2" dx="1"'),
    ("vec-missing-dz", "gnss", rsub(r'(<vec [^>]*) dz="[^"]*"', r"\1"), "<vec from"),
    ("vec-dx-text", "gnss", rsub(r'(<vec [^>]* dx=")[^"]*"', r'\1north"'), 'dx="north"'),
    ("vec-without-cov", "gnss", rsub(r"(?s)  <cov-mat[^<]*</cov-mat>\n", ""), "<vec from"),
    ("dh-missing-from", "level", rsub(r'<dh from="[^"]*" ', "<dh "), "<dh to="),
    ("dh-no-stdev-no-dist", "level", rsub(r' dist="[^"]*"', ""), "<dh "),
    ("dh-dist-zero", "level", rsub(r' dist="[^"]*"', ' dist="0"'), 'dist="0"'),
    ("dh-in-obs", "level", chain(sub("<height-differences>", '<obs from="1">'), sub("</height-differences>", "</obs>")),
     "<dh "),
]

ACCEPT = [
    ("whitespace-in-values", "grid", rsub(r'val="([^"]*)"', r'val="  \1  "', count=0)),
    ("single-quotes", "grid", rsub(r'stdev="([^"]*)"', r"stdev='\1'", count=0)),
    ("attributes-reordered", "grid", rsub(r'<distance to="([^"]*)" val="([^"]*)" stdev="([^"]*)"',
                                          r'<distance stdev="\3" val="\2" to="\1"', count=0)),
    ("comments", "grid", rsub(r"(<obs [^>]*>)", r"<!-- a set -->\n\1\n<!-- its directions -->", count=0)),
    ("crlf", "grid", lambda t: t.replace("\n", "\r\n")),
    ("bom", "grid", lambda t: "\ufeff" + t),
    ("blank-lines", "grid", lambda t: t.replace("\n", "\n\n")),
    ("tabs", "grid", lambda t: t.replace("  <", "\t<")),
    ("explicit-end-tags", "grid", rsub(r"<(direction|distance) ([^/]*)/>", r"<\1 \2></\1>", count=0)),
    ("no-namespace", "grid", sub(' xmlns="http://www.gnu.org/software/gama/gama-local"', "")),
    ("other-description", "grid", sub("synthetic direction/distance grid", "Netz &amp; Messung &lt;2024&gt;")),
    ("cdata-description", "grid", sub("<description>", "<description><![CDATA[a <raw> text]]>")),
    ("exponent-numbers", "grid", rsub(r'stdev="3.0"', 'stdev="3e0"', count=0)),
    ("plus-sign", "grid", rsub(r'val="(\d)', r'val="+\1', count=0)),
    ("direction-with-from", "grid", rsub(r'(<obs from="(P\d)">\n  <direction )', r'\1from="\2" ')),
    ("split-attributes", "grid", rsub(r'<point id="P2" adj="xy" />', '<point\n   id="P2"\n   adj="xy"\n/>')),
    ("cov-full-band-written-as-band-5", "gnss", rsub(r'band="2"', 'band="5"', count=0)),
    ("dh-stdev-instead-of-dist", "level", rsub(r'dist="1.0"', 'stdev="1.0"', count=0)),
]


def _screen(path, tmp_path, name="r.json"):
    out = tmp_path / name
    code = main(["screen", str(path), "--json", str(out), "--quiet"])
    return code, (json.loads(out.read_text()) if out.exists() else None)


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("label,base,transform,where", REJECT, ids=[r[0] for r in REJECT])
def test_rejected(tmp_path, capsys, label, base, transform, where):
    text = transform(BASES[base]())
    path = tmp_path / f"{label}.gkf"
    if label == "not-utf8":
        path.write_bytes(text.encode("utf-8", "surrogateescape"))
    else:
        path.write_text(text, encoding="utf-8", newline="")
    digest = _digest(path)
    code = main(["screen", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"snoop: error: {path}"), lines[0]
    if where is not None:
        m = re.match(rf"snoop: error: {re.escape(str(path))}:(\d+): \S", lines[0])
        assert m, lines[0]
        line = int(m.group(1))
        assert 1 <= line <= max(text.count("\n") + 1, 1)
        if where != "any":
            want = next(k for k, ln in enumerate(text.splitlines(), 1) if where in ln)
            assert line == want, (lines[0], want)
    assert _digest(path) == digest


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    d = tmp_path_factory.mktemp("originals")
    out = {}
    for name, make in BASES.items():
        path = d / f"{name}.gkf"
        path.write_text(make())
        code, doc = _screen(path, d, f"{name}.json")
        assert code == 1
        out[name] = doc
    return out


def _eliminated(doc) -> list:
    return [(e["kind"], e["from"], e.get("to")) for e in doc["eliminations"]]


@pytest.mark.parametrize("label,base,transform", ACCEPT, ids=[a[0] for a in ACCEPT])
def test_accepted(tmp_path, originals, label, base, transform):
    text = transform(BASES[base]())
    path = tmp_path / f"{label}.gkf"
    path.write_text(text, encoding="utf-8", newline="")
    digest = _digest(path)
    code, doc = _screen(path, tmp_path)
    assert code == 1
    ref = originals[base]
    assert _eliminated(doc) == _eliminated(ref) and _eliminated(ref)
    assert doc["final"]["sigma0"] == pytest.approx(ref["final"]["sigma0"], rel=1e-9)
    assert doc["runs"][0]["sigma0"] == pytest.approx(ref["runs"][0]["sigma0"], rel=1e-9)
    assert _digest(path) == digest


def test_corpus_size():
    assert len(REJECT) + len(ACCEPT) >= 60
