"""The package's shape: no import cycle (imports inside functions counted), the Python API imported only by the
command layer, a motion core without Mitsuba, one copy of each helper."""

import ast
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import ROOT

PKG = ROOT / "shakehead"
#: the command layer: the command lines and the package's own lazy API; nothing below them imports shakehead.api
COMMAND_LAYER = {"shakehead", "shakehead.__main__", "shakehead.render.__main__", "shakehead.diff.__main__",
                 "shakehead.bench.__main__", "shakehead.review.__main__", "shakehead.spline"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.Module):
    """Every import statement of a module that can run: at module level, in classes and in functions
    alike (an import inside a function is an edge of the graph as much as one at the top), but not
    under ``if TYPE_CHECKING``."""
    todo = list(tree.body)
    while todo:
        node = todo.pop(0)
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If) and _is_type_checking(node.test):
            todo += node.orelse
        else:
            todo += [c for c in ast.iter_child_nodes(node) if isinstance(c, (ast.stmt, ast.excepthandler))]


def imports_of(name: str) -> set[str]:
    """The shakehead modules that importing ``name`` needs imported (or importing) first.

    ``import a.b.c`` and ``from a.b.c import x`` import a, a.b and a.b.c; x too if it is a
    module, else x is a name of a.b.c, which must have run. The packages above ``name`` are
    always being imported already when it runs: they count only when a name (not a module)
    is taken from them.
    """
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    ancestors = {".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)}
    out = set()

    def chain(dotted: str) -> None:
        parts = dotted.split(".")
        for k in range(1, len(parts) + 1):
            prefix = ".".join(parts[:k])
            if prefix in MODULES and prefix != name and prefix not in ancestors:
                out.add(prefix)

    for node in _imports(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                chain(a.name)
            continue
        if node.level:
            base = package.split(".")
            base = base[:len(base) - node.level + 1]
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        chain(mod)
        for a in node.names:
            if f"{mod}.{a.name}" in MODULES:
                chain(f"{mod}.{a.name}")
            elif mod in MODULES:
                out.add(mod)  # a name defined in mod: mod must have run (an ancestor included)
    return out


def test_import_graph_is_read_right():
    graph = {n: imports_of(n) for n in MODULES}
    # from ..motion.rotation import EULER_ORDERS: the motion package, then its module
    assert {"shakehead.motion", "shakehead.motion.rotation"} <= graph["shakehead.scene.model"]
    # from . import checks, curve as curves, rotation: modules, not names of shakehead.motion
    assert {"shakehead.motion.checks", "shakehead.motion.curve"} <= graph["shakehead.motion.track"]
    assert "shakehead.motion" not in graph["shakehead.motion.track"]
    assert {"shakehead.scene.model", "shakehead.scene.parse"} <= graph["shakehead.scene"]
    assert "shakehead.scene.model" not in graph["shakehead.motion.curve"]  # under TYPE_CHECKING
    assert "shakehead.render.denoise" in graph["shakehead.render.pipeline"]  # inside a function: counted
    assert "shakehead.api" in graph["shakehead"]  # the package's lazy __getattr__


def test_only_the_command_layer_imports_the_api():
    importers = sorted(n for n in MODULES if "shakehead.api" in imports_of(n))
    assert set(importers) <= COMMAND_LAYER, f"below the command layer: {sorted(set(importers) - COMMAND_LAYER)}"


def test_no_import_cycle():
    graph = {n: imports_of(n) for n in MODULES}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                cycle = stack[stack.index(m):] + [m]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)


def test_motion_core_and_scene_never_import_mitsuba(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        sys.modules["mitsuba"] = None  # importing either now raises ImportError
        sys.modules["drjit"] = None
        from pathlib import Path
        import shakehead.scene, shakehead.motion.track, shakehead.motion.io, shakehead.motion.checks
        scene = shakehead.scene.load_scene(Path({str(ROOT / "scenes" / "shakehead.toml")!r}),
                                           {{"animation.frames_per_key": 4}})
        track = shakehead.motion.track.build_track(scene.name, scene.animation, scene.render.seed)
        problems = shakehead.motion.checks.check(track)
        shakehead.motion.io.write_track(track, Path(sys.argv[1]))
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("mitsuba", "drjit") and sys.modules[m])
        print(len(track), loaded)
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["16", "[]"]
    assert {p.name for p in tmp_path.iterdir()} == {"transforms.json", "euler.csv", "euler.png", "motion.png"}


# (what, a pattern that defines or computes it, the one module allowed to)
ONE_PLACE = [
    ("segment lookup", r"\bsearchsorted\(", "shakehead/motion/cubic.py"),
    ("cubic evaluation", r"6(\.0)? \* d\b", "shakehead/motion/cubic.py"),
    ("relative rotation vector", r"quaternion_conjugate\(", "shakehead/motion/rotation.py"),
    ("sha256 of JSON", r"\bsha256\(\s*json\.dumps", "shakehead/files.py"),
    ("Euler orders", r"EULER_ORDERS\s*=|\"(xyz|zyx)\",\s*\"", "shakehead/motion/rotation.py"),
    ("variant names", r"VARIANTS\s*=|\(\"auto\", \"scalar_rgb\"", "shakehead/scene/model.py"),
]


@pytest.mark.parametrize("what, pattern, home", ONE_PLACE, ids=[w for w, _, _ in ONE_PLACE])
def test_one_copy_of_each_helper(what, pattern, home):
    found = sorted(p.relative_to(ROOT).as_posix() for p in MODULES.values() if re.search(pattern, p.read_text()))
    assert found == [home], f"{what}: {found}"


@pytest.mark.parametrize("name, home", [("segment_index", "shakehead.motion.cubic"),
                                        ("evaluate", "shakehead.motion.cubic"),
                                        ("relative_rotvec", "shakehead.motion.rotation"),
                                        ("json_digest", "shakehead.files")])
def test_helpers_are_defined_once(name, home):
    def defines(path):
        return any(isinstance(d, ast.FunctionDef) and d.name == name for d in ast.walk(ast.parse(path.read_text())))

    defined = sorted(n for n, p in MODULES.items() if defines(p))
    assert defined == [home]
