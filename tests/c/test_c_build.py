"""Generated C controller: codegen determinism, build, ctest, symbols, install + find_package.

The library is built once per session from the ACC fixture sets (tests/cbuild.py),
with RESMPC_WITH_DF=OFF so these tests do not depend on the disturbance-feedback
solver being present.
"""
from __future__ import annotations

import json
import random
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cbuild
from resmpc.offline.artifact import seal
from resmpc.codegen import build
from resmpc.codegen.core_tables import CORE_FILES, CodegenError, core_files
from resmpc.codegen.generate import FIXED_SOURCES, banner_for, fixed_c_dir
from resmpc.codegen.tables import TableError, c_double
from resmpc.codegen.writer import MANIFEST_NAME, check_manifest, read_manifest

pytestmark = [pytest.mark.c, pytest.mark.slow]

# what a core-only `resmpc codegen` writes besides its manifest
GENERATED_FILES = (*CORE_FILES, "resmpc_prefix.h", "resmpc_status.h")

REPO = cbuild.REPO


# --------------------------------------------------------------------------- literals


def test_c_double_round_trips():
    rng = random.Random(7)
    vals = [0.1, 1.0 / 3.0, -2.5e-310, 5e-324, 1.7976931348623157e308, 123456789.0, -0.0, 0.0, 1e22, 1e-7]
    vals += [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0] for _ in range(2000)]
    for v in vals:
        if not np.isfinite(v):
            continue
        s = c_double(v)
        assert float(s) == v and str(np.copysign(1, float(s))) == str(np.copysign(1, v)), (v, s)
        assert any(ch in s for ch in ".e"), s          # reads as a double literal in C
    for bad in (float("nan"), float("inf")):
        with pytest.raises(TableError):
            c_double(bad)


# --------------------------------------------------------------------------- codegen


def test_codegen_deterministic_and_matches_committed(acc, acc_sets_path, cacc):
    import hashlib
    sha = hashlib.sha256(Path(acc_sets_path).read_bytes()).hexdigest()
    files, _ = core_files(acc, banner_for(acc, sha))
    files2, _ = core_files(acc, banner_for(acc, sha))
    assert files == files2
    for name in GENERATED_FILES:
        text = (cacc.gen / name).read_text()
        if name in files:
            assert text == files[name]
        assert "/tmp" not in text and str(REPO) not in text
    assert check_manifest(cacc.gen) == []
    # (c) the committed generated_c/ is byte-identical to a fresh generation from the same config
    committed = REPO / "generated_c"
    diff = [n for n in GENERATED_FILES
            if not (committed / n).is_file() or (committed / n).read_bytes() != (cacc.gen / n).read_bytes()]
    assert not diff, (f"generated_c/ differs from `resmpc codegen` of configs/acc.toml for {diff}; "
                      "regenerate: make codegen")
    # (d) the committed manifest pins every generated file by sha256 (also those not committed), and the
    # core files' hashes are those of this fresh generation
    assert check_manifest(committed) == [], "generated_c/ does not match its resmpc_codegen.json: make codegen"
    pinned = read_manifest(committed)["files"]
    assert {n: pinned.get(n) for n in GENERATED_FILES} == {n: read_manifest(cacc.gen)["files"][n] for n in GENERATED_FILES}


def _no_certified_sets(di_sets_path: Path, out: Path) -> Path:
    doc = json.loads(Path(di_sets_path).read_text())
    for p in doc["points"]:
        p["certified"], p["reason"] = False, "empty set"
    doc["certified"] = []
    out.write_text(json.dumps(seal(doc)))
    return out


def test_codegen_no_certified_point_exit_2(di_sets_path, tmp_path):
    sets = _no_certified_sets(di_sets_path, tmp_path / "sets.json")
    out = tmp_path / "gen"
    out.mkdir()
    (out / "resmpc.h").write_text("old contents\n")
    (out / "keep.txt").write_text("x\n")
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    assert "sets" not in before and MANIFEST_NAME not in before
    r = subprocess.run([sys.executable, "-m", "resmpc.runtime.cli", "codegen", "--sets", str(sets), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "no grid point" in r.stderr and "certified" in r.stderr
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen", "sets.json"]    # no temp dir left behind
    from resmpc.offline.artifact import load_sets
    with pytest.raises(CodegenError):
        core_files(load_sets(sets), banner_for(load_sets(sets), None))


def test_codegen_keeps_foreign_files_and_mtimes(di_sets_path, tmp_path):
    from resmpc.codegen.generate import generate_c
    out = tmp_path / "gen"
    generate_c(di_sets_path, out, feedback=())
    (out / "resmpc_df.h").write_text("/* the DF solver's */\n")
    m0 = {n: (out / n).stat().st_mtime_ns for n in GENERATED_FILES}
    generate_c(di_sets_path, out, feedback=())
    assert (out / "resmpc_df.h").read_text() == "/* the DF solver's */\n"
    assert {n: (out / n).stat().st_mtime_ns for n in GENERATED_FILES} == m0
    # files a previous run wrote and this one does not are removed (here: an old name planted in the manifest)
    man = json.loads((out / MANIFEST_NAME).read_text())
    man["files"]["resmpc_old_table.c"] = "0" * 64
    (out / MANIFEST_NAME).write_text(json.dumps(man))
    (out / "resmpc_old_table.c").write_text("/* stale */\n")
    generate_c(di_sets_path, out, feedback=())
    assert not (out / "resmpc_old_table.c").exists() and (out / "resmpc_df.h").exists()
    assert check_manifest(out) == []


def test_codegen_cli_options(di_sets_path, tmp_path):
    """--prefix is validated; an unknown --feedback word is an error (exit 2, nothing written)."""
    for extra, msg in ((["--prefix", "Bad-Name"], "prefix"), (["--feedback", "full,nope"], "feedback")):
        out = tmp_path / f"g_{msg}"
        r = subprocess.run([sys.executable, "-m", "resmpc.runtime.cli", "codegen", "--sets", str(di_sets_path),
                            "--out", str(out), *extra], capture_output=True, text=True)
        assert r.returncode == 2 and msg in r.stderr, r.stderr
        assert not out.exists()


def test_other_configs_compile_strict(di_sets_path, bj_sets_path, tmp_path):
    """The generator is generic: the small configs give C that compiles with the strict flags."""
    cbuild.need_toolchain()
    from resmpc.codegen.generate import generate_c
    for k, sp in enumerate((di_sets_path, bj_sets_path)):
        gen = tmp_path / f"g{k}"
        generate_c(sp, gen, feedback=())
        for src in (gen / "resmpc_data.c", *(fixed_c_dir() / f for f in FIXED_SOURCES)):
            cbuild.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-I", gen,
                        "-I", fixed_c_dir(), "-c", src, "-o", tmp_path / f"{k}_{src.name}.o"])


# --------------------------------------------------------------------------- build products


def test_ctest_passes(cacc):
    r = cbuild.run(["ctest", "--output-on-failure"], cwd=cacc.build)
    assert "100% tests passed" in r.stdout
    assert "resmpc_ctest_mockdf" in r.stdout


FORBIDDEN = ("malloc", "calloc", "realloc", "free", "printf", "fprintf", "sprintf", "snprintf", "puts", "putchar",
             "fopen", "fwrite", "fputs", "stdout", "stderr", "abort", "exit")


def test_objects_reference_no_heap_or_stdio(cacc):
    objs = sorted((cacc.build / "CMakeFiles" / "resmpc_static.dir").rglob("*.o"))
    assert {o.name.split(".")[0] for o in objs} == {"resmpc_data", "resmpc_clip", "resmpc_step", "resmpc_control",
                                                    "resmpc_detector", "resmpc_layout"}
    defined, undefined = set(), set()
    for o in objs:
        out = subprocess.run(["nm", "-P", str(o)], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) >= 2:
                (undefined if parts[1] == "U" else defined).add(parts[0])
    bad = sorted(s for s in undefined if any(s == f or s.startswith(f + "@") or s.lstrip("_") == f for f in FORBIDDEN))
    assert not bad, bad
    # whitelist: only our own symbols, libm's sqrt (the detector's Cholesky) and the DF solver's
    # entry point when built with it
    foreign = sorted(undefined - defined - {"resmpc_df_solve", "_GLOBAL_OFFSET_TABLE_", "sqrt"})
    assert not foreign, f"unexpected external symbols: {foreign}"


def test_install_and_find_package(cacc, tmp_path):
    prefix = tmp_path / "prefix"
    build.install(cacc.build, prefix)
    for rel in ("lib/libresmpc.a", "lib/libresmpc.so", "include/resmpc/resmpc.h", "include/resmpc/resmpc_data.h",
                "include/resmpc/resmpc_config.h", "include/resmpc/resmpc_status.h", "include/resmpc/resmpc_prefix.h",
                "lib/cmake/resmpc/resmpcConfig.cmake", "lib/cmake/resmpc/resmpcConfigVersion.cmake",
                "lib/cmake/resmpc/resmpcTargets.cmake"):
        assert (prefix / rel).exists(), rel
    proj = tmp_path / "consumer"
    proj.mkdir()
    (proj / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.16)\nproject(consumer C)\n"
        "find_package(resmpc 0.1 REQUIRED)\n"
        "add_executable(consumer_static main.c)\ntarget_link_libraries(consumer_static PRIVATE resmpc::static)\n"
        "add_executable(consumer_shared main.c)\ntarget_link_libraries(consumer_shared PRIVATE resmpc::shared)\n"
        "add_executable(consumer_default main.c)\ntarget_link_libraries(consumer_default PRIVATE resmpc::resmpc)\n")
    (proj / "main.c").write_text(r"""
#include <stdio.h>
#include "resmpc.h"
#include "resmpc_data.h"
int main(void)
{
    double x0[RESMPC_NX] = {0};
    resmpc_step_result r;
    int q = 0;
    while (q < RESMPC_NQ && !resmpc_certified[q]) ++q;
    if (resmpc_step(q, x0, &r) != RESMPC_OK) return 1;
    printf("q=%d n_t=%d status=%s u0=%g\n", q, r.n_t, resmpc_status_name(r.status), r.u[0]);
    return 0;
}
""")
    bdir = build.build_consumer(proj, tmp_path / "consumer_build", prefix)
    for exe in ("consumer_static", "consumer_shared", "consumer_default"):
        r = cbuild.run([bdir / exe])
        assert "status=RESMPC_OK" in r.stdout, r.stdout


def test_flash_and_ram(cacc):
    """Sizes (reported, and bounded): all tables const (no .data/.bss)."""
    r = subprocess.run(["size", "-A", str(cacc.a)], capture_output=True, text=True)
    assert r.returncode == 0, f"size failed: {r.stderr}"
    sec = {}
    for line in r.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sec[parts[0]] = sec.get(parts[0], 0) + int(parts[1])
    assert sec.get(".data", 0) == 0 and sec.get(".bss", 0) == 0, sec
    tb = cacc.info["table_bytes"]["total"]
    assert tb == sum(n for n in cacc.info["rows"].values()) * 8 * (cacc.info["n"] + 5) + 8 * 8 * 9
    assert sec.get(".rodata", 0) >= tb
