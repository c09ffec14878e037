"""Warnings about runs that cannot show what they were meant to show.

A closed loop can run without error and still say nothing: a detector that never alarms, constraints
that never bind, initial states drawn mostly outside the feasible region. Each function returns one
line (or None); the runner and the studies put them into summary.json["warnings"] and the command line
prints them, so such a run is never mistaken for evidence.
"""
from __future__ import annotations

import numpy as np

__all__ = ["initial_draw_warning", "detector_blind_warning", "constraints_idle_warning"]


def initial_draw_warning(drawn: int, kept: int) -> str | None:
    """Most candidate initial states were infeasible for every horizon at omega = 0."""
    if drawn <= 0 or 2 * kept >= drawn:
        return None
    return (f"{drawn - kept} of {drawn} initial-state draws ({100.0 * (drawn - kept) / drawn:.0f} %) were "
            "infeasible for every horizon: the runs start from a small part of the sampled box")


def detector_blind_warning(traces, level: float) -> str | None:
    """Runs with blocked sub-steps of a visible input (commanded |u| >= level) whose omega_hat stayed 0."""
    blind, visible_total = 0, 0
    for tr in traces:
        S = len(tr.blocked) // max(1, len(tr.omega))
        u = np.repeat(np.max(np.abs(np.asarray(tr.u_commanded, float).reshape(len(tr.omega), -1)), axis=1), S)
        visible = int(np.sum(np.asarray(tr.blocked, bool) & (u >= level)))
        if visible and not np.any(np.nan_to_num(np.asarray(tr.omega_hat, float)) > 0.0):
            blind += 1
            visible_total += visible
    if not blind:
        return None
    return (f"in {blind} of {len(traces)} runs the detector never alarmed although {visible_total} blocked sub-steps "
            f"had a commanded |u| >= {level:.3g} (its visibility level): omega_hat stayed 0, so q was chosen as if "
            "there were no attack; tune the [detector] section (threshold, Q_f, R_f)")


def constraints_idle_warning(cost_resilient: float, cost_mpc: float) -> str | None:
    """The resilient controller and the MPC baseline cost the same: no constraint was ever active."""
    a, b = float(cost_resilient), float(cost_mpc)
    if not (np.isfinite(a) and np.isfinite(b)) or abs(a - b) > 1e-6 * max(abs(a), abs(b), 1e-300):
        return None
    return (f"resilient and MPC mean cost agree to 6 digits ({a:.6g}): the constraints never bind on these runs, "
            "so they do not exercise the method (larger initial states or a stronger attack would)")
