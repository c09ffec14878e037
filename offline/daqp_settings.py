"""DAQP's pinned version and the settings the generated C gives it (fixed-feedback and vertex QPs).

Shared by the offline LDP maths (offline/ldp.py) and the emitters (codegen/ff_tables.py, vqp_tables.py,
df_tables.py), so the numbers exist once.
"""
from __future__ import annotations

__all__ = ["DAQP_VERSION", "DAQP_SHA256", "DAQP_SETTINGS", "INF"]

DAQP_VERSION = "0.11.0"
# sha256 of PyPI's daqp-0.11.0.tar.gz (the source distribution whose csrc/ the C build compiles)
DAQP_SHA256 = "2f27baf18d2acca14186498e651b34e0bed455627e777d3fd8ba655e7e40f920"
# DAQP settings written into the generated C (DAQPSettings fields of the same name). max_iter: hard cap
# on DAQP iterations per solve (RESMPC_FF_MAX_ITER, overridable with -DRESMPC_FF_MAX_ITER=k);
# check_tol: our own acceptance test of DAQP's point (every row, relative like runtime/control/reference.py).
DAQP_SETTINGS = dict(primal_tol=1e-9, dual_tol=1e-12, zero_tol=1e-11, pivot_tol=1e-8, progress_tol=1e-14,
                     cycle_tol=10, max_iter=100, fval_bound=1e30, rho_soft=1e-6, sing_tol=3.7e-11,
                     refactor_tol=1e-9, check_tol=1e-7)
INF = 1e30                  # DAQP_INF: |bound| >= INF means no bound
