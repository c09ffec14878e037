"""examples/bring_your_own_plant.py (the README tutorial) runs end to end on the public face only:
new config -> offline -> codegen -> C build -> closed loop, the C and Python closed loops agree."""
from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import resmpc

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "bring_your_own_plant.py"
pytestmark = [pytest.mark.c, pytest.mark.slow]


def test_example_uses_only_the_public_face():
    tree = ast.parse(EXAMPLE.read_text())
    mods = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    mods |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not {m for m in mods if m and m.startswith("resmpc.")}, mods
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and getattr(n.value, "id", "") == "resmpc"}
    assert used and used <= set(resmpc.__all__), used - set(resmpc.__all__)
    for name in resmpc.__all__:
        if name != "__version__":
            assert getattr(resmpc, name).__doc__, name


def test_example_runs(tmp_path):
    p = subprocess.run([sys.executable, str(EXAMPLE), "--out", str(tmp_path / "ex"), "--runs", "2"],
                       capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-4000:]
    m = re.search(r"C mean cost (\S+), Python (\S+), violations (\d+)", p.stdout)
    assert m, p.stdout
    c, py = float(m.group(1)), float(m.group(2))
    assert abs(c - py) <= 1e-6 * (1 + abs(py)) and int(m.group(3)) == 0
    assert re.search(r"offline: (\d+) of \1 grid points certified|offline: [1-9]\d* of", p.stdout)
    assert (tmp_path / "ex" / "gen" / "resmpc_codegen.json").is_file()
