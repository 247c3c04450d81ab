"""The pipeline's layers import one way: read case -> build model -> adjust -> test ->
decide -> report. Checked on the AST of every module, imports inside functions
included, so that no circle can hide in a function body."""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "snoop"

# bottom to top; a module may import from lower layers and from its own layer
LAYERS = ["snoop.errors", "snoop.numbers", "snoop.problem", "snoop.geometry", "snoop.weights", "snoop.schur", "snoop.solver", "snoop.adjustment", "snoop.statistics", "snoop.variance",
          "snoop.data", "snoop.models", "snoop.io", "snoop.screening", "snoop.synthetic", "snoop.output",
          "snoop.registry", "snoop.batch", "snoop.cli", "snoop.__main__"]


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _type_checking_only(tree) -> set:
    """The nodes inside ``if TYPE_CHECKING:`` blocks (imports for type checkers only,
    never run)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            for stmt in node.body:
                out.update(id(n) for n in ast.walk(stmt))
    return out


def _imports(path: Path, run_time: bool = False) -> list:
    """(imported snoop module, line) for every import in the file, at any depth;
    ``run_time``: those that run (not the ``if TYPE_CHECKING:`` ones)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    skip = _type_checking_only(tree) if run_time else set()
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "snoop"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            if mod.split(".")[0] == "snoop":
                # "from snoop.output import figures" imports the module snoop.output.figures
                subs = [f"{mod}.{a.name}" for a in node.names
                        if (PACKAGE.parent / f"{mod}.{a.name}".replace(".", "/")).with_suffix(".py").exists()]
                out += [(s, node.lineno) for s in subs] or [(mod, node.lineno)]
    return out


def _layer(module: str) -> int:
    for k, prefix in enumerate(LAYERS):
        if module == prefix or module.startswith(prefix + "."):
            return k
    raise AssertionError(f"{module} belongs to no layer: add it to LAYERS")


MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_no_import_goes_up_a_layer(path):
    name = _module_name(path)
    if name == "snoop":
        return            # the package root only resolves the entry points lazily
    mine = _layer(name)
    up = [(mod, line) for mod, line in _imports(path) if _layer(mod) > mine]
    assert not up, f"{name} imports from layers above it: " + ", ".join(f"{m} (line {ln})" for m, ln in up)


def test_the_package_root_imports_nothing_eagerly():
    assert _imports(PACKAGE / "__init__.py", run_time=True) == []


def test_no_import_cycles():
    graph = {_module_name(p): {m for m, _ in _imports(p)} for p in MODULES}
    state = {}

    def visit(node, stack):
        state[node] = "open"
        for nxt in graph.get(node, ()):
            if nxt not in graph:
                continue
            if state.get(nxt) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = "done"

    for node in graph:
        if node not in state:
            visit(node, [node])


def test_lower_layers_know_nothing_of_the_cli_or_the_output():
    below = [p for p in MODULES if _module_name(p) != "snoop"
             and _layer(_module_name(p)) < LAYERS.index("snoop.output")]
    for p in below:
        text = p.read_text()
        for word in ("argparse", "rich", "matplotlib"):
            assert f"import {word}" not in text and f"from {word}" not in text, (p, word)
