"""The single-precision build (RESMPC_SINGLE_PRECISION, docs/PRECISION.md) against the double build and the exact
LP margin of the problem (offline/df_rows.min_violation): a float RESMPC_OK is never outside the exact feasible
region, on states placed just inside and outside the boundary of each checked (q, N_t) and of N_t = 1; the
binding knows the real type; the floating-point rules (no FMA contraction, no silent double) are in the flags of
the host and ECU builds, for double and float.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from resmpc.codegen import build
from resmpc.offline import df_rows as dr
from resmpc.runtime.control.cbinding import CLibrary, LibraryError
from resmpc.runtime.control.reference import ReferenceSolver

REPO = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.c, pytest.mark.slow]

PAIRS = [(0, 2), (0, 5), (4, 3), (8, 4), (12, 2)]   # (q, N_t) of the DF rays
CLIP_QS = [0, 4, 8]                                  # N_t = 1 rays
OFFSETS = (1e-6, 1e-4, 1e-2)                         # relative offsets along a ray, inside and outside
RAYS = 3


def f32(x):
    return np.asarray(np.asarray(x, np.float64).astype(np.float32), np.float64)


@pytest.fixture(scope="module")
def libs(acc, tmp_path_factory):
    out = tmp_path_factory.mktemp("f32")
    gen = REPO / "generated_c"
    d = build.build(gen, out / "double", feedback=("full",), precision="double", targets=("resmpc_shared",))
    s = build.build(gen, out / "single", feedback=("full",), precision="single", targets=("resmpc_shared",))
    dlib, slib = CLibrary(d.shared), CLibrary(s.shared)
    dlib.check_sets(acc)                     # the committed generated_c/ is that of these sets
    return dlib, slib, out


def _rays(dlib, sets, q, h, rng, n):
    """States at relative offsets inside/outside the double verdict's boundary along n random rays."""
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)

    def ok(x):
        return dlib.solve(q, h, f32(x), feedback="full", raise_errors=False).status == 0
    starts = [x for x in (lo + (hi - lo) * rng.random((200, lo.size))) * 0.3 if ok(x)]
    out = []
    for c in starts[:n]:
        d = rng.standard_normal(lo.size) * (hi - lo)
        tm = np.min(np.where(d > 0, (hi - c) / np.where(d == 0, 1, d), np.where(d < 0, (lo - c) / np.where(d == 0, 1, d),
                                                                                  np.inf)))
        if ok(c + tm * d):
            continue
        a, b = 0.0, tm
        while b - a > 1e-13 * b:
            m = 0.5 * (a + b)
            a, b = (m, b) if ok(c + m * d) else (a, m)
        out += [(e, side, f32(c + t * d)) for e in OFFSETS for side, t in (("in", a * (1 - e)), ("out", b * (1 + e)))]
    return out


def test_binding_knows_the_real_type(libs):
    dlib, slib, _ = libs
    assert (dlib.precision, dlib.real_bytes, dlib.dtype) == ("double", 8, np.float64)
    assert (slib.precision, slib.real_bytes, slib.dtype) == ("single", 4, np.float32)
    # the binding converts: a float64 state is rounded to float32, the outputs come back as Python floats
    x = np.array([-3.0, 1.0, 2.0])
    r = slib.step(0, x, feedback="full", raise_errors=False)
    assert r.status == 0 and np.all(np.isfinite(r.u))
    from resmpc.runtime.sim.batch import CBatchController
    with pytest.raises(LibraryError, match="single-precision"):
        CBatchController(slib, 2)


def test_single_precision_refuses_what_it_does_not_cover(tmp_path):
    with pytest.raises(build.BuildError, match="fixed-feedback"):
        build.build(REPO / "generated_c", tmp_path / "b", feedback=("full", "fixed"), precision="single")
    with pytest.raises(build.BuildError, match="unit tests"):
        build.build(REPO / "generated_c", tmp_path / "b", feedback=("full",), precision="single", tests=True)


def test_float_ok_is_inside_the_exact_region(acc, libs):
    """Every float RESMPC_OK near a boundary has an LP margin <= 0 (the exact problem is feasible at that x0); at
    1e-4 outside the float library never says OK; N_t = 1 likewise against the exact clip."""
    dlib, slib, _ = libs
    ref = ReferenceSolver(acc)
    rng = np.random.default_rng(3)
    n_ok = n_out = 0
    for q, h in PAIRS:
        qp = ref.problem(q, h)
        for e, side, x in _rays(dlib, acc, q, h, rng, RAYS):
            st = slib.solve(q, h, x, feedback="full", raise_errors=False).status
            if st == 0:
                n_ok += 1
                assert dr.min_violation(qp, x) <= 0.0, (q, h, e, side, x.tolist())
            if side == "out" and e >= 1e-4:
                n_out += 1
                assert st != 0, (q, h, e, x.tolist())
    assert n_ok >= 5 and n_out >= 5, (n_ok, n_out)   # the rays did reach both sides
    for q in CLIP_QS:
        for e, side, x in _rays(dlib, acc, q, 1, rng, RAYS):
            if slib.solve(q, 1, x, raise_errors=False).status == 0:
                assert ref.solve_one(q, 1, x).status == "ok", (q, e, side, x.tolist())


def test_float_agrees_with_double_away_from_the_boundary(acc, libs):
    """Closed-loop-like states: where the double step chooses N_t and both say OK, u within 1e-3 (1 + |u|); the
    float step falls back only where the double one does."""
    dlib, slib, _ = libs
    rng = np.random.default_rng(5)
    lo, hi = np.asarray(acc.x_min, float), np.asarray(acc.x_max, float)
    n = 0
    for q in (0, 4, 8):
        for x in (lo + (hi - lo) * rng.random((25, lo.size))) * rng.random((25, 1)) ** 2:
            x = f32(x)
            sd = dlib.step(q, x, feedback="full", raise_errors=False)
            ss = slib.step(q, x, feedback="full", raise_errors=False)
            if sd.status == 0 and ss.status == 0:
                n += 1
                assert abs(ss.u[0] - sd.u[0]) <= 1e-3 * (1 + abs(sd.u[0])), (q, x.tolist(), sd, ss)
            if ss.status != 0:
                assert sd.status != 0 or sd.n_t >= 2, (q, x.tolist(), sd, ss)
    assert n >= 20


def test_floating_point_rules_in_the_builds(libs):
    """Host (CMake) and ECU (ecu/Makefile) compile ours and DAQP with -ffp-contract=off and never -ffast-math;
    the float build adds -fsingle-precision-constant (ours and DAQP's) and the promotion warnings."""
    _, _, out = libs
    for prec in ("double", "single"):
        flags = " ".join(p.read_text() for p in (out / prec).rglob("flags.make"))
        assert "-ffp-contract=off" in flags and "fast-math" not in flags, prec
        single = "-fsingle-precision-constant" in flags and "-Wdouble-promotion" in flags
        assert single == (prec == "single"), prec
    for profile in ("df", "df_f32", "ff"):
        p = subprocess.run(["make", "-n", "-B", "-C", str(REPO / "ecu"), f"PROFILE={profile}", "BUILD=/tmp/x",
                            "REPLAY=/tmp/x/r.c", "lib"], capture_output=True, text=True, check=True)
        cc = [ln for ln in p.stdout.splitlines() if "gcc" in ln and " -c " in ln]
        assert cc and all("-ffp-contract=off" in ln and "fast-math" not in ln for ln in cc), profile
        assert all(("-DRESMPC_SINGLE_PRECISION" in ln or "-DDAQP_SINGLE_PRECISION" in ln) == (profile == "df_f32")
                   for ln in cc), profile
