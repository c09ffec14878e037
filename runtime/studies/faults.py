"""Fault injection in closed loop (issue #6): the generated C controller under sensor and detector faults.

    resmpc faults --config configs/acc.toml --sets build/acc/sets.json --out build/faults [--lib ...]

Each fault is a controller wrapper (the plant, attack and noise are the simulator's) that
corrupts what the controller sees, or what it remembers, from a fault time on:

- spikes:         every 7th sub-step measurement and every 5th period measurement gets a
                  +-60 spike on a random state (many far outside X);
- frozen:         the sensor repeats its last reading from the fault time on;
- nan:            the sensor returns NaN on one state for 1 s, then recovers;
- long_attack:    the actuator link is blocked 80 % of every period for 6 s (omega above
                  the largest certified omega_q);
- blind_detector: the detector receives no sub-step data (n_sub = 0), so omega_hat
                  stays 0 while the nominal attack runs (a detector that misses it);
- restart:        the controller state is re-initialised every 3 s (ECU reset);
- corrupt_state:  random bytes of the caller-owned controller struct are overwritten
                  once per second (8 in the filter and alarm state, 8 in the DF cut pools).

Per fault: inputs always finite and in U (checked at every step), the C statuses and
flags seen (the fault must be reported), violations of X on the true state counted,
with the periods where they occur.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from resmpc.offline.model import discretize

from resmpc.runtime.sim.attack import AttackSchedule, n_periods_for
from resmpc.runtime.sim.plant import make_plant
from resmpc.runtime.sim.closed_loop import scenario_attack
from resmpc.runtime.sim.simulator import simulate

__all__ = ["FAULTS", "run_fault", "run_faults"]

FAULTS = ("none", "spikes", "frozen", "nan", "long_attack", "blind_detector", "restart", "corrupt_state")
X0 = np.array([-30.0, 8.0, 1.0])


@dataclass
class _Faulty:
    """Controller wrapper applying one fault to what the inner CController (detector mode) sees."""
    inner: object
    fault: str
    k_fault: int          # first faulty control period
    k_end: int            # last faulty period (exclusive)
    S: int
    rng: np.random.Generator
    tau: float

    def __post_init__(self):
        self.k = 0
        self.frozen = None
        self.seen: list[tuple[int, str, list[str], np.ndarray]] = []

    def reset(self):
        self.inner.reset()
        self.k = 0
        self.frozen = None
        self.seen = []

    def _active(self) -> bool:
        return self.k_fault <= self.k < self.k_end

    def step(self, y, y_sub, u_prev, omega_next):
        y = np.array(y, float)
        y_sub = None if y_sub is None else np.array(y_sub, float)
        f = self.fault
        if self._active():
            if f == "spikes":
                if y_sub is not None:
                    for j in range(0, len(y_sub), 7):
                        y_sub[j, self.rng.integers(len(y))] += self.rng.choice((-60.0, 60.0))
                if self.k % 5 == 0:
                    y[self.rng.integers(len(y))] += self.rng.choice((-60.0, 60.0))
            elif f == "frozen":
                if self.frozen is None:
                    self.frozen = y.copy()
                y = self.frozen.copy()
                if y_sub is not None:
                    y_sub[:] = self.frozen
            elif f == "nan":
                y[1] = np.nan
                if y_sub is not None:
                    y_sub[:, 1] = np.nan
            elif f == "blind_detector":
                y_sub = None
            elif f == "restart" and (self.k - self.k_fault) % int(round(3.0 / self.tau)) == 0:
                self.inner.reset()
            elif f == "corrupt_state" and (self.k - self.k_fault) % int(round(1.0 / self.tau)) == 0:
                st = self.inner.state
                buf = (ctypes.c_ubyte * ctypes.sizeof(st)).from_buffer(st)
                # 8 bytes of the filter / alarm part (validated: RESMPC_ERR_STATE) and 8 of the DF cut pools
                # (used only when they check out); uniform over the struct would hit mostly the pools
                cut = type(st).warm.offset
                for lo, hi in ((0, cut), (cut, len(buf))):
                    for _ in range(8):
                        buf[int(self.rng.integers(lo, hi))] = int(self.rng.integers(256))
        r = self.inner.step(y, y_sub, u_prev, omega_next)
        c = self.inner.last_control
        self.seen.append((self.k, c.name, c.flag_words, np.array(c.u, float)))
        self.k += 1
        return r


def _attack(cfg, model, fault: str, K: int, k_fault: int, k_end: int, rng) -> AttackSchedule:
    S = int(model.substeps)
    a = scenario_attack(cfg, "nominal", K, rng)
    if fault != "long_attack":
        return a
    blocked = np.array(a.blocked, bool)
    for k in range(k_fault, k_end):
        blocked[k * S:k * S + int(round(0.8 * S))] = True
    return AttackSchedule(blocked, blocked.reshape(K, S).mean(axis=1), S)


def run_fault(cfg, sets, fault: str, *, lib_path=None, seed: int = 0, t_final: float = 20.0,
              t_fault: float = 4.0, t_clear: float = 10.0) -> dict:
    """One closed loop (x0 = X0, nominal attack, detector mode, C backend) with `fault` in [t_fault, t_clear)."""
    from resmpc.checks import run_args
    run_args(seed=seed, t_final=t_final)
    from resmpc.runtime.control.cbinding import CController
    if fault not in FAULTS:
        raise ValueError(f"fault must be one of {FAULTS}, got {fault!r}")
    model = discretize(cfg)
    K = n_periods_for(t_final, cfg.model.tau)
    k_fault, k_end = int(round(t_fault / cfg.model.tau)), int(round(t_clear / cfg.model.tau))
    if fault == "nan":
        k_end = k_fault + int(round(1.0 / cfg.model.tau))
    if fault == "long_attack":
        k_end = k_fault + int(round(6.0 / cfg.model.tau))
    ss = np.random.SeedSequence(int(seed)).spawn(3)
    plant = make_plant(cfg, model, np.random.default_rng(ss[0]))
    ctl = CController(sets, mode="detector", lib_path=lib_path)
    w = _Faulty(ctl, fault, k_fault, k_end, int(model.substeps), np.random.default_rng(ss[1]), cfg.model.tau)
    rng = np.random.default_rng(ss[2])
    attack = _attack(cfg, model, fault, K, k_fault, k_end, rng)
    tr = simulate(cfg, model, plant, w, attack, X0, rng, oracle=False)
    c = cfg.constraints
    xs = tr.x[1:]
    bad_x = np.nonzero(np.any((xs < c.x_min - 1e-9) | (xs > c.x_max + 1e-9), axis=1))[0]
    us = np.array([u for *_, u in w.seen])
    statuses: dict[str, int] = {}
    flags: dict[str, int] = {}
    in_fault_status: dict[str, int] = {}
    for k, name, words, _ in w.seen:
        statuses[name] = statuses.get(name, 0) + 1
        for wd in words:
            flags[wd] = flags.get(wd, 0) + 1
        if k_fault <= k < k_end + 1:
            key = name + ("" if not words else " [" + ",".join(sorted(words)) + "]")
            in_fault_status[key] = in_fault_status.get(key, 0) + 1
    return {
        "fault": fault, "t_fault": k_fault * cfg.model.tau, "t_clear": k_end * cfg.model.tau, "periods": K,
        "inputs_finite": bool(np.all(np.isfinite(us))),
        "inputs_in_U": bool(np.all((us >= c.u_min - 1e-12) & (us <= c.u_max + 1e-12))),
        "state_violations": int(bad_x.size),
        "violation_times": [round(float((k + 1) * cfg.model.tau), 3) for k in bad_x[:20]],
        "statuses": statuses, "flags": flags, "statuses_during_fault": in_fault_status,
        "fallback_steps": int(np.sum(tr.status == "fallback")),
        "omega_true_max": float(np.max(tr.omega)), "omega_hat_max": float(np.nanmax(tr.omega_hat)),
        "cost": float(tr.cost),
        "x_min_seen": np.min(tr.x, axis=0).tolist(), "x_max_seen": np.max(tr.x, axis=0).tolist(),
    }


def run_faults(cfg, sets, faults=FAULTS, **kw) -> dict:
    return {f: run_fault(cfg, sets, f, **kw) for f in faults}
