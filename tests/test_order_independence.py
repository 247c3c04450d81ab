"""A result must not depend on the order of the input rows: the rows of every input file
of the bundled cases are permuted (models.csv, control.csv; DGAP's image blocks and
their points, object points, EO records, images, project lines) and the screening must
give the same eliminations and the same numbers to 1e-9. And two runs give
byte-identical JSON."""
from __future__ import annotations

import json
import math
import random

import pytest

from corpus import CASES, Format, chain, copy_case, nothing, permute_rows, run_snoop
from corpus import dgap as dgap_corpus

RTOL = 1e-9
ABS_FLOOR = 1e-9          # of the largest |value| of the same field: values that are 0 up to rounding
# Qvv = 1/p - a Qxx a' of an observation with redundancy number r loses about log10(1/r)
# digits to cancellation, whatever the order of the unknowns: what derives from it (w,
# tau, nabla, MDB, r itself) is compared to max(RTOL, CANCELLATION / r). Only units
# with r >= 0.1 are tested and decided on, and for them this is RTOL.
CANCELLATION = 1e-11
# a mean of residuals is a small difference of residuals: its floor is their RMS
FLOOR_OF = {"mean_x": "rms_x", "mean_y": "rms_y"}
FROM_QVV = ("redundancy_number", "w", "tau", "t", "nabla", "mdb", "external_reliability", "qvv", "statistic",
            "ratio")
PLANAR = [Format("schneider-completed", CASES / "schneider" / "completed", ".", list),
          Format("schneider", CASES / "schneider", ".", list)]
DGAP = [Format("dgap", CASES / "dgap-schw-ack-dpe", "test.cfg", list),
        Format("dgap-with-blunder", CASES / "dgap-schw-ack-dpe", "test.cfg", list,
               prepare=dgap_corpus.plant_blunder)]
SHUFFLE_SEEDS = (1, 2)


def _planar_permutations():
    out = [("models-reversed", permute_rows("models.csv", 1, "reverse")),
           ("control-reversed", permute_rows("control.csv", 1, "reverse"))]
    for seed in SHUFFLE_SEEDS:
        out.append((f"both-shuffled-{seed}", chain(permute_rows("models.csv", 1, "shuffle", seed),
                                                  permute_rows("control.csv", 1, "shuffle", seed))))
    return out


def _dgap_permutations():
    ic, oc = dgap_corpus.rewrite_ic, dgap_corpus.rewrite_oc
    out = [("images-reversed", ic(lambda b: b[::-1])),
           ("object-points-reversed", oc(lambda r: r[::-1])),
           ("stations-swapped", dgap_corpus.swap_stations),
           ("images-swapped-in-im", dgap_corpus.swap_images),
           ("project-lines-reversed", dgap_corpus.reverse_cfg_lines)]
    for seed in SHUFFLE_SEEDS:
        rng = random.Random(seed)
        out.append((f"all-shuffled-{seed}", chain(
            ic(lambda b, rng=rng: [(h, rng.sample(p, len(p))) for h, p in rng.sample(b, len(b))]),
            oc(lambda r, rng=rng: rng.sample(r, len(r))), dgap_corpus.swap_stations, dgap_corpus.swap_images,
            dgap_corpus.reverse_cfg_lines)))
    return out


SETTINGS = [(), ("--unit", "component"), ("--strategy", "schneider")]
CASES_AND_PERMUTATIONS = ([(f, name, p) for f in PLANAR for name, p in _planar_permutations()]
                          + [(f, name, p) for f in DGAP for name, p in _dgap_permutations()])


def _screen(fmt, edit, tmp_path, options) -> dict:
    d = copy_case(fmt, tmp_path / "case")
    edit(d)
    out = tmp_path / "result.json"
    run = run_snoop(["screen", d / fmt.target, "--json", out, "--quiet", *options])
    assert run.code in (0, 1) and run.err == "" and not run.warnings, run
    doc = json.loads(out.read_text())
    doc.pop("case", None)          # names the directory
    return doc


def _scales(doc, out=None) -> dict:
    """The largest |value| of every numeric field name in the document."""
    out = {} if out is None else out
    if isinstance(doc, dict):
        for k, v in doc.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                out[k] = max(out.get(k, 0.0), abs(v))
            else:
                _scales(v, out)
    elif isinstance(doc, list):
        for v in doc:
            _scales(v, out)
    return out


# listings that may follow the order of the input rows (their rows are matched by their
# identifying strings); every other list is a decision or a history and must agree in order
LISTINGS = ("observations", "single_points", "unused_rays", "warnings")
# fields that follow the order of the input by definition: DGAP's iteration listing names
# the first unknown, in the project's order, that failed the convergence check (seed 000)
INPUT_ORDER = ("convergence_failed_at",)


def _key(item):
    """The identifying strings of a listed row (kind, group, point, component; model and
    point; a warning's text)."""
    if isinstance(item, dict):
        return tuple(sorted((k, v) for k, v in item.items() if isinstance(v, str)))
    return item if isinstance(item, str) else None


def assert_same(a, b, scales, path="", name="", rtol=RTOL):
    """``a`` and ``b`` agree: the same structure and strings, numbers to ``rtol`` (with
    an absolute floor of ABS_FLOOR times the field's largest value)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys {sorted(a)} != {sorted(b)}"
        r = a.get("redundancy_number")
        cancellation = max(RTOL, CANCELLATION / r) if isinstance(r, float) and r > 0 else RTOL
        for k in a:
            if k not in INPUT_ORDER:
                assert_same(a[k], b[k], scales, f"{path}/{k}", k, cancellation if k in FROM_QVV else RTOL)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        keys_a, keys_b = [_key(x) for x in a], [_key(x) for x in b]
        if name in LISTINGS and a and all(k for k in keys_a) and len(set(keys_a)) == len(a):
            assert set(keys_a) == set(keys_b), f"{path}: different rows"
            by_key = dict(zip(keys_b, b))
            for k, x in zip(keys_a, a):
                assert_same(x, by_key[k], scales, f"{path}[{k}]", name, rtol)
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                assert_same(x, y, scales, f"{path}[{i}]", name, rtol)
    elif isinstance(a, float) or isinstance(b, float):
        if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
            assert a == b or (a != a and b != b), f"{path}: {a} != {b}"
        else:
            floor = ABS_FLOOR * scales.get(FLOOR_OF.get(name, name), 0.0)
            assert math.isclose(a, b, rel_tol=rtol, abs_tol=floor), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    """The result of every case as it is, per settings (computed on first use)."""
    cache = {}

    def get(fmt, options):
        key = (fmt.name, options)
        if key not in cache:
            cache[key] = _screen(fmt, nothing, tmp_path_factory.mktemp("original"), options)
        return cache[key]
    return get


@pytest.mark.parametrize("options", SETTINGS, ids=["default", "component", "schneider"])
@pytest.mark.parametrize("fmt, name, permute", CASES_AND_PERMUTATIONS,
                         ids=[f"{f.name}-{n}" for f, n, _ in CASES_AND_PERMUTATIONS])
def test_permuted_rows_give_the_same_result(fmt, name, permute, options, tmp_path, originals):
    original = originals(fmt, options)
    permuted = _screen(fmt, permute, tmp_path, options)
    assert_same(original, permuted, _scales(original))


def test_the_tie_221_goes_to_model_35_in_either_order(tmp_path):
    """The perfect tie (221 in models 35 and 36) is broken by the canonical rule."""
    for k, edit in enumerate((nothing, permute_rows("models.csv", 1, "reverse"))):
        doc = _screen(PLANAR[0], edit, tmp_path / str(k), ())
        first = doc["eliminations"][0]
        assert (first["group"], first["point"]) == ("35", "221")
        assert [(a["group"], a["point"]) for a in first["ambiguous_with"]] == [("36", "221")]


def test_the_comparison_can_fail(tmp_path):
    """assert_same tells a changed number and a changed elimination apart from rounding."""
    doc = _screen(PLANAR[0], nothing, tmp_path, ())
    scales = _scales(doc)
    changed = json.loads(json.dumps(doc))
    changed["final"]["sigma0"] *= 1 + 1e-7
    with pytest.raises(AssertionError):
        assert_same(doc, changed, scales)
    changed = json.loads(json.dumps(doc))
    changed["eliminations"][0]["group"] = "36"
    with pytest.raises(AssertionError):
        assert_same(doc, changed, scales)


@pytest.mark.parametrize("fmt", PLANAR + DGAP, ids=lambda f: f.name)
def test_two_runs_give_byte_identical_json(fmt, tmp_path):
    d = copy_case(fmt, tmp_path / "case")
    outputs = []
    for k in range(2):
        out = tmp_path / f"run{k}.json"
        run = run_snoop(["screen", d / fmt.target, "--json", out, "--quiet"])
        assert run.code in (0, 1)
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1]
