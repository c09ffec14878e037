"""Kalman-filter residual detector and attack-intensity estimate (paper §4, docs/FORMULATION.md §5).

A filterpy Kalman filter runs on the sub-step model (A_s, B_s, C = I) with the
*commanded* input. Each sub-step: residual r = y - C x^{t|t-1}, innovation
covariance P_r = C P C' + R_f, and one of two tests ([detector] kind):
- "chi2" (the paper's): flag when r' P_r^-1 r > T (T: the chi-square quantile, n degrees of
  freedom, of the configured false-alarm rate, or explicit);
- "glr" (NOT IN THE PAPER; docs/EXPERIMENTS.md): a DoS removes the known commanded input, so the
  two hypotheses "applied" (y ~ N(x^-, P_r)) and "blocked" (y ~ N(x^- - b, P_r), b = B_s u) are
  tested against each other: statistic z = -b' P_r^-1 r / sqrt(b' P_r^-1 b) (the log-likelihood
  ratio, normalised: N(0, 1) when applied, N(sqrt(b' P_r^-1 b), 1) when blocked; 0 when b = 0),
  flag when z > T; on a flag the prediction is moved to the blocked hypothesis (x^- - b) before the
  update, so that the filter follows the plant through the attack (decision feedback).
omega_hat = backward moving average of the flags over `window` sub-steps.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from resmpc.offline.detection import chi2_threshold, detector_design

__all__ = ["chi2_threshold", "TUNING_SEED_BASE", "check_evaluation_seed", "DetectorParams", "detector_params", "detector_params_from_sets", "DetectorStep",
           "ResidualDetector", "detection_quality"]


# Seeds that tune a detector (bench/detector_calibrate.py, bench/detector_tuning.py) are >= TUNING_SEED_BASE;
# the experiments that report detection (resmpc experiment --seed s) use s < TUNING_SEED_BASE. A seed s names
# the stream SeedSequence(s) (all runs of an experiment derive from it), so the two sets never share a stream.
TUNING_SEED_BASE = 10_000


def check_evaluation_seed(seed: int, tuning_seeds: tuple[int, int] | None) -> None:
    """Refuse an evaluation seed that a detector may have been tuned on (ValueError)."""
    lo, hi = tuning_seeds if tuning_seeds is not None else (TUNING_SEED_BASE, TUNING_SEED_BASE)
    if int(seed) >= TUNING_SEED_BASE or lo <= int(seed) < hi:
        raise ValueError(f"seed {seed} is reserved for detector tuning (tuning seeds >= {TUNING_SEED_BASE}"
                         + (f", this config's [{lo}, {hi})" if tuning_seeds else "") + "): evaluate on a seed below "
                         f"{TUNING_SEED_BASE}")


MAX_ABS = 1e12   # a sub-step measurement beyond this is a sensor fault (RESMPC_DET_MAX_ABS in the C)


@dataclass(frozen=True, eq=False)
class DetectorParams:
    As: np.ndarray
    Bs: np.ndarray
    Qf: np.ndarray
    Rf: np.ndarray
    P0: np.ndarray
    threshold: float
    window: int
    kind: str = "chi2"        # "chi2" | "glr" (offline/detection.py KINDS)


def detector_params(cfg, model) -> DetectorParams:
    """Parameters from the config's [detector] table and the sub-step model."""
    d = detector_design(cfg.detector, cfg.n)
    return DetectorParams(model.As, model.Bs, d.Qf, d.Rf, d.P0, d.threshold, d.window, d.kind)


def detector_params_from_sets(sets) -> DetectorParams:
    """Parameters as compiled into the generated C: the sets' resolved [detector] table and As, Bs."""
    d = detector_design(sets.config["detector"], sets.n)
    return DetectorParams(sets.As, sets.Bs, d.Qf, d.Rf, d.P0, d.threshold, d.window, d.kind)


@dataclass(frozen=True, eq=False)
class DetectorStep:
    residual: np.ndarray      # r = y - C x^{t|t-1} (glr: of the hypothesis decided, the one updated with)
    S: np.ndarray             # innovation covariance
    statistic: float          # chi2: r' S^-1 r; glr: z of the module docstring
    flag: bool                # statistic > threshold


class ResidualDetector:
    """Per-sub-step attack flags and the moving-average intensity omega_hat."""

    def __init__(self, params: DetectorParams, x0: np.ndarray | None = None):
        self.p = params
        self.reset(x0)

    def reset(self, x0: np.ndarray | None = None) -> None:
        n, m = self.p.Bs.shape
        kf = KalmanFilter(dim_x=n, dim_z=n, dim_u=m)
        kf.F, kf.B, kf.H = self.p.As.copy(), self.p.Bs.copy(), np.eye(n)
        kf.Q, kf.R, kf.P = self.p.Qf.copy(), self.p.Rf.copy(), self.p.P0.copy()
        kf.x = np.zeros((n, 1)) if x0 is None else np.asarray(x0, float).reshape(n, 1)
        self.kf = kf
        self.flags: deque[bool] = deque(maxlen=self.p.window)

    def step(self, y: np.ndarray, u_cmd: np.ndarray) -> DetectorStep:
        """One sub-step: predict with the commanded input, test the residual, update.

        A non-finite or absurd (|y_i| > MAX_ABS) measurement (sensor fault) is not used: predict
        only, no flag (as the generated C, resmpc_control).
        """
        kf = self.kf
        u = np.asarray(u_cmd, float).reshape(-1, 1)
        kf.predict(u=u)
        z = np.asarray(y, float).reshape(-1, 1)
        if not np.all(np.isfinite(z)) or np.any(np.abs(z) > MAX_ABS):
            self.flags.append(False)
            n = len(z)
            return DetectorStep(np.full(n, np.nan), np.asarray(kf.P, float) + self.p.Rf, 0.0, False)
        if self.p.kind == "glr":
            stat = self._glr(z, u)
            flag = stat > self.p.threshold
            if flag:
                kf.x = kf.x - self.p.Bs @ u          # decision feedback: predict as blocked
        kf.update(z)
        r = np.asarray(kf.y, float).ravel()
        S = np.asarray(kf.S, float)
        if self.p.kind != "glr":
            stat = float(r @ np.linalg.solve(S, r))
            flag = stat > self.p.threshold
        self.flags.append(flag)
        return DetectorStep(r, S, stat, flag)

    def _glr(self, z: np.ndarray, u: np.ndarray) -> float:
        """z = -b' S^-1 r / sqrt(b' S^-1 b) at the predicted state (0 when b' S^-1 b is not positive)."""
        b = (self.p.Bs @ u).ravel()
        S = np.asarray(self.kf.P, float) + self.p.Rf
        r = (z - self.kf.x).ravel()
        w = np.linalg.solve(S, b)
        d = float(b @ w)
        return float(-(w @ r) / np.sqrt(d)) if d > 0.0 and np.isfinite(d) else 0.0

    def run_period(self, y_sub: np.ndarray, u_cmd: np.ndarray) -> list[DetectorStep]:
        """All sub-steps of one control period (measurements y_sub (S, n), held input u_cmd)."""
        return [self.step(y, u_cmd) for y in y_sub]

    @property
    def omega_hat(self) -> float:
        """Backward moving average of the flags over the window (0 before any sub-step)."""
        return float(np.mean(self.flags)) if self.flags else 0.0


def detection_quality(flags: np.ndarray, blocked: np.ndarray, u_cmd: np.ndarray, level: float) -> dict:
    """Per-sub-step rates against the true attack signal.

    tpr_conditioned counts only blocked sub-steps whose commanded input has
    |u| >= level: blocking a (near-)zero input changes nothing and cannot be seen.
    """
    flags, blocked = np.asarray(flags, bool), np.asarray(blocked, bool)
    big = np.max(np.abs(np.atleast_2d(np.asarray(u_cmd, float).reshape(len(flags), -1))), axis=1) >= level
    def rate(num, den):
        return float(num.sum() / den.sum()) if den.sum() else float("nan")
    return {"fpr": rate(flags & ~blocked, ~blocked), "tpr": rate(flags & blocked, blocked),
            "tpr_conditioned": rate(flags & blocked & big, blocked & big),
            "n_blocked": int(blocked.sum()), "n_blocked_visible": int((blocked & big).sum()),
            "n_free": int((~blocked).sum()), "level": level}
