"""The architecture as a test: imports point down the layers only, there are no import cycles
(module-level or inside functions), and no module imports another module's private names."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "measurements", "od")
#: layer of each package (longest prefix wins): a module may import its own layer and the ones below
LAYERS = {"models": 0, "models.atmosphere": 1, "models.forces": 2, "models.propagation": 3, "measurements": 4,
          "od.estimation": 5, "od.apps": 6, "od": 7}


def _modules():
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_package(name):
    return MODULES.get(name, Path()).name == "__init__.py"


def _resolve(module, node):
    """The project modules an import statement loads, with the names it takes from each."""
    found = []
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name.split(".")[0] in PACKAGES:
                found.append((alias.name, []))
        return found
    if node.level:
        base = module.split(".")
        base = base if _is_package(module) else base[:-1]
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] not in PACKAGES:
        return found
    names = [a.name for a in node.names]
    plain = [n for n in names if f"{target}.{n}" not in MODULES]
    if plain or not names:
        # ``from pkg import submodule`` loads the submodule; the package itself is loaded by any
        # import of one of its modules, so it is an edge only when names are taken from it
        found.append((target, plain))
    found += [(f"{target}.{n}", []) for n in names if f"{target}.{n}" in MODULES]
    return found


def _imports():
    edges = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        lst = []
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target, names in _resolve(module, node):
                    lst.append((target, names, node.lineno))
        edges[module] = lst
    return edges


EDGES = _imports()


def _layer(module):
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[best]


def test_every_import_resolves_to_a_module_of_the_project():
    missing = [(m, t, ln) for m, lst in EDGES.items() for t, _n, ln in lst if t not in MODULES]
    assert not missing, missing


def test_imports_point_down_the_layers():
    upward = [f"{m}:{ln} imports {t}" for m, lst in EDGES.items() for t, _n, ln in lst
              if t in MODULES and _layer(t) > _layer(m)]
    assert not upward, "\n".join(upward)


def find_cycles(graph):
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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
                cycles.append(sorted(comp))
    for v in graph:
        if v not in index:
            strong(v)
    return cycles


def test_no_import_cycles():
    graph = {m: sorted({t for t, _n, _ln in lst if t in MODULES and t != m}) for m, lst in EDGES.items()}
    cycles = find_cycles(graph)
    assert not cycles, cycles


def test_no_imports_of_private_names():
    private = [f"{m}:{ln} imports {t}.{n}" for m, lst in EDGES.items() for t, names, ln in lst for n in names
               if n.startswith("_") and not n.startswith("__")]
    private += [f"{m}:{ln} imports {t}" for m, lst in EDGES.items() for t, _n, ln in lst
                if any(part.startswith("_") and not part.startswith("__") for part in t.split("."))]
    assert not private, "\n".join(private)


@pytest.mark.parametrize("package", ["models", "models.atmosphere", "models.forces", "models.propagation",
                                     "measurements", "od", "od.estimation", "od.apps"])
def test_each_package_has_a_facade_with_all_and_an_example(package):
    import importlib
    mod = importlib.import_module(package)
    assert isinstance(getattr(mod, "__all__", None), list) and mod.__all__
    assert ">>>" in (mod.__doc__ or "")


def test_the_checks_catch_what_they_should():
    """The checkers themselves: a made-up upward import, a private import and a cycle are found."""
    upward = ast.parse("from od.estimation import Problem").body[0]
    assert _layer(_resolve("models.forces.drag", upward)[0][0]) > _layer("models.forces.drag")
    private = ast.parse("from models.gravity import _unit_field").body[0]
    assert _resolve("od.apps.tle", private)[0][1] == ["_unit_field"]
    assert find_cycles({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == [["a", "b", "c"]]
    inside = ast.parse("def f():\n    from models.propagation import Propagator\n")
    assert any(isinstance(n, ast.ImportFrom) for n in ast.walk(inside))      # imports inside functions count
    rel = ast.parse("from .base import Atmosphere").body[0]
    assert _resolve("models.atmosphere.msis", rel)[0][0] == "models.atmosphere.base"
