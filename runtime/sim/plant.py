"""The simulated truth: sub-step plant with unmodeled dynamics, disturbance, sensor noise.

docs/FORMULATION.md §5, §6. Decisions (all fixed here, none of them tunable at run time
except through the config's bounds):

- Sub-step dynamics (t_s = tau / substeps, exact ZOH matrices As, Bs of the
  continuous model from `resmpc.offline.model.discretize`):
      x_{j+1} = As x_j + Bs u_applied_j + e,
  with u_applied_j = 0 on blocked sub-steps (DoS on the actuator link), else the
  commanded input held over the whole control period (zero-order hold).
- Unmodeled dynamics Delta_i(x) = eta_i * s * tanh(v_i . x / s), s = 10, with
  unit vectors v_i drawn once per plant (seeded). Since |d/dz s tanh(z/s)| <= 1,
  Delta_i is Lipschitz with constant eta_i in the 2-norm and
  |Delta_i(x)| <= eta_i ||x|| (Delta(0) = 0), as the paper's Assumption 1 needs.
- External disturbance d_k uniform in the box |d| <= d_ext, drawn once per
  control period.
- Delta(x_k) and d_k are held over the period and injected per sub-step as
  e = G^{-1} (tau Delta(x_k) + d_k), G = sum_{j=0}^{S-1} As^j, so that their
  effect over one period is exactly tau Delta(x_k) + d_k, i.e. the paper's
  discrete model (eq. Attack_lin):
      x_{k+1} = A_true x_k + B_eff(pattern) u_k + tau Delta(x_k) + d_k,
  B_eff(pattern) = sum_{unblocked j} As^{S-1-j} Bs. A singular G is rejected.
- Measurement at every sub-step: y = (I + chi) x + eps with chi_i uniform in
  [-chi_bar_i, chi_bar_i] and eps_i uniform in [-eps_bar_i, eps_bar_i], drawn
  independently per sub-step and component (uniform, not truncated Gaussian).
- Polytopic uncertainty form (user-given dA/dB vertices, no DoS layer): chi =
  eps = eta = 0 and d_k uniform in |d| <= uncertainty.w_max per period; the
  truth is the nominal model plus that additive disturbance.

Random numbers are drawn in a fixed order per period (d, then chi, then eps),
so a seeded `numpy.random.Generator` reproduces a run exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TruthPlant", "make_plant", "plant_period", "measure", "unmodeled",
           "draw_disturbance", "effective_input_matrix", "DELTA_SCALE"]

DELTA_SCALE = 10.0   # s in Delta_i(x) = eta_i s tanh(v_i . x / s)


@dataclass(frozen=True, eq=False)
class TruthPlant:
    """Frozen description of the simulated truth (all arrays read-only)."""
    As: np.ndarray        # (n, n) sub-step ZOH state matrix
    Bs: np.ndarray        # (n, m) sub-step ZOH input matrix
    A_true: np.ndarray    # As ** S
    B_true: np.ndarray    # B_eff with nothing blocked
    G: np.ndarray         # sum_{j<S} As^j
    G_inv: np.ndarray     # its inverse (shapes the per-period terms into sub-steps)
    powers: np.ndarray    # (S, n, n): powers[j] = As^(S-1-j)
    tau: float
    substeps: int
    V: np.ndarray         # (n, n) rows v_i: unit vectors of Delta
    eta: np.ndarray       # (n,) Lipschitz constants of Delta
    scale: float          # s of Delta
    d_max: np.ndarray     # (n,) |d| <= d_max per period
    chi_bar: np.ndarray   # (n,) multiplicative sensor-noise bound
    eps_bar: np.ndarray   # (n,) additive sensor-noise bound
    form: str             # "dos" | "polytopic"

    @property
    def n(self) -> int:
        return self.As.shape[0]

    @property
    def m(self) -> int:
        return self.Bs.shape[1]


def _ro(a) -> np.ndarray:
    """Read-only float copy, so a frozen plant cannot be changed through its arrays."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def make_plant(cfg, model, rng: np.random.Generator, *, scale: float = DELTA_SCALE) -> TruthPlant:
    """Build the truth plant of docs/FORMULATION.md §5/§6 from a ProblemConfig and its DiscreteModel.

    Draws the unit vectors v_i of Delta once from `rng` (so a plant is one fixed
    realisation of the unmodeled dynamics); noise and disturbance bounds come from
    cfg.uncertainty (dos form) or are chi = eps = eta = 0, d_max = w_max (polytopic form).
    """
    n, S = model.As.shape[0], int(model.substeps)
    As, Bs = np.asarray(model.As, float), np.asarray(model.Bs, float)
    powers = np.empty((S, n, n))
    P = np.eye(n)
    for j in range(S - 1, -1, -1):          # powers[j] = As^(S-1-j)
        powers[j] = P
        P = P @ As
    G = powers.sum(axis=0)
    # singular relative to the size of its terms (cond(G) alone is blind to G ~ 0)
    smin = np.linalg.svd(G, compute_uv=False).min() if np.all(np.isfinite(G)) else 0.0
    ref = sum(np.linalg.norm(Pj, 2) for Pj in powers)
    if not smin > 1e-10 * ref:
        raise ValueError(f"make_plant: G = sum_(j<{S}) As^j is singular "
                         f"(smallest singular value {smin:.3g} vs term size {ref:.3g}); "
                         "As has an eigenvalue that is a non-trivial S-th root of unity, so "
                         "the per-period terms cannot be spread over the sub-steps. "
                         "Choose another number of substeps.")
    V = rng.standard_normal((n, n))
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    unc = cfg.uncertainty
    if getattr(unc, "form", "dos") == "polytopic":
        z = np.zeros(n)
        eta, d_max, chi_bar, eps_bar, form = z, np.asarray(unc.w_max, float), z, z, "polytopic"
    else:
        eta, d_max, chi_bar, eps_bar, form = unc.eta, unc.d_ext, unc.chi_bar, unc.eps_bar, "dos"
    if not (scale > 0 and np.isfinite(scale)):
        raise ValueError(f"make_plant: scale must be positive, got {scale!r}")
    B_true = np.einsum("jab,bm->am", powers, Bs)
    return TruthPlant(_ro(As), _ro(Bs), _ro(powers[0] @ As), _ro(B_true), _ro(G),
                      _ro(np.linalg.inv(G)), _ro(powers), float(model.tau), S, _ro(V),
                      _ro(eta), float(scale), _ro(d_max), _ro(chi_bar), _ro(eps_bar), form)


def unmodeled(plant: TruthPlant, x: np.ndarray) -> np.ndarray:
    """Delta(x)_i = eta_i s tanh(v_i . x / s): Lipschitz eta_i, |Delta_i(x)| <= eta_i ||x|| (§6)."""
    s = plant.scale
    return plant.eta * s * np.tanh((plant.V @ np.asarray(x, float)) / s)


def draw_disturbance(plant: TruthPlant, rng: np.random.Generator) -> np.ndarray:
    """One period's external disturbance d_k, uniform in the box |d| <= d_max (§6)."""
    return rng.uniform(-plant.d_max, plant.d_max)


def effective_input_matrix(plant: TruthPlant, blocked_mask: np.ndarray) -> np.ndarray:
    """B_eff = sum over unblocked sub-steps j of As^(S-1-j) Bs (docs/FORMULATION.md §5, exact attack model)."""
    mask = _mask(plant, blocked_mask)
    return np.einsum("jab,bm->am", plant.powers[~mask], plant.Bs)


def measure(plant: TruthPlant, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One sensor sample y = (I + chi) x + eps with fresh uniform chi, eps (paper eq. Attack_lin_y)."""
    x = np.asarray(x, float)
    chi = rng.uniform(-plant.chi_bar, plant.chi_bar)
    eps = rng.uniform(-plant.eps_bar, plant.eps_bar)
    return (1.0 + chi) * x + eps


def _mask(plant: TruthPlant, blocked_mask) -> np.ndarray:
    """Validate a per-period blocked mask of length S."""
    mask = np.asarray(blocked_mask, dtype=bool)
    if mask.shape != (plant.substeps,):
        raise ValueError(f"blocked_mask must have shape ({plant.substeps},), got {mask.shape}")
    return mask


def plant_period(plant: TruthPlant, x: np.ndarray, u: np.ndarray, blocked_mask: np.ndarray,
                 rng: np.random.Generator, d: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate one control period of the truth (docs/FORMULATION.md §5) under a DoS pattern.

    Returns x_sub (S+1, n): the states at sub-steps 0..S (x_sub[0] = x, x_sub[S] = x_{k+1});
    y_sub (S, n): measurements of x_sub[1..S] (y_sub[-1] is the next control instant's);
    u_applied (S, m): input actually applied on each sub-step (0 where blocked).
    `d` overrides the drawn period disturbance (tests, replay); otherwise it is drawn from rng.
    """
    x = np.asarray(x, float).reshape(-1)
    u = np.asarray(u, float).reshape(-1)
    n, m, S = plant.n, plant.m, plant.substeps
    if x.shape != (n,) or u.shape != (m,):
        raise ValueError(f"plant_period: x must have shape ({n},) and u ({m},), got {x.shape}, {u.shape}")
    mask = _mask(plant, blocked_mask)
    if d is None:
        d = draw_disturbance(plant, rng)
    d = np.asarray(d, float).reshape(n)
    e = plant.G_inv @ (plant.tau * unmodeled(plant, x) + d)
    u_applied = np.where(mask[:, None], 0.0, u[None, :])
    x_sub = np.empty((S + 1, n))
    x_sub[0] = x
    As, Bs = plant.As, plant.Bs
    for j in range(S):
        x_sub[j + 1] = As @ x_sub[j] + Bs @ u_applied[j] + e
    chi = rng.uniform(-plant.chi_bar, plant.chi_bar, size=(S, n))
    eps = rng.uniform(-plant.eps_bar, plant.eps_bar, size=(S, n))
    y_sub = (1.0 + chi) * x_sub[1:] + eps
    return x_sub, y_sub, u_applied
