"""The package's layers, read from its own imports (ast, every import, lazy ones too):

    foundation (errors, config, stats, files, version, log)  <  sim  <  mdp  <  learn  <  experiments  <  cli

A module imports only its own layer or those below it, modules import each other in no
cycle, and within ``learn`` the dense layers (``learn.nn``) import nothing of the package
but themselves and the foundation. Pure: no SUMO, no subprocess."""

import ast
from pathlib import Path

import pytest

import cgrl_sumo

pytestmark = pytest.mark.unit

PACKAGE = Path(cgrl_sumo.__file__).parent
LAYERS = {"foundation": 0, "sim": 1, "mdp": 2, "learn": 3, "experiments": 4, "top": 5}
FOUNDATION = {"errors", "config", "stats", "files", "version", "log"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "top"  # the package itself (its __init__ loads the env)
    if parts[1] in LAYERS:
        return parts[1]
    return "foundation" if parts[1] in FOUNDATION else "top"


def imports_of(path: Path) -> set[str]:
    """The cgrl_sumo modules a file imports, resolved to module names that exist."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name == "cgrl_sumo" or name.startswith("cgrl_sumo."):
                while name not in MODULES and "." in name:  # "from pkg import function": the module is pkg
                    name = name.rsplit(".", 1)[0]
                found.add(name)
    return found


FILES = sorted(PACKAGE.rglob("*.py"))
MODULES = {module_name(p) for p in FILES}
GRAPH = {module_name(p): imports_of(p) - {module_name(p)} for p in FILES}


def test_the_layers_exist_and_the_top_is_small():
    top = [p for p in PACKAGE.glob("*.py")]
    assert len(top) <= 10, sorted(p.name for p in top)
    assert {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()} >= {"sim", "mdp", "learn", "experiments",
                                                                                                   "config", "cli"}


def test_no_module_is_over_500_lines_or_sets_attributes_by_name():
    """One concern a module; nothing patches another object at run time (setattr)."""
    long = [str(p.relative_to(PACKAGE)) for p in FILES if len(p.read_text().splitlines()) > 500]
    assert not long, long
    patched = [f"{module_name(p)}:{node.lineno}" for p in FILES for node in ast.walk(ast.parse(p.read_text()))
               if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "setattr"]
    assert not patched, patched


def test_every_import_runs_downward():
    wrong = []
    for module, imported in GRAPH.items():
        for target in imported:
            if LAYERS[layer_of(target)] > LAYERS[layer_of(module)]:
                wrong.append(f"{module} ({layer_of(module)}) imports {target} ({layer_of(target)})")
    assert not wrong, "\n".join(sorted(wrong))


def test_no_import_cycles():
    state: dict[str, int] = {}
    cycles = []

    def visit(module: str, stack: list[str]) -> None:
        state[module] = 1
        for target in sorted(GRAPH.get(module, ())):
            if target.startswith(module + "."):
                continue  # a package's __init__ re-exporting its own modules is not a cycle
            if state.get(target) == 1 and not module.startswith(target + "."):
                cycles.append(" -> ".join(stack[stack.index(target):] + [target]) if target in stack else f"{module} -> {target}")
            elif target not in state:
                visit(target, stack + [target])
        state[module] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module, [module])
    assert not cycles, "\n".join(cycles)


def test_the_dense_layers_import_only_the_foundation():
    for module, imported in GRAPH.items():
        if module.startswith("cgrl_sumo.learn.nn"):
            assert all(layer_of(t) == "foundation" or t.startswith("cgrl_sumo.learn.nn") for t in imported), (module, imported)


def test_the_checker_sees_a_wrong_way_import(tmp_path):
    """The test above can fail: an mdp module importing the learner is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("from cgrl_sumo.learn.learner import DQNLearner\nimport cgrl_sumo.sim.scenario\n")
    imported = imports_of(bad)
    assert imported == {"cgrl_sumo.learn.learner", "cgrl_sumo.sim.scenario"}
    assert LAYERS[layer_of("cgrl_sumo.learn.learner")] > LAYERS[layer_of("cgrl_sumo.mdp.env")]
