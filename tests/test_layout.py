"""The package's layout is its architecture: imports only go down the floors
core <- runtime <- report <- studies <- cli (and api), and no study is named in core, runtime
or report."""

import ast
import dataclasses
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "esnsweep"
FLOORS = {"core": 0, "runtime": 1, "report": 2, "studies": 3, "cli": 4, "api": 4}
STUDY_WORDS = ("motor", "navigation", "arena", "sine/", "'sine'", "\"sine\"")


def _floor(module: str):
    parts = module.split(".")
    return FLOORS.get(parts[1]) if len(parts) > 1 and parts[0] == "esnsweep" else None


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        yield ".".join(rel.parts).removesuffix(".__init__"), ast.parse(path.read_text())


def _imports(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield from (f"{node.module}.{a.name}" if node.module == "esnsweep" else node.module
                        for a in node.names)


def test_imports_only_go_down():
    up = []
    for module, tree in _modules():
        mine = _floor(module)
        for target in _imports(tree):
            theirs = _floor(target)
            if mine is not None and theirs is not None and theirs > mine:
                up.append(f"{module} imports {target}")
    assert up == []
    floors = {_floor(m) for m, _ in _modules()} - {None}
    assert floors == set(FLOORS.values())  # every floor exists and holds modules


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
    for module, tree in _modules():
        if _floor(module) is not None and _floor(module) <= FLOORS["report"]:
            names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
            texts = _code_strings(tree) + sorted(names)
            named += [f"{module}: {t[:50]!r}" for t in texts
                      if any(w in repr(t).lower() for w in STUDY_WORDS)]
    assert named == []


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
