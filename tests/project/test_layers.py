"""The package's layers and their one import direction, checked over every module (issue: the house in layers).

Imports are read from the source (module level and inside functions alike), so a lazy import against the
flow fails here as a top-level one would. Layers, lowest first: the shared base (resmpc.errors,
resmpc.progress, resmpc.capi) <- offline <- codegen <- runtime.control <- runtime.sim <- runtime.studies <- the facade
(resmpc/__init__.py) <- runtime.cli. A module may import its own layer and lower ones only, and nothing
imports the command line.
"""
from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = {"resmpc": "resmpc", "resmpc.offline": "offline", "resmpc.codegen": "codegen", "resmpc.runtime": "runtime"}
LAYERS = ("resmpc.errors", "resmpc.checks", "resmpc.progress", "resmpc.capi", "resmpc.offline", "resmpc.codegen", "resmpc.runtime.control",
          "resmpc.runtime.sim", "resmpc.runtime.studies", "resmpc", "resmpc.runtime.cli")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in PACKAGES.items():
        for f in sorted((REPO / folder).rglob("*.py")):
            parts = [p for p in f.relative_to(REPO / folder).with_suffix("").parts if p != "__init__"]
            name = ".".join([pkg, *parts])
            if pkg == "resmpc" and parts and parts[0] in ("offline", "codegen", "runtime"):
                continue
            mods[name] = f
    return mods


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The package modules `name` imports anywhere in its source (relative imports resolved)."""
    tree = ast.parse(path.read_text(), str(path))
    base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("resmpc"))
        elif isinstance(node, ast.ImportFrom):
            mod = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else [])) \
                if node.level else (node.module or "")
            if mod.startswith("resmpc"):
                for a in node.names:
                    out.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod)
    return {m for m in out if m in MODULES and m != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def layer(name: str) -> int:
    """Index in LAYERS of the most specific layer that contains the module."""
    best, idx = -1, -1
    for i, lay in enumerate(LAYERS):
        if (name == lay or name.startswith(lay + ".")) and len(lay) > best:
            best, idx = len(lay), i
    assert idx >= 0, name
    return idx


def test_every_module_is_in_a_layer():
    assert len(MODULES) > 60
    for name in MODULES:
        layer(name)


def test_imports_follow_the_layers():
    bad = [f"{a} ({LAYERS[layer(a)]}) imports {b} ({LAYERS[layer(b)]})"
           for a, deps in GRAPH.items() for b in sorted(deps) if layer(b) > layer(a)]
    assert not bad, "\n".join(bad)


def test_nothing_outside_the_command_line_imports_it():
    bad = [f"{a} imports {b}" for a, deps in GRAPH.items() for b in deps
           if layer(b) == LAYERS.index("resmpc.runtime.cli") and layer(a) != layer(b)]
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    # the package itself (resmpc/__init__.py) is the facade: every import of a submodule runs it, but
    # that is Python's loading order, not an edge, so only explicit imports count
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for d in sorted(GRAPH[n]):
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(GRAPH):
        if n not in state:
            visit(n)


def test_no_private_cross_imports():
    bad = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("resmpc") and node.level == 0:
                bad += [f"{name}: from {node.module} import {a.name}" for a in node.names
                        if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, "\n".join(bad)


@pytest.fixture(scope="module")
def di_lib(di_sets_path, tmp_path_factory):
    import cbuild
    return di_sets_path, cbuild.build(di_sets_path, tmp_path_factory.mktemp("c_di_layers")).so


@pytest.mark.c
def test_the_controller_layer_loads_and_steps_without_casadi_or_the_simulator(di_lib):
    """A compiled controller stepped with casadi, the simulation layer and codegen blocked from import."""
    sets_path, lib = di_lib
    code = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "casadi" or name.startswith(("resmpc.runtime.sim", "resmpc.runtime.studies", "resmpc.codegen",
                                                 "resmpc.runtime.cli")):
            raise ImportError("blocked: " + name)
sys.meta_path.insert(0, Block())
import numpy as np
import resmpc
sets = resmpc.load_sets({str(sets_path)!r})
ctl = resmpc.load_controller(sets, {str(lib)!r}, mode="detector")
ctl.reset()
y = np.zeros(sets.n)
r = ctl.step(y, None, np.zeros(sets.m), None)
assert np.all(np.isfinite(r.u)), r
bad = [m for m in sys.modules if m == "casadi" or m.startswith(("resmpc.runtime.sim", "resmpc.codegen"))]
assert not bad, bad
print("OK", r.status)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.startswith("OK"), p.stdout + p.stderr


# ------------------------------------------------------------------ one place runs CMake
CMAKE_OWNER = "codegen/build.py"     # resmpc.codegen.build: configure, build, install of every CMake project
_SHELL_CMAKE = re.compile(r"(?:^|&&|\|\||;)\s*cmake\s+-", re.M)


def _is_cmake_arg(node) -> bool:
    """An element after "cmake" in a list that makes it a command: an option ("-S", f"-D...") or any
    non-literal (a path, *args); a plain word ("ctest", "gcc") is a list of tool names, not a command."""
    if isinstance(node, ast.Constant):
        return isinstance(node.value, str) and node.value.startswith("-")
    if isinstance(node, ast.JoinedStr):
        first = node.values[0] if node.values else None
        return not (isinstance(first, ast.Constant) and not str(first.value).startswith("-"))
    return True


def _cmake_calls(source: str, name: str = "<source>") -> list[int]:
    """Lines of a Python source that run CMake: "cmake" in a list / tuple followed by an argument of it (or
    alone in a list), or a string (not a docstring) holding a shell command `cmake -...` at its start or
    after &&, ||, ;. Comments are not in the AST; setup.py's folder copies (`out / "cmake"`) are no list."""
    tree = ast.parse(source, name)
    skip = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    skip |= {id(v) for n in ast.walk(tree) if isinstance(n, ast.JoinedStr) for v in n.values}
    lines = set()
    for n in ast.walk(tree):
        if isinstance(n, (ast.List, ast.Tuple)):
            el = n.elts
            if any(isinstance(e, ast.Constant) and e.value == "cmake"
                   and ((i + 1 < len(el) and _is_cmake_arg(el[i + 1])) or (isinstance(n, ast.List) and len(el) == 1))
                   for i, e in enumerate(el)):
                lines.add(n.lineno)
        elif isinstance(n, ast.JoinedStr):
            if _SHELL_CMAKE.search("".join(v.value if isinstance(v, ast.Constant) else "{}" for v in n.values)):
                lines.add(n.lineno)
        elif isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in skip:
            if _SHELL_CMAKE.search(n.value):
                lines.add(n.lineno)
    return sorted(lines)


def test_the_cmake_call_check_sees_calls_and_not_tool_lists():
    """The check of test_only_the_build_module_runs_cmake on samples (CM stands for the tool's name, so that
    this file holds no call itself)."""
    calls = ['run(["CM", "-S", src, "-B", b])', 'subprocess.run(["nice", "-n", "10", "CM", "--build", b])',
             'run(["CM", *args])', 'run(["CM"] + args)', 'run(("CM", str(b)))',
             'run(["bash", "-c", f"CM -S {p} -B {b} && CM --build {b}"])', 'os.system("CM --build b")',
             'run(["bash", "-c", "make x && CM -P y.cmake"])']
    for c in calls:
        assert _cmake_calls(c.replace("CM", "cmake")) == [1], c
    fine = ['for t in ("CM", "ctest", "gcc"):\n    pass', 'TOOLS = ("make", "CM")', 'shutil.which("CM")',
            '(out / "CM").mkdir()', '# run(["CM", "--build", b])', 'def f():\n    """CM --install P"""',
            'help = "then CM --install into PREFIX"', 'CHAIN = """\nt["CM --install (build.install)"] = 1\n"""']
    for c in fine:
        assert _cmake_calls(c.replace("CM", "cmake")) == [], c


def test_only_the_build_module_runs_cmake():
    """codegen/build.py is the one place of the repository's Python that invokes CMake (issue: the house in
    layers, item 3): every test, tool and bench builds through resmpc.codegen.build."""
    files = subprocess.run(["git", "ls-files", "-z", "*.py"], cwd=REPO, capture_output=True, check=True).stdout
    found = []
    for rel in sorted(filter(None, files.decode().split("\0"))):
        if rel == CMAKE_OWNER or not (REPO / rel).is_file():
            continue
        found += [f"{rel}:{line}" for line in _cmake_calls((REPO / rel).read_text(), rel)]
    assert not found, ("CMake is run outside resmpc.codegen.build (use its build / install / build_project / "
                       f"build_consumer): {found}")
