"""Standard (non-resilient) MPC baseline, solved with CasADi + Ipopt (docs/FORMULATION.md §6).

As the paper's comparison: the nominal controller model (A_tau, B_tau of
`DiscreteModel`), the same Q, R, N, state box X and input box U, terminal cost
P from the nominal LQR Riccati equation, no terminal set, no constraint
tightening, no knowledge of the attack. Cost (same convention as docs/FORMULATION.md §4):
    sum_{k=0}^{N-1} (x_k' Q x_k + u_k' R u_k) + x_N' P x_N,
    x_{k+1} = A x_k + B u_k, u_k in U (k = 0..N-1), x_k in X (k = 1..N),
x_0 = the measurement (not constrained: a measured x_0 outside X must not make
the problem infeasible by itself).

The NLP (a convex QP) is built once with x_0 as parameter and reused. Ipopt is
warm started from the previous solution shifted by one step (last input
repeated, last state propagated). When Ipopt does not succeed the first input
of its last iterate, clipped to U (0 if not finite), is returned with the status.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from resmpc.offline.gains import lqr

__all__ = ["BaselineMPC"]

_INFEASIBLE = {"Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility"}


class BaselineMPC:
    """Nominal MPC with LQR terminal cost; `solve(x0)` returns (u0, status, cost)."""

    def __init__(self, cfg, model, *, max_iter: int = 500, tol: float = 1e-9, terminal: str = "lqr"):
        """Build the parametric QP once (docs/FORMULATION.md §6: same Q, R, N, X, U as the resilient scheme).

        terminal="none" drops the terminal cost (a labelled variant for runtime/studies/paper_claim.py, not the baseline).
        """
        if terminal not in ("lqr", "none"):
            raise ValueError(f"terminal must be 'lqr' or 'none', got {terminal!r}")
        A, B = np.asarray(model.A, float), np.asarray(model.B, float)
        n, m = B.shape
        Q, R, N = np.asarray(cfg.cost.Q, float), np.asarray(cfg.cost.R, float), int(cfg.cost.N)
        c = cfg.constraints
        self.A, self.B, self.Q, self.R, self.N, self.n, self.m = A, B, Q, R, N, n, m
        self.K, self.P = lqr(A, B, Q, R)      # nominal LQR: terminal cost P, terminal law u = K x
        if terminal == "none":
            self.P = np.zeros_like(self.P)
        self.u_min, self.u_max = np.asarray(c.u_min, float), np.asarray(c.u_max, float)
        self.x_min, self.x_max = np.asarray(c.x_min, float), np.asarray(c.x_max, float)

        # decision vector w = [u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N]
        nz = m + n
        w = ca.SX.sym("w", N * nz)
        x0 = ca.SX.sym("x0", n)
        Us = [w[k * nz:k * nz + m] for k in range(N)]
        Xs = [x0] + [w[k * nz + m:(k + 1) * nz] for k in range(N)]
        Qc, Rc, Pc, Ac, Bc = (ca.DM(M) for M in (Q, R, self.P, A, B))
        J = 0
        g = []
        for k in range(N):
            J += ca.bilin(Qc, Xs[k], Xs[k]) + ca.bilin(Rc, Us[k], Us[k])
            g.append(Xs[k + 1] - (ca.mtimes(Ac, Xs[k]) + ca.mtimes(Bc, Us[k])))
        J += ca.bilin(Pc, Xs[N], Xs[N])
        opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
                "ipopt.hessian_constant": "yes", "ipopt.jac_c_constant": "yes",
                "ipopt.jac_d_constant": "yes", "error_on_fail": False}
        self._solver = ca.nlpsol("baseline_mpc", "ipopt",
                                 {"x": w, "p": x0, "f": J, "g": ca.vertcat(*g)}, opts)
        self._lbw = np.tile(np.concatenate([self.u_min, self.x_min]), N)
        self._ubw = np.tile(np.concatenate([self.u_max, self.x_max]), N)
        self._ng = N * n
        self._nz = nz
        self.reset()

    def reset(self) -> None:
        """Forget the warm start (start of a new closed-loop run)."""
        self._w_prev = None

    def _warm_start(self, x0: np.ndarray) -> np.ndarray:
        """Previous solution shifted by one step, or a saturated-LQR rollout on a cold start."""
        N, n, m, nz = self.N, self.n, self.m, self._nz
        if self._w_prev is None:
            w = np.empty(N * nz)
            x = x0.copy()
            for k in range(N):
                u = np.clip(self.K @ x, self.u_min, self.u_max)
                x = self.A @ x + self.B @ u
                w[k * nz:k * nz + m], w[k * nz + m:(k + 1) * nz] = u, x
            return w
        w = np.empty(N * nz)
        w[:-nz] = self._w_prev[nz:]
        u_last = self._w_prev[(N - 1) * nz:(N - 1) * nz + m]
        x_last = self._w_prev[(N - 1) * nz + m:]
        w[-nz:-n] = u_last
        w[-n:] = self.A @ x_last + self.B @ u_last
        return w

    def solve(self, x0: np.ndarray) -> tuple[np.ndarray, str, float]:
        """Solve the baseline QP at x0: (first input (m,), 'ok'|'infeasible'|'solver_error', cost).

        cost is the optimal value (includes x0'Qx0) when status is 'ok', else nan.
        """
        x0 = np.asarray(x0, float).reshape(self.n)
        if not np.all(np.isfinite(x0)):
            return np.zeros(self.m), "solver_error", float("nan")
        w_init = self._warm_start(x0)
        try:
            sol = self._solver(x0=w_init, p=x0, lbx=self._lbw, ubx=self._ubw,
                               lbg=np.zeros(self._ng), ubg=np.zeros(self._ng))
            stats = self._solver.stats()
            w = np.asarray(sol["x"], float).reshape(-1)
            f = float(sol["f"])
        except RuntimeError:
            stats, w, f = {"success": False, "return_status": "exception"}, np.full(w_init.size, np.nan), np.nan
        u0 = w[:self.m]
        u0 = np.clip(u0, self.u_min, self.u_max) if np.all(np.isfinite(u0)) else np.zeros(self.m)
        if stats.get("success", False):
            status, cost = "ok", f
        elif stats.get("return_status", "") in _INFEASIBLE:
            status, cost = "infeasible", float("nan")
        else:
            status, cost = "solver_error", float("nan")
        self._w_prev = w if np.all(np.isfinite(w)) else None
        return u0, status, cost
