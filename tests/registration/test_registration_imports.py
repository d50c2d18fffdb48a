"""``semmap.registration``'s modules import one another without a cycle, function-level imports included."""

from __future__ import annotations

import ast
from pathlib import Path

import semmap.registration

PACKAGE = "semmap.registration"
FOLDER = Path(semmap.registration.__file__).parent


def _module(path: Path) -> str:
    return PACKAGE if path.stem == "__init__" else f"{PACKAGE}.{path.stem}"


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The modules of ``modules`` that ``path`` imports anywhere in its code (top level, functions, any block).

    ``from semmap.registration import x`` imports the package (its ``__init__``) and, if ``x`` is one, the module
    ``x``; ``from semmap.registration.x import y`` and ``import semmap.registration.x`` import ``x`` (Python runs the
    package's ``__init__`` first for any of its modules, which is no cycle of the modules').
    """
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:   # relative (from . import x, from .x import y): every module here is in the package
                parent = PACKAGE.rsplit(".", node.level - 1)[0]
                base = f"{parent}.{base}" if base else parent
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        found |= set(names) & modules
    found.discard(_module(path))
    return found


def import_graph() -> dict[str, set[str]]:
    paths = sorted(FOLDER.glob("*.py"))
    modules = {_module(p) for p in paths}
    return {_module(p): imports_of(p, modules) for p in paths}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (its modules in import order, the first repeated at the end), or None."""
    state: dict[str, str] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = "open"
        stack.append(node)
        for child in sorted(graph[node]):
            if state.get(child) == "open":
                return stack[stack.index(child):] + [child]
            if child not in state and (cycle := visit(child)):
                return cycle
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_registration_modules_import_one_another_without_a_cycle():
    graph = import_graph()
    assert {"semmap.registration.base", "semmap.registration.registry", "semmap.registration.variants"} <= set(graph)
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_import_graph_sees_function_level_and_relative_imports(tmp_path):
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    module = tmp_path / "probe.py"
    module.write_text("def f():\n    from semmap.registration.variants import icp\n\n"
                      "if True:\n    from .online import Online\n")
    modules = {PACKAGE, f"{PACKAGE}.variants", f"{PACKAGE}.online", f"{PACKAGE}.base"}
    assert imports_of(module, modules) == {f"{PACKAGE}.variants", f"{PACKAGE}.online"}
    module.write_text("import semmap.registration.base\nfrom semmap.registration import online\n")
    assert imports_of(module, modules) == {f"{PACKAGE}.base", PACKAGE, f"{PACKAGE}.online"}


def test_only_the_registry_and_the_package_import_the_variants():
    graph = import_graph()
    variants = {f"{PACKAGE}.{name}" for name in ("variants", "multiway", "online")}
    for module in (f"{PACKAGE}.base", f"{PACKAGE}.settings", f"{PACKAGE}.clouds"):
        assert not graph[module] & variants, module
    assert not graph[f"{PACKAGE}.settings"], "settings imports nothing of the package"
