"""Build helper for the C tests: `resmpc codegen` into a directory + CMake build, cached per process.

Used by tests/c/test_c_build.py and tests/c/test_c_agreement.py through their session fixtures;
the cache makes both files share one build (a fixture imported into two modules would
otherwise be two fixtures).
"""
from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
_CACHE: dict[tuple, "CBuild"] = {}


@dataclass(frozen=True)
class CBuild:
    gen: Path          # generated sources
    build: Path        # CMake build directory
    so: Path           # libresmpc.so
    a: Path            # libresmpc.a
    info: dict         # codegen info


def need_toolchain() -> None:
    """The C tests need these tools; a machine without them fails loudly (never a silent skip)."""
    for tool in ("cmake", "ctest", "cc", "gcc", "nm", "size"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} not available: install it (cmake, gcc, binutils) to run the C tests")


def run(cmd, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}")
    return p


def build(sets_path: Path, work: Path, *, with_df: str = "OFF", with_ff: str = "OFF", feedback=()) -> CBuild:
    """generate_c(sets_path, feedback) into work/generated_c, cmake build into work/build (cached).

    Default: the N_t = 1 library (no DF, no FF horizons), which the Python reference with
    horizons [1] reproduces exactly. feedback ("full", "fixed"): also emit those horizons' data."""
    key = (str(sets_path), with_df, with_ff, tuple(feedback))
    if key in _CACHE:
        return _CACHE[key]
    need_toolchain()
    from resmpc.codegen import build as cb
    from resmpc.codegen.generate import generate_c
    gen, bdir = work / "generated_c", work / "build"
    info = generate_c(sets_path, gen, feedback=tuple(feedback))
    # with_df / with_ff as CMake's options: ON = required, AUTO = when the folder has the data, OFF = not
    have = cb.generated_feedback(gen)
    kinds = tuple(k for k, opt in (("full", with_df), ("fixed", with_ff))
                  if opt.upper() == "ON" or (opt.upper() == "AUTO" and k in have))
    r = cb.build(gen, bdir, feedback=kinds, jobs=2, tests=True)
    b = CBuild(gen, bdir, r.shared, r.static, info)
    _CACHE[key] = b
    return b


def assert_same_traces(dir_a, dir_b, runs: int, atol: float = 1e-6) -> None:
    """Closed-loop traces run_XXX.npz of two `resmpc simulate` outputs agree (x, u within atol, same q)."""
    import numpy as np
    from resmpc.runtime.sim.simulator import load_trace_npz
    for i in range(runs):
        a, b = load_trace_npz(Path(dir_a) / f"run_{i:03d}.npz"), load_trace_npz(Path(dir_b) / f"run_{i:03d}.npz")
        np.testing.assert_allclose(b.x, a.x, rtol=0, atol=atol)
        np.testing.assert_allclose(b.u_commanded, a.u_commanded, rtol=0, atol=atol)
        np.testing.assert_array_equal(b.q, a.q)


def build_with_detector(sets_path: Path, work: Path, **detector):
    """(sets, CBuild) of sets_path with its config's [detector] updated by `detector` (other tests' variants)."""
    import json
    from resmpc.offline.artifact import seal
    from resmpc.offline.artifact import load_sets
    doc = json.loads(Path(sets_path).read_text())
    doc["config"]["detector"].update(detector)
    path = Path(work) / "sets.json"
    path.write_text(json.dumps(seal(doc)))
    return load_sets(path), build(path, work)


def attacked_period(sets, x, u, rng, omega: float, noise: float = 0.005):
    """One control period of the sub-step model with each sub-step blocked with probability omega:
    (state at its end, the (S, n) noisy sub-step measurements, the blocked mask)."""
    import numpy as np
    S, n = sets.substeps, sets.n
    blocked = rng.random(S) < omega
    ys = np.empty((S, n))
    for j in range(S):
        x = sets.As @ x + (0.0 if blocked[j] else 1.0) * (sets.Bs @ u)
        ys[j] = x + rng.normal(0, noise, n)
    return x, ys, blocked
