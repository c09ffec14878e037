"""Shared session fixtures: offline artefacts built once per test run.

Each `*_sets_path` fixture runs the offline grid for one shipped config and writes sets.json
(resmpc.offline.compute.compute_sets)
into a session tmp dir; the fixture value is the path of that sets.json. Built
lazily: a test session that uses none of them pays nothing. ACC takes ~50-60 s
with 2 workers (much longer on a loaded machine); the small configs take about a second.
`acc_sets_path` reuses build/acc/sets.json when it is up to date (not older than configs/acc.toml
and offline/*.py: the Makefile's rule, and the grid is deterministic) unless RESMPC_TEST_FRESH_SETS=1.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

# small dense problems: threaded BLAS only oversubscribes the two cores (as the CLI does)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def build_sets(name: str, out_dir: Path, jobs: int = 2) -> Path:
    """Offline grid for configs/<name>.toml into out_dir; returns out_dir/sets.json."""
    from resmpc.offline.compute import compute_sets
    from resmpc.offline.config import load_config

    return compute_sets(load_config(CONFIGS / f"{name}.toml"), out_dir, jobs=jobs).path


@pytest.fixture(scope="session")
def configs_dir() -> Path:
    return CONFIGS


def fresh_build_sets(name: str) -> Path | None:
    """build/<name>/sets.json of `make offline` when it is newer than its config and offline/*.py."""
    p = CONFIGS.parent / "build" / name / "sets.json"
    deps = [CONFIGS / f"{name}.toml", *sorted((CONFIGS.parent / "offline").glob("*.py"))]
    if os.environ.get("RESMPC_TEST_FRESH_SETS") == "1" or not p.is_file():
        return None
    return p if all(p.stat().st_mtime >= d.stat().st_mtime for d in deps) else None


@pytest.fixture(scope="session")
def acc_sets_path(tmp_path_factory) -> Path:
    return fresh_build_sets("acc") or build_sets("acc", tmp_path_factory.mktemp("sets_acc"))


@pytest.fixture(scope="session")
def di_sets_path(tmp_path_factory) -> Path:
    return build_sets("double_integrator", tmp_path_factory.mktemp("sets_double_integrator"), jobs=1)


@pytest.fixture(scope="session")
def bj_sets_path(tmp_path_factory) -> Path:
    return build_sets("bujarbaruah2021", tmp_path_factory.mktemp("sets_bujarbaruah2021"), jobs=1)


@pytest.fixture(scope="session")
def acc(acc_sets_path):
    """The ACC artefact loaded by the product's loader (test_invariance overrides with raw JSON)."""
    from resmpc.offline.artifact import load_sets
    return load_sets(acc_sets_path)


@pytest.fixture(scope="session")
def di(di_sets_path):
    from resmpc.offline.artifact import load_sets
    return load_sets(di_sets_path)


@pytest.fixture(scope="session")
def bj(bj_sets_path):
    from resmpc.offline.artifact import load_sets
    return load_sets(bj_sets_path)


# the N_t = 1 C library of the ACC sets (tests/cbuild.py: one build per session, shared by the C tests)
@pytest.fixture(scope="session")
def cacc(acc_sets_path, tmp_path_factory):
    import cbuild
    return cbuild.build(acc_sets_path, tmp_path_factory.mktemp("c_acc"))


@pytest.fixture(scope="session")
def clib(cacc):
    from resmpc.runtime.control.cbinding import CLibrary
    return CLibrary(cacc.so)



# markers (registered in pyproject.toml): `pytest -m "not slow"` is the fast inner loop. A test that needs
# the ACC grid (minutes on a fresh clone) is slow wherever it lives; one that uses the session's C library
# of the ACC sets is also a C test. Whole modules add their own marks (pytestmark) for builds, ECU, fuzzing.
# quick_map: test_regime's closed-loop map; ctt, glr_build, lag_build, di_lib: C library builds of 5-20 s each
_SLOW_FIXTURES = {"acc_sets_path", "ff_sets_path", "quick_map", "ctt", "glr_build", "lag_build", "di_lib"}
_C_FIXTURES = {"cacc", "clib", "cff"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        if names & _SLOW_FIXTURES:
            item.add_marker(pytest.mark.slow)
        if names & _C_FIXTURES:
            item.add_marker(pytest.mark.c)
