"""Mutation fuzzing of the bundled cases: every mutated input either adjusts or fails
with a one-line SnoopError (exit code 2 or 3), never with another exception."""
import random
import shutil
from pathlib import Path

import pytest

from snoop.adjustment import adjust
from snoop.errors import SnoopError
from snoop.registry import build_model, read_case

CASES = Path(__file__).resolve().parents[1] / "cases"
TOKENS = ["x", "nan", "-1", "1e400", "", "0", "stop-dep", "#", "-0", "1,5", "inf"]


def mutate(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    if not lines:
        return "junk\n"
    i = rng.randrange(len(lines))
    op = rng.randrange(6)
    if op == 0:
        lines[i] = lines[i][:rng.randrange(len(lines[i]) + 1)]
    elif op == 1:
        del lines[i]
    elif op == 2:
        lines.insert(i, lines[rng.randrange(len(lines))])
    elif op == 3:
        toks = lines[i].replace(",", " , ").split()
        if toks:
            toks[rng.randrange(len(toks))] = rng.choice(TOKENS)
        lines[i] = " ".join(toks).replace(" , ", ",")
    elif op == 4:
        lines[i] += rng.choice([" 7", ",3", " junk", ",", " 1e-31"])
    else:
        lines = lines[:i]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("case, target, trials", [
    ("schneider/completed", ".", 150), ("schneider", ".", 100), ("dgap-schw-ack-dpe", "test.cfg", 150)])
def test_mutated_inputs_fail_cleanly(tmp_path, case, target, trials):
    rng = random.Random(sum(case.encode()))
    src = CASES / case
    outcomes = {"ok": 0, "error": 0}
    for t in range(trials):
        d = tmp_path / f"t{t}"
        shutil.copytree(src, d, ignore=shutil.ignore_patterns("published", "completed", "*.md", "*.json"))
        files = sorted(p for p in d.iterdir() if p.is_file())
        f = rng.choice(files)
        f.write_text(mutate(f.read_text(), rng))
        try:
            c = read_case(d / target if target != "." else d)
            adjust(build_model(c), c.sigma0)
            outcomes["ok"] += 1
        except SnoopError as exc:
            assert "\n" not in str(exc), str(exc)
            assert exc.exit_code in (2, 3)
            outcomes["error"] += 1
        shutil.rmtree(d)
    assert outcomes["error"] > trials // 10      # the mutations do hit the validation
