"""Symbol prefix (`resmpc codegen --prefix NAME`): two controllers from different configs in one binary.

(a) ACC (prefix acc) and the double integrator (prefix di) are generated, their fixed C compiled
against each directory (strict flags) and linked with tests/c/two_ctl_main.c into one executable; both
controllers run and their resmpc_step inputs equal the Python reference's (horizon N_t = 1).
(b) every global symbol a prefixed library defines starts with the prefix (nm), so the map of
resmpc.capi.symbols misses nothing; (c) the ctypes binding loads a prefixed library by its prefix.
"""
from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

import cbuild
from resmpc.codegen.generate import FIXED_SOURCES, fixed_c_dir, generate_c
from resmpc.runtime.control.reference import ReferenceSolver

pytestmark = [pytest.mark.c]
REPO = cbuild.REPO
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2"]


def _objects(gen, work, tag, extra=()):
    objs = []
    for src in (gen / "resmpc_data.c", *(fixed_c_dir() / f for f in FIXED_SOURCES), *extra):
        o = work / f"{tag}_{src.stem}.o"
        cbuild.run(["cc", *STRICT, "-I", gen, "-I", fixed_c_dir(), "-c", src, "-o", o])
        objs.append(o)
    return objs


def _defined_globals(objs) -> set[str]:
    out = cbuild.run(["nm", "-g", "--defined-only", *objs]).stdout
    return {ln.split()[-1] for ln in out.splitlines() if len(ln.split()) == 3}


@pytest.mark.slow
def test_two_prefixed_controllers_in_one_binary(acc, di, acc_sets_path, di_sets_path, tmp_path):
    cbuild.need_toolchain()
    objs = []
    for name, sp in (("acc", acc_sets_path), ("di", di_sets_path)):
        gen = tmp_path / f"gen_{name}"
        generate_c(sp, gen, feedback=(), prefix=name)
        unit = tmp_path / f"{name}_unit.o"
        cbuild.run(["cc", *STRICT, f"-DRUN_NAME=run_{name}", "-I", gen, "-I", fixed_c_dir(), "-c",
                    REPO / "tests" / "c" / "two_ctl_unit.c", "-o", unit])
        own = _objects(gen, tmp_path, name)
        bad = sorted(s for s in _defined_globals(own) if not s.startswith(name + "_"))
        assert not bad, f"symbols outside the prefix {name}_: {bad}"
        objs += [*own, unit]
    exe = tmp_path / "two_controllers"
    cbuild.run(["cc", "-O2", REPO / "tests" / "c" / "two_ctl_main.c", *objs, "-lm", "-o", exe])
    out = cbuild.run([exe]).stdout
    rows = {m.group(1): m for m in re.finditer(r"^(\w+) nx=(\d+) rc=0 q=(\d+) status=(\w+) u=(\S+) u_control=(\S+)$",
                                                out, re.M)}
    assert set(rows) == {"acc", "di"}, out
    for name, sets in (("acc", acc), ("di", di)):
        m = rows[name]
        assert int(m.group(2)) == sets.n
        assert m.group(4) == "RESMPC_OK"
        q = int(m.group(3))
        x0 = 0.05 * np.asarray(sets.x_max, float)
        ref = ReferenceSolver(sets, horizons=[1]).solve(q, x0)
        assert ref.status == "ok" and ref.n_t == 1
        assert abs(float(m.group(5)) - float(ref.u[0])) <= 1e-9 * (1 + abs(ref.u[0])), (name, m.group(5), ref.u)


@pytest.mark.slow
def test_prefixed_library_through_the_binding(di, di_sets_path, tmp_path):
    """CMake names the library after the prefix (libdi.so); CLibrary(prefix='di') runs it, the default
    prefix finds none of its symbols."""
    cbuild.need_toolchain()
    gen, bdir = tmp_path / "gen", tmp_path / "build"
    generate_c(di_sets_path, gen, feedback=(), prefix="di")
    from resmpc.codegen import build
    build.build(gen, bdir, feedback=(), tests=False)              # DF OFF, FF OFF, no C unit tests
    so = bdir / "libdi.so"
    assert so.is_file() and not (bdir / "libresmpc.so").exists()
    syms = _defined_globals([bdir / "libdi.a"])
    assert syms and all(s.startswith("di_") for s in syms), sorted(s for s in syms if not s.startswith("di_"))
    from resmpc.runtime.control.cbinding import CLibrary
    lib = CLibrary(so, prefix="di")
    lib.check_sets(di)
    x0 = 0.05 * np.asarray(di.x_max, float)
    q = int(np.flatnonzero(lib.certified)[0])
    r = lib.step(q, x0)
    ref = ReferenceSolver(di, horizons=[1]).solve(q, x0)
    assert r.status == 0 and abs(r.u[0] - ref.u[0]) <= 1e-9 * (1 + abs(ref.u[0]))
    assert lib.status_name(r.status) == "RESMPC_OK"
    with pytest.raises(ValueError, match="prefix 'resmpc'"):
        CLibrary(so)
