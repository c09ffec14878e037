"""cppcheck over the fixed C (codegen/c/*.c): zero findings of the enabled checks.

Enabled: cppcheck's default error checks plus --enable=warning,style,performance,portability (C99),
for two configurations: the committed ACC data with the fixed-feedback module (RESMPC_WITH_FF=1, N = 5,
3 states) and the double integrator without it (N_t = 1 only, 2 states). missingIncludeSystem is the only
suppression (system headers are not analysed). cppcheck comes from Debian (`make setup`).
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from resmpc.codegen.generate import fixed_c_dir, generate_c

pytestmark = [pytest.mark.c]
REPO = Path(__file__).resolve().parents[2]
CHECKS = ["--enable=warning,style,performance,portability", "--std=c99", "--error-exitcode=1", "--quiet",
          "--suppress=missingIncludeSystem"]


def _cppcheck(gen: Path, defines: list[str], extra_inc=()) -> subprocess.CompletedProcess:
    if shutil.which("cppcheck") is None:
        pytest.fail("cppcheck not available: install it (Debian: cppcheck; `make setup` does)")
    srcs = sorted(fixed_c_dir().glob("*.c"))
    if "-DRESMPC_WITH_FF=0" in defines:
        srcs = [s for s in srcs if not s.name.startswith("resmpc_ff")]
    cmd = ["cppcheck", *CHECKS, *defines, "-I", str(gen), "-I", str(fixed_c_dir()),
           *[f"-I{d}" for d in extra_inc], *map(str, srcs)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_cppcheck_acc_with_fixed_feedback():
    daqp = sorted((REPO / "build" / "daqp_sdist").glob("daqp-*/csrc/include"))
    if not daqp:
        pytest.fail("DAQP sources missing: run `make setup` (make daqp)")
    r = _cppcheck(REPO / "generated_c", ["-DRESMPC_WITH_DF=0", "-DRESMPC_WITH_FF=1"], [daqp[0]])
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr[-4000:]


def test_cppcheck_double_integrator_n1(di_sets_path, tmp_path):
    gen = tmp_path / "gen"
    generate_c(di_sets_path, gen, feedback=())
    r = _cppcheck(gen, ["-DRESMPC_WITH_DF=0", "-DRESMPC_WITH_FF=0"])
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr[-4000:]


def test_cppcheck_finds_a_planted_defect(di_sets_path, tmp_path):
    """The check can fail: an out-of-bounds write planted in a copy of resmpc_clip.c is reported."""
    gen = tmp_path / "gen"
    generate_c(di_sets_path, gen, feedback=())
    bad = tmp_path / "resmpc_bad.c"
    bad.write_text('#include "resmpc_data.h"\nint resmpc_bad(void);\n'
                   'int resmpc_bad(void)\n{\n    double a[RESMPC_NX];\n    a[RESMPC_NX] = 0.0;\n    return (int)a[0];\n}\n')
    r = subprocess.run(["cppcheck", *CHECKS, "-I", str(gen), "-I", str(fixed_c_dir()), str(bad)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "arrayIndexOutOfBounds" in r.stderr, r.stderr
