"""Variants of the DGAP project ``cases/dgap-schw-ack-dpe`` (test.cfg and the files it
names). The corpus starts from the bundled project with one planted gross error
(image 1 point 13 x, +80 um on test.ic line 3), so that an accepted variant must
find the same elimination, not only the same sigma0.

Line numbers of the files: test.cfg 1 params .. 7 obj-crds, 8 stop-dep; test.ic 1
``1 1e-3``, 2-10 the points of image 1 (2: point 11), 11 stop-dep, 13 ``2 1e-3``,
14-22 image 2; test.eo 3 the record of station 1, 4 its Xo Yo Zo, 5 their sigmas, 6
its angles, 7 their sigmas, 9-13 station 2; test.oc 1 indiv-sdev, 2-5 control points
11 13 31 33, 7-11 new points 12 21 22 23 32; test.lsp one option per line (1 sigma0,
2 max_iter, 3 flags, 5 smin smax, 7 unksup_wt constr_wt, 10 t_quantil, 13 units);
test.ca 1 camera-frame, 2 id and name, 3 c xp yp, 4 format; test.im 1-2 the images.
"""
from __future__ import annotations

import math
import random

from corpus import (CASES, Format, accept, bom, case_named, chain, crlf, every_file, field_on_line, nothing,
                    on_line, read, reject, replace, set_bytes, write)

CFG, PR, LSP, CA, IM, IC, EO, OC = ("test.cfg", "test.pr", "test.lsp", "test.ca", "test.im", "test.ic", "test.eo",
                                    "test.oc")
FILES = (CFG, PR, LSP, CA, IM, IC, EO, OC)
BLUNDER = ("  13  88.560  81.134", "  13  88.640  81.134")    # +80 um in image 1 point 13 x
GON = math.pi / 200


def plant_blunder(d):
    replace(IC, *BLUNDER)(d)


def _ic_blocks(text):
    """The image blocks of test.ic: (header, point lines) up to the closing stop-dep,
    and the rest of the file after it."""
    lines = text.split("\n")
    blocks, k = [], 0
    while not lines[k].startswith("stop-dep"):
        if not lines[k].strip():
            k += 1
            continue
        header, pts = lines[k], []
        k += 1
        while lines[k].strip() != "stop-dep":
            pts.append(lines[k])
            k += 1
        blocks.append((header, pts))
        k += 1
    return blocks, lines[k:]


def _write_ic(d, blocks, rest, end="stop-dep"):
    lines = []
    for header, pts in blocks:
        lines += [header, *pts, end, ""]
    write(d, IC, "\n".join(lines + rest))


def rewrite_ic(change):
    """Rewrite test.ic from ``change(blocks) -> blocks``."""
    def edit(d):
        blocks, rest = _ic_blocks(read(d, IC))
        new = change(blocks)
        assert new != blocks
        _write_ic(d, new, rest)
    return edit


def _ic_scaled(factor, scale):
    """Image coordinates and sigmas in another unit: values times ``factor``, scale
    factor ``scale`` (same metric values)."""
    def change(blocks):
        out = []
        for header, pts in blocks:
            iid = header.split()[0]
            out.append((f"{iid} {scale}", ["  " + " ".join([p.split()[0]] + [repr(round(float(v) * factor, 9))
                                                                              for v in p.split()[1:]])
                                           for p in pts]))
        return out
    return rewrite_ic(change)


def rewrite_oc(change):
    """Rewrite the point records of test.oc (before its stop-dep) by ``change(list)``."""
    def edit(d):
        lines = read(d, OC).split("\n")
        stop = lines.index("stop-dep")
        recs = [ln for ln in lines[1:stop] if ln.strip()]
        new = change(recs)
        assert new != recs
        write(d, OC, "\n".join([lines[0], *new, *lines[stop:]]))
    return edit


def _eo_angles_in(unit, factor):
    """The EO records with angles (and their sigmas' unit) in ``unit``."""
    def edit(d):
        lines = read(d, EO).split("\n")
        for k in (3, 9):                       # the records' headers (1-based 3 and 9)
            lines[k - 1] = lines[k - 1].replace(" gon ", f" {unit} ")
            lines[k + 2] = " ".join(repr(float(v) * GON / factor) for v in lines[k + 2].split())
        write(d, EO, "\n".join(lines))
    return edit


def _eo_common_type(d):
    """Both stations have the same sigmas: write them as DGAP's common-type."""
    lines = read(d, EO).split("\n")
    out = ["common-type", "ext-ori-pok-rot gon 0 0", lines[4], lines[6], ""]
    for k in (3, 9):
        sid = lines[k - 1].split()[1]
        out.append(f"{sid} {lines[k]} {lines[k + 2]}")
    write(d, EO, "\n".join(out + ["stop-dep", ""]))


def swap_stations(d):
    """The two EO records of test.eo in the other order."""
    lines = read(d, EO).split("\n")
    write(d, EO, "\n".join(lines[:2] + lines[8:14] + lines[2:8] + lines[14:]))


def swap_images(d):
    lines = read(d, IM).split("\n")
    write(d, IM, "\n".join([lines[1], lines[0]] + lines[2:]))


def reverse_cfg_lines(d):
    lines = read(d, CFG).split("\n")
    write(d, CFG, "\n".join(lines[:7][::-1] + lines[7:]))


def _add_file(name, text, keyword):
    def edit(d):
        write(d, name, text)
        replace(CFG, "stop-dep", f"{keyword:<15} {name}\nstop-dep")(d)
    return edit


def _rename(old, new):
    def edit(d):
        (d / old).rename(d / new)
    return edit


def variants() -> list:
    v = []
    a = r = v.append
    # -- accepted --------------------------------------------------------------------------
    for name in FILES:
        a(accept(f"bom-{name}", set_bytes(name, bom)))
    a(accept("bom-every-file", every_file(lambda n, b: bom(b))))
    a(accept("crlf-every-file", every_file(lambda n, b: crlf(b))))
    a(accept("bom-and-crlf-every-file", every_file(lambda n, b: bom(crlf(b)))))
    a(accept("cr-only-every-file", every_file(lambda n, b: b.replace(b"\n", b"\r"))))
    a(accept("tabs-for-spaces", every_file(lambda n, b: b.replace(b" ", b"\t"))))
    a(accept("trailing-whitespace", every_file(lambda n, b: b.replace(b"\n", b" \t \n"))))
    a(accept("blank-lines-doubled", every_file(lambda n, b: b.replace(b"\n", b"\n\n"))))
    a(accept("leading-blank-lines", every_file(lambda n, b: b"\n\n" + b)))
    a(accept("project-named-prj", _rename(CFG, "test.prj"), target="test.prj", check=case_named("case/test")))
    a(accept("project-named-upper-case", _rename(CFG, "TEST.CFG"), target="TEST.CFG"))
    a(accept("project-given-relative", nothing, target=CFG, relative=True, edits_files=False,
             check=case_named("case/test")))
    a(accept("case-toml-around-the-project", lambda d: write(
        d, "case.toml", '[case]\nname = "dgap"\nmodel = "bundle"\n[files]\ncfg = "test.cfg"\n'), target="."))
    a(accept("case-toml-with-bom", lambda d: (d / "case.toml").write_bytes(
        bom(b'[case]\nmodel = "bundle"\n[files]\ncfg = "test.cfg"\n')), target="case.toml"))
    a(accept("images-reordered", rewrite_ic(lambda b: b[::-1])))
    a(accept("points-reversed-in-images", rewrite_ic(lambda b: [(h, p[::-1]) for h, p in b])))
    a(accept("points-shuffled-in-images", rewrite_ic(lambda b: [(h, random.Random(3).sample(p, len(p)))
                                                                for h, p in b])))
    a(accept("images-terminated-by-minus-1", lambda d: _write_ic(d, *_ic_blocks(read(d, IC)), end="-1")))
    a(accept("object-points-reversed", rewrite_oc(lambda recs: recs[::-1])))
    a(accept("object-points-shuffled", rewrite_oc(lambda recs: random.Random(5).sample(recs, len(recs)))))
    a(accept("stations-swapped", swap_stations))
    a(accept("images-swapped-in-im", swap_images))
    a(accept("cfg-lines-reversed", reverse_cfg_lines))
    a(accept("object-coordinates-in-exponent-notation", rewrite_oc(lambda recs: [
        " " + " ".join([x.split()[0]] + [format(float(t), ".7e") for t in x.split()[1:]]) for x in recs])))
    a(accept("image-coordinates-with-plus-sign", replace(IC, "  0.006  0.006", "  +0.006  +0.006", 0)))
    a(accept("trailing-zeros-in-eo", replace(EO, "5000.765 5027.343 1997.357", "5000.76500 5027.3430 1997.357000")))
    a(accept("image-coordinates-in-metres-scale-1", _ic_scaled(1e-3, "1")))
    a(accept("image-coordinates-in-micrometres", _ic_scaled(1e3, "1e-6")))
    a(accept("eo-angles-in-radians", _eo_angles_in("rad", 1.0)))
    a(accept("eo-angles-in-degrees", _eo_angles_in("deg", math.pi / 180)))
    a(accept("eo-common-type", _eo_common_type))
    a(accept("junk-after-final-stop-dep", replace(OC, "111 5550.000", "Bemerkung: frei, 111 5550.000")))
    a(accept("text-after-stop-dep-on-its-line", replace(CA, "stop-dep", "stop-dep   end of the camera file")))
    a(accept("lsp-ends-with-stop-dep-and-notes", lambda d: write(d, LSP, read(d, LSP) + "stop-dep\nnotes 1 2 3\n")))
    a(accept("pr-without-file-names", replace(PR, "none\nnone\nnone\nnone\n", "")))
    a(accept("pr-print-flags-changed", replace(PR, "0 0 1 1\n", "1 1 1 1\n")))
    a(accept("control-support-co-and-comment", _add_file(
        "test.cs", "# control support\n11 co xyz\n13 co xyz\n#12 ch xyz\nstop-dep\n", "ctrl-supp")))
    a(accept("approximations-given-explicit", nothing, edits_files=False, options=("--approximations", "given")))
    # -- rejected: bad input, exit 2 naming file and line ------------------------------------
    r(reject("cfg-utf16", set_bytes(CFG, lambda b: b.decode().encode("utf-16")), 2, CFG, 1, "not UTF-8"))
    r(reject("cfg-nul-byte", set_bytes(CFG, lambda b: b.replace(b"camera ", b"camera\x00", 1)), 2, CFG, 3, "NUL"))
    r(reject("ic-latin1-byte", set_bytes(IC, lambda b: b.replace(b"  33  82.240", "  33\xe4 82.240".encode("latin-1"),
                                                                 1)), 2, IC, 5, "not UTF-8"))
    r(reject("ic-line-200000-characters", on_line(IC, 4, lambda s: s + " " * 200_000 + "x"), 2, IC, 4,
             "line of 200"))
    r(reject("ic-token-2000-characters", field_on_line(IC, 4, 0, "3" * 2000, sep=None), 2, IC, 4,
             "2000 characters"))
    r(reject("ic-junk-appended-to-line-3", on_line(IC, 3, lambda s: s + " junk"), 2, IC, 3, "extra: junk"))
    r(reject("ic-field-missing-on-line-3", on_line(IC, 3, lambda s: s.rsplit(None, 1)[0]), 2, IC, 3,
             "missing: sy"))
    r(reject("ic-x-1e308", field_on_line(IC, 2, 1, "1e308", sep=None), 2, IC, 2,
             "outside the plausible range of a metric image coordinate"))
    r(reject("ic-x-wrong-scale", field_on_line(IC, 2, 1, "16012", sep=None), 2, IC, 2, "is the scale factor right"))
    r(reject("ic-sx-1e-300", field_on_line(IC, 6, 3, "1e-300", sep=None), 2, IC, 6,
             "outside the plausible range of a standard deviation"))
    r(reject("ic-sx-zero", field_on_line(IC, 6, 3, "0", sep=None), 2, IC, 6, "must be positive"))
    r(reject("ic-sy-negative", field_on_line(IC, 7, 4, "-0.006", sep=None), 2, IC, 7, "must be positive"))
    r(reject("ic-scale-zero", field_on_line(IC, 1, 1, "0", sep=None), 2, IC, 1, "scale: must be positive"))
    r(reject("ic-scale-1e300", field_on_line(IC, 13, 1, "1e300", sep=None), 2, IC, 13,
             "outside the plausible range of a scale factor"))
    r(reject("ic-undefined-image", field_on_line(IC, 13, 0, "7", sep=None), 2, IC, 13, "image 7 is not defined"))
    r(reject("ic-point-twice-in-image", field_on_line(IC, 4, 0, "11", sep=None), 2, IC, 4,
             "point 11 measured twice in image 1"))
    r(reject("ic-x-underscores", field_on_line(IC, 2, 1, "1_6.012", sep=None), 2, IC, 2, "is not a number"))
    r(reject("ic-x-nan", field_on_line(IC, 8, 1, "nan", sep=None), 2, IC, 8, "not a finite number"))
    r(reject("ic-y-1e400", field_on_line(IC, 9, 2, "1e400", sep=None), 2, IC, 9, "not a finite number"))
    r(reject("ic-all-numbers-times-1e300", rewrite_ic(lambda b: [(h, ["  " + " ".join(
        [p.split()[0]] + [repr(float(t) * 1e300) for t in p.split()[1:]]) for p in pts]) for h, pts in b]), 2, IC, 2,
        "plausible range"))
    r(reject("ic-no-image-points", lambda d: write(d, IC, "stop-dep\n"), 2, IC, None, "no image coordinates"))
    r(reject("lsp-sigma0-1e308", on_line(LSP, 1, lambda s: "1e308"), 2, LSP, 1,
             "outside the plausible range of sigma0"))
    r(reject("lsp-sigma0-1e-300", on_line(LSP, 1, lambda s: "1e-300"), 2, LSP, 1, "plausible range of sigma0"))
    r(reject("lsp-sigma0-zero", on_line(LSP, 1, lambda s: "0"), 2, LSP, 1, "must be positive"))
    r(reject("lsp-max-iter-word", on_line(LSP, 2, lambda s: "ten"), 2, LSP, 2, "max_iter: 'ten' is not an integer"))
    r(reject("lsp-max-iter-zero", on_line(LSP, 2, lambda s: "0"), 2, LSP, 2, "max_iter: must be at least 1"))
    r(reject("lsp-flag-2", on_line(LSP, 3, lambda s: "0 0 2 0"), 2, LSP, 3, "chk_rot"))
    r(reject("lsp-smin-above-smax", on_line(LSP, 5, lambda s: "1e+30 1e-30"), 2, LSP, 5, "want smin < smax"))
    r(reject("lsp-constr-wt-1e300", on_line(LSP, 7, lambda s: "1e+10 1e+300"), 2, LSP, 7,
             "outside the plausible range of a weight"))
    r(reject("lsp-t-quantile-negative", on_line(LSP, 10, lambda s: "-1.96"), 2, LSP, 10, "t_quantil"))
    r(reject("lsp-unit-grad", on_line(LSP, 13, lambda s: "m  grad"), 2, LSP, 13, "unit_angle"))
    r(reject("lsp-truncated", lambda d: write(d, LSP, "6.0e-6\n10\n0 0 1 0\n"), 2, LSP, 3,
             "conv_obj: missing (unexpected end of file)"))
    r(reject("eo-kappa-1e12-gon", on_line(EO, 6, lambda s: "0.00000 0.00000 1e12"), 2, EO, 6,
             "1e+12 is outside the plausible range of an angle"))
    r(reject("eo-xo-1e308", on_line(EO, 4, lambda s: "1e308 5027.343 1997.357"), 2, EO, 4,
             "outside the plausible range of a coordinate"))
    r(reject("eo-zo-1e9", on_line(EO, 10, lambda s: "5918.253 5134.023 1e9"), 2, EO, 10, "field 'Zo'"))
    r(reject("eo-xo-not-a-number", on_line(EO, 4, lambda s: "5000.765 5027.343 x"), 2, EO, 4,
             "Zo: 'x' is not a number"))
    r(reject("eo-unknown-type", replace(EO, "ext-ori-pok-rot 1", "ext-ori-kop-rot 1"), 2, EO, 3, "eo_type"))
    r(reject("eo-station-twice", replace(EO, "ext-ori-pok-rot 2", "ext-ori-pok-rot 1"), 2, EO, 9,
             "station 1 given twice"))
    r(reject("eo-sigma-observed-out-of-range", on_line(EO, 5, lambda s: "1e-20 1e+31 1e+31"), 2, EO, 5,
             "a sigma below smin fixes the value"))
    r(reject("eo-sigma-zero", on_line(EO, 7, lambda s: "1e+31 0 1e+31"), 2, EO, 7, "must be positive"))
    r(reject("eo-matrix-not-orthogonal", chain(replace(EO, "ext-ori-pok-rot 1 gon 0 0", "ext-ori-pok-rot 1 gon 0 1"),
                                               on_line(EO, 6, lambda s: "1 0 0 0 1 0 0 0 -1")), 2, EO, 6,
             "not a proper orthogonal matrix"))
    r(reject("oc-x-1e308", field_on_line(OC, 2, 1, "1e308", sep=None), 2, OC, 2, "plausible range of a coordinate"))
    r(reject("oc-z-minus-1e9", field_on_line(OC, 8, 3, "-1e9", sep=None), 2, OC, 8, "field 'Z'"))
    r(reject("oc-sigma-observed-out-of-range", field_on_line(OC, 3, 4, "1e-20", sep=None), 2, OC, 3,
             "outside the plausible range of a standard deviation"))
    r(reject("oc-field-appended", on_line(OC, 4, lambda s: s + " 0.5"), 2, OC, 4, "8 field(s) on this line, want 7"))
    r(reject("oc-field-missing", on_line(OC, 5, lambda s: s.rsplit(None, 1)[0]), 2, OC, 5, "missing: sZ"))
    r(reject("oc-point-twice", field_on_line(OC, 8, 0, "13", sep=None), 2, OC, 8, "object point 13 given twice"))
    r(reject("oc-unknown-sdev-type", on_line(OC, 1, lambda s: "individual-sdev"), 2, OC, 1, "sdev type"))
    r(reject("ca-focal-zero", on_line(CA, 3, lambda s: "0  0.000  0.000"), 2, CA, 3, "must not be 0"))
    r(reject("ca-focal-1e9", on_line(CA, 3, lambda s: "1e9  0.000  0.000"), 2, CA, 3,
             "outside the plausible range of a camera constant"))
    r(reject("ca-principal-point-1e6", on_line(CA, 3, lambda s: "150.000  1e6  0.000"), 2, CA, 3, "xp (mm)"))
    r(reject("ca-focal-not-a-number", on_line(CA, 3, lambda s: "150,000  0.000  0.000"), 2, CA, 3,
             "is not a number"))
    r(reject("ca-unknown-camera-type", on_line(CA, 1, lambda s: "camera-pinhole"), 2, CA, 1, "camera type"))
    r(reject("im-unknown-camera", on_line(IM, 2, lambda s: "image-frame 2 2 999"), 2, IM, 2,
             "camera 999 of image 2 is not defined"))
    r(reject("im-camera-missing", on_line(IM, 2, lambda s: "image-frame 2 2"), 2, IM, 2, "camera_id: missing"))
    r(reject("cfg-unknown-keyword", on_line(CFG, 2, lambda s: s.replace("ls-params", "ls-param")), 2, CFG, 2,
             "unknown keyword 'ls-param'"))
    r(reject("cfg-file-missing", on_line(CFG, 3, lambda s: "camera          missing.ca"), 2, CFG, 3,
             "file 'missing.ca' not found"))
    r(reject("cfg-without-image-crds", on_line(CFG, 5, lambda s: ""), 2, CFG, None, "keyword 'image-crds' missing"))
    r(reject("cfg-pos-cor", replace(CFG, "stop-dep", "pos-cor test.pc\nstop-dep"), 2, CFG, 8, "file 'test.pc' not found"))
    r(reject("cfg-file-name-300-characters", on_line(CFG, 3, lambda s: "camera " + "c" * 300), 2, CFG, 3,
             "not a usable file name"))
    r(reject("pr-flag-x", on_line(PR, 3, lambda s: "0 1 0 0 x"), 2, PR, 3, "pr_att_cor"))
    r(reject("pr-negative-grid", on_line(PR, 5, lambda s: "-1 0"), 2, PR, 5, "must not be negative"))
    r(reject("ctrl-supp-unknown-point", _add_file("test.cs", "99 co xyz\n", "ctrl-supp"), 2, "test.cs", 1,
             "object point 99 is not in the object coordinate file"))
    r(reject("ap-set-unknown-camera", _add_file("test.ap", "inner-or set1 999\n", "ap-set"), 2, "test.ap", 1,
             "camera 999 of AP set set1 is not defined"))
    r(reject("case-path-is-the-ic-file", nothing, 2, IC, None, "not a case", target=IC, edits_files=False))
    r(reject("project-file-missing", nothing, 2, "test.prj", None, "no such project file", target="test.prj",
             edits_files=False))
    # -- rejected: the adjustment cannot be made, exit 3 naming the observation -------------
    r(reject("eo-projection-centre-in-the-object-plane", on_line(EO, 4, lambda s: "5000.765 5027.343 504.192"),
             3, None, None, "is not finite"))
    return v


FORMAT = Format("dgap", CASES / "dgap-schw-ack-dpe", "test.cfg", variants, prepare=plant_blunder)
