"""Detector design values resolved offline (paper §4, docs/FORMULATION.md §5).

One place that turns the [detector] table (as a DetectorConfig or as the resolved
config dict inside sets.json) into the numbers the online detector uses, so the
Python detector (runtime/control/detector.py) and the generated C (codegen/) cannot drift:
Q_f, R_f, P_0, the test kind, the threshold T (unless given: for 'chi2' the chi-square
quantile with n degrees of freedom, for 'glr' the one-sided standard normal quantile, of the
configured false-alarm rate; for 'lag' explicit only), the window, the margin, the lag, and the grid-point
selection (omega_hat + margin, or the hold of hold_omega: NOT IN THE PAPER).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2, norm

from resmpc.offline.config import SELECTIONS

__all__ = ["DetectorDesign", "KINDS", "SELECTIONS", "chi2_threshold", "glr_threshold", "detector_design", "hold_omega"]

KINDS = ("chi2", "glr", "lag")   # the tests (runtime/control/detector.py, codegen/c/resmpc_control.c); "lag": fixed-lag


def chi2_threshold(false_alarm: float, n: int) -> float:
    """T with P(chi2_n > T) = false_alarm: the test's false-alarm rate under Gaussian residuals."""
    return float(chi2.ppf(1.0 - false_alarm, n))


def glr_threshold(false_alarm: float) -> float:
    """T with P(N(0, 1) > T) = false_alarm: the GLR statistic's false-alarm rate under Gaussian residuals."""
    return float(norm.ppf(1.0 - false_alarm))


@dataclass(frozen=True, eq=False)
class DetectorDesign:
    Qf: np.ndarray        # process noise covariance of the filter (n, n)
    Rf: np.ndarray        # measurement noise covariance (n, n)
    P0: np.ndarray        # initial covariance (n, n)
    threshold: float      # T: flag when the statistic > T
    window: int           # moving-average window of the flags [sub-steps]
    margin: float         # omega used for the selection = omega_hat + margin
    kind: str = "chi2"    # "chi2": r' S^-1 r; "glr": normalised log-likelihood ratio blocked vs applied;
                          # "lag": log-likelihood ratio over the sub-step and the `lag` later ones (NOT IN THE PAPER)
    lag: int = 0          # kind "lag": the decision about sub-step k is made at sub-step k + lag
    selection: str = "paper"   # "paper": omega = omega_hat + margin; "hold" (NOT IN THE PAPER): hold_omega below
    hold_boost: float = 0.0    # "hold": added to omega_hat + margin while the window holds an alarm
    hold_decay: float = 0.0    # "hold": the held omega drops by this much per control period
    hold_start: float = 0.0    # "hold": the held omega at a (re)start of the controller


def hold_omega(omega_hat: float, margin: float, held: float, boost: float, decay: float) -> float:
    """The "hold" selection (NOT IN THE PAPER, docs/FORMULATION.md section 5): the omega of this period from omega_hat
    (the alarm rate over the window), the margin and the previous period's held omega (hold_start after a reset):
    max(omega_hat + margin (+ boost when omega_hat > 0, i.e. an alarm in the window), held - decay). The same
    floating-point operations in this order are resmpc_control's (codegen/c/resmpc_control.c), so both give the
    same bits."""
    w = omega_hat + margin
    if omega_hat > 0.0:
        w = w + boost
    d = held - decay
    return w if w >= d else d


def detector_design(det, n: int) -> DetectorDesign:
    """DetectorDesign from a DetectorConfig or its dict form (sets.json 'config.detector')."""
    get = (lambda k: det[k]) if isinstance(det, dict) else (lambda k: getattr(det, k))
    mat = lambda k: np.array(get(k), dtype=float).reshape(n, n)  # noqa: E731
    kind = (det.get("kind", "chi2") if isinstance(det, dict) else getattr(det, "kind", "chi2"))
    if kind not in KINDS:
        raise ValueError(f"detector kind must be one of {KINDS}, got {kind!r}")
    T = get("threshold")
    lag = int((det.get("lag", 0) if isinstance(det, dict) else getattr(det, "lag", 0)) or 0)
    if kind == "lag" and not lag >= 1:
        raise ValueError(f"detector kind 'lag' needs lag >= 1, got {lag}")
    if T is None:
        if kind == "lag":       # no closed-form null quantile (the statistic is an unnormalised LLR): calibrate
            raise ValueError("detector kind 'lag' needs an explicit threshold (bench/detector_calibrate.py)")
        fa = float(get("false_alarm"))
        T = chi2_threshold(fa, n) if kind == "chi2" else glr_threshold(fa)
    opt = (lambda k, d: det.get(k, d)) if isinstance(det, dict) else (lambda k, d: getattr(det, k, d))  # noqa: E731
    sel = opt("selection", "paper")       # absent (sets written before the switch existed): the paper's
    if sel not in SELECTIONS:
        raise ValueError(f"detector selection must be one of {SELECTIONS}, got {sel!r}")
    boost, decay, start = (float(opt(k, 0.0)) for k in ("hold_boost", "hold_decay", "hold_start"))
    if not (0.0 <= boost <= 1.0 and 0.0 <= decay <= 1.0 and 0.0 <= start <= 1.0):
        raise ValueError(f"detector hold_boost, hold_decay and hold_start must be in [0, 1], got {boost!r}, {decay!r}, "
                         f"{start!r}")
    return DetectorDesign(mat("Qf"), mat("Rf"), mat("P0"), float(T), int(get("window")), float(get("margin")), kind,
                          lag if kind == "lag" else 0, sel, boost, decay, start)
