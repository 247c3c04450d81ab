"""Property-based fuzzing (hypothesis) of the readers and of whole small cases.

Random mutations of numbers, tokens, lines and bytes of one or more files of a
bundled case. The properties: a reader returns a case or raises InputError with a
one-line message, nothing else; ``snoop screen`` on the whole case exits 0, 1, 2 or
3 (never 4), prints no traceback and no warning, says what is wrong in one line,
leaves its inputs as they were, and finishes within the deadline. Derandomized, so
that CI is reproducible (SNOOP_FUZZ_EXAMPLES=2000 SNOOP_FUZZ_RANDOM=1 for a longer
session with new examples).
"""
from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from corpus import copy_case, formats, run_snoop, snapshot
from snoop.errors import InputError
from snoop.registry import read_case

FORMATS = {f.name: f for f in formats()}
EXAMPLES = int(os.environ.get("SNOOP_FUZZ_EXAMPLES", "60"))      # more for a longer fuzzing session
DEADLINE_MS = 2000
RANDOM = bool(os.environ.get("SNOOP_FUZZ_RANDOM"))                # new examples every run (local fuzzing)
PROPERTY = settings(max_examples=EXAMPLES, deadline=DEADLINE_MS, derandomize=not RANDOM, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
TOKEN = re.compile(rb"[^\s,]+")
ODD_NUMBERS = ["0", "-0", "1e308", "-1e308", "1e-300", "5e-324", "1e400", "nan", "-inf", "1_0", "\u0663",
               "0x10", "1,5", "1e", ".", "+", "99999999999999999999999"]
ODD_TOKENS = ["stop-dep", "-1", "#", ",", '"', "", " ", "ext-ori-pok-rot", "indiv-sdev", "camera-ccd", "gon",
              "[case]", "model", "=", "\\", "\u00e4", "\ufeff", "\x00", "\t", "<", ">", "/>", "&", "<obs>",
              'x="1e308"', "</obs>"]


def _numbers():
    return st.one_of(st.floats().map(repr), st.integers(-10 ** 30, 10 ** 30).map(str), st.sampled_from(ODD_NUMBERS))


def _tokens():
    return st.one_of(st.sampled_from(ODD_TOKENS), st.text(max_size=12))


@st.composite
def _mutate(draw, data: bytes) -> bytes:
    """One mutation of a file's bytes: a number, a token, a line or raw bytes."""
    kind = draw(st.sampled_from(["number", "token", "line", "bytes"]))
    if kind in ("number", "token"):
        spans = [m.span() for m in (NUMBER if kind == "number" else TOKEN).finditer(data)]
        if spans:
            a, b = spans[draw(st.integers(0, len(spans) - 1))]
            new = draw(_numbers() if kind == "number" else _tokens())
            return data[:a] + new.encode("utf-8", "surrogatepass") + data[b:]
        kind = "bytes"
    if kind == "line":
        lines = data.split(b"\n")
        i = draw(st.integers(0, len(lines) - 1))
        j = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "truncate", "join", "empty-file"]))
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(j, lines[i])
        elif op == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "truncate":
            lines[i] = lines[i][:draw(st.integers(0, max(len(lines[i]), 0)))]
        elif op == "join" and i + 1 < len(lines):
            lines[i:i + 2] = [lines[i] + b" " + lines[i + 1]]
        elif op == "empty-file":
            lines = []
        return b"\n".join(lines)
    pos = draw(st.integers(0, len(data)))
    op = draw(st.sampled_from(["insert", "replace", "truncate"]))
    junk = draw(st.one_of(st.binary(min_size=1, max_size=8),
                          st.sampled_from([b"\xef\xbb\xbf", b"\x00", b"\r", b"\xff\xfe", b"\xe4", b"\n\n"])))
    if op == "insert":
        return data[:pos] + junk + data[pos:]
    if op == "replace":
        return data[:pos] + junk + data[pos + len(junk):]
    return data[:pos]


@st.composite
def _mutated_case(draw, fmt_name: str) -> dict:
    """The files of a format's case (as prepared for the corpus), one to three of them
    mutated: {name: bytes}."""
    files = _FILES[fmt_name]
    out = dict(files)
    for _ in range(draw(st.integers(1, 3))):
        name = draw(st.sampled_from(sorted(files)))
        out[name] = draw(_mutate(out[name]))
    return out


def _prepared_files(fmt) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        return snapshot(copy_case(fmt, Path(tmp) / "case"))


_FILES = {name: _prepared_files(fmt) for name, fmt in FORMATS.items()}


def _write(files: dict, d: Path) -> Path:
    d.mkdir()
    for name, data in files.items():
        (d / name).write_bytes(data)
    return d


def _check_reader(fmt_name: str, files: dict) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = _write(files, Path(tmp) / "case")
        try:
            read_case(d / FORMATS[fmt_name].target)
        except InputError as exc:
            assert "\n" not in str(exc) and exc.message, str(exc)


def _check_whole_case(fmt_name: str, files: dict) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = _write(files, Path(tmp) / "case")
        run = run_snoop(["screen", d / FORMATS[fmt_name].target, "--quiet", "--json", Path(tmp) / "out.json"])
        assert run.code in (0, 1, 2, 3), run.err
        assert "Traceback" not in run.out + run.err
        assert not run.warnings, run.warnings
        if run.code >= 2:
            lines = run.err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("snoop: error: "), run.err
        else:
            assert run.err == ""
        assert snapshot(d) == files, "an input file was changed"


@PROPERTY
@given(_mutated_case("planar"))
def test_planar_reader_accepts_or_says_what_is_wrong(files):
    _check_reader("planar", files)


@PROPERTY
@given(_mutated_case("dgap"))
def test_dgap_reader_accepts_or_says_what_is_wrong(files):
    _check_reader("dgap", files)


@PROPERTY
@given(_mutated_case("planar"))
def test_planar_case_screens_or_fails_cleanly(files):
    _check_whole_case("planar", files)


def _with(fmt_name: str, name: str, old: bytes, new: bytes) -> dict:
    """A format's files with one edit (the examples the fuzzer found)."""
    files = dict(_FILES[fmt_name])
    assert old in files[name]
    files[name] = files[name].replace(old, new, 1)
    return files


@PROPERTY
@given(_mutated_case("dgap"))
# found by fuzzing: control point 11 renamed, so that an elimination opens a datum
# defect; the fast engine lost its base factorisation on the refusal (exit 4)
@example(_with("dgap", "test.oc", b" 11  5083.205", b" 0.0  5083.205"))
def test_dgap_case_screens_or_fails_cleanly(files):
    _check_whole_case("dgap", files)


@PROPERTY
@given(_mutated_case("gama"))
def test_gama_reader_accepts_or_says_what_is_wrong(files):
    _check_reader("gama", files)


@PROPERTY
@given(_mutated_case("gama"))
def test_gama_network_screens_or_fails_cleanly(files):
    _check_whole_case("gama", files)
