"""`resmpc experiment`: the paper's §5 experiments with the detector in the loop (docs/FORMULATION.md §5, §6).

    resmpc experiment --config configs/acc.toml --out out/acc [--sets S] [--runs K] [--t-final T]
                      [--seed S] [--backend c|python] [--quick] [--visibility-level L]

What runs (both scenarios of docs/FORMULATION.md §6, nominal and stress, same seeds for both controllers):
- the resilient controller (runtime/control/resilient.py) in mode='detector': q from the residual
  detector's omega_hat + margin (config [detector] margin), the per-step optimisation in the
  generated C library (--backend c, runtime/control/cbinding.py, default when build/c/libresmpc.so
  exists and was generated from these sets) or in the Python reference (--backend python);
- the standard MPC baseline (runtime/sim/baseline_mpc.py, CasADi + Ipopt, nominal model).
Closed loops are resmpc.runtime.sim.closed_loop.run_simulation (same initial conditions, attacks, noise
for both controllers; raw traces in OUT/runs/<scenario>_<controller>/run_XXX.npz).

Outputs in OUT: detection.png, closed_loop.png, mpc_vs_resilient.png, cost.png, runtime.png,
roc.png, table.md, table.csv, summary.json, REPORT.md (see README "experiment").

Detection bookkeeping: at control step k >= 1 the detector processes the sub-steps of period
k-1 (measurements y_sub and the input commanded at k-1); its statistics r' P^-1 r and flags are
controller.infos[k]['det_statistic'] / ['det_flag']. The last period of a run is never processed
(the run ends), so per-sub-step rates use periods 0..K-2. omega_hat after period k-1 estimates
omega[k-1] (omega_mae) and is applied, + margin, to period k (the bet of docs/FORMULATION.md §6: the count of
periods whose true omega exceeded the omega_q used is reported).
Runtime: per-step solver time in the closed loop (AdaptiveResult.seconds: the C call through
ctypes, or the Python reference) for all horizons ("resilient_N5"); the same visited (q, y) are
re-solved with horizons [1] only ("resilient_N1"); MPC: the wall time of BaselineMPC.solve
(CasADi + Ipopt) per closed-loop step.
"""
from __future__ import annotations

import csv
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from resmpc.progress import progress_bar
from resmpc.runtime.sim.diagnostics import constraints_idle_warning

from resmpc.runtime.studies.report_md import render_experiment

__all__ = ["run_experiment", "PAPER", "roc_points"]

PAPER = {"mpc_mean_cost": 9.2163e5, "resilient_mean_cost": 5.7300e5, "improvement_pct": 38.0}
# the paper's numbers are about its ACC case only: shown beside a config named "acc" (configs/acc.toml), never beside
# another plant's
PAPER_CONFIG = "acc"
SCENARIOS = ("nominal", "stress")
QUICK = {"runs": 2, "t_final": 3.0, "horizons": [1, 2]}


# ----------------------------------------------------------------------------- helpers

def _finite(v, default=0.0) -> float:
    v = float(v)
    return v if math.isfinite(v) else float(default)


def roc_points(stat: np.ndarray, blocked: np.ndarray, visible: np.ndarray, n_points: int = 60) -> list[dict]:
    """Per-sub-step FPR and (conditioned) TPR of the test stat > T over a log grid of thresholds T."""
    stat = np.asarray(stat, float)
    free, vis = ~blocked, blocked & visible
    lo = max(float(np.nanmin(stat)), 1e-6) if stat.size else 1e-6
    hi = max(float(np.nanmax(stat)), lo * 10) if stat.size else 1.0
    pts = []
    for T in np.concatenate([[0.0], np.geomspace(lo, hi * 1.01, n_points)]):
        fl = stat > T
        pts.append({"threshold": float(T),
                    "fpr": _finite(fl[free].mean() if free.any() else 0.0),
                    "tpr": _finite(fl[blocked].mean() if blocked.any() else 0.0),
                    "tpr_conditioned": _finite(fl[vis].mean() if vis.any() else 0.0)})
    return pts


_trapz = getattr(np, "trapezoid", None) or np.trapz


class _Collector:
    """on_run callback for run_simulation: keeps traces, per-step times and the detector's records."""

    def __init__(self, S: int):
        self.S, self.lag = S, 0
        self.traces, self.x0s, self.step_seconds = [], [], []
        self.solver_seconds, self.stat, self.flag, self.visited = [], [], [], []
        self.callback = None

    def __call__(self, i, x0, tr, controller, step_seconds):
        self.traces.append(tr)
        self.x0s.append(np.asarray(x0, float))
        self.step_seconds.extend(step_seconds)
        infos = getattr(controller, "infos", None)
        if infos is not None:
            K, S = len(tr.omega), self.S
            p = getattr(getattr(controller, "detector", None), "p", None)
            self.lag = int(p.lag) if p is not None and p.kind == "lag" else 0     # decisions come lag sub-steps late
            st, fl = np.full(K * S, np.nan), np.zeros(K * S, bool)
            for k, inf in enumerate(infos[1:], start=1):
                s, f = inf.get("det_statistic", []), inf.get("det_flag", [])
                if len(s) == S:
                    lo = (k - 1) * S - self.lag
                    keep = slice(max(0, -lo), S)
                    st[lo + keep.start:k * S - self.lag], fl[lo + keep.start:k * S - self.lag] = \
                        np.asarray(s, float)[keep], np.asarray(f, bool)[keep]
            self.stat.append(st)
            self.flag.append(fl)
            self.solver_seconds.extend(float(inf["seconds"]) for inf in infos
                                       if inf.get("seconds", 0.0) > 0.0)
            self.visited.extend((int(inf["q"]), np.asarray(y, float)) for inf, y in zip(infos, tr.y)
                                if inf.get("q") is not None and inf.get("seconds", 0.0) > 0.0)
        if self.callback is not None:
            self.callback()


def premise(traces, sets) -> dict:
    """The guarantee's premise (true omega <= omega_q of the grid point used) over the periods of the traces:
    periods where it failed, periods at omega_q = 0, and the blocked input (sum over blocked sub-steps of
    max_a |u_a| commanded) in all periods / in those where it failed; premise_coverage = the share of the
    blocked input in periods where it held (1 when nothing was blocked)."""
    exceed = n_periods = n_zero = 0
    w_all = w_above = 0.0
    for tr in traces:
        S = len(tr.blocked) // len(tr.omega)
        removed = np.abs(np.asarray(tr.u_commanded, float)).max(axis=1) * np.asarray(tr.omega, float) * S
        for k in range(len(tr.omega)):
            q = int(tr.q[k])
            if q >= 0:
                n_periods += 1
                above = bool(tr.omega[k] > sets.points[q].omega + 1e-12)
                exceed += int(above)
                n_zero += int(sets.points[q].omega == 0.0)
                w_all += removed[k]
                w_above += removed[k] if above else 0.0
    return {"periods_omega_above_omega_q": int(exceed), "periods": int(n_periods), "periods_omega_q_zero": int(n_zero),
            "blocked_u_removed": _finite(w_all),
            "omega_above_omega_q_weighted_by_blocked_u": _finite(w_above / w_all if w_all > 0 else 0.0),
            "premise_coverage": _finite(1.0 - w_above / w_all if w_all > 0 else 1.0)}


def _detection(col: _Collector, sets, params, margin: float, level: float) -> dict:
    """Per-sub-step rates, omega_hat error and the omega_q bet over all runs of one scenario."""
    from resmpc.runtime.control.detector import detection_quality
    S = col.S
    stats, flags, blocked, ucmd = [], [], [], []
    err_est, err_next = [], []
    for tr, st, fl in zip(col.traces, col.stat, col.flag):
        K = len(tr.omega)
        m = slice(0, (K - 1) * S - col.lag)   # sub-steps the detector decided (periods it processed)
        stats.append(st[m]); flags.append(fl[m]); blocked.append(np.asarray(tr.blocked, bool)[m])
        ucmd.append(np.repeat(np.asarray(tr.u_commanded, float), S, axis=0)[m])
        est = np.asarray(tr.omega_hat, float)[1:] - margin        # estimate of omega[k-1]
        err_est.extend(np.abs(est - tr.omega[:-1]))
        err_next.extend(np.abs(np.asarray(tr.omega_hat, float) - tr.omega))
    prem = premise(col.traces, sets)
    exceed, n_periods, n_zero = prem["periods_omega_above_omega_q"], prem["periods"], prem["periods_omega_q_zero"]
    stat, flag = np.concatenate(stats), np.concatenate(flags)
    blk, u = np.concatenate(blocked), np.concatenate(ucmd)
    dq = detection_quality(flag, blk, u, level)
    from resmpc.runtime.control.detector import np_bound
    bound = {f"lag_{L}": np_bound(params, ucmd, blocked, level, lag=L)
             for L in sorted({0, int(params.lag) if params.kind == "lag" else 0})}
    visible = np.max(np.abs(u.reshape(len(flag), -1)), axis=1) >= level
    roc = roc_points(stat, blk, visible)
    auc = float(abs(_trapz([p["tpr_conditioned"] for p in roc], [p["fpr"] for p in roc])))
    auc_all = float(abs(_trapz([p["tpr"] for p in roc], [p["fpr"] for p in roc])))
    n_hat0 = sum(int(np.sum(np.asarray(tr.omega_hat, float) - margin <= 0.0)) for tr in col.traces)
    return {
        "tpr": _finite(dq["tpr"]), "tpr_conditioned": _finite(dq["tpr_conditioned"]),
        "fpr": _finite(dq["fpr"]), "omega_mae": _finite(np.mean(err_est) if err_est else 0.0),
        "omega_mae_applied": _finite(np.mean(err_next) if err_next else 0.0),
        "visibility_level": float(level), "n_blocked": dq["n_blocked"],
        "n_blocked_visible": dq["n_blocked_visible"], "n_free": dq["n_free"],
        "tpr_conditioned_defined": bool(dq["n_blocked_visible"] > 0),
        "threshold": float(params.threshold), "window": int(params.window), "margin": float(margin),
        "periods_omega_above_omega_q": int(exceed), "periods": int(n_periods),
        "statistic_median_free": _finite(np.median(stat[~blk]) if (~blk).any() else 0.0),
        "statistic_median_blocked_visible": _finite(np.median(stat[blk & visible]) if (blk & visible).any() else 0.0),
        "statistic_max": _finite(np.max(stat) if stat.size else 0.0),
        "blocked_abs_u_median": _finite(np.median(np.abs(u[blk])) if blk.any() else 0.0),
        "blocked_abs_u_p99": _finite(np.percentile(np.abs(u[blk]), 99) if blk.any() else 0.0),
        "periods_omega_q_zero": int(n_zero), "roc_auc_conditioned": auc, "roc": roc, "roc_auc": auc_all,
        "periods_omega_hat_zero": int(n_hat0),
        # Neyman-Pearson bound on TPR_c of a test deciding from the sub-step's own shift (lag_0) or from its
        # signature over the lag later sub-steps (lag_L), at per-sub-step FPR 0.01 (runtime/control/detector.py np_bound)
        "np_bound": bound,
        # the omega_q bet weighted by the input the attack removed (sum over blocked sub-steps of |u|)
        "omega_above_omega_q_weighted_by_blocked_u": prem["omega_above_omega_q_weighted_by_blocked_u"],
        "blocked_u_removed": prem["blocked_u_removed"], "premise_coverage": prem["premise_coverage"],
        "blocked_below_visibility_fraction": _finite(np.mean(np.max(np.abs(u[blk]).reshape(int(blk.sum()), -1),
                                                                    axis=1) < level) if blk.any() else 0.0),
    }


def _replay_variant(col: _Collector, params, Qf_scale: float, level_u: float) -> dict:
    """Detector with Q_f scaled (NOT the formulation's setting) replayed open loop on the recorded data.

    The detector is passive, so re-running it on the measurements and commanded inputs of the
    closed loops gives the flags this variant would have raised on the same data (the controller
    would then have chosen other q: this is a detection-only comparison).
    """
    import dataclasses

    from resmpc.runtime.control.detector import detection_quality, replay
    p = dataclasses.replace(params, Qf=np.asarray(params.Qf, float) * Qf_scale)
    S = col.S
    flags, blocked, ucmd = [], [], []
    for tr in col.traces:
        J = (len(tr.omega) - 1) * S
        u_sub = np.repeat(np.asarray(tr.u_commanded, float), S, axis=0)[:J]
        fl = replay(p, tr.y[0], tr.y_sub[:J], u_sub)[1]          # aligned (kind "lag": lag sub-steps fewer)
        flags.append(fl); blocked.append(np.asarray(tr.blocked, bool)[:len(fl)]); ucmd.append(u_sub[:len(fl)])
    dq = detection_quality(np.concatenate(flags), np.concatenate(blocked), np.concatenate(ucmd), level_u)
    return {"Qf_scale": Qf_scale, "tpr": _finite(dq["tpr"]), "tpr_conditioned": _finite(dq["tpr_conditioned"]),
            "fpr": _finite(dq["fpr"]), "visibility_level": float(level_u)}


def _replay_estimator(col: _Collector, sets, params, margin: float, level: float) -> dict:
    """Another detector (e.g. the other test kind) replayed open loop on the recorded closed loops.

    Detection: its alarms on the same measurements and commanded inputs. The omega_q bet: the grid
    point it would have picked each period (select_point of its omega_hat + margin at the recorded
    ||y_k||) against the true omega of that period, weighted as in _detection. The trajectory is the
    recorded one (the configured detector's): a detection-only comparison, not a second closed loop.
    """
    from resmpc.runtime.control.detector import ResidualDetector, detection_quality
    from resmpc.runtime.control.resilient import select_point
    S = col.S
    flags, blocked, ucmd = [], [], []
    n_periods = exceed = 0
    w_all = w_above = 0.0
    for tr in col.traces:
        K = len(tr.omega)
        det = ResidualDetector(params, np.nan_to_num(np.asarray(tr.y[0], float)))
        removed = np.abs(np.asarray(tr.u_commanded, float)).max(axis=1) * np.asarray(tr.omega, float) * S
        fl = []
        for k in range(K):
            if k > 0:
                fl.extend(det.step(tr.y_sub[j], tr.u_commanded[k - 1]).flag for j in range((k - 1) * S, k * S))
            y = np.asarray(tr.y[k], float)
            q, _ = select_point(sets, det.omega_hat + margin,
                                float(np.linalg.norm(y)) if np.all(np.isfinite(y)) else float("inf"))
            if q is None or int(tr.q[k]) < 0:
                continue
            above = bool(tr.omega[k] > sets.points[int(q)].omega + 1e-12)
            n_periods += 1
            exceed += int(above)
            w_all += removed[k]
            w_above += removed[k] if above else 0.0
        flags.append(np.array(fl, bool)); blocked.append(np.asarray(tr.blocked, bool)[:(K - 1) * S])
        ucmd.append(np.repeat(np.asarray(tr.u_commanded, float), S, axis=0)[:(K - 1) * S])
    dq = detection_quality(np.concatenate(flags), np.concatenate(blocked), np.concatenate(ucmd), level)
    return {"kind": params.kind, "threshold": float(params.threshold), "tpr": _finite(dq["tpr"]),
            "tpr_conditioned": _finite(dq["tpr_conditioned"]), "fpr": _finite(dq["fpr"]),
            "n_blocked_visible": dq["n_blocked_visible"], "visibility_level": float(level),
            "periods": int(n_periods), "periods_omega_above_omega_q": int(exceed),
            "omega_above_omega_q_weighted_by_blocked_u": _finite(w_above / w_all if w_all > 0 else 0.0)}


PREMISE_TARGET = {"premise_coverage_min": 0.95, "cost_over_paper_pct_max": 2.0}   # issue 27 item 3


def _conservative(results: dict, summaries: dict, sets, params) -> dict:
    """The hold selection (NOT IN THE PAPER) beside the paper's: premise coverage and mean cost per scenario."""
    out = {"selection": "hold", "hold_boost": float(params.hold_boost), "hold_decay": float(params.hold_decay),
           "hold_start": float(params.hold_start), "target": PREMISE_TARGET}
    for scen in SCENARIOS:
        prem = premise(results[scen]["resilient_hold"].traces, sets)
        paper, hold = float(summaries[scen]["resilient"]["mean_cost"]), float(summaries[scen]["resilient_hold"]["mean_cost"])
        row = dict(prem, mean_cost=_finite(hold), mean_cost_paper=_finite(paper),
                   cost_over_paper_pct=_finite(100.0 * (hold - paper) / paper if paper else 0.0),
                   premise_coverage_paper=premise(results[scen]["resilient"].traces, sets)["premise_coverage"])
        out.update(row) if scen == "nominal" else out.update({scen: row})
    out["meets_target"] = bool(out["premise_coverage"] >= PREMISE_TARGET["premise_coverage_min"]
                               and out["cost_over_paper_pct"] <= PREMISE_TARGET["cost_over_paper_pct_max"])
    return out


TARGET = {"fpr_max": 0.01, "tpr_conditioned_min": 0.9}    # issue 14 item 5, per sub-step on unseen seeds


def _unseen(det: dict, alts: list[dict], cfg, seed: int, runs: int, backend: str) -> dict:
    """Detection on the evaluation seeds: the in-loop estimator and the replayed alternative vs the targets."""
    from resmpc.runtime.control.detector import TUNING_SEED_BASE
    ts = cfg.detector.tuning_seeds
    rows = [{"estimator": f"{cfg.detector.kind} (in the loop, {'C resmpc_control' if backend == 'c' else 'Python'})",
             "kind": cfg.detector.kind, "threshold": det["threshold"], "fpr": det["fpr"], "tpr": det["tpr"],
             "tpr_conditioned": det["tpr_conditioned"], "n_blocked_visible": det["n_blocked_visible"],
             "omega_above_omega_q_weighted_by_blocked_u": det["omega_above_omega_q_weighted_by_blocked_u"],
             "periods_omega_above_omega_q": det["periods_omega_above_omega_q"], "periods": det["periods"]}]
    for alt in alts:
        rows.append(dict(alt, estimator=f"{alt['kind']} (replayed open loop on the same runs, Python)"))
    for r in rows:
        r["meets_target"] = bool(r["fpr"] <= TARGET["fpr_max"] and r["tpr_conditioned"] >= TARGET["tpr_conditioned_min"]
                                 and r["n_blocked_visible"] > 0)
    return {"evaluation_seeds": f"seed {int(seed)} (SeedSequence({int(seed)}), runs 0..{int(runs) - 1})",
            "tuning_seeds": (f"[{ts[0]}, {ts[1]}) (SeedSequence(s), one run each; bench/detector_calibrate.py)"
                             if ts else f"not declared in the config (tuning seeds are >= {TUNING_SEED_BASE})"),
            "disjoint": True, "target": TARGET, "visibility_level": det["visibility_level"], "rows": rows,
            "np_bound": det.get("np_bound", {})}


def _time_n1(sets, visited, backend: str, lib_path) -> list[float]:
    """Re-solve the visited (q, y) with horizons [1] only; solver seconds per step."""
    from resmpc.runtime.control.reference import ReferenceSolver
    if backend == "c":
        from resmpc.runtime.control.cbinding import CSolver
        solver = CSolver(sets, horizons=[1], lib_path=lib_path)
    else:
        solver = ReferenceSolver(sets, horizons=[1])
    out = []
    for q, y in visited:
        try:
            r = solver.solve(q, y)
        except ValueError:
            continue
        out.append(float(r.seconds))
    return out


# ----------------------------------------------------------------------------- figures

def _labels(cfg):
    if cfg.name.lower().startswith("acc") and cfg.n == 3:
        return [r"$\delta_d$ [m]", r"$\delta_v$ [m/s]", r"$a_h$ [m/s$^2$]"], r"$u$ [m/s$^2$]"
    return [f"$x_{i + 1}$" for i in range(cfg.n)], "$u$"


def _fig_detection(path, tr, st, thr, margin, sets):
    import matplotlib.pyplot as plt
    S = len(tr.blocked) // len(tr.omega)
    ts = (np.arange(len(tr.blocked)) + 0.5) * (tr.t[1] - tr.t[0]) / S
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax[0].step(ts, tr.blocked.astype(float), where="mid", color="C3", lw=0.8)
    ax[0].set_ylabel("attack (1 = blocked)")
    ax[0].set_title("DoS attack signal per sub-step")
    ok = np.isfinite(st)
    ax[1].semilogy(ts[ok], np.maximum(st[ok], 1e-6), lw=0.6, label=r"$r^\top \mathcal{P}^{-1} r$")
    ax[1].axhline(thr, color="k", ls="--", lw=1, label=f"threshold T = {thr:.3g}")
    blk = tr.blocked & ok
    ax[1].plot(ts[blk], np.maximum(st[blk], 1e-6), ".", ms=2, color="C3", label="blocked sub-steps")
    ax[1].set_ylabel("detector statistic")
    ax[1].legend(loc="upper right", fontsize=8)
    tk = tr.t[:-1]
    K = len(tr.omega)
    ax[2].step(tk, tr.omega, where="post", color="k", label=r"true $\omega$ (period)")
    est = np.full(K, np.nan)
    est[:-1] = np.asarray(tr.omega_hat, float)[1:] - margin
    ax[2].step(tk, est, where="post", color="C0", label=r"$\hat\omega$ (estimate of the same period)")
    wq = np.array([sets.points[int(q)].omega if q >= 0 else np.nan for q in tr.q])
    ax[2].step(tk, wq, where="post", color="C2", ls=":", label=r"$\omega_q$ used")
    ax[2].set_ylabel(r"$\omega$")
    ax[2].set_xlabel("t [s]")
    ax[2].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_closed_loop(path, cfg, tr):
    import matplotlib.pyplot as plt
    labels, ulab = _labels(cfg)
    n = cfg.n
    S = len(tr.blocked) // len(tr.omega)
    dt = (tr.t[1] - tr.t[0]) / S
    tsub = np.arange(len(tr.x_sub)) * dt
    fig, ax = plt.subplots(n + 1, 1, figsize=(9, 2.2 * (n + 1)), sharex=True)
    for i in range(n):
        ax[i].plot(tsub, tr.x_sub[:, i], lw=1)
        ax[i].plot(tr.t, tr.x[:, i], ".", ms=3, color="C0")
        ax[i].set_ylabel(labels[i])
        ax[i].grid(alpha=0.3)
    ax[0].set_title("resilient controller (detector in the loop), run 0")
    tk = tr.t[:-1]
    m = tr.u_commanded.shape[1]
    for a in range(m):                              # every input (m > 1: one pair of lines per component)
        tag = "" if m == 1 else f" u{a + 1}"
        ax[n].step(np.append(tk, tr.t[-1]), np.append(tr.u_commanded[:, a], tr.u_commanded[-1, a]), where="post",
                   color=f"C{1 + 2 * a}", label="commanded" + tag)
        ax[n].step(np.arange(len(tr.u_applied_sub) + 1) * dt,
                   np.append(tr.u_applied_sub[:, a], tr.u_applied_sub[-1, a]), where="post", color=f"C{2 * a}",
                   lw=0.7, label="applied (0 when blocked)" + tag)
    ax[n].set_ylabel(ulab)
    ax[n].set_xlabel("t [s]")
    ax[n].legend(fontsize=8)
    ax[n].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_compare(path, cfg, results):
    import matplotlib.pyplot as plt
    labels, _ = _labels(cfg)
    n = cfg.n
    fig, ax = plt.subplots(len(SCENARIOS), n, figsize=(4 * n, 3.2 * len(SCENARIOS)), squeeze=False)
    for r, scen in enumerate(SCENARIOS):
        for ctl, color in (("resilient", "C0"), ("mpc", "C3")):      # MPC dashed on top: overlaps stay visible
            trs = results[scen][ctl].traces
            X = np.stack([tr.x for tr in trs])
            t = trs[0].t
            for i in range(n):
                ax[r, i].plot(t, X[:, :, i].mean(axis=0), color=color, ls="--" if ctl == "mpc" else "-",
                              lw=1.2 if ctl == "mpc" else 2.0,
                              label="MPC (Ipopt)" if ctl == "mpc" else "resilient (detector)")
                ax[r, i].fill_between(t, X[:, :, i].min(axis=0), X[:, :, i].max(axis=0), color=color, alpha=0.2)
        for i in range(n):
            ax[r, i].set_ylabel(labels[i])
            ax[r, i].set_title(f"{scen}: {labels[i]}", fontsize=9)
            ax[r, i].grid(alpha=0.3)
            ax[r, i].set_xlabel("t [s]")
        ax[r, 0].legend(fontsize=8)
    fig.suptitle(f"mean and min/max over {len(results[SCENARIOS[0]]['mpc'].traces)} initial conditions")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_cost(path, results):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, len(SCENARIOS), figsize=(11, 4), squeeze=False)
    for j, scen in enumerate(SCENARIOS):
        for ctl, color, lab in (("mpc", "C3", "MPC (Ipopt)"), ("resilient", "C0", "resilient (detector)"),
                                ("resilient_oracle", "C2", "resilient, oracle omega (reference)")):
            if ctl not in results[scen]:
                continue
            trs = results[scen][ctl].traces
            C = np.stack([np.cumsum(tr.cost_per_step) for tr in trs])
            t = trs[0].t[1:]
            ax[0, j].plot(t, C.mean(axis=0), color=color, label=lab, ls=":" if ctl == "resilient_oracle" else "-")
            if ctl != "resilient_oracle":
                ax[0, j].fill_between(t, C.min(axis=0), C.max(axis=0), color=color, alpha=0.15)
        ax[0, j].set_yscale("log")
        ax[0, j].set_title(f"{scen}: mean cumulative stage cost (band: min/max)", fontsize=9)
        ax[0, j].set_xlabel("t [s]")
        ax[0, j].grid(alpha=0.3)
        ax[0, j].legend(fontsize=8)
    ax[0, 0].set_ylabel(r"$\sum_k y_k^\top Q y_k + u_k^\top R u_k$")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_runtime(path, rt: dict, labels: dict):
    import matplotlib.pyplot as plt
    keys = [k for k in ("mpc", "resilient_N1", "resilient_N5") if len(rt[k])]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.boxplot([np.asarray(rt[k]) * 1e6 for k in keys], showfliers=True, whis=(5, 95))
    ax.set_xticks(range(1, len(keys) + 1), [labels[k] for k in keys], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("per-step solve time [µs]")
    ax.set_title("runtime per control step (box: quartiles, whiskers: 5-95 %)")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_roc(path, det: dict, variant: dict | None):
    import matplotlib.pyplot as plt
    roc = det["roc"]
    fig, ax = plt.subplots(figsize=(5.5, 5))
    fpr = [p["fpr"] for p in roc]
    ax.plot(fpr, [p["tpr_conditioned"] for p in roc], "-", color="C0",
            label=f"conditioned TPR (|u| >= {det['visibility_level']:.3g})")
    ax.plot(fpr, [p["tpr"] for p in roc], "--", color="C1", label="TPR (all blocked sub-steps)")
    ax.plot([det["fpr"]], [det["tpr_conditioned"]], "o", color="C0", label=f"T = {det['threshold']:.3g} (used)")
    if variant is not None:
        ax.plot([variant["fpr"]], [variant["tpr_conditioned"]], "s", color="C2",
                label=f"variant Q_f x {variant['Qf_scale']:g} (replay, not the formulation's setting)")
    ax.plot([0, 1], [0, 1], ":", color="gray", lw=0.8)
    ax.set_xlabel("false positive rate per sub-step")
    ax.set_ylabel("true positive rate per sub-step")
    ax.set_title("ROC over the threshold T (nominal scenario)", fontsize=10)
    ax.set_xlim(-0.01, 1.01)
    ax.set_ylim(-0.01, 1.01)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ----------------------------------------------------------------------------- tables / report

def _table(summary: dict) -> tuple[str, str]:
    rows = []
    for scen in SCENARIOS:
        s = summary["scenarios"][scen]
        for ctl in ("mpc", "resilient", "resilient_oracle"):
            if ctl not in s:
                continue
            r = s[ctl]
            imp = {"resilient": s["improvement_pct"], "resilient_oracle": s.get("improvement_pct_oracle")}.get(ctl)
            P = summary.get("paper") or {}
            paper = {"mpc": f"{P['mpc_mean_cost']:.5g}", "resilient": f"{P['resilient_mean_cost']:.5g}"} if P else {}
            label = {"mpc": "MPC (Ipopt)", "resilient": "resilient (detector)",
                     "resilient_oracle": "resilient, oracle omega (reference, not the method)"}[ctl]
            rows.append([scen, label, f"{r['mean_cost']:.5g}", "" if imp is None else f"{imp:.1f}",
                         r["violations"], r["infeasible_steps"], r["fallback_steps"], paper.get(ctl, ""),
                         f"{P['improvement_pct']:.0f}" if P and ctl == "resilient" else ""])
    head = ["scenario", "controller", "mean_cost", "improvement_pct", "violations", "infeasible_steps",
            "fallback_steps", "paper_mean_cost", "paper_improvement_pct"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(head)
    w.writerows(rows)
    md = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    md += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return buf.getvalue(), "\n".join(md) + "\n"


def _protocol_text(p: dict) -> str:
    return "\n".join(f"- **{k}**: {v}" for k, v in p.items()) + "\n"


def _scenario_table(summaries: dict) -> dict:
    """Per scenario: each controller's cost, violations, statuses, and the improvements over the MPC."""
    scen_out = {}
    for scen in SCENARIOS:
        d = {}
        for ctl in summaries[scen]:
            s = summaries[scen][ctl]
            d[ctl] = {"mean_cost": _finite(s["mean_cost"]), "violations": int(s["violations"]),
                      "infeasible_steps": int(s["infeasible_steps"]), "fallback_steps": int(s["fallback_steps"]),
                      "status_counts": s["status_counts"]}
            if ctl.startswith("resilient"):
                d[ctl]["n_t_histogram"] = s["n_t_histogram"]
                d[ctl]["omega_above_certified_steps"] = s["omega_above_certified_steps"]
        mc, rc = d["mpc"]["mean_cost"], d["resilient"]["mean_cost"]
        d["improvement_pct"] = _finite(100.0 * (mc - rc) / mc if mc else 0.0)
        if "resilient_oracle" in d:
            oc = d["resilient_oracle"]["mean_cost"]
            d["improvement_pct_oracle"] = _finite(100.0 * (mc - oc) / mc if mc else 0.0)
        scen_out[scen] = d
    return scen_out


def _protocol(cfg, params, margin, T, S, K, runs, seed, hs, feedback, backend, ic_scale) -> dict:
    """The protocol of the experiment in words (REPORT.md and summary.json)."""
    sim = cfg.simulation
    protocol = {
        "runs": f"{int(runs)} initial conditions per scenario and controller",
        "t_final": f"{T} s ({K} control periods of {cfg.model.tau} s, "
                   f"{S} plant sub-steps each)",
        "seeds": f"seed {int(seed)}: SeedSequence({int(seed)}) split into (initial conditions, plant, one per run); "
                 "both controllers and both scenarios see the same initial conditions and noise; the attack of run i "
                 "depends only on (seed, i, scenario)",
        "initial conditions": f"uniform in the state box scaled by {ic_scale} about the origin, kept when the "
                              "resilient controller is feasible at t = 0 (omega = 0)",
        "attack (nominal)": f"periodic DoS from t = {sim.attack_start} s, period tau = {cfg.model.tau} s, first "
                            f"round(omega S) sub-steps of each period blocked, omega ~ U[{sim.omega_min}, "
                            f"{sim.omega_max}] per period",
        "attack (stress)": f"period {sim.stress_period} s from t = {sim.attack_start} s, blocked fraction "
                           f"~ U[{sim.stress_min}, {sim.stress_max}] per attack period (whole control periods "
                           "blocked: omega = 1 there; outside the model's assumptions)",
        "plant and noise": "exact-ZOH sub-steps with the held input (0 when blocked), unmodeled "
                           "Delta_i = eta_i s tanh(v_i x / s) and external d ~ U[-d_ext, d_ext] held per period; "
                           "sensor noise chi, eps uniform within their bounds, per sub-step",
        "detector": f"{params.kind} test on a filterpy Kalman filter on the {cfg.model.tau / S:g} s model with the "
                    "commanded input, "
                    f"Q_f = diag({np.diag(params.Qf).tolist()}), R_f = diag({np.diag(params.Rf).tolist()}), "
                    f"P_0 = diag({np.diag(params.P0).tolist()}), T = {params.threshold:.4g} "
                    + ("(explicit in the config)" if cfg.detector.threshold is not None else
                       f"({'chi-square' if params.kind == 'chi2' else 'standard normal'} quantile at false-alarm "
                       f"{cfg.detector.false_alarm})")
                    + f", window {params.window} sub-steps, margin {margin}",
        "resilient controller": f"mode 'detector', horizons N_t in {hs}, feedback {feedback or 'full'}, "
                                f"backend {backend}",
        "baseline": "nominal MPC, same Q, R, N, X, U, LQR terminal cost, no terminal set, CasADi + Ipopt",
        "backend": backend,
    }
    return protocol


# ----------------------------------------------------------------------------- main

def run_experiment(cfg, sets, out, *, runs: int = 10, t_final: float | None = None, seed: int = 0,
                   backend: str = "c", lib_path=None, horizons=None, visibility: float | None = None,
                   variant_qf_scale: float | None = 1e-2, oracle_reference: bool = True, progress=sys.stderr,
                   feedback: str | None = None) -> dict:
    """Both scenarios x both controllers, detection, runtime; writes every output into out."""
    from resmpc.checks import run_args
    run_args(runs=runs, seed=seed, t_final=t_final)
    import matplotlib
    matplotlib.use("Agg")
    from resmpc.offline.artifact import write_atomic
    from resmpc.offline.model import discretize

    from resmpc.runtime.control.detector import detector_params, visibility_level
    from resmpc.runtime.sim.closed_loop import IC_SCALE, run_simulation

    from resmpc.runtime.control.detector import check_evaluation_seed
    check_evaluation_seed(seed, cfg.detector.tuning_seeds)      # detection is reported on unseen seeds only
    t_start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = discretize(cfg)
    params = detector_params(cfg, model)
    margin = float(cfg.detector.margin)
    S = int(cfg.model.substeps)
    T = float(cfg.simulation.t_final if t_final is None else t_final)
    if visibility is not None:
        level = float(visibility)
    elif cfg.detector.visibility_level is not None:
        level = float(cfg.detector.visibility_level)
    else:
        level = visibility_level(params)
    if backend == "c":
        from resmpc.runtime.control.cbinding import CController
        probe = CController(sets, lib_path=lib_path, feedback=feedback)
        all_h = probe.horizons
        # the library's default kind unless given: "full" (DF horizons) or "fixed" (FF horizons, WITH_DF=0)
        feedback = feedback or probe.solver.feedback or "full"
    else:
        all_h = list(range(1, int(sets.N) + 1))
    hs = sorted(set(int(h) for h in horizons)) if horizons is not None else all_h
    # (name, controller, mode): the oracle run is a labelled reference (true omega known), not the method
    # (name, controller, mode, selection): "resilient" is the paper's selection, "resilient_hold" the hold beside it
    ctls = [("mpc", "mpc", "detector", None), ("resilient", "resilient", "detector", "paper"),
            ("resilient_hold", "resilient", "detector", "hold")]
    if oracle_reference:
        ctls.append(("resilient_oracle", "resilient", "oracle", None))
    bar = progress_bar(len(SCENARIOS) * len(ctls) * int(runs) + 1, f"experiment {cfg.name}", progress, unit="run")
    results: dict = {}
    summaries: dict = {}
    for scen in SCENARIOS:
        results[scen], summaries[scen] = {}, {}
        for name, ctl, mode, selection in ctls:
            col = _Collector(S)
            col.callback = lambda scen=scen, name=name: (bar.set_postfix_str(f"{scen} / {name}"), bar.update(1))
            summaries[scen][name] = run_simulation(
                cfg, sets, controller=ctl, scenario=scen, runs=int(runs), seed=int(seed),
                out=out / "runs" / f"{scen}_{name}", t_final=T, horizons=hs, progress=None,
                backend=backend, lib_path=lib_path, mode=mode, margin=margin, on_run=col,
                feedback=feedback or "full", selection=selection)
            results[scen][name] = col
    bar.set_postfix_str("runtime N = 1")
    n1 = _time_n1(sets, [v for scen in SCENARIOS for v in results[scen]["resilient"].visited], backend, lib_path)
    bar.set_postfix_str("figures")
    bar.update(1)
    bar.close()

    det = _detection(results["nominal"]["resilient"], sets, params, margin, level)
    det_stress = _detection(results["stress"]["resilient"], sets, params, margin, level)
    import dataclasses
    others: dict[str, float] = {}       # per-sub-step tests replayed on the same runs, tuned on the same seeds
    if cfg.detector.alt_threshold is not None:
        others["glr" if params.kind == "chi2" else "chi2"] = float(cfg.detector.alt_threshold)
    others.update({k: v for k, v in (cfg.detector.compare or {}).items() if k != params.kind})
    alts = [_replay_estimator(results["nominal"]["resilient"], sets,
                              dataclasses.replace(params, kind=k, threshold=T, lag=0), margin, level)
            for k, T in others.items()]
    unseen = _unseen(det, alts, cfg, seed, runs, backend)
    conservative = _conservative(results, summaries, sets, params)
    variant = None
    if variant_qf_scale:
        variant = _replay_variant(results["nominal"]["resilient"], params, float(variant_qf_scale), level)
    rt = {"mpc": [s for scen in SCENARIOS for s in results[scen]["mpc"].step_seconds],
          "resilient_N1": n1,
          "resilient_N5": [s for scen in SCENARIOS for s in results[scen]["resilient"].solver_seconds]}
    what = "C library" if backend == "c" else "Python reference"
    rt_labels = {"mpc": "MPC\n(CasADi + Ipopt)", "resilient_N1": f"resilient N = 1\n({what}, N_t = 1)",
                 "resilient_N5": f"resilient N = {max(hs)}\n({what}, N_t = {','.join(map(str, hs))})"}

    scen_out = _scenario_table(summaries)
    sim = cfg.simulation
    x0s = np.array(results["nominal"]["mpc"].x0s)
    K = len(results['nominal']['mpc'].traces[0].omega)
    protocol = _protocol(cfg, params, margin, T, S, K, runs, seed, hs, feedback, backend, IC_SCALE)
    summary = {
        "config": cfg.name, "scenarios": scen_out,
        "detection": {k: v for k, v in det.items()},
        "detection_stress": {k: v for k, v in det_stress.items() if k != "roc"},
        "detection_unseen": unseen,
        "detection_conservative": conservative,
        "runtime_us": {k: _finite(np.median(v) * 1e6 if len(v) else 0.0) for k, v in rt.items()},
        "runtime_us_p95": {k: _finite(np.percentile(v, 95) * 1e6 if len(v) else 0.0) for k, v in rt.items()},
        "runtime_samples": {k: len(v) for k, v in rt.items()},
        "runtime_labels": {k: v.replace("\n", " ") for k, v in rt_labels.items()},
        "paper": PAPER if cfg.name == PAPER_CONFIG else None, "protocol": protocol, "horizons": hs, "backend": backend, "seed": int(seed),
        "runs": int(runs), "t_final": T, "initial_conditions": x0s.tolist(),
    }
    if variant is not None:
        summary["detection_variant"] = variant
    qf, rf = np.diag(params.Qf).tolist(), np.diag(params.Rf).tolist()
    summary["detector_settings"] = {
        "Qf_diag": qf, "Rf_diag": rf, "false_alarm": float(cfg.detector.false_alarm), "kind": params.kind,
        "threshold_source": "explicit" if cfg.detector.threshold is not None else "chi2",
        "method_defaults": bool(np.allclose(params.Qf, 0.01 * np.eye(cfg.n)) and np.allclose(params.Rf, 0.01 * np.eye(cfg.n))
                                and cfg.detector.threshold is None)}
    summary["attack_start"] = float(sim.attack_start)
    warns = [w for scen in SCENARIOS for ctl in summaries[scen] for w in summaries[scen][ctl].get("warnings", [])]
    warns += [constraints_idle_warning(scen_out[scen]["resilient"]["mean_cost"], scen_out[scen]["mpc"]["mean_cost"])
              for scen in SCENARIOS]
    summary["warnings"] = list(dict.fromkeys(w for w in warns if w))

    tr0 = results["nominal"]["resilient"].traces[0]
    _fig_detection(out / "detection.png", tr0, results["nominal"]["resilient"].stat[0], params.threshold, margin, sets)
    _fig_closed_loop(out / "closed_loop.png", cfg, tr0)
    _fig_compare(out / "mpc_vs_resilient.png", cfg, results)
    _fig_cost(out / "cost.png", results)
    _fig_runtime(out / "runtime.png", rt, rt_labels)
    _fig_roc(out / "roc.png", det, variant)
    table_csv, table_md = _table(summary)
    write_atomic(out / "table.csv", table_csv)
    write_atomic(out / "table.md", f"# Mean closed-loop cost ({cfg.name})\n\n" + table_md
                 + "\nPaper (ACC, protocol not fully specified): MPC 9.2163e5, resilient 5.7300e5, 38 %.\n\n"
                 "## Protocol\n\n" + _protocol_text(protocol))
    summary["table_md"] = table_md
    summary["wall_seconds"] = time.perf_counter() - t_start
    write_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True, allow_nan=False) + "\n")
    # REPORT.md from the summary alone (runtime/studies/report_md.py; `resmpc report check` re-checks it)
    write_atomic(out / "REPORT.md", render_experiment(json.loads((out / "summary.json").read_text())))
    return summary
