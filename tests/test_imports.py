"""``semmap``'s modules import one another without a cycle, function-level imports included, the detectors
reach into no earlier stage's modules (they get their data from the frames and the map), the sources and the
detectors import no evaluation module (what they share with it lives below them all), and no stage imports the
training package (it sits above them)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import semmap

ROOT = Path(semmap.__file__).parent


def module_name(path: Path, root: Path = ROOT) -> str:
    """The dotted name of the module at ``path`` (a package is its ``__init__``)."""
    parts = [root.name, *path.relative_to(root).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, name: str, modules: set[str]) -> set[str]:
    """The modules of ``modules`` that the module ``name`` at ``path`` imports anywhere in its code (top level,
    functions, any block).

    ``from p import x`` imports the package ``p`` (its ``__init__``) and, if ``x`` is one, the module ``p.x``;
    ``from p.x import y`` and ``import p.x`` import ``p.x`` (Python runs the packages' ``__init__`` first for
    any of their modules, which is no cycle of the modules'). Relative imports resolve against the module's
    package.
    """
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{parent}.{base}" if base else parent
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        found |= set(names) & modules
    found.discard(name)
    return found


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Every module under ``root`` -> the modules under it that it imports."""
    paths = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    return {name: imports_of(path, name, set(paths)) for name, path in paths.items()}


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


def test_the_package_imports_without_a_cycle():
    graph = import_graph()
    assert {"semmap.detection.base", "semmap.detection.registry", "semmap.sources", "semmap.pipeline",
            "semmap.registration.registry", "semmap.registration.variants", "semmap.registration.online"} <= set(graph)
    cycle = find_cycle(graph)
    assert cycle is None, " -> ".join(cycle)


def test_the_import_graph_sees_function_level_relative_and_nested_imports(tmp_path):
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    for name in ("__init__.py", "base.py", "sub/__init__.py", "sub/leaf.py"):
        (root / name).write_text("")
    (root / "sub" / "leaf.py").write_text("def f():\n    from pkg.base import x\n\nif True:\n    from .. import base\n")
    (root / "base.py").write_text("import pkg.sub.leaf\nfrom .sub import leaf\n")
    graph = import_graph(root)
    assert graph["pkg.sub.leaf"] == {"pkg", "pkg.base"}
    assert graph["pkg.base"] == {"pkg.sub", "pkg.sub.leaf"}
    assert find_cycle(graph) == ["pkg.base", "pkg.sub.leaf", "pkg.base"]


def test_detection_reaches_into_no_earlier_stage():
    """Detectors and mask providers read the frames and the map they are given, never a source's, the map's or
    registration's modules."""
    graph = import_graph()
    earlier = ("semmap.sources", "semmap.mapping", "semmap.registration", "semmap.pipeline")
    for module, imported in graph.items():
        if module.startswith("semmap.detection"):
            reaches = sorted(m for m in imported if m.startswith(earlier))
            assert not reaches, f"{module} imports {reaches}"


def test_sources_and_detection_import_no_evaluation_module():
    """What a source or a detector shares with OMQ (box overlaps, the class lookup) lives in modules below the
    stages (``semmap.boxes``, ``semmap.io.benchbot``), so no stage reaches into the evaluation's internals."""
    graph = import_graph()
    for module, imported in graph.items():
        if module.startswith(("semmap.sources", "semmap.detection")):
            reaches = sorted(m for m in imported if m.startswith("semmap.evaluation"))
            assert not reaches, f"{module} imports {reaches}"


def test_only_the_registry_and_the_package_import_the_detectors():
    graph = import_graph()
    detectors = {f"semmap.detection.{name}" for name in ("oracle", "lift2d", "geometric", "bev", "votenet",
                                                         "ensemble")}
    for module in ("semmap.detection.base", "semmap.detection.priors", "semmap.detection.classes",
                   "semmap.detection.fusion", "semmap.detection.calibration"):
        assert not graph[module] & detectors, module
    importers = {m for m, imported in graph.items() if m.startswith("semmap.detection") and imported & detectors}
    assert importers <= {"semmap.detection.registry", "semmap.detection.votenet"}, importers   # votenet uses bev's


def test_no_stage_imports_the_training_package():
    """``semmap.training`` holds what the training scripts share; the pipeline never depends on it."""
    graph = import_graph()
    assert {"semmap.training.rooms", "semmap.training.bev"} <= set(graph)
    for module, imported in graph.items():
        if not module.startswith("semmap.training"):
            reaches = sorted(m for m in imported if m.startswith("semmap.training"))
            assert not reaches, f"{module} imports {reaches}"


@pytest.mark.parametrize("code", [
    "import semmap.detection",
    "import semmap.evaluation, semmap.evaluation.omq",
    "import semmap.cli",
    "import semmap.pipeline",
    "from semmap.detection import DetectorConfig, make_detector, model_files\n"
    "make_detector(DetectorConfig(name='lift2d')); model_files('geometric')",
])
def test_torch_loads_only_when_a_learned_detector_is_looked_up(code):
    """The registry imports a detector's module when it is looked up, so evaluation, the command line and a run
    without a learned detector never pay for PyTorch."""
    check = "import sys\n{}\nassert 'torch' not in sys.modules, sorted(m for m in sys.modules if 'torch' in m)[:5]"
    subprocess.run([sys.executable, "-c", check.format(code)], check=True)


def test_looking_up_a_learned_detector_loads_torch():
    """The check above is live: the same subprocess sees PyTorch once ``bev`` is looked up."""
    code = ("import sys\nfrom semmap.detection import detector_class\n"
            "detector_class('bev')\nassert 'torch' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
