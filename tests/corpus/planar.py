"""Variants of the planar case ``cases/schneider/completed`` (case.toml, models.csv,
control.csv). Line numbers are those of the bundled files: models.csv line 2 is
``11,124,771590.746,...``, control.csv line 2 ``129,772674.770,...``, case.toml line
13 ``sigma0 = 0.1``."""
from __future__ import annotations

from corpus import (CASES, Format, accept, add_column, case_named, chain, csv_columns, drop_lines,
                    field_on_line, harmless_text_variants, nothing, on_line, read, reject, replace, set_bytes, write)

M, C, T = "models.csv", "control.csv", "case.toml"
TOML_LINES = 13


def _drop_column(name, index):
    return csv_columns(name, lambda f, k: f[:index] + f[index + 1:])


def _swap_columns(name, i, j):
    def change(f, k):
        f = list(f)
        f[i], f[j] = f[j], f[i]
        return f
    return csv_columns(name, change)


def _scale_numbers(name, columns, factor):
    def change(f, k):
        if k == 0:
            return f
        return [repr(float(v) * factor) if c in columns else v for c, v in enumerate(f)]
    return csv_columns(name, change)


def _numbers_as(name, columns, fmt):
    def change(f, k):
        return f if k == 0 else [format(float(v), fmt) if c in columns else v for c, v in enumerate(f)]
    return csv_columns(name, change)


def _only_model_point(model, point):
    """Keep one measurement of ``model`` (a model with a single point)."""
    def keep(k, line):
        return not line.startswith(f"{model},") or line.startswith(f"{model},{point},")
    return drop_lines(M, keep)


def variants() -> list:
    v = []
    a = r = v.append
    # -- accepted: what a new user's harmless files look like -------------------------------
    v += harmless_text_variants((T, M, C), (M, C))
    for name in (M, C):
        a(accept(f"blank-lines-between-rows-{name}", replace(name, "\n", "\n\n", 3)))
        a(accept(f"leading-comment-{name}", set_bytes(name, lambda b: b"# exported 2024-05-01\n\n" + b)))
        a(accept(f"trailing-spaces-{name}", replace(name, "\n", "   \n", 0)))
    a(accept("columns-model-point-swapped", _swap_columns(M, 0, 1)))
    a(accept("columns-x-y-header-order", _swap_columns(C, 1, 2)))
    a(accept("code-and-source-dropped", chain(_drop_column(M, 5), _drop_column(M, 4))))
    a(accept("numbers-in-exponent-notation", _numbers_as(M, (2, 3), ".9e")))
    a(accept("numbers-with-plus-sign", csv_columns(C, lambda f, k: f if k == 0 else [f[0], "+" + f[1], "+" + f[2]])))
    a(accept("trailing-zeros", csv_columns(C, lambda f, k: f if k == 0 else [f[0], f[1] + "000", f[2] + "0"])))
    a(accept("sigmas-equal-to-sigma0", chain(add_column(M, "sx", "0.1"), add_column(M, "sy", "0.1"))))
    a(accept("control-group-1-explicit", add_column(C, "group", "1")))
    a(accept("use-xy-explicit", add_column(M, "use", "xy")))
    a(accept("unmeasured-control-point", lambda d: write(d, C, read(d, C) + "9999,775000.0,2052000.0\n")))
    a(accept("toml-sigma0-as-1e-1", replace(T, "sigma0 = 0.1", "sigma0 = 1e-1")))
    a(accept("toml-keys-reordered-comments", lambda d: write(d, T, (
        '# written by hand\n[stochastic]\nsigma0 = 0.1   # metres\n\n[files]\ncontrol = "control.csv"\n'
        'models = "models.csv"\n\n[case]\nmodel = "planar-block"\nname = "schneider-completed"\n'))))
    a(accept("toml-umlauts-in-description", replace(T, "simulated", "simuliert, über Fehlersuche")))
    a(accept("files-renamed", chain(lambda d: (d / M).rename(d / "Modelle 2024.csv"),
                                    replace(T, '"models.csv"', '"Modelle 2024.csv"'))))
    a(accept("case-given-as-toml-file", nothing, target=T, edits_files=False))
    a(accept("case-given-relative", nothing, target=".", relative=True, edits_files=False,
             check=case_named("schneider-completed")))
    # -- rejected: bad input, exit 2 naming file and line ------------------------------------
    r(reject("toml-utf16", set_bytes(T, lambda b: b.decode().encode("utf-16")), 2, T, 1, "not UTF-8"))
    r(reject("toml-utf16-without-bom", set_bytes(T, lambda b: b.decode().encode("utf-16-le")), 2, T, 1,
             "not a text file"))
    r(reject("toml-binary-junk", set_bytes(T, lambda b: bytes(range(256)) * 4), 2, T, 3, "not UTF-8"))   # LF, CR
    r(reject("toml-nul-bytes", set_bytes(T, lambda b: bytes(64) + b), 2, T, 1, "not a text file"))
    r(reject("toml-latin1-umlaut", set_bytes(T, lambda b: b.replace(b"simulated", "über".encode("latin-1"))),
             2, T, 4, "not UTF-8"))
    r(reject("models-latin1-code", set_bytes(M, lambda b: b.replace(b"2051945.864,TP 2",
                                                                     "2051945.864,TP ä".encode("latin-1"))),
             2, M, 2, "not UTF-8"))
    r(reject("models-nul-byte", set_bytes(M, lambda b: b.replace(b"11,140", b"11,1\x0040", 1)), 2, M, 4,
             "NUL"))
    r(reject("models-field-200000-characters", field_on_line(M, 4, 4, "TP" + "x" * 200_000), 2, M, 4,
             "line of 200"))
    r(reject("models-field-2000-characters", field_on_line(M, 4, 5, "y" * 2000), 2, M, 4,
             "2000 characters"))
    r(reject("toml-line-20000-characters", replace(T, "simulated", "s" * 20_000), 2, T, 4, "line of"))
    r(reject("models-unclosed-quote", field_on_line(M, 6, 4, '"TP 2'), 2, M, 6, "CSV"))
    r(reject("sigma0-1e308", replace(T, "sigma0 = 0.1", "sigma0 = 1e308"), 2, T, TOML_LINES,
             "outside the plausible range of sigma0"))
    r(reject("sigma0-1e-300", replace(T, "sigma0 = 0.1", "sigma0 = 1e-300"), 2, T, TOML_LINES,
             "outside the plausible range of sigma0"))
    r(reject("sigma0-huge-integer", replace(T, "sigma0 = 0.1", "sigma0 = 1" + "0" * 400), 2, T, TOML_LINES,
             "outside the plausible range"))
    r(reject("sigma0-inf", replace(T, "sigma0 = 0.1", "sigma0 = inf"), 2, T, TOML_LINES, "plausible range"))
    r(reject("sigma0-nan", replace(T, "sigma0 = 0.1", "sigma0 = nan"), 2, T, TOML_LINES, "positive number"))
    r(reject("sigma0-zero", replace(T, "sigma0 = 0.1", "sigma0 = 0"), 2, T, TOML_LINES, "positive number"))
    r(reject("sigma0-string", replace(T, "sigma0 = 0.1", 'sigma0 = "0.1"'), 2, T, TOML_LINES,
             "positive number"))
    r(reject("control-X-1e308", field_on_line(C, 2, 1, "1e308"), 2, C, 2,
             "field 'X': 1e+308 is outside the plausible range of a coordinate (|X| < 1e+08 m)"))
    r(reject("control-Y-minus-1e9", field_on_line(C, 5, 2, "-1e9"), 2, C, 5, "field 'Y'"))
    r(reject("model-x-1e300", field_on_line(M, 3, 2, "1e300"), 2, M, 3, "field 'x': 1e+300 is outside"))
    r(reject("model-y-1e400", field_on_line(M, 3, 3, "1e400"), 2, M, 3, "'1e400' is not a finite number"))
    r(reject("model-x-nan", field_on_line(M, 7, 2, "nan"), 2, M, 7, "not a finite number"))
    r(reject("model-x-decimal-comma", field_on_line(M, 7, 2, '"771494,012"'), 2, M, 7, "is not a number"))
    r(reject("model-x-underscores", field_on_line(M, 7, 2, "771_494.012"), 2, M, 7, "is not a number"))
    r(reject("model-x-arabic-digits", field_on_line(M, 7, 2, "\u0667\u0667\u0661"), 2, M, 7, "is not a number"))
    r(reject("model-x-empty", field_on_line(M, 8, 2, ""), 2, M, 8, "field 'x' is empty"))
    r(reject("all-values-times-1e300", _scale_numbers(M, (2, 3), 1e300), 2, M, 2, "plausible range"))
    r(reject("sigma-1e-300", chain(add_column(M, "sx", "0.1"), add_column(M, "sy", "0.1"),
                                   field_on_line(M, 9, 6, "1e-300")), 2, M, 9, "field 'sx': 1e-300"))
    r(reject("sigma-1e7", chain(add_column(C, "sx", ""), add_column(C, "sy", ""), field_on_line(C, 3, 4, "1e7")),
             2, C, 3, "field 'sy': 1e+07 is outside the plausible range of a standard deviation"))
    r(reject("sigma-zero", chain(add_column(C, "sx", ""), add_column(C, "sy", ""), field_on_line(C, 4, 3, "0")),
             2, C, 4, "sigma must be positive"))
    r(reject("sigma-negative", chain(add_column(M, "sx", ""), add_column(M, "sy", ""),
                                     field_on_line(M, 10, 7, "-0.1")), 2, M, 10, "sigma must be positive"))
    r(reject("control-group-3", chain(add_column(C, "group", "1"), field_on_line(C, 6, 3, "3")), 2, C, 6,
             "weight group must be 1"))
    r(reject("use-z", chain(add_column(M, "use", "xy"), field_on_line(M, 11, 6, "z")), 2, M, 11,
             "field 'use'"))
    r(reject("point-twice-in-model", lambda d: write(d, M, read(d, M) + "11,124,1.0,2.0,TP 2,x\n"), 2, M, 110,
             "measured twice in model 11 (first on line 2)"))
    r(reject("control-twice", lambda d: write(d, C, read(d, C) + "129,1.0,2.0\n"), 2, C, 11, "given twice"))
    r(reject("missing-column-y", replace(M, "model,point,x,y,", "model,point,x,yy,"), 2, M, 1,
             "missing column(s) y"))
    r(reject("duplicate-column", replace(C, "point,X,Y", "point,X,Y,X"), 2, C, 1, "duplicate column(s) X"))
    r(reject("row-with-missing-field", on_line(M, 12, lambda s: s.rsplit(",", 1)[0]), 2, M, 12,
             "5 fields, the header has 6"))
    r(reject("models-empty", lambda d: write(d, M, ""), 2, M, None, "file is empty"))
    r(reject("models-only-header", lambda d: write(d, M, read(d, M).split("\n")[0] + "\n"), 2, M, None,
             "no measurements"))
    r(reject("models-missing", lambda d: (d / M).unlink(), 2, M, None, "file not found"))
    r(reject("control-missing", lambda d: (d / C).unlink(), 2, C, None, "file not found"))
    r(reject("models-is-a-directory", lambda d: ((d / M).unlink(), (d / M).mkdir()), 2, M, None,
             "is a directory"))
    r(reject("toml-syntax-error", replace(T, "[files]", "[files"), 2, T, 6, "TOML"))
    r(reject("toml-without-case-table", replace(T, "[case]", "[kase]"), 2, T, 1,
             "[kase]: unknown table (known: camera, case, datum, files, network, stochastic); did you mean [case]?"))
    r(reject("toml-no-case-table", replace(T, "[case]", "[stochastic-x]"), 2, T, None, "missing table [case]"))
    r(reject("toml-unknown-model-type", replace(T, '"planar-block"', '"planar"'), 2, T, 3,
             "unknown model type 'planar'"))
    r(reject("toml-models-not-a-string", replace(T, 'models = "models.csv"', "models = 0"), 2, T, None,
             "must be a file name"))
    r(reject("toml-name-not-a-string", replace(T, 'name = "schneider-completed"', "name = 3"), 2, T, None,
             "name must be a string"))
    r(reject("toml-stochastic-not-a-table", lambda d: write(d, T, "stochastic = 3\n" + read(d, T).replace(
        "[stochastic]", "[other]")), 2, T, None, "'stochastic' must be a table"))
    r(reject("toml-file-name-with-nul", replace(T, '"models.csv"', '"models\\u0000.csv"'), 2, None, None,
             "not a usable file name"))
    r(reject("toml-file-name-too-long", replace(T, '"models.csv"', '"' + "m" * 300 + '.csv"'), 2, None, None,
             "not a usable file name"))
    r(reject("case-path-is-a-csv", nothing, 2, M, None, "not a case", target=M, edits_files=False))
    r(reject("case-path-missing", nothing, 2, "nothing-here", None, "no such case", target="nothing-here",
             edits_files=False))
    r(reject("case-directory-without-toml", lambda d: (d / T).unlink(), 2, T, None, "needs a case.toml"))
    # -- rejected: a table or key that no reader reads (issue 23, item 2), with "did you mean" --------
    r(reject("toml-case-key-misspelt", replace(T, 'name = "schneider-completed"', 'nmae = "schneider-completed"'),
             2, T, 2, "[case] nmae: unknown setting (known: description, model, name); did you mean 'name'?"))
    r(reject("toml-unknown-case-key", replace(T, 'model = "planar-block"', 'model = "planar-block"\nauthor = "S."'),
             2, T, 4, "[case] author: unknown setting (known: description, model, name)"))
    r(reject("toml-files-key-misspelt", replace(T, 'control = "control.csv"', 'contol = "control.csv"'), 2, T, 8,
             "[files] contol: unknown setting for model 'planar-block' (known: control, models); "
             "did you mean 'control'?"))
    r(reject("toml-sigma_0", replace(T, "sigma0 = 0.1", "sigma_0 = 0.1"), 2, T, TOML_LINES,
             "[stochastic] sigma_0: unknown setting (known: sigma0); did you mean 'sigma0'?"))
    r(reject("toml-sigam0", replace(T, "sigma0 = 0.1", "sigam0 = 0.1"), 2, T, TOML_LINES,
             "[stochastic] sigam0: unknown setting (known: sigma0); did you mean 'sigma0'?"))
    r(reject("toml-stochastic-table-misspelt", replace(T, "[stochastic]", "[stocastic]"), 2, T, 10,
             "[stocastic]: unknown table (known: case, files, stochastic); did you mean [stochastic]?"))
    r(reject("toml-files-table-misspelt", replace(T, "[files]", "[fils]"), 2, T, 6,
             "[fils]: unknown table (known: case, files, stochastic); did you mean [files]?"))
    r(reject("toml-unknown-table", lambda d: write(d, T, read(d, T) + '\n[survey]\nteam = "B"\n'), 2, T,
             TOML_LINES + 2, "[survey]: unknown table (known: case, files, stochastic)"))
    r(reject("toml-key-outside-any-table", lambda d: write(d, T, "sigma0 = 0.1\n" + read(d, T)), 2, T, 1,
             "sigma0: unknown setting outside any table (known tables: case, files, stochastic); "
             "it belongs in a table: [stochastic] sigma0"))
    # -- rejected: the CSV header (issue 23, item 7): the column named on line 1 -------------------
    r(reject("header-codes-for-code", replace(M, "model,point,x,y,code,", "model,point,x,y,codes,"), 2, M, 1,
             "column 'codes': unknown (known: model, point, x, y, code, sx, sy, use, original_point); "
             "did you mean 'code'?"))
    r(reject("header-lower-case-X-Y", replace(C, "point,X,Y", "point,x,y"), 2, C, 1,
             "missing column(s) X, Y (header has point, x, y); did you mean 'X' for 'x', 'Y' for 'y'?"))
    r(reject("missing-column-y-did-you-mean", replace(M, "model,point,x,y,", "model,point,x,yy,"), 2, M, 1,
             "did you mean 'y' for 'yy'?"))
    r(reject("header-semicolons-models", replace(M, ",", ";", 0), 2, M, 1,
             "the header is separated by semicolons, not commas: write the file comma-separated, "
             "with '.' as the decimal point"))
    r(reject("header-semicolons-decimal-commas-control", chain(replace(C, ",", ";", 0), replace(C, ".", ",", 0)),
             2, C, 1, "the header is separated by semicolons"))
    r(reject("header-tabs-control", replace(C, ",", "\t", 0), 2, C, 1, "the header is separated by tabs"))
    r(reject("control-decimal-commas", on_line(C, 3, lambda s: s.replace(".", ",")), 2, C, 3,
             "5 fields, the header has 3 (decimal commas? write numbers as 12.5, not 12,5"))
    r(reject("model-x-decimal-comma-hint", field_on_line(M, 7, 2, '"771494,012"'), 2, M, 7,
             "field 'x': '771494,012' is not a number (a decimal comma? write 771494.012)"))
    # -- rejected: the adjustment cannot be made, exit 3 naming the part --------------------
    r(reject("model-with-one-point", _only_model_point("11", "124"), 3, None, None, "model(s) 11: not determined"))
    r(reject("one-control-point-only", drop_lines(C, lambda k, line: k <= 2), 3, None, None,
             "datum defect"))
    r(reject("all-control-weight-0", add_column(C, "group", "2"), 3, None, None, "datum defect"))
    return v


FORMAT = Format("planar", CASES / "schneider" / "completed", ".", variants)
