"""Variants of a gama-local XML network (``net.gkf``): the synthetic 3 x 3
direction/distance grid of :mod:`snoop.synthetic.network` (seed 3) with a planted
5 cm error in the distance P5-P6, so that an accepted variant must find the same
elimination. (tests/test_network_malformed.py has more XML syntax variants.)

Lines of the file: 5 ``<parameters sigma-apr=...>``, 7 ``<point id="P1" x=... fix>``,
8 ``<point id="P2" adj>``, 9 P3 (fixed), 16 ``<obs from="P1">``, 17-19 its directions,
20-21 its distances (20: to P2, val 483.89116, stdev 2.968), 23 ``<obs from="P2">``,
86 ``</points-observations>``.
"""
from __future__ import annotations

import re

from corpus import Format, accept, bom, chain, crlf, every_file, nothing, read, reject, replace, set_bytes, write
from snoop.synthetic.network import Blunder, direction_distance_network

NET = "net.gkf"


def write_network(d):
    text = direction_distance_network(3, 3, seed=3, blunders=[Blunder("distance", "P5", "P6", 0.05)]).text
    write(d, NET, text)


def _rewrite(change):
    """Rewrite the document with ``change(text) -> text`` (it must change it)."""
    def edit(d):
        text = read(d, NET)
        new = change(text)
        assert new != text
        write(d, NET, new)
    return edit


def _obs_blocks(text):
    """(head, [obs blocks], tail) of the document."""
    blocks = re.findall(r"<obs from=\"[^\"]+\">\n(?:  .*\n)*?</obs>\n", text)
    first, last = text.index(blocks[0]), text.index(blocks[-1]) + len(blocks[-1])
    return text[:first], blocks, text[last:]


def _reverse_obs(text):
    head, blocks, tail = _obs_blocks(text)
    return head + "".join(blocks[::-1]) + tail


def _reverse_inside_obs(text):
    head, blocks, tail = _obs_blocks(text)
    out = []
    for b in blocks:
        lines = b.split("\n")
        out.append("\n".join([lines[0]] + lines[1:-2][::-1] + lines[-2:]))
    return head + "".join(out) + tail


def _reverse_points(text):
    points = re.findall(r"<point [^\n]*/>\n", text)
    first, last = text.index(points[0]), text.index(points[-1]) + len(points[-1])
    return text[:first] + "".join(points[::-1]) + text[last:]


def _numbers(fmt):
    def change(text):
        return re.sub(r'(val|stdev|x|y)="([-+0-9.]+)"', lambda m: f'{m.group(1)}="{format(float(m.group(2)), fmt)}"',
                      text)
    return change


def variants() -> list:
    v = []
    a = r = v.append
    # -- accepted --------------------------------------------------------------------------
    a(accept("bom", set_bytes(NET, bom)))
    a(accept("crlf", set_bytes(NET, crlf)))
    a(accept("bom-and-crlf", set_bytes(NET, lambda b: bom(crlf(b)))))
    a(accept("tabs-between-attributes", replace(NET, '" ', '"\t', 0)))
    a(accept("blank-lines-doubled", every_file(lambda n, b: b.replace(b"\n", b"\n\n"))))
    a(accept("comments", replace(NET, "<obs ", "<!-- a set, as measured -->\n<obs ", 0)))
    a(accept("single-quoted-attributes", _rewrite(lambda t: t.replace('stdev="3.0"', "stdev='3.0'"))))
    a(accept("attributes-reordered", replace(NET, '<point id="P1" x="81.6368" y="-102.2266" fix="xy" />',
                                             '<point fix="xy" y="-102.2266" x="81.6368" id="P1" />')))
    a(accept("sets-reversed", _rewrite(_reverse_obs)))
    a(accept("observations-reversed-in-sets", _rewrite(_reverse_inside_obs)))
    a(accept("points-reversed", _rewrite(_reverse_points)))
    a(accept("numbers-in-exponent-notation", _rewrite(_numbers(".12e"))))
    a(accept("numbers-with-trailing-zeros", _rewrite(lambda t: re.sub(r'val="([0-9.]+)"', r'val="\g<1>000"', t))))
    a(accept("plus-signs", replace(NET, 'stdev="3.0"', 'stdev="+3.0"', 0)))
    a(accept("spaces-in-values", replace(NET, 'stdev="3.0"', 'stdev=" 3.0 "', 0)))
    a(accept("spaces-around-equals", replace(NET, ' stdev="', ' stdev = "', 0)))
    a(accept("explicit-closing-tags", replace(NET, '<point id="P2" adj="xy" />', '<point id="P2" adj="xy"></point>')))
    a(accept("attributes-on-several-lines", replace(
        NET, '<point id="P3" x="-18.1060" y="791.3761" fix="xy" />',
        '<point id="P3"\n   x="-18.1060"\n   y="791.3761"\n   fix="xy" />')))
    a(accept("encoding-declared", replace(NET, '<?xml version="1.0" ?>', '<?xml version="1.0" encoding="UTF-8"?>')))
    a(accept("umlauts-in-description", replace(NET, "synthetic", "Übungsnetz, gemessen")))
    a(accept("point-given-in-two-entries", replace(NET, '<point id="P1" x="81.6368" y="-102.2266" fix="xy" />',
                                                   '<point id="P1" x="81.6368" y="-102.2266" />\n'
                                                   '<point id="P1" fix="xy" />')))
    a(accept("case-toml-around-the-network", lambda d: write(
        d, "case.toml", '[case]\nname = "net"\nmodel = "network"\n[files]\ngkf = "net.gkf"\n'), target="."))
    a(accept("given-relative", nothing, target=NET, relative=True, edits_files=False))
    # -- rejected: exit 2 naming file and line ------------------------------------------------
    r(reject("truncated", lambda d: write(d, NET, read(d, NET)[:1500]), 2, NET, 35, "malformed XML: unclosed token"))
    r(reject("empty-file", lambda d: write(d, NET, ""), 2, NET, 1, "malformed XML: no element found"))
    r(reject("binary-junk", set_bytes(NET, lambda b: bytes(range(256)) * 4), 2, NET, 1, "malformed XML"))
    r(reject("latin1-byte", set_bytes(NET, lambda b: b.replace(b"synthetic", "\u00fcber".encode("latin-1"))), 2,
             NET, 4, "malformed XML"))
    r(reject("nul-byte", set_bytes(NET, lambda b: b.replace(b"<parameters", b"<param\x00eters")), 2, NET, 5,
             "malformed XML"))
    r(reject("control-character", replace(NET, "synthetic", "syn\x01thetic"), 2, NET, 4, "malformed XML"))
    r(reject("mismatched-tag", replace(NET, "</obs>", "</ob>"), 2, NET, 22, "malformed XML"))
    r(reject("unescaped-ampersand", replace(NET, "synthetic", "a & b"), 2, NET, 4, "malformed XML"))
    r(reject("doctype", replace(NET, '<?xml version="1.0" ?>',
                                '<?xml version="1.0" ?>\n<!DOCTYPE g [<!ENTITY e "x">]>'), 2, NET, 2, "DOCTYPE"))
    r(reject("wrong-root", chain(replace(NET, "<gama-local ", "<gama "), replace(NET, "</gama-local>", "</gama>")),
             2, NET, 2, "want <gama-local>"))
    r(reject("two-networks", replace(NET, "</network>", "</network>\n<network />"), 2, NET, 2,
             "exactly one <network>"))
    r(reject("x-1e308", replace(NET, 'x="81.6368"', 'x="1e308"'), 2, NET, 7,
             "x='1e308': outside the plausible range of a coordinate (|x| < 1e+08 m)"))
    r(reject("x-1e12", replace(NET, 'x="81.6368"', 'x="1e12"'), 2, NET, 7, "plausible range of a coordinate"))
    r(reject("y-nan", replace(NET, 'y="791.3761"', 'y="nan"'), 2, NET, 9, "not a number"))
    r(reject("x-1e400", replace(NET, 'x="81.6368"', 'x="1e400"'), 2, NET, 7, "not a finite number"))
    r(reject("x-400-digits", replace(NET, 'x="81.6368"', 'x="' + "9" * 400 + '"'), 2, NET, 7, "not a finite number"))
    r(reject("x-hexadecimal", replace(NET, 'x="81.6368"', 'x="0x51"'), 2, NET, 7, "not a number"))
    r(reject("x-without-y", replace(NET, ' y="-102.2266"', ""), 2, NET, 7, "x and y must be given together"))
    r(reject("fix-flag-unknown", replace(NET, 'fix="xy" />\n<point id="P2"', 'fix="xyzz" />\n<point id="P2"'), 2, NET,
             7, "attribute fix="))
    r(reject("point-unknown-attribute", replace(NET, '<point id="P2" adj="xy" />', '<point id="P2" adj="xy" h="3" />'),
             2, NET, 8, "unknown attribute 'h'"))
    r(reject("point-empty-id", replace(NET, '<point id="P2" adj="xy" />', '<point id="" adj="xy" />'), 2, NET, 8,
             "is empty"))
    r(reject("point-with-text", replace(NET, '<point id="P2" adj="xy" />', '<point id="P2" adj="xy">junk</point>'),
             2, NET, 8, "unexpected text"))
    r(reject("unknown-element", replace(NET, '<obs from="P1">', '<foo />\n<obs from="P1">'), 2, NET, 16,
             "<foo>: unknown element"))
    r(reject("distance-1e300", replace(NET, 'val="483.89116"', 'val="1e300"'), 2, NET, 20,
             "outside the plausible range of a length"))
    r(reject("distance-negative", replace(NET, 'val="483.89116"', 'val="-483.89116"'), 2, NET, 20, "must be positive"))
    r(reject("distance-inf", replace(NET, 'val="483.89116"', 'val="inf"'), 2, NET, 20, "not a number"))
    r(reject("distance-empty-value", replace(NET, 'val="483.89116"', 'val=""'), 2, NET, 20, "is empty"))
    r(reject("distance-without-value", replace(NET, ' val="483.89116"', ""), 2, NET, 20, "missing attribute 'val'"))
    r(reject("stdev-1e-300", replace(NET, 'stdev="2.968"', 'stdev="1e-300"'), 2, NET, 20,
             "outside the plausible range of a standard deviation"))
    r(reject("stdev-1e300", replace(NET, 'stdev="2.968"', 'stdev="1e300"'), 2, NET, 20, "plausible range"))
    r(reject("stdev-zero", replace(NET, 'stdev="2.510"', 'stdev="0"'), 2, NET, 21, "must be positive"))
    r(reject("stdev-word", replace(NET, 'stdev="2.510"', 'stdev="three"'), 2, NET, 21, "not a number"))
    r(reject("direction-1e12-gon", replace(NET, 'val="230.079492"', 'val="1e12"'), 2, NET, 17,
             "outside the plausible range of an angle (|val| < 4000 gon)"))
    r(reject("direction-decimal-comma", replace(NET, 'val="145.256319"', 'val="145,256319"'), 2, NET, 18,
             "not an angle"))
    r(reject("direction-underscores", replace(NET, 'val="145.256319"', 'val="145_256"'), 2, NET, 18, "not an angle"))
    r(reject("direction-dms-minutes-60", replace(NET, 'val="194.766368"', 'val="175-60-10"'), 2, NET, 19,
             "minutes and seconds must be below 60"))
    r(reject("direction-dms-5000-degrees", replace(NET, 'val="194.766368"', 'val="5000-00-00"'), 2, NET, 19,
             "outside the plausible range of an angle (|val| < 3600 deg)"))
    r(reject("from-equals-to", replace(NET, '<distance to="P2" val="483.89116"', '<distance to="P1" val="483.89116"'),
             2, NET, 20, "same point"))
    r(reject("direction-other-stand-point", replace(NET, '<direction to="P4" val="145.256319"',
                                                    '<direction from="P3" to="P4" val="145.256319"'), 2, NET, 18,
             "share one stand-point"))
    r(reject("instrument-height-1e9", replace(NET, '<obs from="P2">', '<obs from="P2" from_dh="1e9">'), 2, NET, 23,
             "plausible range of a length"))
    r(reject("z-angle-1e12", replace(NET, '<direction to="P5" val="194.766368" stdev="3.0" />',
                                     '<z-angle to="P5" val="1e12" stdev="3.0" />'), 2, NET, 19,
             "plausible range of an angle"))
    r(reject("sigma-apr-1e308", replace(NET, 'sigma-apr="1.0"', 'sigma-apr="1e308"'), 2, NET, 5,
             "outside the plausible range of sigma0"))
    r(reject("sigma-apr-zero", replace(NET, 'sigma-apr="1.0"', 'sigma-apr="0"'), 2, NET, 5, "must be positive"))
    r(reject("conf-pr-1.5", replace(NET, 'conf-pr="0.95"', 'conf-pr="1.5"'), 2, NET, 5, "between 0 and 1"))
    r(reject("tol-abs-negative", replace(NET, 'tol-abs="1000"', 'tol-abs="-1"'), 2, NET, 5, "must be positive"))
    r(reject("sigma-act-unknown", replace(NET, 'sigma-act="apriori"', 'sigma-act="both"'), 2, NET, 5,
             "want apriori or aposteriori"))
    r(reject("axes-unknown", replace(NET, 'axes-xy="ne"', 'axes-xy="nx"'), 2, NET, 3, "axes-xy"))
    r(reject("unknown-point-observed", replace(NET, '<distance to="P4" val="255.09896"',
                                               '<distance to="P44" val="255.09896"'), 2, NET, 21, "P44"))
    r(reject("case-path-missing", nothing, 2, "other.gkf", None, "no such project file", target="other.gkf",
             edits_files=False))
    # -- rejected: a case.toml around the network with a table or key no reader reads (issue 23) ----
    toml = '[case]\nname = "net"\nmodel = "network"\n[files]\ngkf = "net.gkf"\n'
    for name, text, line, message in (
            ("case-toml-gkf-misspelt", toml.replace("gkf =", "gfk ="), 5,
             "[files] gfk: unknown setting for model 'network' (known: gkf, observations, points); "
             "did you mean 'gkf'?"),
            ("case-toml-name-misspelt", toml.replace("name =", "nmae ="), 2, "did you mean 'name'?"),
            ("case-toml-stochastic-table-misspelt", toml + "[stocastic]\nsigma0 = 1.0\n", 6,
             "[stocastic]: unknown table (known: case, files, network, stochastic); did you mean [stochastic]?"),
            ("case-toml-sigma0-not-read-from-toml", toml + "[stochastic]\nsigma0 = 3.0\n", 6,
             "[stochastic]: not read for a gama-local case ([files] gkf): the XML's sigma-apr says it"),
            ("case-toml-network-not-read-from-toml", toml + '[network]\nangle-unit = "deg"\n', 6,
             "[network]: not read for a gama-local case ([files] gkf)")):
        r(reject(name, lambda d, text=text: write(d, "case.toml", text), 2, "case.toml", line, message, target="."))
    # -- rejected: exit 3 ----------------------------------------------------------------------
    r(reject("no-fixed-points", replace(NET, 'fix="xy"', 'adj="xy"', 0), 3, None, None, "datum defect"))
    return v


FORMAT = Format("gama", write_network, NET, variants)
