"""Detector design values resolved offline (paper §4, docs/FORMULATION.md §5).

One place that turns the [detector] table (as a DetectorConfig or as the resolved
config dict inside sets.json) into the numbers the online detector uses, so the
Python detector (runtime/detector.py) and the generated C (codegen/) cannot drift:
Q_f, R_f, P_0, the threshold T (the chi-square quantile with n degrees of freedom
for the configured false-alarm rate unless T is given), the window and the margin.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

__all__ = ["DetectorDesign", "chi2_threshold", "detector_design"]


def chi2_threshold(false_alarm: float, n: int) -> float:
    """T with P(chi2_n > T) = false_alarm: the test's false-alarm rate under Gaussian residuals."""
    return float(chi2.ppf(1.0 - false_alarm, n))


@dataclass(frozen=True, eq=False)
class DetectorDesign:
    Qf: np.ndarray        # process noise covariance of the filter (n, n)
    Rf: np.ndarray        # measurement noise covariance (n, n)
    P0: np.ndarray        # initial covariance (n, n)
    threshold: float      # T: flag when r' S^-1 r > T
    window: int           # moving-average window of the flags [sub-steps]
    margin: float         # omega used for the selection = omega_hat + margin


def detector_design(det, n: int) -> DetectorDesign:
    """DetectorDesign from a DetectorConfig or its dict form (sets.json 'config.detector')."""
    get = (lambda k: det[k]) if isinstance(det, dict) else (lambda k: getattr(det, k))
    mat = lambda k: np.array(get(k), dtype=float).reshape(n, n)  # noqa: E731
    T = get("threshold")
    T = chi2_threshold(float(get("false_alarm")), n) if T is None else float(T)
    return DetectorDesign(mat("Qf"), mat("Rf"), mat("P0"), T, int(get("window")), float(get("margin")))
