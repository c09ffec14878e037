"""Resilient controller (paper Algorithm 2, docs/FORMULATION.md §4, §5): grid-point selection + adaptive horizon.

Implements the controller protocol of runtime/sim/simulator.py (reset(), step(...) ->
StepResult). Per control step:

1. x0 = the measurement y (the paper does; no state estimator).
2. Grid point q: the ||y|| level is the smallest ||y||_q >= ||y|| (the largest
   level if ||y|| exceeds them all: info 'ynorm_above_grid'); among the certified
   points of that level, the one with the smallest omega_q >= omega. If omega
   exceeds the largest certified omega_q of that level, the largest certified one
   is used and info['omega_flag'] = 'omega_above_certified'.
   mode="oracle": omega = the true omega of the coming period (omega_next).
   mode="detector": omega = omega_hat + margin, omega_hat the moving average of the
   residual detector's flags (runtime/control/detector.py) over the previous sub-steps, fed
   with the measured sub-steps y_sub and the commanded input u_prev (Algorithm 2); with
   selection "hold" (NOT IN THE PAPER, offline/detection.py hold_omega) omega is held after an
   alarm (+ hold_boost) and decays by hold_decay per period.
3. All N_t are solved (runtime/control/reference.py); the cheapest feasible first input is
   applied. No feasible N_t -> u = sat(K_q x0), status 'fallback'.
4. x0 outside X (or a ||y|| level without any certified point): the reference API
   raises; the controller catches it and returns the fallback with status
   'fallback' and info['reason'] naming the cause, so the simulator keeps running.

StepResult is unchanged; per-step details go to `controller.last_info` (a dict)
and the list `controller.infos` (one dict per step since reset()).
"""
from __future__ import annotations

import numpy as np

from resmpc.offline.detection import SELECTIONS, hold_omega
from resmpc.runtime.control.detector import DetectorParams, ResidualDetector
from resmpc.runtime.control.reference import ReferenceSolver, StateOutsideX, fallback_input
from resmpc.runtime.control.results import StepResult

__all__ = ["ResilientController", "select_point", "MODES"]

MODES = ("oracle", "detector")


def select_point(sets, omega: float, ynorm: float) -> tuple[int | None, list[str]]:
    """Grid point q for (omega, ||y||) per docs/FORMULATION.md §5, and flags (see module docstring).

    Returns (None, flags) when the ||y|| level has no certified point at all.
    """
    flags: list[str] = []
    ys = np.asarray(sets.ynorms, float)
    cand = np.nonzero(ys >= ynorm)[0]
    if len(cand):
        iy = int(cand[0])
    else:
        iy, _ = len(ys) - 1, flags.append("ynorm_above_grid")
    pts = sorted((p for p in sets.points if p.certified and p.i_y == iy), key=lambda p: p.omega)
    if not pts:
        flags.append("no_certified_point")
        return None, flags
    for p in pts:
        if p.omega >= omega:
            return p.q, flags
    flags.append("omega_above_certified")
    return pts[-1].q, flags


class ResilientController:
    """The resilient MPC of the paper on an OfflineSets artefact.

    sets: resmpc.offline.artifact.OfflineSets. mode: "oracle" (omega_next from the
    simulator). feedback: "full" (disturbance feedback) or "fixed" (NOT IN THE PAPER:
    M from K_q). horizons: the N_t set (default 1..N). exact_clip: N_t = 1 by the clip.
    bound: "paper" or "centred" (NOT IN THE PAPER, offline/qp.py) for N_t > 1.
    solver: hook for another per-step solver with ReferenceSolver's solve(q, x0) /
    feasible(q, x0) interface (runtime/control/cbinding.py CSolver: the generated C); default
    ReferenceSolver(sets, feedback, horizons, exact_clip).
    selection: the grid-point selection in mode 'detector', "paper" or "hold" (NOT IN THE PAPER); None: the
    detector parameters' (the config's [detector] selection).
    """

    def __init__(self, sets, *, mode: str = "oracle", feedback: str = "full", horizons=None,
                 exact_clip: bool = True, detector: DetectorParams | None = None, margin: float = 0.0,
                 solver=None, bound: str = "paper", selection: str | None = None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if mode == "detector" and detector is None:
            raise ValueError("mode='detector' needs detector=DetectorParams (runtime.detector.detector_params)")
        self.detector = ResidualDetector(detector) if detector is not None else None
        self.margin = float(margin)
        self.selection = selection or (detector.selection if detector is not None else "paper")
        if self.selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got {selection!r}")
        self._held = self._hold_start()       # selection "hold": the omega of the previous period
        self._det_started = False
        if not sets.certified:
            raise ValueError("the offline sets have no certified grid point; nothing to control with")
        self.sets = sets
        self.mode = mode
        self.solver = solver if solver is not None else \
            ReferenceSolver(sets, feedback=feedback, horizons=horizons, exact_clip=exact_clip, bound=bound)
        self.infos: list[dict] = []
        self.last_info: dict = {}

    def reset(self) -> None:
        self.infos = []
        self.last_info = {}
        if self.detector is not None:
            self.detector.reset()
        self._det_started = False
        self._held = self._hold_start()

    def _hold_start(self) -> float:
        return float(self.detector.p.hold_start) if self.detector is not None else 0.0

    def _detect(self, y, y_sub, u_prev) -> tuple[float, list]:
        """Run the detector over the last period's sub-steps; omega = omega_hat + margin (selection "hold":
        hold_omega of it and the previous period's omega)."""
        det = self.detector
        steps = []
        if not self._det_started:
            y0 = np.asarray(y, float)
            det.reset(np.where(np.isfinite(y0), y0, 0.0))     # filter starts at the first measurement (as C)
            self._det_started = True
        elif y_sub is not None:
            steps = det.run_period(np.asarray(y_sub, float), np.asarray(u_prev, float))
        if self.selection == "paper":
            return det.omega_hat + self.margin, steps
        p = det.p
        self._held = hold_omega(det.omega_hat, self.margin, self._held, p.hold_boost, p.hold_decay)
        return self._held, steps

    def _omega(self, omega_next) -> float:
        if omega_next is None:
            raise ValueError("ResilientController(mode='oracle') needs omega_next from the simulator "
                             "(simulate(..., oracle=True))")
        w = float(omega_next)
        if not np.isfinite(w):
            raise ValueError(f"omega_next must be finite, got {omega_next!r}")
        return w

    def step(self, y, y_sub, u_prev, omega_next) -> StepResult:
        det_steps = []
        if self.mode == "detector":
            omega, det_steps = self._detect(y, y_sub, u_prev)
        else:
            omega = self._omega(omega_next)
        sets = self.sets
        y = np.asarray(y, float).reshape(-1)
        if y.shape != (sets.n,):
            raise ValueError(f"y must have shape ({sets.n},), got {y.shape}")
        ynorm = float(np.linalg.norm(y)) if np.all(np.isfinite(y)) else float("inf")
        q, flags = select_point(sets, omega, ynorm)
        info = {"omega": omega, "ynorm": ynorm, "q": q, "flags": flags,
                "omega_flag": "omega_above_certified" if "omega_above_certified" in flags else "",
                "reason": "", "statuses": {}, "costs": {}, "seconds": 0.0,
                "det_statistic": [d.statistic for d in det_steps], "det_flag": [d.flag for d in det_steps]}
        if q is None:
            # no certified point at this ||y|| level: saturated gain of the nearest certified point
            p = max(sets.certified, key=lambda p: (p.i_y, p.omega))   # highest level, most robust gain
            u = fallback_input(sets, p, np.nan_to_num(y))
            info["reason"] = "no certified grid point for this ||y|| level"
            return self._done(info, StepResult(u=u, status="fallback", n_t=0, q=p.q, omega_hat=omega))
        point = sets.points[q]
        try:
            res = self.solver.solve(q, y)
        except StateOutsideX as e:
            info["reason"] = str(e)
            u = fallback_input(sets, point, y)
            return self._done(info, StepResult(u=u, status="fallback", n_t=0, q=q, omega_hat=omega))
        except ValueError as e:            # non-finite measurement
            info["reason"] = str(e)
            u = fallback_input(sets, point, np.zeros(sets.n))
            return self._done(info, StepResult(u=u, status="fallback", n_t=0, q=q, omega_hat=omega))
        info["statuses"], info["costs"], info["seconds"] = res.statuses, res.costs, res.seconds
        if res.status == "fallback":
            info["reason"] = "no N_t feasible"
        return self._done(info, StepResult(u=res.u, status=res.status, n_t=res.n_t, q=q, cost=res.cost,
                                           omega_hat=omega))

    def _done(self, info: dict, r: StepResult) -> StepResult:
        info["status"] = r.status
        info["n_t"] = r.n_t
        self.last_info = info
        self.infos.append(info)
        return r
