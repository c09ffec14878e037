"""Algorithm 1: terminal ingredients for every grid point q, as Dask tasks (offline/cluster.py)."""
from __future__ import annotations

import sys
from dataclasses import dataclass
from uuid import uuid4

import numpy as np

from .config import ProblemConfig
from .gains import Gain, design_gain, vertex_closed_loops
from .model import DiscreteModel, discretize
from .terminal_set import TerminalSet, constraint_set, mrpi
from .uncertainty import GridPointUncertainty, grid_uncertainties


@dataclass(frozen=True, eq=False)
class GridPointResult:
    unc: GridPointUncertainty
    gain: Gain
    terminal: TerminalSet | None     # None when no robustly stabilizing gain exists

    @property
    def certified(self) -> bool:
        return self.terminal is not None and self.terminal.certified

    @property
    def reason(self) -> str:
        if not self.gain.stable:
            return f"no stabilizing gain (vertex spectral radius {self.gain.rho_max:.4f} >= 1)"
        return self.terminal.reason if self.terminal is not None else "not computed"


def _gain_omega(cfg: ProblemConfig, omega: float) -> float:
    return cfg.gain.shared_omega if cfg.gain.shared else omega


def solve_point(cfg: ProblemConfig, model: DiscreteModel, unc: GridPointUncertainty) -> GridPointResult:
    """K_q, Q^N_q and X_N^q for one grid point (docs/FORMULATION.md §3)."""
    c = cfg.constraints
    gain = design_gain(model.A, model.B, cfg.cost.Q, cfg.cost.R, unc.dA, unc.dB,
                       design=cfg.gain.design, omega=_gain_omega(cfg, unc.omega),
                       K_given=cfg.gain.K, poles=cfg.gain.poles)
    if not gain.stable:
        return GridPointResult(unc, gain, None)
    H0, h0 = constraint_set(c.x_min, c.x_max, c.u_min, c.u_max, gain.K)
    scale = np.maximum(np.abs(c.x_min), np.abs(c.x_max))
    ts = mrpi(vertex_closed_loops(model.A, model.B, gain.K, unc.dA, unc.dB), unc.delta, H0, h0,
              scale, max_iter=cfg.terminal.max_iter, tol=cfg.terminal.tol)
    return GridPointResult(unc, gain, ts)


def solve_point_checked(cfg: ProblemConfig, model: DiscreteModel, unc: GridPointUncertainty):
    """solve_point, or the text of the numerical failure of this point (a Dask task: the error travels as a
    value, so no worker logs a traceback and run_grid raises one ConfigError for the lowest failing q)."""
    try:
        return solve_point(cfg, model, unc)
    except (np.linalg.LinAlgError, ValueError) as e:
        return f"{type(e).__name__}: {e}"


def _raise_failed(cfg: ProblemConfig, uncs, results) -> None:
    bad = [(u, r) for u, r in zip(uncs, results) if isinstance(r, str)]
    if bad:
        from .config import ConfigError
        u, why = bad[0]
        raise ConfigError(cfg.source, "model.A, model.B", f"a stabilisable (A, B): grid point q={u.q} "
                          f"(omega {u.omega:g}) has no {cfg.gain.design} gain ({why}; {len(bad)} of {len(uncs)} "
                          "points fail)")


def _bar(total: int, stream):
    """Progress bar over grid points on `stream` (None: no bar)."""
    from resmpc.progress import progress_bar
    return progress_bar(total, "  grid points", stream, unit="pt")


def run_grid(cfg: ProblemConfig, jobs: int = 1, progress=sys.stderr, *, scheduler: str | None = None,
             client=None) -> tuple[DiscreteModel, list[GridPointResult]]:
    """Solve every grid point; results in q order whatever the number of workers.

    Where the points run: on `client` (a distributed.Client) if given; else on the Dask
    scheduler at `scheduler`; else, for jobs > 1, on an embedded Dask LocalCluster of `jobs`
    worker processes (offline/cluster.py); jobs <= 1 without a scheduler runs them here, one
    after the other. Each point is one Dask task (solve_point), so the result of a point never
    depends on where it ran: sets.json is byte-identical for any worker count.
    """
    model = discretize(cfg)
    uncs = grid_uncertainties(cfg, model)
    if client is None and scheduler is None and jobs <= 1:
        with _bar(len(uncs), progress) as bar:
            results = []
            for u in uncs:
                results.append(solve_point_checked(cfg, model, u))
                bar.update(1)
        _raise_failed(cfg, uncs, results)
        return model, results
    if client is not None:
        results = _on_dask(client, cfg, model, uncs, progress)
    else:
        from .cluster import dask_client
        with dask_client(workers=jobs, scheduler=scheduler) as c:
            results = _on_dask(c, cfg, model, uncs, progress)
    _raise_failed(cfg, uncs, results)
    return model, results


def _on_dask(client, cfg, model, uncs, progress) -> list[GridPointResult]:
    """One task per grid point, largest (slowest) omega levels first; gathered in q order."""
    from distributed import as_completed
    order = sorted(range(len(uncs)), key=lambda i: -uncs[i].omega)
    cfg_f, model_f = client.scatter([cfg, model], broadcast=True)
    futs = {}
    for rank, i in enumerate(order):
        futs[client.submit(solve_point_checked, cfg_f, model_f, uncs[i], key=f"grid-point-{i}-{uuid4().hex}",
                           priority=len(order) - rank, pure=False)] = i
    results: list[GridPointResult | None] = [None] * len(uncs)
    with _bar(len(uncs), progress) as bar:
        for fut in as_completed(futs):
            results[futs[fut]] = fut.result()
            bar.update(1)
    return results  # type: ignore[return-value]
