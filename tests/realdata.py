"""Where the tests find DBAT's real projects: in ../shared (third-party data, never
copied into the project); tests that need them skip with a message where it is absent."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SXB = ROOT / "cases" / "real" / "dbat-sxb"
need_sxb = pytest.mark.skipif(not (ROOT.parent / "shared" / "cases" / "real" / "dbat-sxb" / "raw" / "sxb.xml").exists(),
                              reason="DBAT's demo data not found in ../shared/cases/real")
