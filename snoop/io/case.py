"""Locate and read a case: a directory with ``case.toml``, the ``case.toml`` itself,
or a DGAP project file (``*.cfg``)."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

from snoop.errors import InputError

MODEL_TYPES = ("planar-block", "bundle")
# the bundled default case, relative to the project root (the working directory)
DEFAULT_CASE = Path("cases/schneider/completed")


def read_case(path, approximations: str | None = None):
    """Read the case at ``path`` and return its case object (PlanarCase, BundleCase).

    ``approximations`` (bundle projects only): "given" (the EO file's values), "auto"
    (PAT-B's automatic approximations) or None (auto where the EO file lacks them)."""
    path = Path(path)
    if path.suffix == ".cfg":
        from snoop.io.dgap import read_dgap_case
        return read_dgap_case(path, approximations)
    toml_path = path / "case.toml" if path.is_dir() else path
    if not toml_path.exists():
        if not path.exists():
            raise InputError(path, None, "no such case (want a directory with case.toml, a case.toml or a DGAP .cfg)")
        raise InputError(toml_path, None, "file not found (a case directory needs a case.toml)")
    text = toml_path.read_text(encoding="utf-8")
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"\(at line (\d+)", str(exc))
        line = getattr(exc, "lineno", None) or (int(found.group(1)) if found else None)
        msg = str(exc).split(" (at line")[0]
        raise InputError(toml_path, line, f"TOML: {msg}") from None
    if "case" not in spec or not isinstance(spec["case"], dict):
        raise InputError(toml_path, None, "missing table [case]")
    model = spec["case"].get("model")
    if model is None:
        raise InputError(toml_path, None, "[case] needs 'model' (one of: " + ", ".join(MODEL_TYPES) + ")")
    if model not in MODEL_TYPES:
        raise InputError(toml_path, _line_of(text, "model"),
                         f"unknown model type '{model}' (known: {', '.join(MODEL_TYPES)})")
    directory = toml_path.parent
    if model == "planar-block":
        from snoop.io.planar import read_planar_case
        return read_planar_case(directory, spec, toml_path, text)
    from snoop.io.dgap import read_dgap_case
    cfg = spec.get("files", {}).get("cfg")
    if not cfg:
        raise InputError(toml_path, None, "[files] needs 'cfg' (the DGAP project file) for model 'bundle'")
    return read_dgap_case(directory / cfg, approximations)


def _line_of(text: str, key: str):
    for i, line in enumerate(text.splitlines(), 1):
        if line.strip().startswith(key) and "=" in line:
            return i
    return None
