"""The package's layout is its architecture: imports only go down the floors

    core <- runtime <- report <- studies <- execution <- app (the Hydra adapter)
         <- cli, api, the sweeper plugin (hydra_plugins/) <- the package root

no module imports one that imports it back (directly, lazily inside a function, or through
the plugin: the whole import graph of every file of the package and the plugin is walked),
and no study is named in core, runtime or report."""

import ast
import dataclasses
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FLOORS = {"core": 0, "runtime": 1, "report": 2, "studies": 3, "execution": 4, "app": 5,
          "cli": 6, "api": 6, "results": 6, "version": 0}
PLUGIN_FLOOR, ROOT_FLOOR = 6, 7
STUDY_WORDS = ("motor", "navigation", "arena", "sine/", "'sine'", "\"sine\"")


def _floor(module: str):
    parts = module.split(".")
    if parts[0] == "hydra_plugins":
        return PLUGIN_FLOOR if len(parts) > 1 and parts[1] == "esnsweep_sweeper" else None
    if parts[0] != "esnsweep":
        return None
    if len(parts) == 1 or parts[1] == "__main__":
        return ROOT_FLOOR
    return FLOORS.get(parts[1])


def _modules() -> dict[str, tuple[Path, ast.Module]]:
    out = {}
    for base in ("esnsweep", "hydra_plugins"):
        for path in sorted((ROOT / base).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            out[".".join(rel.parts).removesuffix(".__init__")] = (path, ast.parse(path.read_text()))
    return out


def _imports(module: str, path: Path, tree: ast.Module, known) -> set[str]:
    """The modules ``module`` imports anywhere in its file (top level or inside a function):
    ``from pkg import name`` is ``pkg.name`` where that is a module, else ``pkg``. A
    package's own ``__init__`` running before its submodules is Python's doing, not an
    import of the file."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                     for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    return found


def _graph():
    mods = _modules()
    return {m: _imports(m, p, t, mods) for m, (p, t) in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_one_that_imports_it_back():
    assert _cycles(_graph()) == []


def test_the_walk_sees_lazy_imports_and_the_plugin():
    """The walk itself: it finds an import inside a function, and the plugin's edge."""
    graph = _graph()
    assert "hydra_plugins.esnsweep_sweeper.esnsweep_sweeper" in graph
    assert "esnsweep.app.sweeper" in graph["hydra_plugins.esnsweep_sweeper.esnsweep_sweeper"]
    assert "esnsweep.api" in graph["esnsweep"]  # esnsweep.run() imports it lazily
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_imports_only_go_down():
    up = []
    graph = _graph()
    for module, targets in graph.items():
        mine = _floor(module)
        assert mine is not None, f"{module} is on no floor: add it to FLOORS"
        for target in targets:
            theirs = _floor(target)
            if theirs is not None and theirs > mine:
                up.append(f"{module} imports {target}")
    assert up == []
    floors = {_floor(m) for m in graph} - {None}
    assert set(FLOORS.values()) | {PLUGIN_FLOOR, ROOT_FLOOR} <= floors  # every floor is used


def _code_strings(tree):
    """String constants that are code (not docstrings)."""
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
            and n.body and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)}
    return [n.value for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs]


def test_no_study_is_named_below_the_studies():
    named = []
    for module, (_, tree) in _modules().items():
        if _floor(module) is not None and _floor(module) <= FLOORS["report"]:
            names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
            texts = _code_strings(tree) + sorted(names)
            named += [f"{module}: {t[:50]!r}" for t in texts
                      if any(w in repr(t).lower() for w in STUDY_WORDS)]
    assert named == []


def test_no_hydra_internals():
    """Only Hydra's public API: no ``hydra._internal`` (the reason hydra-core was pinned)."""
    used = [f"{m}: {n.module}" for m, (_, tree) in _modules().items() for n in ast.walk(tree)
            if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("hydra._internal")]
    used += [f"{m}: {a.name}" for m, (_, tree) in _modules().items() for n in ast.walk(tree)
             if isinstance(n, ast.Import) for a in n.names if a.name.startswith("hydra._internal")]
    assert used == []


def test_the_swept_axes_are_named_once():
    """esnsweep.core.grid.GRID_AXES is the one list: the network parameters, the config
    schema and the report's panels follow it."""
    from esnsweep.core import esn, grid
    from esnsweep.report import render
    from esnsweep.runtime import schema

    assert esn.NetworkParams._fields == ("key", *grid.AXES)
    fields = [f.name for f in dataclasses.fields(schema.GridConfig)]
    assert fields == [*grid.AXES, "replicates", "pairing", "design", "samples",
                      "stream_offset"]
    assert sorted(render.SWEPT_AXES) == sorted(grid.AXES)
