"""The malformed-input corpus (tests/corpus): every variant of the bundled cases runs
through ``snoop screen`` in-process. A rejected variant exits with its code and one
line on stderr naming the file (and the line where there is one) and what is wrong;
an accepted one gives the original's eliminations and sigma0 (to 1e-9). Never a
traceback, never a warning, and the inputs are byte-identical afterwards."""
from __future__ import annotations

import json

import pytest

from corpus import copy_case, formats, outcome, run_snoop, snapshot

FORMATS = formats()
VARIANTS = [(fmt, v) for fmt in FORMATS for v in fmt.variants()]
MIN_VARIANTS = 60          # per format, and at least a few of each label
SIGMA0_RTOL = 1e-9


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    """The outcome of every format's case as it is (computed once)."""
    out = {}
    for fmt in FORMATS:
        d = copy_case(fmt, tmp_path_factory.mktemp(fmt.name) / "case")
        json_path = d.parent / "result.json"
        run = run_snoop(["screen", d / fmt.target, "--json", json_path, "--quiet"])
        assert run.code in (0, 1) and run.err == "" and not run.warnings, run
        out[fmt.name] = outcome(json.loads(json_path.read_text()))
    return out


def test_corpus_size_and_labels():
    for fmt in FORMATS:
        vs = fmt.variants()
        assert len(vs) >= MIN_VARIANTS, fmt.name
        assert len({v.name for v in vs}) == len(vs), f"{fmt.name}: variant names must be unique"
        assert sum(v.reject is None for v in vs) >= 20 and sum(v.reject is not None for v in vs) >= 40


@pytest.mark.parametrize("fmt, variant", VARIANTS, ids=[f"{f.name}-{v.name}" for f, v in VARIANTS])
def test_variant(fmt, variant, tmp_path, capfd, monkeypatch, originals):
    d = copy_case(fmt, tmp_path / "case")
    before_edit = snapshot(d)
    variant.edit(d)
    inputs = snapshot(d)
    if variant.edits_files:
        assert inputs != before_edit, "the edit changed nothing"
    target = variant.target or fmt.target
    if variant.relative:
        monkeypatch.chdir(d)
        path = target
    else:
        path = d / target
    json_path = tmp_path / "result.json"
    run = run_snoop(["screen", path, "--json", json_path, "--quiet", *variant.options])
    fd_out, fd_err = capfd.readouterr()
    assert fd_err == "", "something wrote to the stderr file descriptor"
    assert snapshot(d) == inputs, "an input file was changed"
    assert not run.warnings, run.warnings
    assert "Traceback" not in run.out + run.err and "Warning" not in run.err
    if variant.reject is None:
        assert run.err == "", run.err
        doc = json.loads(json_path.read_text())
        if variant.check:
            variant.check(doc)
        got = outcome(doc)
        want = originals[fmt.name]
        assert (got["exit_code"], got["eliminations"]) == (want["exit_code"], want["eliminations"])
        if variant.same_sigma0:
            assert got["sigma0"] == pytest.approx(want["sigma0"], rel=SIGMA0_RTOL)
        return
    rej = variant.reject
    lines = run.err.strip().splitlines()
    assert run.code == rej.code, run.err
    assert len(lines) == 1, run.err
    message = lines[0]
    assert message.startswith("snoop: error: "), message
    if rej.file is not None:
        where = str(d / rej.file if not variant.relative else rej.file)
        where += f":{rej.line}: " if rej.line is not None else ": "
        assert where in message, f"{where!r} not in {message!r}"
    assert rej.text in message, message
    assert not json_path.exists()
