"""Short seeded libFuzzer runs on the ECU profile (issue #6, robustness; the long campaign is `make fuzz`).

tests/fuzz/fuzz.py builds tests/fuzz/fuzz_resmpc.c with the generated C of generated_c/ in the default
ECU profile (RESMPC_WITH_DF=0, fixed-feedback horizons on DAQP: `make daqp`) under -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all and runs
20 000 inputs from the generated seed corpus with -seed=1: any sanitizer report or harness
assertion (status outside the documented set, non-finite or out-of-U input, ...) fails the test;
likewise 5 000 resmpc_control episodes with corrupted controller state (tests/fuzz/fuzz_control.c), and
1 500 of them in the library's configuration with the DF horizons and their warm pools (target control_df).
A negative control links the harness against tests/fuzz/mock_broken.c (one planted defect) and
requires the run to report the crash. A machine without clang or its sanitizer/libFuzzer runtimes
(Debian: clang, libclang-rt-14-dev; `make setup` installs them) fails, never skips.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytestmark = [pytest.mark.fuzz, pytest.mark.c, pytest.mark.slow]

_SPEC = importlib.util.spec_from_file_location("resmpc_fuzz_driver", Path(__file__).parent / "fuzz.py")
fz = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(fz)


@pytest.fixture(scope="module")
def toolchain():
    problem = fz.toolchain_problem()
    if problem:
        pytest.fail(problem)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")     # one object cache for the three builds


def test_seed_corpus_deterministic():
    a, b = fz.seed_inputs(0), fz.seed_inputs(0)
    assert a == b and len(a) > 100
    nx = fz.header_int("RESMPC_NX")
    assert all(len(x) in (0, 9 + 9 * nx, 10 + 9 * nx, 14 + 9 * nx) for x in a) and len(set(a)) == len(a)
    assert fz.seed_inputs(1) != a


def test_fuzz_ecu_seeded_run(toolchain, out):
    exe, _ = fz.build("ecu", out)
    r = fz.run(exe, out / "ecu", runs=20000, seed=1)
    assert r["exit_code"] == 0 and r["crashes"] == 0, f"{r['crash_inputs']}\n{r['failure']}\n{r['log_tail']}"
    assert r["executions"] >= 20000
    assert r["coverage"]["edges"] and r["coverage"]["edges"] > 100, r["coverage"]


def test_fuzz_control_seeded_run(toolchain, out):
    """resmpc_control episodes with corrupted / never-initialised state (tests/fuzz/fuzz_control.c)."""
    exe, _ = fz.build("control", out)
    r = fz.run(exe, out / "control", runs=5000, seed=1, target="control")
    assert r["exit_code"] == 0 and r["crashes"] == 0, f"{r['crash_inputs']}\n{r['failure']}\n{r['log_tail']}"
    assert r["executions"] >= 5000


def test_fuzz_control_df_seeded_run(toolchain, out):
    """resmpc_control with the DF horizons and their warm cut pools (the library's configuration). Its seed
    corpus caught a pool written back from DAQP's stale workspace after a verdict that solved no QP."""
    exe, _ = fz.build("control_df", out)
    r = fz.run(exe, out / "control_df", runs=1500, seed=1, target="control_df")
    assert r["exit_code"] == 0 and r["crashes"] == 0, f"{r['crash_inputs']}\n{r['failure']}\n{r['log_tail']}"
    assert r["executions"] >= 1500


def test_fuzz_harness_catches_a_planted_defect(toolchain, out):
    srcs = [(fz.GEN / "resmpc_data.c", fz.COVERAGE + fz.STRICT), (fz.HERE / "mock_broken.c", fz.COVERAGE + fz.STRICT),
            (fz.HERE / "fuzz_resmpc.c", fz.COVERAGE + fz.STRICT)]
    exe = fz.compile_link("broken", srcs, ["-I", str(fz.GEN), "-I", str(fz.FIXED), "-DRESMPC_WITH_DF=0",
                                           "-DRESMPC_WITH_FF=0"], out)
    r = fz.run(exe, out / "broken", runs=20000, seed=1)
    assert r["exit_code"] != 0 and r["crashes"] == 1, r["log_tail"]
    assert any("is not finite" in ln for ln in r["failure"]), r["failure"]
