"""The package's import structure: no cycles, every module importable on its own, a pure STL package."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import stlplan

ROOT = Path(stlplan.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(ROOT.rglob("*.py")):
        rel = p.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or \
        (isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(name: str, path: Path) -> set[str]:
    """stlplan modules that ``name`` imports anywhere (module level or inside functions), except under
    ``if TYPE_CHECKING:``."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for c in child.orelse:
                    visit(c)
                continue
            if isinstance(child, ast.Import):
                for a in child.names:
                    if a.name.split(".")[0] == "stlplan":
                        found.add(_known(a.name))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[:len(base) - (child.level - 1)]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                if mod.split(".")[0] != "stlplan":
                    continue
                for a in child.names:
                    sub = f"{mod}.{a.name}"
                    found.add(sub if sub in MODULES else _known(mod))
            visit(child)

    visit(tree)
    found.discard(name)
    return {m for m in found if m}


def _known(mod: str) -> str:
    while mod and mod not in MODULES:
        mod = mod.rpartition(".")[0]
    return mod


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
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

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10000))
    for v in graph:
        if v not in index:
            strong(v)
    return out


def test_no_import_cycles():
    graph = {name: _imports(name, path) for name, path in MODULES.items()}
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _import_alone(name: str):
    return name, subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True, text=True,
                                timeout=120, env={**os.environ, "PYTHONWARNINGS": "error"})


def test_every_module_imports_in_a_fresh_interpreter():
    names = [n for n in MODULES if not n.endswith("__main__")]
    with ThreadPoolExecutor(max_workers=2) as pool:
        bad = {n: r.stderr.strip().splitlines()[-1:] for n, r in pool.map(_import_alone, names) if r.returncode}
    assert bad == {}


def test_the_stl_package_is_pure():
    """``stlplan.stl`` (formulas, parser, robustness, monitor) loads nothing of the planning core: the
    MILP encodings build on it alone."""
    code = ("import sys\n"
            "import stlplan.stl\n"
            "from stlplan.stl import parse, robustness, Monitor\n"
            "f = parse('G[0,5](x(\"amr-01\") > 1) & F[0,9](reach(r0, 0.3))')\n"
            "loaded = sorted(m for m in sys.modules if m.startswith('stlplan'))\n"
            "print(' '.join(loaded))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    loaded = out.stdout.split()
    assert loaded and all(m in ("stlplan", "stlplan.errors") or m.startswith("stlplan.stl") for m in loaded), loaded


@pytest.mark.parametrize("low, high", [("stlplan.model", "stlplan.scenario"), ("stlplan.geometry", "stlplan.scenario"),
                                       ("stlplan.stl.formula", "stlplan.trace"), ("stlplan.kernels", "stlplan.geometry")])
def test_layers(low, high):
    """A lower layer never imports a higher one, even indirectly."""
    graph = {name: _imports(name, path) for name, path in MODULES.items()}
    seen, todo = set(), [low]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(graph.get(m, ()))
    assert high not in seen
