"""Valgrind memcheck on the host C unit tests: no errors, no leaks (issue #6, robustness).

Builds the ECU profile (RESMPC_WITH_DF=OFF; RESMPC_WITH_FF=AUTO, i.e. with the fixed-feedback DAQP
horizons when `make daqp` has unpacked DAQP, as `make setup` does) of the committed generated_c/ with
-O2 -g into a temporary CMake build: the C unit tests resmpc_ctest and resmpc_ctest_mockdf (the
step/solve dispatch against the scripted DF solver of tests/c/mock_df.c); runs each under

    valgrind --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=all --show-leak-kinds=all

A machine without valgrind, cmake or a C compiler fails (never a silent skip): `make setup` installs them.
"""
from __future__ import annotations

import re
import shutil
import subprocess

import pytest

import cbuild

pytestmark = [pytest.mark.fuzz, pytest.mark.c, pytest.mark.slow]

REPO = cbuild.REPO
EXES = ("resmpc_ctest", "resmpc_ctest_mockdf")
VALGRIND = ["valgrind", "--error-exitcode=1", "--leak-check=full", "--errors-for-leak-kinds=all",
            "--show-leak-kinds=all", "--track-origins=yes"]


@pytest.fixture(scope="module")
def ecu_tests(tmp_path_factory):
    if shutil.which("valgrind") is None:
        pytest.fail("valgrind not available: install it (Debian: valgrind; `make setup` does)")
    cbuild.need_toolchain()
    from resmpc.codegen import build
    bdir = tmp_path_factory.mktemp("valgrind") / "build"
    gen = REPO / "generated_c"
    # DF OFF; FF as CMake's AUTO would have it: when the folder has its data and DAQP is unpacked
    ff = ("fixed",) if "fixed" in build.generated_feedback(gen) and build.daqp_dir() is not None else ()
    build.build(gen, bdir, feedback=ff, build_type="RelWithDebInfo", tests=True, targets=EXES)
    return bdir


@pytest.mark.parametrize("exe", EXES)
def test_c_tests_clean_under_memcheck(ecu_tests, exe):
    path = ecu_tests / exe
    assert path.is_file(), path
    p = subprocess.run([*VALGRIND, str(path)], capture_output=True, text=True, timeout=120)
    report = p.stderr
    assert p.returncode == 0, f"{exe} under valgrind exited {p.returncode}:\n{p.stdout[-2000:]}\n{report[-6000:]}"
    assert re.search(r"ERROR SUMMARY: 0 errors from 0 contexts", report), report[-4000:]
    # no heap use at all is expected (the library has no malloc); stdio of the test may allocate and free
    assert ("All heap blocks were freed -- no leaks are possible" in report
            or re.search(r"in use at exit: 0 bytes in 0 blocks", report)), report[-4000:]
    assert re.search(r"\b0 failures\b", p.stdout), p.stdout[-2000:]      # the unit tests themselves passed
