"""ResMPC: resilient robust MPC against actuator DoS, with generated embedded C.

The public face (everything a user needs; examples/bring_your_own_plant.py uses only this):

    cfg = resmpc.load_config("configs/double_integrator.toml")
    sets = resmpc.compute_sets(cfg, "build/di")            # Algorithm 1 offline -> build/di/sets.json
    sets = resmpc.load_sets("build/di/sets.json")
    resmpc.generate_c(sets, "build/di/gen")                # data of the C controller
    lib = resmpc.build_c("build/di/gen", "build/di/c")     # CMake build -> libresmpc.so / .a
    ctl = resmpc.load_controller(sets, lib)                # Algorithm 2 online, in the compiled C
    summary = resmpc.simulate(cfg, sets, "build/di/sim", backend="c", lib=lib)

The sub-packages live in the repository's top-level folders `offline/`, `codegen/` and `runtime/`
and are mapped here by pyproject.toml; heavy imports happen on first use.
"""
from __future__ import annotations

from pathlib import Path

from resmpc.errors import ArtifactError, BuildError, CodegenError, Error, LibraryError, UsageError

__version__ = "0.1.0"
__all__ = ["Error", "ConfigError", "ArtifactError", "CodegenError", "BuildError", "LibraryError", "UsageError",
           "load_config", "compute_sets", "build_controller", "load_sets", "generate_c", "build_c", "load_controller", "simulate",
           "__version__"]


def load_config(path):
    """The problem of a TOML config (ProblemConfig; ConfigError with the offending field otherwise)."""
    from resmpc.offline.config import load_config as _load
    return _load(path)


def compute_sets(config, out_dir, *, jobs: int = 1, progress=None):
    """Algorithm 1: robust sets of every grid point of `config` (a ProblemConfig or a TOML path),
    written to out_dir/sets.json (+ report.txt); returns the loaded OfflineSets.

    jobs: 1 (default) runs in this process; more starts an embedded Dask cluster of that many workers
    (a script that asks for workers needs the usual `if __name__ == "__main__":` guard)."""
    from resmpc.offline.artifact import load_sets as _load_sets
    from resmpc.offline.compute import compute_sets as _compute
    cfg = load_config(config) if isinstance(config, (str, Path)) else config
    return _load_sets(_compute(cfg, out_dir, jobs=jobs, progress=progress).path)


def load_sets(path):
    """An OfflineSets artefact from sets.json (or its directory)."""
    from resmpc.offline.artifact import load_sets as _load
    p = Path(path)
    return _load(p / "sets.json" if p.is_dir() else p)


def generate_c(sets, out_dir, *, feedback="full", prefix: str = "resmpc") -> dict:
    """Write the generated data of the C controller (configuration headers, const tables) into out_dir.

    sets: OfflineSets or a sets.json path. feedback: N_t >= 2 solvers to emit ("full" = disturbance
    feedback, the paper's method and the default; "fixed" = fixed feedback, not in the paper; both; or ()
    for N_t = 1 only). prefix: C symbol prefix. The C code is the fixed sources of codegen/c/,
    compiled against out_dir by the project's CMakeLists.txt (build_c)."""
    from resmpc.codegen.generate import generate_c as _gen
    return _gen(sets, out_dir, feedback=feedback, prefix=prefix)


def build_c(gen_dir, build_dir, *, feedback="auto", with_ff=None, jobs: int = 2) -> Path:
    """CMake build of the generated controller in gen_dir into build_dir; returns the shared library.

    feedback: "auto" (default) compiles every N_t >= 2 kind the folder has data for -- the disturbance-feedback
    horizons of the paper ("full", `resmpc codegen --feedback full`) and the fixed-feedback ones ("fixed");
    or a list of kinds, exactly those. with_ff: True also requires "fixed", False leaves it out.
    A kind that is requested (or present under "auto") but cannot be built raises
    resmpc.errors.BuildError naming what is missing (its data, DAQP's sources, CMake); nothing is dropped
    silently. The work is resmpc.codegen.build.build (the one place CMake is invoked)."""
    from resmpc.codegen import build as _build
    gen = Path(gen_dir)
    kinds = list(_build.generated_feedback(gen) if feedback in (None, "auto") else
                 ([k for k in feedback.split(",") if k] if isinstance(feedback, str) else feedback))
    if with_ff is True and "fixed" not in kinds:
        kinds.append("fixed")
    elif with_ff is False:
        kinds = [k for k in kinds if k != "fixed"]
    return _build.build(gen, build_dir, feedback=tuple(kinds), jobs=jobs).shared


def load_controller(sets, lib_path, *, mode: str = "oracle", prefix: str = "resmpc", **kw):
    """The compiled controller as a Python object (runtime.cbinding.CController): step(y, y_sub,
    u_prev, omega_next) runs Algorithm 2 in the C library (mode "detector": detector, selection and
    step all in C). Refuses a library generated from other sets or with another struct layout."""
    from resmpc.runtime.control.cbinding import CController, load_library
    return CController(sets, mode=mode, lib=load_library(lib_path, prefix=prefix), **kw)


def build_controller(config_or_sets, out_dir, *, feedback="full", prefix: str = "resmpc", mode: str = "detector",
                     jobs: int = 1, progress=None, **kw):
    """One call: offline sets (when out_dir/sets.json is missing or of another config) -> generated data ->
    compiled library -> the loaded controller (CController; mode "detector": all of Algorithm 2 in C).
    feedback: "full" (disturbance feedback, the paper's method, default), "fixed", "full,fixed" or "".
    out_dir holds sets.json, gen/ and c/lib<prefix>.so, .a."""
    from resmpc.pipeline import build_controller as _bc
    return _bc(config_or_sets, out_dir, feedback=feedback, prefix=prefix, mode=mode, jobs=jobs, progress=progress,
               **kw)


def simulate(config, sets, out_dir, *, scenario: str = "nominal", runs: int = 5, seed: int = 0,
             backend: str = "python", lib=None, mode: str = "oracle", t_final=None, horizons=None,
             feedback: str = "full") -> dict:
    """Closed-loop runs of the resilient controller against the sub-step truth plant under the DoS
    attack of `scenario` ("nominal" | "stress"); writes out_dir/summary.json + run_XXX.npz and returns
    the summary (mean cost, violations, fallback steps, ...). backend "c" runs the compiled library lib.
    sets: OfflineSets or a sets.json path; refused (ArtifactError) unless computed from `config`.
    horizons: the N_t to solve (None: 1..N for the Python reference, every horizon the library has for C)."""
    from resmpc.offline.artifact import check_matches
    from resmpc.runtime.sim.closed_loop import run_simulation
    cfg = load_config(config) if isinstance(config, (str, Path)) else config
    sets = load_sets(sets) if isinstance(sets, (str, Path)) else sets
    check_matches(cfg, sets)              # ArtifactError naming the differing fields
    return run_simulation(cfg, sets, controller="resilient", scenario=scenario, runs=runs, seed=seed,
                          out=Path(out_dir), t_final=t_final, backend=backend, lib_path=lib, mode=mode,
                          progress=None, horizons=horizons, feedback=feedback)


def __getattr__(name):
    # ConfigError lives with the config parser (it names the field); imported on first use
    if name == "ConfigError":
        from resmpc.offline.config import ConfigError
        return ConfigError
    raise AttributeError(f"module 'resmpc' has no attribute {name!r}")
