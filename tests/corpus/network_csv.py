"""Variants of a network in the plain format (case.toml with ``model = "network"``,
points.csv, observations.csv; :mod:`snoop.io.network`): the synthetic 3 x 3
direction/distance grid of :mod:`snoop.synthetic.network` (seed 3, the gama format's
network) with a planted 5 cm error in the distance P5-P6, written as plain CSV by
:func:`write_case`, so that an accepted variant must find the same elimination.

Lines of the files: points.csv 1 ``id,x,y,fix,adj``, 2 ``P1,81.6368,-102.2266,xy,``,
3 ``P2,,,,xy``, 4 P3 (fixed), 10 P9 (fixed, the last); observations.csv 1
``kind,from,to,val,stdev``, 2 ``direction,P1,P2,230.079492,3.0``, 3-4 the other
directions of P1, 5 ``distance,P1,P2,483.89116,2.968``, 6 ``distance,P1,P4,...,2.510``,
7 ``direction,P2,P1,351.881684,3.0``, 33 ``distance,P5,P6,256.76076,2.513`` (the
blunder), 53 the last row; case.toml 3 ``model``, 7 ``points``, 8 ``observations``,
11 ``axes-xy``, 12 ``angles``, 13 ``angle-unit``, 16 ``sigma0 = 1.0``.
"""
from __future__ import annotations

import re

from corpus import (Format, accept, add_column, case_named, chain, csv_columns, field_on_line,
                    harmless_text_variants, nothing, on_line, read, reject, replace, set_bytes, write)
from snoop.synthetic.network import Blunder, direction_distance_network

T, P, O = "case.toml", "points.csv", "observations.csv"

TOML = """[case]
name = "grid-plain"
model = "network"
description = "synthetic direction/distance grid 3 x 3 in the plain format"

[files]
points = "points.csv"
observations = "observations.csv"

[network]
axes-xy = "ne"
angles = "left-handed"
angle-unit = "gon"

[stochastic]
sigma0 = 1.0
"""


def write_case(d):
    """The grid of the gama format as a plain case: the points and observations of
    the XML with their values as written there (explicit stdev on every row)."""
    text = _grid().text
    points = ["id,x,y,fix,adj"]
    for m in re.finditer(r'<point id="(\w+)"(?: x="([^"]+)" y="([^"]+)")? (fix|adj)="xy" />', text):
        pid, x, y, flag = m.groups()
        points.append(f"{pid},{x or ''},{y or ''},{'xy' if flag == 'fix' else ''},{'xy' if flag == 'adj' else ''}")
    obs = ["kind,from,to,val,stdev"]
    for m in re.finditer(r'<obs from="(\w+)">\n((?:  .*\n)*?)</obs>', text):
        for o in re.finditer(r'<(direction|distance) to="(\w+)" val="([^"]+)" stdev="([^"]+)" />', m.group(2)):
            obs.append(",".join((o.group(1), m.group(1), *o.groups()[1:])))
    assert len(points) == 10 and len(obs) == 53
    write(d, T, TOML)
    write(d, P, "\n".join(points) + "\n")
    write(d, O, "\n".join(obs) + "\n")


# -- edits ----------------------------------------------------------------------------------
def _rows(name, change):
    """Apply ``change(fields) -> fields`` to the data rows of ``name`` (header kept)."""
    return csv_columns(name, lambda f, k: f if k == 0 else change(list(f)))


def _reorder(name, order):
    return csv_columns(name, lambda f, k: [f[i] for i in order])


def _append(name, text):
    return lambda d: write(d, name, read(d, name) + text)


def _angles_to_degrees(dms: bool):
    """Directions in decimal degrees or d-m-s, their sigmas in arc seconds; the toml
    says ``angle-unit = "deg"`` (d-m-s values need no unit)."""
    def change(f):
        if f[0] != "direction":
            return f
        deg = float(f[3]) * 0.9
        if dms:
            d_, rest = divmod(deg * 3600, 3600)
            m_, s_ = divmod(rest, 60)
            f[3] = f"{int(d_)}-{int(m_)}-{s_:.9f}"
        else:
            f[3] = repr(deg)
        f[4] = repr(float(f[4]) * 0.324)
        return f
    return chain(_rows(O, change), replace(T, 'angle-unit = "gon"', 'angle-unit = "deg"'))


def _approximate(f):
    """A free point's row with approximate coordinates (the true ones to the decimetre)."""
    if f[1]:
        return f
    x, y, _ = _grid().truth[f[0]]
    return [f[0], f"{x:.1f}", f"{y:.1f}", f[3], f[4]]


def _warns(text):
    def check(doc):
        assert any(text in w for w in doc["warnings"]), doc["warnings"]
    return check


def _observations(n):
    def check(doc):
        assert doc["final"]["observations_count"] == n, doc["final"]["observations_count"]
    return check


def _passive(line, text):
    def check(doc):
        assert [(p["line"], text in p["reason"]) for p in doc["final"]["network"]["passive"]] == [(line, True)]
    return check


def _grid():
    return direction_distance_network(3, 3, seed=3, blunders=[Blunder("distance", "P5", "P6", 0.05)])


def variants() -> list:
    v = []
    a = r = v.append
    # -- accepted: what a new user's harmless files look like -------------------------------
    v += harmless_text_variants((T, P, O), (P, O))
    a(accept("blank-lines-between-rows", replace(O, "\n", "\n\n", 5)))
    a(accept("leading-comment-and-blank", set_bytes(O, lambda b: b"# exported 2024-05-01\n\n" + b)))
    a(accept("columns-reordered-observations", _reorder(O, (4, 3, 2, 1, 0))))
    a(accept("columns-reordered-points", _reorder(P, (4, 3, 0, 2, 1))))
    a(accept("known-empty-columns", chain(add_column(P, "z", ""), add_column(O, "set", ""),
                                          add_column(O, "from_dh", ""), add_column(O, "to_dh", ""))))
    a(accept("set-named-per-stand-point", add_column(O, "set", "1")))
    a(accept("numbers-in-exponent-notation", _rows(O, lambda f: f[:3] + [format(float(f[3]), ".12e"), f[4]])))
    a(accept("numbers-with-plus-sign", _rows(O, lambda f: f[:4] + ["+" + f[4]])))
    a(accept("trailing-zeros", _rows(P, lambda f: [f[0], f[1] + "00" if f[1] else "", *f[2:]])))
    a(accept("direction-stdev-from-toml", chain(
        _rows(O, lambda f: f[:4] + [""] if f[0] == "direction" else f),
        replace(T, 'angle-unit = "gon"\n', 'angle-unit = "gon"\ndirection-stdev = 3\n'))))
    a(accept("angles-in-degrees", _angles_to_degrees(dms=False)))
    a(accept("angles-in-d-m-s", _angles_to_degrees(dms=True)))
    a(accept("toml-without-network-table", replace(T, '[network]\naxes-xy = "ne"\nangles = "left-handed"\n'
                                                      'angle-unit = "gon"\n\n', "")))
    a(accept("toml-sigma0-integer", replace(T, "sigma0 = 1.0", "sigma0 = 1")))
    a(accept("toml-keys-reordered-comments", lambda d: write(d, T, (
        '# written by hand\n[stochastic]\nsigma0 = 1.0   # Gama\'s sigma-apr\n\n[files]\n'
        'observations = "observations.csv"\npoints = "points.csv"  # id,x,y,fix,adj\n\n'
        '[case]\nmodel = "network"\nname = "grid-plain"\n'))))
    a(accept("toml-umlauts-in-description", replace(T, "synthetic", "Übungsnetz, gemessen")))
    a(accept("files-renamed", chain(lambda d: (d / O).rename(d / "Beobachtungen 2024.csv"),
                                    replace(T, '"observations.csv"', '"Beobachtungen 2024.csv"'))))
    a(accept("approximate-coordinates-given", _rows(P, _approximate)))
    a(accept("unobserved-free-point", _append(P, "P10,,,,xy\n"), check=_warns("point P10: coordinate x is adjusted "
                                                                           "but not observed")))
    a(accept("unobserved-fixed-point", _append(P, "P10,500.0,400.0,xy,\n")))
    # a row given twice is a repeated measurement (docs/networks.md: its unit gets #2), as in Gama's XML
    for row in ("distance,P1,P2,483.89116,2.968", "direction,P1,P2,230.079492,3.0"):
        a(accept(f"repeated-{row.split(',')[0]}", _append(O, row + "\n"), same_sigma0=False,
                 check=_observations(52)))
    a(accept("height-diff-without-heights-is-passive", _append(O, "height-diff,P1,P2,1.0,1.0\n"),
             check=_passive(54, "coordinate z neither fixed")))
    a(accept("case-given-as-toml-file", nothing, target=T, edits_files=False))
    a(accept("case-given-relative", nothing, target=".", relative=True, edits_files=False,
             check=case_named("grid-plain")))
    # -- rejected: bad input, exit 2 naming file and line ------------------------------------
    r(reject("points-missing", lambda d: (d / P).unlink(), 2, P, None, "file not found"))
    r(reject("observations-missing", lambda d: (d / O).unlink(), 2, O, None, "file not found"))
    r(reject("observations-is-a-directory", lambda d: ((d / O).unlink(), (d / O).mkdir()), 2, O, None,
             "is a directory"))
    r(reject("points-empty", lambda d: write(d, P, ""), 2, P, None, "file is empty"))
    r(reject("observations-only-comments", lambda d: write(d, O, "# nothing yet\n\n"), 2, O, None, "file is empty"))
    r(reject("points-only-header", lambda d: write(d, P, "id,x,y,fix,adj\n"), 2, P, None, "no points"))
    r(reject("observations-only-header", lambda d: write(d, O, "kind,from,to,val,stdev\n\n"), 2, O, None,
             "no observations"))
    r(reject("missing-column-id", replace(P, "id,x,y", "name,x,y"), 2, P, 1, "missing column(s) id"))
    r(reject("missing-column-kind", replace(O, "kind,from", "type,from"), 2, O, 1, "missing column(s) kind"))
    r(reject("missing-column-from", replace(O, "kind,from,", "kind,"), 2, O, 1, "missing column(s) from"))
    r(reject("duplicate-column", replace(O, "kind,from,to,val,stdev", "kind,from,to,val,val"), 2, O, 1,
             "duplicate column(s) val"))
    r(reject("empty-column-name", add_column(P, "", ""), 2, P, 1, "empty column name"))
    r(reject("row-with-missing-field", on_line(O, 12, lambda s: s.rsplit(",", 1)[0]), 2, O, 12,
             "4 fields, the header has 5"))
    r(reject("row-with-extra-field", on_line(P, 6, lambda s: s + ",xy"), 2, P, 6, "6 fields, the header has 5"))
    r(reject("x-not-a-number", field_on_line(P, 2, 1, "81.63.68"), 2, P, 2, "field 'x': '81.63.68' is not a number"))
    r(reject("y-decimal-comma", field_on_line(P, 4, 2, '"791,3761"'), 2, P, 4, "field 'y': '791,3761' is not"))
    r(reject("z-not-a-number", chain(add_column(P, "z", ""), field_on_line(P, 5, 5, "high")), 2, P, 5,
             "field 'z'"))
    r(reject("val-not-a-number", field_on_line(O, 5, 3, "483.891l6"), 2, O, 5, "field 'val'"))
    r(reject("direction-not-an-angle", field_on_line(O, 3, 3, "N45E"), 2, O, 3, "field 'val': 'N45E' is not"))
    r(reject("stdev-not-a-number", field_on_line(O, 6, 4, "2.5mm"), 2, O, 6, "field 'stdev'"))
    r(reject("stdev-underscores", field_on_line(O, 6, 4, "2_510"), 2, O, 6, "field 'stdev': '2_510' is not a number"))
    r(reject("x-nan", field_on_line(P, 8, 1, "nan"), 2, P, 8, "not a finite number"))
    r(reject("y-inf", field_on_line(P, 8, 2, "-inf"), 2, P, 8, "not a finite number"))
    r(reject("val-nan", field_on_line(O, 13, 3, "NaN"), 2, O, 13, "not a finite number"))
    r(reject("stdev-inf", field_on_line(O, 7, 4, "inf"), 2, O, 7, "not a finite number"))
    r(reject("x-1e308", field_on_line(P, 2, 1, "1e308"), 2, P, 2,
             "field 'x': 1e+308 is outside the plausible range of a coordinate (|x| < 1e+08 m)"))
    r(reject("y-minus-1e9", field_on_line(P, 10, 2, "-1e9"), 2, P, 10, "plausible range of a coordinate"))
    r(reject("x-1e400", field_on_line(P, 2, 1, "1e400"), 2, P, 2, "'1e400' is not a finite number"))
    r(reject("distance-1e300", field_on_line(O, 5, 3, "1e300"), 2, O, 5, "plausible range of a length"))
    r(reject("distance-negative", field_on_line(O, 5, 3, "-483.89116"), 2, O, 5, "must be positive"))
    r(reject("distance-zero", field_on_line(O, 6, 3, "0"), 2, O, 6, "must be positive"))
    r(reject("direction-1e12-gon", field_on_line(O, 2, 3, "1e12"), 2, O, 2,
             "outside the plausible range of an angle (|val| < 4000 gon)"))
    r(reject("direction-dms-minutes-60", field_on_line(O, 4, 3, "175-60-10"), 2, O, 4,
             "minutes and seconds must be below 60"))
    r(reject("direction-val-empty", field_on_line(O, 4, 3, ""), 2, O, 4, "field 'val' is empty"))
    r(reject("angle-unit-rad", replace(T, 'angle-unit = "gon"', 'angle-unit = "rad"'), 2, T, 13,
             "angle-unit = 'rad': want gon or deg"))
    r(reject("stdev-zero", field_on_line(O, 6, 4, "0"), 2, O, 6, "must be positive"))
    r(reject("stdev-negative", field_on_line(O, 7, 4, "-3.0"), 2, O, 7, "must be positive"))
    r(reject("stdev-1e-300", field_on_line(O, 9, 4, "1e-300"), 2, O, 9,
             "field 'stdev': 1e-300 is outside the plausible range of a standard deviation"))
    r(reject("stdev-1e300", field_on_line(O, 9, 4, "1e300"), 2, O, 9, "plausible range of a standard deviation"))
    r(reject("stdev-empty-without-default", field_on_line(O, 9, 4, ""), 2, O, 9,
             "[network] has no direction-stdev"))
    r(reject("dist-negative", add_column(O, "dist", "-1"), 2, O, 2, "field 'dist': must be positive"))
    r(reject("instrument-height-1e9", chain(add_column(O, "from_dh", ""), field_on_line(O, 7, 5, "1e9")),
             2, O, 7, "field 'from_dh'"))
    r(reject("unknown-point-to", field_on_line(O, 10, 2, "P55"), 2, O, 10,
             "field 'to': point 'P55' is not in the points file"))
    r(reject("unknown-point-from", field_on_line(O, 14, 1, "p3"), 2, O, 14,
             "field 'from': point 'p3' is not in the points file"))
    r(reject("from-empty", field_on_line(O, 14, 1, ""), 2, O, 14, "field 'from' is empty"))
    r(reject("to-empty", field_on_line(O, 15, 2, ""), 2, O, 15, "field 'to' is empty"))
    r(reject("from-equals-to", field_on_line(O, 5, 2, "P1"), 2, O, 5, "same point 'P1'"))
    r(reject("duplicate-point-id", _append(P, "P5,1.0,2.0,,xy\n"), 2, P, 11, "point P5 given twice (first on line 6)"))
    r(reject("point-id-empty", field_on_line(P, 3, 0, ""), 2, P, 3, "field 'id' is empty"))
    r(reject("x-without-y", field_on_line(P, 4, 2, ""), 2, P, 4, "'x' and 'y' must be given together"))
    r(reject("fix-flag-unknown", field_on_line(P, 2, 3, "xz"), 2, P, 2, "field 'fix': 'xz' is not one of"))
    r(reject("unknown-kind", field_on_line(O, 20, 0, "distanse"), 2, O, 20, "unknown observation 'distanse'"))
    r(reject("kind-empty", field_on_line(O, 21, 0, ""), 2, O, 21, "field 'kind'"))
    r(reject("angle-without-bs-fs", field_on_line(O, 22, 0, "angle"), 2, O, 22, "needs fields 'bs' and 'fs'"))
    # bytes 0x0a (LF) and 0x0d (CR) end lines 1 and 2; 0x80 on line 3 is the first byte that is not UTF-8
    r(reject("binary-junk", set_bytes(O, lambda b: bytes(range(256)) * 4), 2, O, 3, "not UTF-8"))
    r(reject("cr-only-latin1-byte", set_bytes(O, lambda b: b.replace(b"\n", b"\r").replace(
        b"P5,P6", "P5,P\u00e46".encode("latin-1"))), 2, O, 29, "not UTF-8"))
    r(reject("cr-only-nul-byte", set_bytes(P, lambda b: b.replace(b"\n", b"\r").replace(b"P7,", b"P\x007,")), 2, P,
             8, "NUL"))
    r(reject("utf16-points", set_bytes(P, lambda b: b.decode().encode("utf-16")), 2, P, 1, "not UTF-8"))
    r(reject("latin1-byte", set_bytes(O, lambda b: b.replace(b"P1,P2", "P1,P\u00e42".encode("latin-1"), 1)), 2, O,
             2, "not UTF-8"))
    r(reject("nul-byte", set_bytes(P, lambda b: b.replace(b"P3,", b"P\x003,")), 2, P, 4, "NUL"))
    r(reject("field-200000-characters", field_on_line(O, 8, 2, "P" * 200_000), 2, O, 8, "line of 200"))
    r(reject("field-2000-characters", field_on_line(P, 7, 0, "Q" * 2000), 2, P, 7, "2000 characters"))
    r(reject("line-of-20000-characters", on_line(O, 30, lambda s: s + " " * 20_000), 2, O, 30, "line of 20"))
    r(reject("unclosed-quote", field_on_line(O, 11, 1, '"P2'), 2, O, 11, "CSV"))
    # -- rejected: the case.toml ----------------------------------------------------------------
    r(reject("toml-without-points-entry", replace(T, 'points = "points.csv"\n', ""), 2, T, None,
             "[files] needs 'points'"))
    r(reject("toml-without-files-table", replace(T, '[files]\npoints = "points.csv"\n'
                                                    'observations = "observations.csv"\n', ""), 2, T, None,
             "missing table [files]"))
    r(reject("toml-unknown-file-entry", replace(T, 'points = "points.csv"', 'points = "points.csv"\nheights = "h.csv"'),
             2, T, 8, "[files] heights: unknown setting for model 'network' (known: gkf, observations, points)"))
    r(reject("toml-gkf-and-points", replace(T, 'points = "points.csv"', 'gkf = "net.gkf"\npoints = "points.csv"'),
             2, T, 7, "give either gkf or points"))
    r(reject("toml-points-not-a-string", replace(T, 'points = "points.csv"', "points = 1"), 2, T, 7,
             "[files] points must be a file name"))
    r(reject("toml-wrong-model-name", replace(T, 'model = "network"', 'model = "networks"'), 2, T, 3,
             "unknown model type 'networks'"))
    r(reject("toml-without-model", replace(T, 'model = "network"\n', ""), 2, T, None, "[case] needs 'model'"))
    r(reject("toml-unknown-network-key", replace(T, 'angle-unit = "gon"', 'angle-unit = "gon"\nunit = "m"'), 2, T,
             14, "[network] unit: unknown setting"))
    r(reject("toml-axes-unknown", replace(T, 'axes-xy = "ne"', 'axes-xy = "xy"'), 2, T, 11, "[network] axes-xy"))
    r(reject("toml-angles-unknown", replace(T, 'angles = "left-handed"', 'angles = "clockwise"'), 2, T, 12,
             "[network] angles = 'clockwise'"))
    r(reject("toml-axes-a-list", replace(T, 'axes-xy = "ne"', 'axes-xy = ["ne"]'), 2, T, 11,
             "[network] axes-xy = ['ne']: want one of"))
    r(reject("toml-angles-a-table", replace(T, 'angles = "left-handed"', 'angles = {handed = "left"}'), 2, T, 12,
             "[network] angles"))
    r(reject("toml-angle-unit-a-list", replace(T, 'angle-unit = "gon"', 'angle-unit = ["gon"]'), 2, T, 13,
             "want gon or deg"))
    r(reject("toml-distance-stdev-bad", replace(T, 'angle-unit = "gon"', 'angle-unit = "gon"\ndistance-stdev = "2 mm"'),
             2, T, 14, "[network] distance-stdev"))
    r(reject("toml-direction-stdev-zero", replace(T, 'angle-unit = "gon"', 'angle-unit = "gon"\ndirection-stdev = 0'),
             2, T, 14, "want one positive number"))
    r(reject("toml-network-not-a-table", chain(replace(T, '[network]\naxes-xy = "ne"\nangles = "left-handed"\n'
                                                          'angle-unit = "gon"\n', ""),
                                                lambda d: write(d, T, "network = 3\n" + read(d, T))), 2, T, 1,
             "[network] must be a table"))
    r(reject("toml-sigma0-zero", replace(T, "sigma0 = 1.0", "sigma0 = 0"), 2, T, 16, "positive number"))
    r(reject("toml-sigma0-1e308", replace(T, "sigma0 = 1.0", "sigma0 = 1e308"), 2, T, 16,
             "outside the plausible range of sigma0"))
    r(reject("toml-sigma0-string", replace(T, "sigma0 = 1.0", 'sigma0 = "1.0"'), 2, T, 16, "positive number"))
    r(reject("toml-syntax-error", replace(T, "[files]", "[files"), 2, T, 6, "TOML"))
    r(reject("toml-utf16", set_bytes(T, lambda b: b.decode().encode("utf-16")), 2, T, 1, "not UTF-8"))
    r(reject("toml-line-separator-then-bad-sigma0", chain(replace(T, "synthetic", "synthetic\u2028grid"),
                                                          replace(T, "sigma0 = 1.0", "sigma0 = -1")), 2, T, 16,
             "positive number"))
    # -- rejected: a table or key that no reader reads (issue 23, item 2), with "did you mean" --------
    r(reject("toml-unknown-case-key", replace(T, 'model = "network"', 'model = "network"\nauthor = "W. S."'), 2, T, 4,
             "[case] author: unknown setting (known: description, model, name)"))
    r(reject("toml-case-key-misspelt", replace(T, 'name = "grid-plain"', 'nmae = "grid-plain"'), 2, T, 2,
             "[case] nmae: unknown setting (known: description, model, name); did you mean 'name'?"))
    r(reject("toml-files-key-misspelt", replace(T, 'points = "points.csv"', 'point = "points.csv"'), 2, T, 7,
             "[files] point: unknown setting for model 'network' (known: gkf, observations, points); "
             "did you mean 'points'?"))
    r(reject("toml-network-key-misspelt", replace(T, 'angle-unit = "gon"', 'angle_unit = "gon"'), 2, T, 13,
             "[network] angle_unit: unknown setting (known: angle-stdev, angle-unit, angles, axes-xy, "
             "azimuth-stdev, direction-stdev, distance-stdev, zenith-angle-stdev); did you mean 'angle-unit'?"))
    r(reject("toml-stochastic-key-misspelt", replace(T, "sigma0 = 1.0", "sigam0 = 1.0"), 2, T, 16,
             "[stochastic] sigam0: unknown setting (known: sigma0); did you mean 'sigma0'?"))
    r(reject("toml-stochastic-table-misspelt", replace(T, "[stochastic]", "[stocastic]"), 2, T, 15,
             "[stocastic]: unknown table (known: case, files, network, stochastic); did you mean [stochastic]?"))
    r(reject("toml-network-table-misspelt", replace(T, "[network]", "[netwrok]"), 2, T, 10,
             "[netwrok]: unknown table (known: case, files, network, stochastic); did you mean [network]?"))
    r(reject("toml-files-table-misspelt", replace(T, "[files]", "[file]"), 2, T, 6,
             "[file]: unknown table (known: case, files, network, stochastic); did you mean [files]?"))
    r(reject("toml-unknown-table", _append(T, '\n[survey]\nteam = "B"\n'), 2, T, 18,
             "[survey]: unknown table (known: case, files, network, stochastic)"))
    r(reject("toml-key-outside-any-table", lambda d: write(d, T, "sigma0 = 1.0\n" + read(d, T)), 2, T, 1,
             "sigma0: unknown setting outside any table (known tables: case, files, network, stochastic); "
             "it belongs in a table: [stochastic] sigma0"))
    # -- rejected: the CSV header (issue 23, item 7): the column named on line 1 -------------------
    r(reject("header-value-for-val", replace(O, "kind,from,to,val,stdev", "kind,from,to,value,stdev"), 2, O, 1,
             "column 'value': unknown (known: kind, from, to, val, stdev, "))
    r(reject("header-value-for-val-did-you-mean", replace(O, "kind,from,to,val,stdev", "kind,from,to,value,stdev"),
             2, O, 1, "; did you mean 'val'?"))
    r(reject("header-stddev-for-stdev", replace(O, "kind,from,to,val,stdev", "kind,from,to,val,stddev"), 2, O, 1,
             "column 'stddev': unknown (known: "))
    r(reject("header-fixed-for-fix", replace(P, "id,x,y,fix,adj", "id,x,y,fixed,adj"), 2, P, 1,
             "column 'fixed': unknown (known: id, x, y, z, fix, adj); did you mean 'fix'?"))
    r(reject("header-capitalised", replace(O, "kind,from,to,val,stdev", "Kind,From,To,Val,Stdev"), 2, O, 1,
             "missing column(s) kind, from (header has Kind, From, To, Val, Stdev); "
             "did you mean 'kind' for 'Kind', 'from' for 'From'?"))
    r(reject("header-without-stdev", _reorder(O, (0, 1, 2, 3)), 2, O, 1,
             "missing column stdev (the direction on line 2 has no stdev and [network] has no direction-stdev; "
             "header has kind, from, to, val)"))
    r(reject("header-without-val", _reorder(O, (0, 1, 2, 4)), 2, O, 1,
             "missing column val (the direction on line 2 needs it; header has kind, from, to, stdev)"))
    r(reject("semicolons", replace(O, ",", ";", 0), 2, O, 1, "the header is separated by semicolons, not commas"))
    r(reject("tabs", replace(P, ",", "\t", 0), 2, P, 1, "the header is separated by tabs, not commas"))
    r(reject("decimal-commas", on_line(P, 2, lambda s: s.replace(".", ",")), 2, P, 2,
             "7 fields, the header has 5 (decimal commas? write numbers as 12.5, not 12,5"))
    r(reject("stdev-decimal-comma-quoted", field_on_line(O, 6, 4, '"2,510"'), 2, O, 6,
             "field 'stdev': '2,510' is not a number (a decimal comma? write 2.510)"))
    r(reject("case-directory-without-toml", lambda d: (d / T).unlink(), 2, T, None, "needs a case.toml"))
    r(reject("case-path-is-a-csv", nothing, 2, O, None, "not a case", target=O, edits_files=False))
    # -- rejected: the adjustment cannot be made, exit 3 ----------------------------------------
    r(reject("no-fixed-points", _rows(P, lambda f: [f[0], f[1], f[2], "", "xy"]), 3, None, None, "datum defect"))
    r(reject("point-undetermined", chain(_append(P, "P10,,,,xy\n"), _append(O, "distance,P9,P10,300.0,2.6\n")),
             3, None, None, "P10"))
    return v


FORMAT = Format("network-csv", write_case, ".", variants)
