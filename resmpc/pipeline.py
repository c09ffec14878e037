"""One call from a config to a loaded controller: offline sets (when stale) -> codegen -> build -> load check.

`build_all` is what `resmpc build` runs; `build_controller` (the public `resmpc.build_controller`) returns
the loaded controller as well. The output folder holds sets.json (+ report.txt), gen/ (the generated data),
c/ (the CMake build: lib<prefix>.so and lib<prefix>.a). The paper's method (disturbance feedback, "full")
is the default; fixed feedback is an explicit option. A kind asked for that the built library does not
have is an error, never a silent N_t = 1 controller.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from resmpc.errors import ArtifactError, BuildError
from resmpc.progress import progress_bar

__all__ = ["BuiltController", "build_all", "build_controller"]


@dataclass(frozen=True)
class BuiltController:
    """What `build_all` produced, and how long each stage took."""
    sets_path: Path
    gen_dir: Path
    library: Path            # lib<prefix>.so (ctypes)
    static_library: Path     # lib<prefix>.a (firmware)
    feedback: tuple          # N_t >= 2 kinds compiled in
    horizons: list           # the horizons the loaded library solves
    offline_ran: bool        # False: an up-to-date sets.json of the same config was reused
    seconds: dict            # {"offline": s, "codegen": s, "build": s, "load": s}


def _sets(config_or_sets, out: Path, jobs: int, progress):
    """(sets, sets.json path, offline ran?): a sets artefact as given, or the config's sets in out (reused when
    out/sets.json exists and was computed from the same config, recomputed otherwise)."""
    from resmpc.offline.artifact import OfflineSets, check_matches, load_sets
    from resmpc.offline.compute import compute_sets
    from resmpc.offline.config import ProblemConfig, load_config
    if isinstance(config_or_sets, OfflineSets):
        return config_or_sets, Path(config_or_sets.source), False
    p = Path(config_or_sets) if not isinstance(config_or_sets, ProblemConfig) else None
    if p is not None and p.suffix == ".json" or (p is not None and p.is_dir()):
        sets = load_sets(p)
        return sets, Path(sets.source), False
    cfg = config_or_sets if isinstance(config_or_sets, ProblemConfig) else load_config(p)
    old = out / "sets.json"
    if old.is_file():
        try:
            sets = load_sets(old)
            check_matches(cfg, sets)
            return sets, old, False
        except ArtifactError:
            pass                     # stale, edited or of another config: computed anew below
    run = compute_sets(cfg, out, jobs=jobs, progress=progress)
    return load_sets(run.path), run.path, True


def build_all(config_or_sets, out_dir, *, feedback="full", prefix: str = "resmpc", jobs: int = 1,
              progress=None) -> BuiltController:
    """Offline (when stale) -> codegen -> CMake build -> load check, into out_dir (see the module docstring).

    config_or_sets: a TOML path, a ProblemConfig, a sets.json path or an OfflineSets. feedback: the N_t >= 2
    kinds ("full" = disturbance feedback, the paper's; "fixed"; both; "" = N_t = 1 only)."""
    from resmpc.codegen import build as cbuild
    from resmpc.codegen.generate import generate_c, parse_feedback
    from resmpc.runtime.control.cbinding import CLibrary
    kinds = parse_feedback(feedback)
    out = Path(out_dir)
    sec = {}
    t0 = time.perf_counter()
    sets, sets_path, ran = _sets(config_or_sets, out, jobs, progress)
    sec["offline"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    generate_c(sets_path, out / "gen", feedback=kinds, prefix=prefix, progress=progress)
    sec["codegen"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with progress_bar(1, "  CMake build", progress, unit="step") as bar:    # one step: CMake reports no progress
        res = cbuild.build(out / "gen", out / "c", feedback=kinds, jobs=2)
        bar.update(1)
    sec["build"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    lib = CLibrary(res.shared, prefix=prefix)
    lib.check_sets(sets)
    have = {"full": lib.has_df, "fixed": lib.has_ff}
    missing = [k for k in kinds if not have[k]]
    if missing:
        raise BuildError(f"{res.shared} was asked to have the {', '.join(missing)} horizons but does not")
    horizons = lib.horizons_for(kinds[0] if kinds else None)
    sec["load"] = time.perf_counter() - t0
    return BuiltController(Path(sets_path), out / "gen", res.shared, res.static, res.feedback, list(horizons), ran,
                           sec)


def build_controller(config_or_sets, out_dir, *, feedback="full", prefix: str = "resmpc", mode: str = "detector",
                     jobs: int = 1, progress=None, **kw):
    """`build_all`, then the loaded controller (runtime.control.cbinding.CController) on the new library.

    mode "detector" (default): the whole online step in C (resmpc_control), as on the ECU; "oracle": the
    true omega of the coming period is passed in (a reference, not the method)."""
    from resmpc.offline.artifact import load_sets
    from resmpc.codegen.generate import parse_feedback
    from resmpc.runtime.control.cbinding import CController, load_library
    b = build_all(config_or_sets, out_dir, feedback=feedback, prefix=prefix, jobs=jobs, progress=progress)
    kinds = parse_feedback(feedback)
    return CController(load_sets(b.sets_path), mode=mode, lib=load_library(b.library, prefix=prefix),
                       feedback=kinds[0] if kinds else None, **kw)
