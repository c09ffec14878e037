"""Many seeded closed loops stepped together: plant, attack and noise in numpy, the C controller per run.

The closed loop is runtime/simulator.simulate's (same timing convention, same random-number
order, same cost and violation definitions), for a batch of B runs at once:

- each run's random numbers are drawn from its own numpy Generator in simulate()'s order
  (attack schedule, then the first measurement's chi, eps, then per period d, chi (S, n),
  eps (S, n)); `noise_stream` draws them all with one `rng.random` call and
  `_uniform` maps them exactly as `Generator.uniform` does (low + (high - low) * u), so the
  noise is bit-identical to the per-run simulator's;
- the plant sub-steps are written as element-wise numpy over the batch (`_matvec`: a fixed
  summation order per row), so a run's arithmetic never depends on which other runs share
  its batch or on the batch size (what makes campaign records independent of the chunking and
  the worker count). Against simulate() (whose As @ x goes through BLAS) states agree to
  rounding (checked in tests/sim/test_campaign_batch.py);
- the controller is the generated C library, called through ctypes once per run and period
  with raw pointers into preallocated buffers (`CBatchController`): `resmpc_control` in
  detector mode (filter, alarms, omega_hat, selection, all horizons, fallback: the ECU's
  step), `resmpc_select` + `resmpc_step_with` in oracle mode (runtime/control/cbinding.py
  CController's oracle path with the library's default feedback).
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from resmpc.runtime.sim.attack import AttackSchedule
from resmpc.capi.status import Feedback

from resmpc.runtime.control.cbinding import CLibrary, LibraryError
from resmpc.runtime.sim.plant import TruthPlant

__all__ = ["noise_stream", "BatchResult", "CBatchController", "simulate_batch", "stream_length"]

_OK, _FALLBACK = 0, 2
_OMEGA_ABOVE = 1      # RESMPC_SEL_OMEGA_ABOVE


def stream_length(n: int, substeps: int, n_periods: int) -> int:
    """Uniforms one run consumes after its attack schedule: 2n (first measurement) + K (n + 2 S n)."""
    return 2 * n + n_periods * (n + 2 * substeps * n)


def noise_stream(rng: np.random.Generator, n: int, substeps: int, n_periods: int) -> np.ndarray:
    """The run's measurement noise and disturbance draws as raw uniforms in [0, 1), in simulate()'s order."""
    return rng.random(stream_length(n, substeps, n_periods))


def _uniform(bar: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Generator.uniform(-bar, bar) from its raw uniform draws u: low + (high - low) * u, exactly."""
    lo = -bar
    return lo + (bar - lo) * u


def _matvec(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Rows of x times M' (M (n, n) shared or (B, n, n) per row), summed in a fixed order per row.

    Element-wise on purpose (not BLAS): a row's result does not depend on the batch it is in.
    """
    n = x.shape[1]
    if M.ndim == 2:
        out = x[:, 0:1] * M[:, 0]
        for j in range(1, n):
            out = out + x[:, j:j + 1] * M[:, j]
        return out
    out = M[:, :, 0] * x[:, 0:1]
    for j in range(1, n):
        out = out + M[:, :, j] * x[:, j:j + 1]
    return out


@dataclass(frozen=True, eq=False)
class BatchResult:
    """B closed loops of K periods (the Trace fields a campaign record needs)."""
    x: np.ndarray           # (B, K+1, n) true states at control instants
    y: np.ndarray           # (B, K, n) measurements the controller used
    u: np.ndarray           # (B, K, m) commanded inputs
    omega: np.ndarray       # (B, K) true blocked fraction
    omega_hat: np.ndarray   # (B, K) the omega the controller selected with (oracle: the true one)
    n_t: np.ndarray         # (B, K) horizon applied (0: fallback)
    q: np.ndarray           # (B, K) grid point
    c_status: np.ndarray    # (B, K) C status code of the step
    flags: np.ndarray       # (B, K) RESMPC_SEL_* | RESMPC_DET_* (oracle: the selection flags)


class CBatchController:
    """B caller-owned C controller states and one result struct, called with raw pointers.

    The ctypes prototypes of runtime/cbinding.CLibrary convert numpy arrays on every call
    (ndpointer checks, result copies); here the library is opened again with void-pointer
    prototypes (same handle, separate function objects) and the results are read from
    numpy views on the preallocated structs.
    """

    def __init__(self, lib: CLibrary, batch: int):
        if getattr(lib, "real_bytes", 8) != 8:
            raise LibraryError(f"{lib.path}: is a single-precision build (resmpc_real = float); the batched "
                               "simulation passes float64 buffers: use a double build, or the per-run C backend")
        self.lib, self.B = lib, int(batch)
        raw = ctypes.CDLL(str(lib.path))
        vp, ci = ctypes.c_void_p, ctypes.c_int
        self._control = raw.resmpc_control
        self._control.argtypes = [vp, vp, vp, ci, vp]
        self._control.restype = ci
        self._select = raw.resmpc_select
        self._select.argtypes = [ctypes.c_double, ctypes.c_double, vp, vp]
        self._select.restype = ci
        self._step = raw.resmpc_step_with
        self._step.argtypes = [ci, ci, vp, vp]
        self._step.restype = ci
        self._fallback = raw.resmpc_fallback_input
        self._fallback.argtypes = [ci, vp, vp]
        self._fallback.restype = ci
        self.states = (lib.ControllerState * self.B)()
        self._state_size = ctypes.sizeof(lib.ControllerState)
        self._base = ctypes.addressof(self.states)
        self.out = type(lib._ctl)()                # resmpc_control_result layout of this library
        self._out_p = ctypes.addressof(self.out)
        self._u = np.ctypeslib.as_array(self.out.u)
        step = self.out.step
        self._step_res = type(step)()
        self._step_p = ctypes.addressof(self._step_res)
        self._step_u = np.ctypeslib.as_array(self._step_res.u)
        self._qf = (ctypes.c_int * 2)()
        self._q_p = ctypes.addressof(self._qf)
        self._f_p = self._q_p + ctypes.sizeof(ctypes.c_int)
        self.feedback_code = int(Feedback.from_word(lib.default_feedback))

    def state_ptr(self, i: int) -> int:
        return self._base + i * self._state_size

    def reset(self) -> None:
        """resmpc_controller_init on every state."""
        for i in range(self.B):
            self.lib.controller_init(self.states[i])

    def control(self, i: int, y_p: int, ysub_p: int, n_sub: int, u_out: np.ndarray) -> tuple:
        """resmpc_control for run i; u written to u_out; returns (status, n_t, q, flags, omega)."""
        out = self.out
        st = self._control(self.state_ptr(i), y_p, ysub_p, n_sub, self._out_p)
        u_out[:] = self._u
        return st, out.n_t, out.q, out.flags, out.omega

    def oracle(self, omega: float, ynorm: float, y_p: int, u_out: np.ndarray) -> tuple:
        """resmpc_select(omega, ||y||) + resmpc_step_with(default feedback); returns (status, n_t, q, flags)."""
        sel = self._select(omega, ynorm, self._q_p, self._f_p)
        q, flags = self._qf[0], self._qf[1]
        if sel != _OK:                 # no certified point at this level: the most robust point's fallback
            self._fallback(q, y_p, self._step_p)     # u is the struct's first member
            u_out[:] = self._step_u
            return _FALLBACK, 0, q, flags
        st = self._step(self.feedback_code, q, y_p, self._step_p)
        u_out[:] = self._step_u
        return st, (self._step_res.n_t if st == _OK else 0), q, flags


def simulate_batch(ctl: CBatchController, plants: list[TruthPlant], attacks: list[AttackSchedule],
                   x0: np.ndarray, streams: np.ndarray, oracle: bool,
                   blind: tuple[int, int] | None = None) -> BatchResult:
    """Run len(plants) closed loops together (simulate()'s protocol; see the module docstring).

    plants: one TruthPlant per run, all from the same model (only the Delta directions V
    differ); attacks: one schedule per run, same n_periods; x0 (B, n); streams (B, L): each
    run's noise_stream. ctl must have at least B states; they are re-initialised here.
    blind = (k0, k1): in periods k0 <= k < k1 the detector gets no sub-step data (n_sub = 0, the
    blind_detector fault; simulate() with y_sub = None there).
    """
    B = len(plants)
    p0 = plants[0]
    n, m, S, K = p0.n, p0.m, p0.substeps, attacks[0].n_periods
    if ctl.B < B or len(attacks) != B or x0.shape != (B, n) or streams.shape != (B, stream_length(n, S, K)):
        raise ValueError(f"simulate_batch: inconsistent batch (B={B}, controller states {ctl.B}, "
                         f"attacks {len(attacks)}, x0 {x0.shape}, streams {streams.shape})")
    for p, a in zip(plants, attacks):
        if p.substeps != S or a.substeps != S or a.n_periods != K or p.As is not p0.As and not (
                np.array_equal(p.As, p0.As) and np.array_equal(p.Bs, p0.Bs) and np.array_equal(p.eta, p0.eta)):
            raise ValueError("simulate_batch: the runs of a batch must share the model, substeps and n_periods")
    As, Bs, G_inv, tau, s = p0.As, p0.Bs, p0.G_inv, p0.tau, p0.scale
    eta, d_max, chi_bar, eps_bar = p0.eta, p0.d_max, p0.chi_bar, p0.eps_bar
    V = np.stack([p.V for p in plants])                            # (B, n, n)
    blocked = np.stack([a.blocked for a in attacks]).reshape(B, K, S)
    omega = np.stack([a.omega for a in attacks])                   # (B, K)

    X = np.empty((B, K + 1, n)); Y = np.empty((B, K, n)); U = np.empty((B, K, m))
    W_hat = np.empty((B, K)); NT = np.zeros((B, K), dtype=np.int32); Qs = np.full((B, K), -1, dtype=np.int32)
    ST = np.zeros((B, K), dtype=np.int32); FL = np.zeros((B, K), dtype=np.int32)
    x = np.array(x0, float)
    X[:, 0] = x
    ctl.reset()
    y_buf = np.empty((B, n))                      # C-contiguous: row i is run i's y
    ysub_buf = np.zeros((B, S, n))
    y_row = y_buf.strides[0]
    ysub_row = ysub_buf.strides[0]
    y_base, ysub_base = y_buf.ctypes.data, ysub_buf.ctypes.data
    u = np.empty((B, m))
    o = 2 * n
    y_buf[:] = (1.0 + _uniform(chi_bar, streams[:, :n])) * x + _uniform(eps_bar, streams[:, n:o])
    block = n + 2 * S * n
    for k in range(K):
        Y[:, k] = y_buf
        if oracle:
            ynorm = np.sqrt(np.einsum("bi,bi->b", y_buf, y_buf))
            for i in range(B):
                w = float(omega[i, k])
                ST[i, k], NT[i, k], Qs[i, k], FL[i, k] = ctl.oracle(w, float(ynorm[i]), y_base + i * y_row, u[i])
                W_hat[i, k] = w
        else:
            n_sub = 0 if k == 0 or (blind is not None and blind[0] <= k < blind[1]) else S
            for i in range(B):
                ST[i, k], NT[i, k], Qs[i, k], FL[i, k], W_hat[i, k] = ctl.control(
                    i, y_base + i * y_row, ysub_base + i * ysub_row, n_sub, u[i])
        U[:, k] = u
        r = streams[:, o + k * block:o + (k + 1) * block]
        d = _uniform(d_max, r[:, :n])
        chi = _uniform(chi_bar, r[:, n:n + S * n].reshape(B, S, n))
        eps = _uniform(eps_bar, r[:, n + S * n:].reshape(B, S, n))
        delta = eta * s * np.tanh(_matvec(V, x) / s)
        e = _matvec(G_inv, tau * delta + d)
        for j in range(S):
            ua = np.where(blocked[:, k, j:j + 1], 0.0, u)
            x = _matvec(As, x) + _matvec(Bs, ua) + e
            ysub_buf[:, j] = (1.0 + chi[:, j]) * x + eps[:, j]
        X[:, k + 1] = x
        y_buf[:] = ysub_buf[:, S - 1]
    return BatchResult(X, Y, U, omega, W_hat, NT, Qs, ST, FL)
