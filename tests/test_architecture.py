"""The packages' layers (docs/architecture.md): no import cycles, and imports only go down.

Imports are read from the source (every ``import`` statement, at module level or inside a function, so a
function-level import cannot hide a cycle); imports under ``if TYPE_CHECKING:`` are left out of the cycle
check, since they never run, but not out of the layer rules.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sb3_noisy_a3c", "robot_envs")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(tree: ast.Module, module: str, is_package: bool, with_type_checking: bool) -> set[str]:
    """Every module name an import statement of ``tree`` names (``from a import b`` names ``a`` and ``a.b``)."""
    hidden: set[int] = set()
    if not with_type_checking:
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                hidden.update(id(n) for n in ast.walk(node))
    names: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in hidden:
            continue
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative import: resolve against this module's package
                package = module.split(".") if is_package else module.split(".")[:-1]
                package = package[: len(package) - node.level + 1]
                base = ".".join([*package, base] if base else package)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def import_graph(with_type_checking: bool = False) -> dict[str, set[str]]:
    """Module -> the package modules it imports; a package's ``__init__`` importing its own children is no edge."""
    sources = {_module_name(path): path for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py"))}
    graph = {}
    for module, path in sources.items():
        names = _imported(ast.parse(path.read_text()), module, path.name == "__init__.py", with_type_checking)
        graph[module] = {n for n in names if n in sources and n != module and not n.startswith(module + ".")}
    return graph


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    todo = list(graph[start])
    while todo:
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            todo.extend(graph[module])
    return seen


def test_graph_reads_the_packages() -> None:
    graph = import_graph()
    assert "sb3_noisy_a3c.a3c.a3c" in graph and "robot_envs.scene" in graph
    # the reader sees real edges (a check over an empty graph would pass on anything)
    assert "sb3_noisy_a3c.policies" in _reachable(graph, "sb3_noisy_a3c.a3c.a3c")


def test_no_import_cycles() -> None:
    graph = import_graph()
    cycles = sorted(m for m in graph if m in _reachable(graph, m))
    assert not cycles, f"modules that import themselves back through others: {cycles}"


def _violations(prefix: str, forbidden: tuple[str, ...]) -> list[str]:
    graph = import_graph(with_type_checking=True)
    return sorted(
        f"{module} -> {target}"
        for module, targets in graph.items()
        if module == prefix or module.startswith(prefix + ".")
        for target in targets
        if any(target == f or target.startswith(f + ".") for f in forbidden)
    )


@pytest.mark.parametrize(
    ("layer", "forbidden"),
    [
        # the parallel learners serve any algorithm through their Protocol
        (
            "sb3_noisy_a3c.parallel",
            (
                "sb3_noisy_a3c.a3c",
                "sb3_noisy_a3c.ppo",
                "sb3_noisy_a3c.recurrent_ppo",
                "sb3_noisy_a3c.policies",
                "sb3_noisy_a3c.experiments",
            ),
        ),
        # common/ is used by every layer and uses none of them
        (
            "sb3_noisy_a3c.common",
            (
                "sb3_noisy_a3c.a3c",
                "sb3_noisy_a3c.ppo",
                "sb3_noisy_a3c.recurrent_ppo",
                "sb3_noisy_a3c.parallel",
                "sb3_noisy_a3c.policies",
                "sb3_noisy_a3c.presets",
                "sb3_noisy_a3c.experiments",
                "sb3_noisy_a3c.report",
                "sb3_noisy_a3c.cli",
                "sb3_noisy_a3c.zoo",
            ),
        ),
        # the layers themselves know nothing of policies or algorithms
        (
            "sb3_noisy_a3c.noisy",
            ("sb3_noisy_a3c.policies", "sb3_noisy_a3c.a3c", "sb3_noisy_a3c.ppo", "sb3_noisy_a3c.recurrent_ppo"),
        ),
        # the pose pipeline is pure geometry and image processing: the scene hands it a camera
        ("robot_envs.perception", ("robot_envs.scene", "robot_envs.episode", "robot_envs.gym_env")),
        # the controllers are pure logic: the episode drives them, they know no simulator
        ("robot_envs.control", ("robot_envs.scene", "robot_envs.episode", "robot_envs.gym_env", "robot_envs.perception")),
    ],
)
def test_layers_import_only_downwards(layer: str, forbidden: tuple[str, ...]) -> None:
    assert _violations(layer, forbidden) == []


def test_packages_stay_in_their_rooms() -> None:
    graph = import_graph(with_type_checking=True)
    # module names outside the two packages are not in the graph: read them from the sources directly
    outside: list[str] = []
    for package, forbidden in (("sb3_noisy_a3c", ("robot_envs", "benchmarks")), ("robot_envs", ("benchmarks",))):
        for path in sorted((ROOT / package).rglob("*.py")):
            module = _module_name(path)
            names = _imported(ast.parse(path.read_text()), module, path.name == "__init__.py", True)
            outside += [f"{module} -> {n}" for n in names if n.split(".")[0] in forbidden]
    assert graph and outside == []


def long_functions(folder: str, limit: int) -> list[str]:
    """Every function (nested ones and methods too) of ``folder``'s sources longer than ``limit`` lines, docstring
    included (``end_lineno - lineno + 1``, decorators left out), as ``LINES path:line name``."""
    found = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = (node.end_lineno or node.lineno) - node.lineno + 1
                if lines > limit:
                    found.append(f"{lines} {path.relative_to(ROOT)}:{node.lineno} {node.name}")
    return found


@pytest.mark.parametrize(
    ("folder", "limit"),
    [
        pytest.param("sb3_noisy_a3c", 80, id="sb3_noisy_a3c-80"),
        # robot_envs and benchmarks are being brought under their limits: these two list what is left
        pytest.param("robot_envs", 80, id="robot_envs-80"),
        pytest.param("benchmarks", 100, id="benchmarks-100"),
    ],
)
def test_functions_stay_short(folder: str, limit: int) -> None:
    assert (ROOT / folder).is_dir()
    offenders = long_functions(folder, limit)
    assert not offenders, f"functions of {folder}/ over {limit} lines (split them by concern):\n" + "\n".join(offenders)


def test_long_functions_reads_the_sources() -> None:
    # a reader that sees no function would pass any limit: the package has functions of several lines
    assert long_functions("sb3_noisy_a3c", 5)
