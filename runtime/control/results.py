"""What a controller returns per control step and the interface the simulator drives.

Kept apart from the simulator so the controller layer (reference, resilient, C binding) needs
neither the simulation layer nor CasADi (the baseline MPC) to be imported.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["StepResult", "Controller"]


@dataclass(frozen=True, eq=False)
class StepResult:
    """What a controller returns per control step (fields not applicable: 0, -1, nan)."""
    u: np.ndarray             # (m,) commanded input
    status: str               # 'ok' | 'fallback' | 'infeasible' | 'solver_error' | ...
    n_t: int = 0              # horizon used (0 if not applicable)
    q: int = -1               # grid point used (-1 if not applicable)
    cost: float = float("nan")       # optimal value of the problem solved
    omega_hat: float = float("nan")  # detector's estimate of omega


class Controller(Protocol):
    """Interface `simulate` drives (the resilient controller and the baseline adapter)."""

    def reset(self) -> None: ...

    def step(self, y: np.ndarray, y_sub: np.ndarray | None, u_prev: np.ndarray,
             omega_next: float | None) -> StepResult: ...
