"""The settings of the disturbance-feedback constraint-generation solver, once for both solvers.

The generated C (codegen/df_tables.py writes them into resmpc_df_config.h) and the Python reference
(runtime/control/df_reference.py) read the same frozen dataclass. docs/DF_SOLVER.md explains each.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["DFSettings", "DF_SETTINGS", "df_settings_dict"]


@dataclass(frozen=True)
class DFSettings:
    viol_tol: float = 1e-9        # scaled robust-row violation accepted as feasible
    cuts_per_round: int = 10
    max_rounds: int = 200         # bounded work (RESMPC_ERR_ITER / 'solver_error' beyond)
    # cuts held by the C solver (its LDP capacity, at least pool_cap(nz); the cuts outside DAQP's working set are
    # dropped when full, the Python reference keeps up to max_cuts). 48, not 64: the same instructions per
    # warm-started step on the bench's states, and the ECU profile df fits 64 KiB of RAM (docs/ECU.md).
    pool_cap: int = 48
    max_cuts: int = 1024          # the Python reference's pool bound
    warm_cuts: int = 32           # cuts carried per horizon in a caller-owned resmpc_df_warm
    # proximal weight on M in cost units (ACC's Hv diagonal is 8-21) until the first round whose point satisfies
    # every robust row, eps_prox_final from then on (docs/DF_SOLVER.md: 1e-3 throughout let the iterates zigzag
    # between sign patterns for tens of rounds near the boundary, 1 throughout made the last proximal steps slow)
    eps_prox: float = 1.0
    eps_prox_final: float = 1e-3
    seed_dist: float = 1e-6       # a cold solve this close (box-scaled) inside a stored facet starts from its cuts
    eps_phase1: float = 1e-8      # proximal weight on z in the phase-1 problem (certificates)
    phase1_steps: int = 16        # phase-1 steps; none certifies: tolerance level at the boundary, 'solver_error'
    prox_tol: float = 1e-11       # proximal step converged: eps |dM|_inf <= prox_tol (1 + |f|_inf)
    farkas_tol: float = 1e-9      # certificate: boxmin(D'y)'z - y'rhs > farkas_tol sum_c y_c (1 + |rhs_c| + |d_c|'|box|)
    primal_tol: float = 1e-12     # DAQP's primal tolerance (on the normalised LDP rows)
    daqp_iter_limit: int = 2000   # DAQP iterations per LDP (C)
    hot_iter_limit: int = 100     # ... of a hot-started LDP (C)


DF_SETTINGS = DFSettings()


def df_settings_dict(s: DFSettings = DF_SETTINGS) -> dict:
    """The settings as a plain dict (what manifests and the bench record)."""
    return asdict(s)
