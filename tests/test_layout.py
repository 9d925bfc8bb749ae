"""The package's layout keeps its rules (issue 12): dependencies point one way, modules and
functions stay small, private names stay home, and every documented public name imports.

The import graph counts every import of an orbitnet module anywhere in a file, inside functions
too: a function-local import that climbs back up is still a cycle, only a later one.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "orbitnet"
MAX_MODULE_LINES = 700
MAX_FUNCTION_LINES = 80


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _sources() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


SOURCES = _sources()


def _resolve(module: str, is_package: bool, node: ast.ImportFrom | ast.Import) -> list[tuple[str, list[str]]]:
    """(imported module, names taken from it) for one import statement."""
    if isinstance(node, ast.Import):
        return [(alias.name, []) for alias in node.names]
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    names = [alias.name for alias in node.names]
    out = [(target, names)]
    # `from pkg import sub` imports the submodule pkg.sub when there is one.
    out += [(f"{target}.{n}", []) for n in names if f"{target}.{n}" in SOURCES]
    return out


def _imports(module: str) -> list[tuple[str, list[str], int]]:
    path = SOURCES[module]
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for target, names in _resolve(module, path.name == "__init__.py", node):
                if target == "orbitnet" or target.startswith("orbitnet."):
                    found.append((target, names, node.lineno))
    return found


def import_graph() -> dict[str, set[str]]:
    """Edges between orbitnet's modules (the compiled ``orbitnet._render`` is a leaf)."""
    graph = {}
    for module in SOURCES:
        graph[module] = {t for t, _, _ in _imports(module) if t in SOURCES and t != module}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _is_package_init_edge(a: str, b: str) -> bool:
    """A package's ``__init__`` re-exporting its own submodule (orbitnet.train -> orbitnet.train.loop)."""
    return b.startswith(a + ".") and SOURCES[a].name == "__init__.py"


def test_no_import_cycles():
    graph = {
        a: {b for b in bs if not _is_package_init_edge(a, b) and not _is_package_init_edge(b, a)}
        for a, bs in import_graph().items()
    }
    # The package root only re-exports lazily; it is not part of the layers.
    graph = {a: bs - {"orbitnet"} for a, bs in graph.items()}
    assert _cycles(graph) == []


@pytest.mark.parametrize(
    "low, high",
    [
        ("orbitnet.constants", "orbitnet"),
        ("orbitnet.io", "orbitnet"),
        ("orbitnet.model", "orbitnet.checkpoints"),
        ("orbitnet.checkpoints", "orbitnet.pose"),
        ("orbitnet.pose", "orbitnet.evaluate"),
        ("orbitnet.evaluate", "orbitnet.train"),
        ("orbitnet.train", "orbitnet.cli"),
    ],
)
def test_layers_point_one_way(low, high):
    """Nothing at a lower layer reaches a higher one, directly or through other modules."""
    graph = import_graph()
    reach, todo = set(), [m for m in SOURCES if m == low or m.startswith(low + ".")]
    while todo:
        m = todo.pop()
        for n in graph[m]:
            if n not in reach:
                reach.add(n)
                todo.append(n)
    climbing = sorted(m for m in reach if (m == high or m.startswith(high + ".")) and high != "orbitnet")
    if high == "orbitnet":  # the leaves import nothing of the package but other leaves
        climbing = sorted(m for m in reach if m not in ("orbitnet.constants", "orbitnet._version"))
    assert climbing == [], f"{low} reaches {climbing}"


@pytest.mark.parametrize("module", sorted(SOURCES))
def test_module_and_function_sizes(module):
    path = SOURCES[module]
    text = path.read_text()
    lines = len(text.splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.relative_to(PACKAGE.parent)}: {lines} lines (at most {MAX_MODULE_LINES})"
    long = [
        f"{node.name} ({node.end_lineno - node.lineno + 1} lines, line {node.lineno})"
        for node in ast.walk(ast.parse(text))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
        and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert long == [], f"{path.relative_to(PACKAGE.parent)}: functions over {MAX_FUNCTION_LINES} lines: {long}"


def test_private_names_stay_in_their_module():
    crossing = []
    for module in SOURCES:
        for target, names, line in _imports(module):
            private_module = any(
                part.startswith("_") and part not in ("__init__", "_version", "_render")
                for part in target.split(".")[1:]
            )
            # The compiled module is the package's own, imported by its wrappers (render, _tools).
            private = [n for n in names if n.startswith("_") and n not in ("__version__", "_render")]
            if private or private_module:
                crossing.append(f"{module}:{line} takes {private or target} from {target}")
    assert crossing == []


#: Names the README, docs/ and BENCHMARKS.md show: they keep working wherever code moves.
PUBLIC_NAMES = {
    "orbitnet": ["__version__", "Renderer", "RenderError", "PoseEstimator"],
    "orbitnet.render": [
        "Renderer",
        "RenderError",
        "RenderWarning",
        "MeshRef",
        "Lighting",
        "Deformation",
        "composite",
        "save_image",
        "unpremultiply",
        "seed_for_object",
        "list_egl_devices",
        "library_versions",
        "memory_limit",
        "import_helper_path",
    ],
    "orbitnet.pose": [
        "PoseEstimator",
        "compare_orbits",
        "orbit_metric",
        "directed_comparison",
        "orbit_distance",
        "fit_sinusoid",
        "parabolic_peak",
        "prepare_images",
        "load_model",
        "wrap_degrees",
        "wrap_azimuth",
        "OrbitComparison",
        "DEFAULT_MODEL",
        "CheckpointError",
        "ModelNotFoundError",
    ],
    "orbitnet.data": [
        "LiveOrbitData",
        "StaticOrbitData",
        "RealPairData",
        "BackgroundPool",
        "composite_batch",
        "find_meshes",
        "read_image",
        "read_rgb",
        "PAPER_ELEVATIONS",
    ],
    "orbitnet.static_data": ["StaticOrbitIndex"],
    "orbitnet.datasets": ["EPFLCars", "EPFLSequence", "Pascal3DCars", "average_viewpoint_precision"],
    "orbitnet.trigger": ["extract_trigger", "assemble_vehicle", "trigger_car_files"],
    "orbitnet.sources.torcs": ["extract_torcs", "torcs_car_files", "HELD_OUT_CARS"],
    "orbitnet.train": [
        "Trainer",
        "TrainConfig",
        "TrainResult",
        "TrainingError",
        "export_model",
        "load_checkpoint",
        "checkpoint_path",
        "init_distributed",
        "exit_distributed",
        "make_data",
        "PAPER_ELEVATIONS",
    ],
    "orbitnet.evaluate": [
        "evaluate_meshes",
        "evaluate_dataset",
        "evaluate_orbits",
        "format_reports",
        "pose_report",
        "angular_error",
        "render_reference",
        "REFERENCE_CAR_SEED",
    ],
    "orbitnet.model": ["OrbitNet", "OrbitNetConfig", "OrbitNetOutput", "orbit", "rotate", "rotation"],
    "orbitnet.losses": ["OrbitLoss"],
    "orbitnet.meshes": [
        "Mesh",
        "procedural_car",
        "procedural_cars",
        "cube",
        "tetrahedron",
        "sphere",
        "textured_quad",
        "builtin_mesh",
    ],
    "orbitnet.checkpoints": ["load_model", "load_checkpoint", "export_model", "read_file", "CheckpointError"],
    "orbitnet.io": ["read_image", "find_meshes", "atomic_write", "atomic_path", "to_uint8"],
    "orbitnet.constants": ["ORBIT_K", "PAPER_ELEVATIONS", "MESH_SUFFIXES", "IMAGE_SUFFIXES"],
    "orbitnet.cli": ["main"],
}


@pytest.mark.parametrize("module", sorted(PUBLIC_NAMES))
def test_public_names_import(module):
    m = importlib.import_module(module)
    missing = [n for n in PUBLIC_NAMES[module] if not hasattr(m, n)]
    assert missing == []


def test_the_compiled_module_matches_its_stub():
    render = importlib.import_module("orbitnet._render")
    stub = ast.parse((PACKAGE / "_render.pyi").read_text())
    top = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert top == {n for n in dir(render) if not n.startswith("_")}
    renderer = next(n for n in stub.body if isinstance(n, ast.ClassDef) and n.name == "Renderer")
    methods = {n.name for n in renderer.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")}
    assert methods == {n for n in dir(render.Renderer) if not n.startswith("_")}
