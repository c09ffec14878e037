"""Algorithm 1: terminal ingredients for every grid point q, in a process pool."""
from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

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


def _work(args):
    cfg, model, unc = args
    return solve_point(cfg, model, unc)


def _progress(done: int, total: int, t0: float, stream) -> None:
    if stream is None:
        return
    width = 30
    fill = int(width * done / total)
    stream.write(f"\r  grid points [{'#' * fill}{'.' * (width - fill)}] {done}/{total}"
                 f"  {time.perf_counter() - t0:6.1f} s")
    if done == total:
        stream.write("\n")
    stream.flush()


def run_grid(cfg: ProblemConfig, jobs: int = 1, progress=sys.stderr) -> tuple[DiscreteModel, list[GridPointResult]]:
    """Solve every grid point; results in q order whatever the number of jobs."""
    model = discretize(cfg)
    uncs = grid_uncertainties(cfg, model)
    t0 = time.perf_counter()
    results: list[GridPointResult | None] = [None] * len(uncs)
    _progress(0, len(uncs), t0, progress)
    if jobs <= 1:
        for i, u in enumerate(uncs):
            results[i] = solve_point(cfg, model, u)
            _progress(i + 1, len(uncs), t0, progress)
    else:
        # largest (slowest) omega levels first keeps both workers busy to the end
        order = sorted(range(len(uncs)), key=lambda i: -uncs[i].omega)
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            futs = {ex.submit(_work, (cfg, model, uncs[i])): i for i in order}
            for done, fut in enumerate(as_completed(futs), start=1):
                results[futs[fut]] = fut.result()
                _progress(done, len(uncs), t0, progress)
    return model, results  # type: ignore[return-value]
