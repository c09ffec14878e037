"""Algorithm 1 end to end: run the grid and write its artefact (sets.json, timing.json, report.txt).

The one place that computes and writes the sets (the CLI, the Python API, the studies and the tests
call `compute_sets`); offline/artifact.py only reads them, so loading a sets.json does not import the
offline solvers.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .artifact import OfflineSets, SCHEMA, SCHEMA_VERSION, _clean, check_matches, dumps, load_sets, seal, write_atomic
from resmpc.errors import ArtifactError

from .config import ProblemConfig, config_to_dict
from .grid import GridPointResult, run_grid
from .model import DiscreteModel
from .grid_report import report_table
from .uncertainty import d_bar, ynorm_sup

__all__ = ["ComputedSets", "compute_sets", "sets_for", "sets_document", "write_sets", "point_record"]


def point_record(r: GridPointResult) -> dict:
    u, g, t = r.unc, r.gain, r.terminal
    rec = {
        "q": u.q, "i_omega": u.i_omega, "i_y": u.i_y, "omega": u.omega, "ynorm": u.ynorm,
        "certified": r.certified, "reason": r.reason,
        "gain_design": g.design, "rho_max": g.rho_max,
        "K": g.K, "QN": g.QN, "delta": u.delta, "wbar": u.wbar,
        "dA_vertices": u.dA, "dB_vertices": u.dB,
        "terminal": None if t is None else {
            "H": t.H, "h": t.h, "facets": int(len(t.h)), "vertices": t.vertices,
            "volume": t.volume, "chebyshev_radius": t.chebyshev_radius,
            "converged": t.converged, "tol": None},
        "iterations": 0 if t is None else t.iterations,
        "seconds": None,
    }
    return rec


def sets_document(cfg: ProblemConfig, model: DiscreteModel, results: list[GridPointResult]) -> dict:
    """The whole artefact as a plain dict (see docs/SETS_SCHEMA.md)."""
    pts = [point_record(r) for r in results]
    for p in pts:
        if p["terminal"] is not None:
            p["terminal"]["tol"] = cfg.terminal.tol
    dos = cfg.uncertainty.form == "dos"
    doc = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "name": cfg.name,
        "config": config_to_dict(cfg),
        "model": {"A": model.A, "B": model.B, "As": model.As, "Bs": model.Bs,
                  "A_true": model.A_true, "B_true": model.B_true,
                  "tau": model.tau, "substeps": model.substeps, "mismatch": model.mismatch,
                  "d_bar": d_bar(cfg, model) if dos else None},
        "constraints": {"x_min": cfg.constraints.x_min, "x_max": cfg.constraints.x_max,
                        "u_min": cfg.constraints.u_min, "u_max": cfg.constraints.u_max},
        "cost": {"Q": cfg.cost.Q, "R": cfg.cost.R, "N": cfg.cost.N},
        "levels": {"omega": sorted({p["omega"] for p in pts}), "ynorm": sorted({p["ynorm"] for p in pts}),
                   "ynorm_sup": ynorm_sup(cfg) if dos else None},
        "grid": [{"q": p["q"], "omega": p["omega"], "ynorm": p["ynorm"]} for p in pts],
        "certified": [p["q"] for p in pts if p["certified"]],
        "points": pts,
    }
    return seal(_clean(doc))


def write_sets(out_dir: str | Path, cfg, model, results) -> Path:
    """Write sets.json and timing.json into out_dir; return the sets.json path."""
    out = Path(out_dir)
    doc = sets_document(cfg, model, results)
    write_atomic(out / "sets.json", dumps(doc))
    timing = {"points": [{"q": r.unc.q, "seconds": None if r.terminal is None else r.terminal.seconds}
                         for r in results]}
    write_atomic(out / "timing.json", dumps(_clean(timing)))
    return out / "sets.json"


@dataclass(frozen=True)
class ComputedSets:
    """What one offline run produced: the written sets.json, the per-point results and the report text."""
    path: Path
    results: list
    wall: float
    report: str


def compute_sets(cfg: ProblemConfig, out_dir: str | Path, *, jobs: int = 1, progress=None,
                 scheduler: str | None = None, client=None) -> ComputedSets:
    """Run the grid of cfg and write out_dir/sets.json, timing.json and report.txt.

    The outputs of an earlier run in out_dir are removed first, so a run that fails leaves no stale
    sets.json behind to be mistaken for its result."""
    from resmpc.checks import integer_at_least, out_dir as check_out_dir
    integer_at_least("jobs", jobs, 1)
    out = check_out_dir(out_dir)
    for name in ("sets.json", "timing.json", "report.txt"):
        (out / name).unlink(missing_ok=True)
    t0 = time.perf_counter()
    model, results = run_grid(cfg, jobs=jobs, progress=progress, scheduler=scheduler, client=client)
    wall = time.perf_counter() - t0
    path = write_sets(out, cfg, model, results)
    text = report_table(cfg.name, results, wall)
    write_atomic(out / "report.txt", text + "\n")
    if not any(r.certified for r in results):
        # the artefact and its report are written (they say why), but a run without a certified point is a failure
        raise ArtifactError(f"{path}: no grid point is certified (0 of {len(results)}; reasons in "
                            f"{out / 'report.txt'}): the constraints, bounds or grid of {cfg.source} admit no "
                            "robust terminal set")
    return ComputedSets(path, results, wall, text)


def sets_for(cfg: ProblemConfig, sets_path: str | Path | None, out_dir: str | Path, *, jobs: int = 2,
             progress=None) -> OfflineSets:
    """The given sets.json (refused unless computed from cfg: check_matches), or a fresh offline run for cfg
    written into out_dir/sets."""
    if sets_path:
        sets = load_sets(sets_path)
        check_matches(cfg, sets)
        return sets
    return load_sets(compute_sets(cfg, Path(out_dir) / "sets", jobs=jobs, progress=progress).path)
