"""The package's floors (docs/architecture.md): imports only go down, no cycle anywhere.

Every ``import`` of every module under ``rdc/`` is read from its source (function-local
ones included), resolved to the module it loads, and checked:

* no import cycle among ``rdc`` modules (a package's ``__init__`` counts as a module: a
  submodule that imports its own package closes a cycle through it);
* no import of a higher floor (``FLOORS``);
* a function-local import only in the command line (commands are imported on use so the
  start-up stays lazy) or of a heavy library outside ``rdc`` (numba, scipy, matplotlib,
  control, dask, pyarrow, ...), with a comment on its line or the line above saying why.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RDC = ROOT / "rdc"

# A module may import its own package's modules and those of lower floors.
FLOORS = {
    "rdc": 0,
    "rdc.fmt": 0,
    "rdc.errors": 0,
    "rdc.config": 0,
    "rdc.progress": 0,
    "rdc.scenario": 1,
    "rdc.sim": 2,
    "rdc.sil": 3,
    "rdc.io": 4,
    "rdc.analysis": 5,
    "rdc.exec": 6,
    "rdc.cli": 7,
    "rdc.api": 7,
}
LAZY_PACKAGES = ("rdc.cli",)


def _module_name(path):
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(RDC.rglob("*.py"))}


def _floor(name):
    best = None
    for prefix, floor in FLOORS.items():
        if name == prefix or name.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, floor)
    assert best is not None, f"{name}: no floor declared in FLOORS"
    return best


def _resolve(name):
    """The module that ``import name`` loads (its longest known prefix)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(path):
    """(line, target module, is function-local, has a why-comment) of every rdc import
    and every function-local import."""
    text = path.read_text()
    lines = text.splitlines()
    tree = ast.parse(text)
    mod = _module_name(path)
    is_pkg = path.name == "__init__.py"
    local_nodes = set()
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            for n in ast.walk(fn):
                if isinstance(n, ast.Import | ast.ImportFrom):
                    local_nodes.add(id(n))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = mod if is_pkg else mod.rpartition(".")[0]
                for _ in range(node.level - 1):
                    pkg = pkg.rpartition(".")[0]
                base = f"{pkg}.{base}".strip(".")
            names = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names
            ]
        else:
            continue
        line = node.lineno
        why = "#" in lines[line - 1] or (line > 1 and lines[line - 2].strip().startswith("#"))
        for n in names:
            out.append((line, n, id(node) in local_nodes, why))
    return out


def _graph():
    g = {m: set() for m in MODULES}
    for m, p in MODULES.items():
        for _, target, _, _ in _imports(p):
            if target.split(".")[0] != "rdc":
                continue
            t = _resolve(target)
            if t and t != m:
                g[m].add(t)
    return g


def _cycles(g):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_every_module_has_a_floor():
    for m in MODULES:
        _floor(m)


def test_no_import_cycle():
    assert _cycles(_graph()) == []


def test_imports_only_go_down():
    bad = []
    for m, targets in _graph().items():
        pm, fm = _floor(m)
        for t in targets:
            pt, ft = _floor(t)
            # floor 0 is one set of small modules that may use each other
            if ft > fm or (ft == fm and pt != pm and fm != 0):
                bad.append(f"{m} (floor {fm}) -> {t} (floor {ft})")
    assert bad == []


def test_function_local_imports_are_lazy_commands_or_heavy_libraries():
    bad = []
    for m, p in MODULES.items():
        lazy_ok = any(m == pkg or m.startswith(pkg + ".") for pkg in LAZY_PACKAGES)
        for line, target, local, why in _imports(p):
            if not local:
                continue
            top = target.split(".")[0]
            if top in ("rdc", "firmware_model"):
                if not lazy_ok:
                    bad.append(f"{p.relative_to(ROOT)}:{line}: local import of {target}")
            elif not why:
                bad.append(
                    f"{p.relative_to(ROOT)}:{line}: local import of {target} without a comment"
                )
    assert bad == []


def test_firmware_model_imports_nothing_of_rdc():
    for p in sorted((ROOT / "firmware_model").rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                assert not any(a.name.split(".")[0] == "rdc" for a in node.names), p
            elif isinstance(node, ast.ImportFrom) and node.module:
                assert node.module.split(".")[0] != "rdc", p


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_size(module):
    """One job a module: at most ~500 lines of code (the schema table excepted)."""
    if module in ("rdc.scenario.schema",):
        return
    code = [
        ln
        for ln in MODULES[module].read_text().splitlines()
        if ln.strip() and not ln.strip().startswith("#")
    ]
    assert len(code) <= 520, f"{module}: {len(code)} lines of code"


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
