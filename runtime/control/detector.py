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
- "lag" (NOT IN THE PAPER; docs/FORMULATION.md §5): fixed-lag likelihood-ratio test. The decision about
  sub-step j is made L = `lag` sub-steps later, from the innovations of sub-steps j..j+L: a blocked input
  at j leaves the known signature mu_j = -b_j, mu_{i+1} = A_s (I - K_i) mu_i in them (Willsky-Jones, a
  jump of known direction and size), so the log-likelihood ratio "j blocked, j+1..j+L as decided so far"
  vs "j applied" is  N - D/2  with N = sum_i mu_i' S_i^-1 r_i, D = sum_i mu_i' S_i^-1 mu_i; flag when
  > T (and the measurement at j was used). On a flag the stored residuals of j+1..j+L and the filter
  estimate move to the blocked hypothesis (decision feedback). With L = 0 this is the "glr" decision
  with the unnormalised statistic. Flags come L sub-steps late; the first L after a reset decide nothing.
omega_hat = backward moving average of the (decided) flags over `window` sub-steps.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from resmpc.offline.detection import chi2_threshold, detector_design

__all__ = ["chi2_threshold", "visibility_level", "TUNING_SEED_BASE", "check_evaluation_seed", "DetectorParams", "detector_params", "detector_params_from_sets", "DetectorStep",
           "ResidualDetector", "replay", "detection_quality", "np_bound"]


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
    kind: str = "chi2"        # "chi2" | "glr" | "lag" (offline/detection.py KINDS)
    lag: int = 0              # kind "lag": decisions L sub-steps late
    selection: str = "paper"  # the omega of the grid-point selection: "paper" | "hold" (offline/detection.py)
    hold_boost: float = 0.0   # "hold": offline/detection.py hold_omega
    hold_decay: float = 0.0
    hold_start: float = 0.0


def detector_params(cfg, model) -> DetectorParams:
    """Parameters from the config's [detector] table and the sub-step model."""
    d = detector_design(cfg.detector, cfg.n)
    return DetectorParams(model.As, model.Bs, d.Qf, d.Rf, d.P0, d.threshold, d.window, d.kind, d.lag, d.selection,
                          d.hold_boost, d.hold_decay, d.hold_start)


def detector_params_from_sets(sets) -> DetectorParams:
    """Parameters as compiled into the generated C: the sets' resolved [detector] table and As, Bs."""
    d = detector_design(sets.config["detector"], sets.n)
    return DetectorParams(sets.As, sets.Bs, d.Qf, d.Rf, d.P0, d.threshold, d.window, d.kind, d.lag, d.selection,
                          d.hold_boost, d.hold_decay, d.hold_start)


@dataclass(frozen=True, eq=False)
class DetectorStep:
    residual: np.ndarray      # r = y - C x^{t|t-1} (glr: of the hypothesis decided, the one updated with)
    S: np.ndarray             # innovation covariance
    statistic: float          # chi2: r' S^-1 r; glr: z of the module docstring; lag: N - D/2 of sub-step k - lag
    flag: bool                # statistic > threshold (lag: the decision about sub-step k - lag)
    decided: bool = True      # lag: False in the first `lag` sub-steps after a reset (no decision, no flag)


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
        self.pending: deque[dict] = deque()      # kind "lag": the undecided sub-steps (at most lag + 1)

    def step(self, y: np.ndarray, u_cmd: np.ndarray) -> DetectorStep:
        """One sub-step: predict with the commanded input, test the residual, update.

        A non-finite or absurd (|y_i| > MAX_ABS) measurement (sensor fault) is not used: predict
        only, no flag (as the generated C, resmpc_control).
        """
        kf = self.kf
        u = np.asarray(u_cmd, float).reshape(-1, 1)
        kf.predict(u=u)
        z = np.asarray(y, float).reshape(-1, 1)
        if self.p.kind == "lag":
            return self._lag_step(z, u)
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

    def _lag_step(self, z: np.ndarray, u: np.ndarray) -> DetectorStep:
        """kind "lag" after the prediction: update, store the sub-step, decide the one `lag` sub-steps back."""
        kf, n = self.kf, self.p.As.shape[0]
        b = (self.p.Bs @ u).ravel()
        if not np.all(np.isfinite(z)) or np.any(np.abs(z) > MAX_ABS):     # predict only: no information
            r, S = np.full(n, np.nan), np.asarray(kf.P, float) + self.p.Rf
            self.pending.append({"r": np.zeros(n), "W": np.zeros((n, n)), "IK": np.eye(n), "b": b, "ok": False})
        else:
            kf.update(z)
            r, S = np.asarray(kf.y, float).ravel(), np.asarray(kf.S, float)
            self.pending.append({"r": r.copy(), "W": np.linalg.inv(S), "IK": np.eye(n) - np.asarray(kf.K, float),
                                 "b": b, "ok": True})
        if len(self.pending) <= self.p.lag:
            return DetectorStep(r, S, 0.0, False, decided=False)
        mu, N, D, mus = -self.pending[0]["b"], 0.0, 0.0, []
        for e in self.pending:                   # signature of "sub-step j blocked" through j..j+lag
            mus.append(mu)
            w = e["W"] @ mu
            N += float(w @ e["r"])
            D += float(w @ mu)
            post = e["IK"] @ mu                  # its effect on the posterior estimate of that sub-step
            mu = self.p.As @ post
        ok = self.pending[0]["ok"]               # an unmeasured sub-step is not decided blocked: statistic 0
        stat = N - 0.5 * D if ok and np.isfinite(N) and np.isfinite(D) else 0.0
        flag = bool(stat > self.p.threshold)
        if flag:                                 # decision feedback: the blocked hypothesis from now on
            for e, m in zip(self.pending, mus):
                e["r"] = e["r"] - m
            kf.x = kf.x + post.reshape(-1, 1)
        self.pending.popleft()
        self.flags.append(flag)
        return DetectorStep(r, S, float(stat), flag)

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


def replay(params: DetectorParams, y0: np.ndarray, y_sub: np.ndarray, u_sub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The detector run open loop from y0 over the sub-steps (y_sub[j], u_sub[j]): (statistic, flag) per sub-step,
    aligned to the sub-step each decision is about (kind "lag": the last `lag` sub-steps stay undecided, so the
    arrays have len(y_sub) - lag entries)."""
    det = ResidualDetector(params, np.nan_to_num(np.asarray(y0, float)))
    steps = [det.step(y, u) for y, u in zip(y_sub, u_sub)]
    lag = params.lag if params.kind == "lag" else 0
    done = steps[lag:]
    return np.array([s.statistic for s in done], float), np.array([s.flag for s in done], bool)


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


def np_bound(params: DetectorParams, u_runs: list, blocked_runs: list, level: float, fpr: float = 0.01,
             lag: int = 0) -> dict:
    """Neyman-Pearson bound on the conditioned TPR of a per-sub-step test at per-sub-step FPR `fpr`.

    Per run (u_runs[i]: (J, m) commanded input per sub-step, blocked_runs[i]: (J,)), for each blocked sub-step
    k with |u_k| >= level: the innovation mean shift of that sub-step alone is m = -C B_s u_k (C = I) with
    covariance S_k (the filter's, from the covariance recursion from P0: it does not depend on the data),
    d'_k = sqrt(m' S_k^-1 m); a test that sees only this shift (known, one-sided) has TPR at most
    Phi(d'_k - z_{1-fpr}). lag > 0: the same with the shift's known signature over sub-steps k..k+lag
    (mu_{i+1} = A_s (I - K_i) mu_i, later sub-steps applied): d'^2 = sum_i mu_i' S_i^-1 mu_i.
    Returns the mean bound over those sub-steps, their count and the d' range.
    """
    from scipy.stats import norm
    n = params.As.shape[0]
    z = float(norm.ppf(1.0 - fpr))
    d = []
    for u_sub, blocked in zip(u_runs, blocked_runs):
        blocked = np.asarray(blocked, bool)
        u_sub = np.asarray(u_sub, float).reshape(len(blocked), -1)
        vis = blocked & (np.max(np.abs(u_sub), axis=1) >= level)
        P = np.asarray(params.P0, float).copy()
        W, IK = [], []
        for _ in range(len(blocked)):            # filterpy's covariance recursion (Joseph form)
            P = params.As @ P @ params.As.T + params.Qf
            Si = np.linalg.inv(P + params.Rf)
            K = P @ Si
            W.append(Si)
            IK.append(np.eye(n) - K)
            P = IK[-1] @ P @ IK[-1].T + K @ params.Rf @ K.T
        for k in np.nonzero(vis)[0]:
            mu, d2 = -(params.Bs @ u_sub[k]).ravel(), 0.0
            for i in range(k, min(len(blocked), k + lag + 1)):
                d2 += float(mu @ W[i] @ mu)
                mu = params.As @ (IK[i] @ mu)
            d.append(np.sqrt(d2))
    d = np.asarray(d, float)
    return {"bound": float(np.mean(norm.cdf(d - z))) if d.size else 0.0, "n": int(d.size),      # n = 0: no such
            "d_min": float(d.min()) if d.size else 0.0, "d_max": float(d.max()) if d.size else 0.0,   # sub-step
            "fpr": float(fpr), "lag": int(lag)}


def visibility_level(params) -> float:
    """|u| whose one-sub-step effect B_s u has unit Mahalanobis norm in the steady innovation covariance.

    S_ss = P_pred + R_f with P_pred the steady-state prior covariance of the detector's Kalman
    filter (DARE of (A_s', I, Q_f, R_f)). A blocked sub-step with |u| below this level moves the
    measurement by less than one innovation standard deviation: it is invisible by construction.
    With m > 1 inputs |u| is max_a |u_a| (as the conditioned TPR uses it) and the level is the worst case over
    that box: 1 / max over the sign vertices s of sqrt(s' B' S^-1 B s) (for m = 1: 1 / sqrt(b' S^-1 b)).
    """
    import math

    import scipy.linalg as sla
    A, B = np.asarray(params.As, float), np.asarray(params.Bs, float)
    n = A.shape[0]
    P = sla.solve_discrete_are(A.T, np.eye(n), np.asarray(params.Qf, float), np.asarray(params.Rf, float))
    S = P + np.asarray(params.Rf, float)
    W = B.T @ np.linalg.solve(S, B)
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * B.shape[1])).reshape(B.shape[1], -1).T
    return float(1.0 / math.sqrt(max(float(s @ W @ s) for s in signs)))
