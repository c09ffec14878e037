"""Detector tuning study (issue #5): which [detector] defaults meet the nominal-scenario target.

    .venv/bin/python bench/detector_tuning.py --sets build/acc/sets.json --config configs/acc.toml \
        --runs 40 --confirm-runs 20 --out build/detector_tuning        # about 5.5 min on 2 cores

Not part of `make test`. Everything is seeded; the same command gives the same numbers.
Stages: (1) grid of Q_f x R_f at the chi-square threshold, with ROC and the attack-free null distribution;
(2) explicit thresholds calibrated to --fpr-design on the tuning seeds, re-run in the closed loop; the
recommended setting = the stage-2 one meeting the target with the highest TPR_c at the 'bound' level;
(3) margin and P0 variants of it, oracle reference; (4) confirmation seeds B+100..B+119 (nominal, attack-free,
stress) for the formulation's setting, the earlier quick look (Q_f 1e-4 I) and the recommendation; (5) the same three on
seeds B+100..B+199 (--extended-runs) and replayed open loop on `make demo`'s recorded traces (--replay).
B = runtime.detector.TUNING_SEED_BASE (10000): every seed of this study is >= B, the experiments that report
detection use seeds < B (resmpc experiment refuses others), so the reported figures are on unseen seeds.
(The threshold of the shipped configs comes from bench/detector_calibrate.py, on the same seed range.)

Protocol
- One closed loop per seed s: SeedSequence(s).spawn(3) -> (initial condition, plant, run), i.e. exactly
  `resmpc simulate --runs 1 --seed s` (x0 uniform in the half state box, kept when q(omega = 0) is feasible;
  plant Delta directions; attack schedule, disturbance and sensor noise). 20 s (config t_final), the
  resilient controller in mode 'detector' (q from omega_hat + margin), Python reference backend restricted
  to horizons [1] with the exact clip (N_t = 1 carries the scheme, docs/FORMULATION.md §4; the C library compiles the same
  detector from the sets). Tuning seeds B..B+runs-1, confirmation seeds B+100..B+100+confirm_runs-1.
- The noise, disturbance and attack of seed s do not depend on the detector setting (paired comparison);
  only the trajectory does, through q.
- Attack-free counterpart of each seed: the same random stream (the nominal schedule is drawn and
  discarded, so chi, eps, d are identical), nothing blocked -> the statistic's null distribution.
- Rates per sub-step as runtime/studies/experiment.py: the detector processes period k-1 at step k, so sub-steps of
  periods 0..K-2 are scored. FPR = flags on unblocked sub-steps / unblocked sub-steps; TPR = flags on
  blocked / blocked; TPR_cond = the same over blocked sub-steps with |u_commanded| >= level.
  The level is FIXED across settings (default 10.2, the value runtime/studies/experiment.py's visibility_level()
  gives for the formulation's Q_f = R_f = 0.01 I), because visibility_level() depends on the detector's own Q_f, R_f
  and would move the denominator with the setting; its per-setting value is reported too.
- omega MAE: |omega_hat(after period k-1) - omega[k-1]| (the estimate of the period just seen);
  exceed: periods whose true omega exceeded the omega_q actually used (the bet on the coming period).
- ROC: the recorded statistic swept over T (detection only: in the closed loop other flags would move q,
  the trajectory barely). Selected thresholds are re-run in the closed loop.

Outputs: OUT/tuning.json (every setting, every metric, ROC, null distribution) and OUT/tuning.md.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

ROOT = Path(__file__).resolve().parents[1]

LEVEL_DEFAULT = 10.2          # |u| visibility level (fixed across settings)
TARGET_FPR, TARGET_TPR = 0.01, 0.90
# the outcome of the full run (build/detector_tuning/tuning.json "recommended"), for --replay-only
RECOMMENDED = {"name": "RECOMMENDED: Qf 1e-4 I, Rf diag(1,1,0.01), T 7.6", "Qf": [1e-4] * 3, "Rf": [1.0, 1.0, 0.01],
               "P0": [0.1] * 3, "threshold": 7.6, "false_alarm": 0.01, "window": 20, "margin": 0.0}


# ----------------------------------------------------------------------------- context

class Context:
    """Config, sets, model, the shared N_t = 1 solver and per-seed (x0, plant)."""

    def __init__(self, config: str, sets_path: str):
        from resmpc.offline.artifact import load_sets
        from resmpc.offline.config import load_config
        from resmpc.offline.model import discretize
        from resmpc.runtime.sim.attack import n_periods_for
        from resmpc.runtime.control.resilient import ResilientController
        self.cfg = load_config(config)
        self.sets = load_sets(sets_path)
        self.model = discretize(self.cfg)
        self.S = int(self.cfg.model.substeps)
        self.K = n_periods_for(float(self.cfg.simulation.t_final), float(self.cfg.model.tau))
        self.base = ResilientController(self.sets, horizons=[1], exact_clip=True)
        self._seed_cache: dict[int, tuple] = {}
        unc = self.cfg.uncertainty
        self.chi_bar, self.eps_bar = np.asarray(unc.chi_bar, float), np.asarray(unc.eps_bar, float)

    def seed_data(self, seed: int):
        """(x0, plant, SeedSequence of the run) of seed s, as `resmpc simulate --runs 1 --seed s`."""
        if seed not in self._seed_cache:
            from resmpc.runtime.sim.plant import make_plant
            from resmpc.runtime.sim.closed_loop import IC_SCALE, feasible_at_start
            from resmpc.runtime.sim.simulator import initial_conditions
            ss_ic, ss_plant, ss_run = np.random.SeedSequence(int(seed)).spawn(3)
            x0 = initial_conditions(self.cfg, 1, np.random.default_rng(ss_ic),
                                    feasible=feasible_at_start(self.base), scale=IC_SCALE)[0]
            plant = make_plant(self.cfg, self.model, np.random.default_rng(ss_plant))
            self._seed_cache[seed] = (x0, plant, ss_run)
        return self._seed_cache[seed]

    def params(self, st: dict):
        """DetectorParams of a setting dict (Qf, Rf, P0 diagonals; threshold or false_alarm; window)."""
        from resmpc.offline.detection import glr_threshold
        from resmpc.runtime.control.detector import DetectorParams, chi2_threshold
        n = self.cfg.n
        kind = st.get("kind", "chi2")
        T = st.get("threshold")
        if T is None:
            fa = float(st.get("false_alarm", 0.01))
            T = chi2_threshold(fa, n) if kind == "chi2" else glr_threshold(fa)
        return DetectorParams(self.model.As, self.model.Bs, np.diag(np.asarray(st["Qf"], float)),
                              np.diag(np.asarray(st["Rf"], float)), np.diag(np.asarray(st["P0"], float)),
                              float(T), int(st.get("window", self.S)), kind)


def visibility_level(params) -> float:
    from resmpc.runtime.control.detector import visibility_level as vl
    return vl(params)


# ----------------------------------------------------------------------------- one closed loop

def run_one(ctx: Context, st: dict, seed: int, scenario: str) -> dict:
    """One seeded closed loop (scenario nominal | stress | free) with the detector setting st."""
    from resmpc.runtime.control.resilient import ResilientController
    from resmpc.runtime.sim.closed_loop import scenario_attack
    from resmpc.runtime.sim.attack import no_attack
    from resmpc.runtime.sim.simulator import simulate
    cfg, S, K = ctx.cfg, ctx.S, ctx.K
    x0, plant, ss_run = ctx.seed_data(seed)
    rng = np.random.default_rng(ss_run)
    attack = scenario_attack(cfg, "nominal" if scenario == "free" else scenario, K, rng)
    if scenario == "free":
        attack = no_attack(K, S)           # same random stream as the nominal run, nothing blocked
    p = ctx.params(st)
    oracle = st.get("mode") == "oracle"      # reference only: the true omega of the coming period known
    ctl = ResilientController(ctx.sets, solver=ctx.base.solver, mode="detector", detector=p,
                              margin=float(st.get("margin", 0.0)))
    if oracle:
        ctl.mode = "oracle"                  # q from the true omega; the detector does not run (no statistics)
    tr = simulate(cfg, ctx.model, plant, ctl, attack, x0, rng, oracle=oracle)
    stat = np.full(K * S, np.nan)
    for k, inf in enumerate(ctl.infos[1:], start=1):
        s = inf.get("det_statistic", [])
        if len(s) == S:
            stat[(k - 1) * S:k * S] = s
    n_proc = (K - 1) * S
    omega_q = np.array([ctx.sets.points[int(q)].omega if q >= 0 else np.nan for q in tr.q])
    # per-channel normalised residual^2 is not kept by the controller; |y| per sub-step is
    return {"seed": seed, "scenario": scenario, "threshold": p.threshold,
            "stat": stat[:n_proc], "blocked": np.asarray(tr.blocked, bool)[:n_proc],
            "u": np.repeat(np.abs(tr.u_commanded[:, 0]), S)[:n_proc],
            "y_sub": np.asarray(tr.y_sub)[:n_proc], "x_sub": np.asarray(tr.x_sub)[1:n_proc + 1],
            "omega": np.asarray(tr.omega), "omega_hat": np.asarray(tr.omega_hat, float),
            "omega_q": omega_q, "cost": float(tr.cost), "violations": int(tr.violations),
            "fallback": int(tr.fallback_steps), "nonok": int(tr.infeasible_steps),
            "omega_above_certified": sum(1 for inf in ctl.infos if inf.get("omega_flag")),
            "tsub": (np.arange(n_proc) + 1) * (cfg.model.tau / S)}


# ----------------------------------------------------------------------------- metrics

def _rate(num, den) -> float:
    den = int(np.sum(den))
    return float(np.sum(num) / den) if den else float("nan")


def metrics(runs: list[dict], T: float, levels: dict, margin: float, attack_start: float) -> dict:
    """Detection and closed-loop metrics of one setting over its runs (flags recomputed from stat > T).

    levels: name -> |u| level; tpr_conditioned[name] and n_blocked_visible[name] per level.
    """
    stat = np.concatenate([r["stat"] for r in runs])
    blk = np.concatenate([r["blocked"] for r in runs])
    u = np.concatenate([r["u"] for r in runs])
    t = np.concatenate([r["tsub"] for r in runs])
    fl = stat > T
    free = ~blk
    pre = free & (t <= attack_start + 1e-12)
    post = free & ~pre
    err, err_vis, exceed, periods = [], {k: [] for k in levels}, 0, 0
    S = len(runs[0]["blocked"]) // (len(runs[0]["omega"]) - 1) if runs else 1
    for r in runs:
        est = r["omega_hat"][1:] - margin
        e = np.abs(est - r["omega"][:-1])
        err.extend(e)
        u_per = r["u"][::S]                      # |u| commanded in periods 0..K-2
        for k, L in levels.items():
            err_vis[k].extend(e[u_per >= L])
        ok = np.isfinite(r["omega_q"])
        exceed += int(np.sum(r["omega"][ok] > r["omega_q"][ok] + 1e-12))
        periods += int(ok.sum())
    since = np.concatenate([_since_blocked(r["blocked"]) for r in runs])
    fpr_since = []
    for lo, hi in [(1, 1), (2, 5), (6, 20), (21, 10 ** 9)]:
        m = free & ~pre & (since >= lo) & (since <= hi)
        fpr_since.append({"after_lo": lo, "after_hi": hi if hi < 10 ** 8 else None, "n": int(m.sum()),
                          "fpr": _rate(fl & m, m), "false_alarms": int((fl & m).sum())})
    bins = [0.0, 1.0, 3.0, 6.0, 10.2, 15.0, 1e9]
    tpr_by_u = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        m = blk & (u >= lo) & (u < hi)
        tpr_by_u.append({"u_lo": lo, "u_hi": hi if hi < 1e8 else None, "n": int(m.sum()),
                         "tpr": _rate(fl & m, m)})
    return {"threshold": float(T), "fpr": _rate(fl & free, free), "fpr_pre_attack": _rate(fl & pre, pre),
            "fpr_during_attack_phase": _rate(fl & post, post), "tpr": _rate(fl & blk, blk),
            "tpr_conditioned": {k: _rate(fl & blk & (u >= L), blk & (u >= L)) for k, L in levels.items()},
            "n_blocked_visible": {k: int((blk & (u >= L)).sum()) for k, L in levels.items()},
            "n_free": int(free.sum()), "n_blocked": int(blk.sum()),
            "omega_mae": float(np.mean(err)),
            "omega_mae_visible": {k: (float(np.mean(v)) if v else float("nan")) for k, v in err_vis.items()},
            "runs_with_visible": {k: int(sum(1 for r in runs if np.any(r["blocked"] & (r["u"] >= L))))
                                  for k, L in levels.items()},
            "tpr_conditioned_ci95": {k: wilson(int((fl & blk & (u >= L)).sum()), int((blk & (u >= L)).sum()))
                                     for k, L in levels.items()},
            "periods_omega_above_omega_q": int(exceed), "periods": periods,
            "exceed_frac": exceed / periods if periods else float("nan"),
            "mean_omega_q": float(np.nanmean(np.concatenate([r["omega_q"] for r in runs]))),
            "mean_cost": float(np.mean([r["cost"] for r in runs])),
            "violations": int(sum(r["violations"] for r in runs)),
            "fallback_steps": int(sum(r["fallback"] for r in runs)),
            "nonok_steps": int(sum(r["nonok"] for r in runs)),
            "omega_above_certified_steps": int(sum(r["omega_above_certified"] for r in runs)),
            "tpr_by_abs_u": tpr_by_u, "fpr_by_substeps_after_block": fpr_since,
            "false_alarms_pre_attack": int((fl & pre).sum()), "false_alarms": int((fl & free).sum())}


def wilson(k: int, n: int, z: float = 1.96) -> list[float]:
    """Wilson score 95 % interval of a proportion k/n (nan for n = 0)."""
    if n == 0:
        return [float("nan"), float("nan")]
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [float(c - h), float(c + h)]


def _since_blocked(blocked: np.ndarray) -> np.ndarray:
    """Per sub-step: sub-steps since the last blocked one (0 on blocked sub-steps, huge before any)."""
    out = np.empty(blocked.size, dtype=np.int64)
    last = -10 ** 9
    for i, b in enumerate(blocked):
        if b:
            last = i
        out[i] = i - last
    return out


def roc(runs: list[dict], levels: dict, n: int = 80) -> list[dict]:
    """FPR / TPR / TPR_cond of stat > T over a log grid of T (detection only, on the recorded data)."""
    stat = np.concatenate([r["stat"] for r in runs])
    blk = np.concatenate([r["blocked"] for r in runs])
    u = np.concatenate([r["u"] for r in runs])
    free = ~blk
    out = []
    for T in np.geomspace(0.3, max(1e3, float(np.nanmax(stat)) * 1.01), n):
        fl = stat > T
        out.append({"threshold": float(T), "fpr": _rate(fl & free, free), "tpr": _rate(fl & blk, blk),
                    "tpr_conditioned": {k: _rate(fl & blk & (u >= L), blk & (u >= L)) for k, L in levels.items()}})
    return out


def threshold_for_fpr(runs: list[dict], fpr: float) -> float:
    """Smallest T whose per-sub-step FPR on these runs is <= fpr (empirical quantile of the free statistic)."""
    stat = np.concatenate([r["stat"] for r in runs])
    blk = np.concatenate([r["blocked"] for r in runs])
    s = np.sort(stat[~blk])
    k = int(math.floor(fpr * len(s)))                # at most k free sub-steps may exceed T
    return float(s[len(s) - k - 1]) if k < len(s) else 0.0


def null_distribution(free_runs: list[dict], T_nominal: float, n: int, chi_bar, eps_bar) -> dict:
    """The statistic on attack-free runs vs chi2(n): quantiles, exceedances, by |y| and by time."""
    stat = np.concatenate([r["stat"] for r in free_runs])
    y = np.concatenate([r["y_sub"] for r in free_runs])
    t = np.concatenate([r["tsub"] for r in free_runs])
    qs = [0.5, 0.9, 0.99, 0.999]
    ynorm = np.linalg.norm(y, axis=1)
    by_y = []
    for lo, hi in [(0, 1), (1, 5), (5, 20), (20, 50), (50, 1e9)]:
        m = (ynorm >= lo) & (ynorm < hi)
        by_y.append({"ynorm_lo": lo, "ynorm_hi": hi if hi < 1e8 else None, "n": int(m.sum()),
                     "mean_stat": float(np.mean(stat[m])) if m.any() else float("nan"),
                     "fpr": _rate((stat > T_nominal) & m, m)})
    by_t = []
    for lo, hi in [(0, 1), (1, 2), (2, 5), (5, 10), (10, 1e9)]:
        m = (t > lo) & (t <= hi)
        by_t.append({"t_lo": lo, "t_hi": hi if hi < 1e8 else None, "n": int(m.sum()),
                     "mean_stat": float(np.mean(stat[m])) if m.any() else float("nan"),
                     "fpr": _rate((stat > T_nominal) & m, m)})
    # the sensor model's true per-sample noise variance along the attack-free trajectories (component 3 = a_h)
    x = np.concatenate([r["x_sub"] for r in free_runs])
    var_true = eps_bar ** 2 / 3 + chi_bar ** 2 * x ** 2 / 3
    return {"n": int(stat.size), "dof": n, "mean_stat": float(np.mean(stat)), "chi2_mean": float(n),
            "quantiles": {str(q): {"empirical": float(np.quantile(stat, q)), "chi2": float(chi2.ppf(q, n))}
                          for q in qs},
            "exceed": {str(a): {"T": float(chi2.ppf(1 - a, n)), "empirical": float(np.mean(stat > chi2.ppf(1 - a, n)))}
                       for a in (0.1, 0.01, 0.001)},
            "fpr_at_T": float(np.mean(stat > T_nominal)), "T": float(T_nominal), "by_ynorm": by_y, "by_time": by_t,
            "true_noise_var_median": np.median(var_true, axis=0).tolist(),
            "true_noise_var_p90": np.quantile(var_true, 0.9, axis=0).tolist(),
            "true_noise_var_max": np.max(var_true, axis=0).tolist()}


# ----------------------------------------------------------------------------- driver

def evaluate(ctx: Context, st: dict, seeds, scenario: str, levels: dict, with_free: bool = True,
             n_roc: int = 80) -> dict:
    """Closed loops of setting st on seeds: metrics at its own T, ROC, and (optionally) the null distribution."""
    t0 = time.perf_counter()
    runs = [run_one(ctx, st, s, scenario) for s in seeds]
    p = ctx.params(st)
    att = float(ctx.cfg.simulation.attack_start)
    out = {"setting": _jsonable_setting(st), "scenario": scenario, "seeds": [int(s) for s in seeds],
           "visibility_level_of_setting": visibility_level(p)}
    lv = dict(levels, own=out["visibility_level_of_setting"])
    out["metrics"] = metrics(runs, p.threshold, lv, float(st.get("margin", 0.0)), att)
    if n_roc:
        out["roc"] = roc(runs, levels, n_roc)
        T1 = threshold_for_fpr(runs, TARGET_FPR)
        m1 = metrics(runs, T1, levels, 0.0, att)
        out["at_empirical_fpr_1pct"] = {k: m1[k] for k in ("threshold", "fpr", "tpr", "tpr_conditioned")}
        out["threshold_at_empirical_fpr"] = {f"{f:g}": threshold_for_fpr(runs, f) for f in (0.005, 0.008, 0.01)}
    if with_free:
        free = [run_one(ctx, st, s, "free") for s in seeds]
        out["null"] = null_distribution(free, p.threshold, ctx.cfg.n, ctx.chi_bar, ctx.eps_bar)
        out["fpr_attack_free_runs"] = out["null"]["fpr_at_T"]
    out["seconds"] = time.perf_counter() - t0
    return out


def _jsonable_setting(st: dict) -> dict:
    return {k: (list(map(float, v)) if isinstance(v, (list, tuple, np.ndarray)) else v) for k, v in st.items()}


def setting(name, Qf, Rf, P0=(0.1, 0.1, 0.1), threshold=None, false_alarm=0.01, window=20, margin=0.0) -> dict:
    diag = lambda v: [float(a) for a in np.broadcast_to(np.asarray(v, float), (3,))]  # noqa: E731
    return {"name": name, "Qf": diag(Qf), "Rf": diag(Rf), "P0": diag(P0), "threshold": threshold,
            "false_alarm": false_alarm, "window": int(window), "margin": float(margin)}


def levels_for(ctx: Context, fixed: float) -> dict:
    """The |u| levels the conditioned TPR is reported at (all fixed, none depends on the detector setting).

    '10.2' (or --level): the stated level; 'bound': |u| at which one blocked sub-step moves the most
    input-sensitive channel (a_h) by the sensor's additive noise bound eps_bar; 'sd': by one standard
    deviation of that (uniform) noise, eps_bar / sqrt(3).
    """
    Bs = np.abs(np.asarray(ctx.model.Bs, float)[:, 0])
    i = int(np.argmax(Bs))
    return {f"{fixed:g}": float(fixed), "bound": float(ctx.eps_bar[i] / Bs[i]),
            "sd": float(ctx.eps_bar[i] / math.sqrt(3) / Bs[i])}


def _round_up(x: float, digits: int = 2) -> float:
    """x rounded UP to `digits` significant digits (a threshold is only ever made stricter)."""
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - digits + 1
    return float(f"{math.ceil(x / 10 ** e - 1e-9) * 10 ** e:.{max(0, -e)}f}")


def _strip(e: dict) -> dict:
    return {k: v for k, v in e.items() if k != "roc"} | ({"roc": e["roc"]} if "roc" in e else {})


def _meets(m: dict, key: str) -> bool:
    tc = m["tpr_conditioned"][key]
    return bool(m["fpr"] <= TARGET_FPR and np.isfinite(tc) and tc >= TARGET_TPR)


def table_md(rows: list[dict], key: str, title: str) -> str:
    """Markdown table of evaluated settings (one row per entry)."""
    lk = [k for k in rows[0]["metrics"]["tpr_conditioned"] if k != "own"] if rows else []
    hdr = ["setting", "Q_f diag", "R_f diag", "T", "margin", "FPR", "FPR t<=2s", "FPR attack phase",
           "FPR attack-free runs", "TPR"] + [f"TPR_c \\|u\\|>={k} (n, runs)" for k in lk] + \
          ["TPR_c at own visibility_level() (level)", "omega MAE", "omega > omega_q [%]", "mean omega_q", "mean cost", "viol.", "fallback", "target"]
    out = [f"### {title}", "", "| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    for e in rows:
        m, st = e["metrics"], e["setting"]
        f = lambda v, d=4: ("n/a" if v is None or not np.isfinite(v) else f"{v:.{d}f}")  # noqa: E731
        if st.get("mode") == "oracle":        # no detector ran: only the closed-loop columns mean something
            cells = [st["name"], "-", "-", "-", "-"] + ["n/a"] * (5 + len(lk) + 2) + \
                    [f"{100 * m['exceed_frac']:.1f}", f(m["mean_omega_q"], 3), f"{m['mean_cost']:.0f}",
                     str(m["violations"]), str(m["fallback_steps"]), "-"]
            out.append("| " + " | ".join(cells) + " |")
            continue
        cells = [st["name"], " ".join(f"{v:g}" for v in st["Qf"]), " ".join(f"{v:.3g}" for v in st["Rf"]),
                 f"{m['threshold']:.3g}", f"{st.get('margin', 0.0):g}", f(m["fpr"]), f(m["fpr_pre_attack"]),
                 f(m["fpr_during_attack_phase"]), f(e.get("fpr_attack_free_runs")), f(m["tpr"], 3)]
        for k in lk:
            cells.append(f"{f(m['tpr_conditioned'][k], 3)} ({m['n_blocked_visible'][k]}, {m['runs_with_visible'][k]})")
        cells.append(f"{f(m['tpr_conditioned'].get('own'), 3)} ({e['visibility_level_of_setting']:.3g})")
        cells += [f(m["omega_mae"], 3), f"{100 * m['exceed_frac']:.1f}", f(m["mean_omega_q"], 3),
                  f"{m['mean_cost']:.0f}", str(m["violations"]), str(m["fallback_steps"]),
                  "yes" if _meets(m, key) else "no"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def roc_md(rows: list[dict], key: str) -> str:
    lk = [k for k in rows[0]["at_empirical_fpr_1pct"]["tpr_conditioned"]]
    hdr = ["setting", "T at empirical FPR 1 %", "FPR", "TPR"] + [f"TPR_c \\|u\\|>={k}" for k in lk]
    out = ["### ROC read-out (recorded statistic of the closed loops above, swept over T)", "",
           "| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    for e in rows:
        a = e["at_empirical_fpr_1pct"]
        out.append("| " + " | ".join([e["setting"]["name"], f"{a['threshold']:.3g}", f"{a['fpr']:.4f}",
                                      f"{a['tpr']:.3f}"] + [f"{a['tpr_conditioned'][k]:.3f}" for k in lk]) + " |")
    return "\n".join(out) + "\n"


def null_md(rows: list[dict]) -> str:
    out = ["### Statistic on attack-free runs vs chi2(3)", "",
           "| setting | mean (chi2: 3) | q50 emp / chi2 | q90 | q99 | q99.9 | P(stat > chi2 1 % quantile) | "
           "FPR at own T | FPR by ‖y‖ <1, 1-5, 5-20, 20-50, >50 | FPR by t 0-1, 1-2, 2-5, 5-10, >10 s |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for e in rows:
        n = e["null"]
        q = n["quantiles"]
        out.append("| " + " | ".join([
            e["setting"]["name"], f"{n['mean_stat']:.2f}",
            *[f"{q[k]['empirical']:.2f} / {q[k]['chi2']:.2f}" for k in ("0.5", "0.9", "0.99", "0.999")],
            f"{n['exceed']['0.01']['empirical']:.4f}", f"{n['fpr_at_T']:.4f}",
            ", ".join("n/a" if not np.isfinite(b["fpr"]) else f"{b['fpr']:.3f}" for b in n["by_ynorm"]),
            ", ".join(f"{b['fpr']:.3f}" for b in n["by_time"])]) + " |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", default=str(ROOT / "build" / "acc" / "sets.json"))
    ap.add_argument("--config", default=str(ROOT / "configs" / "acc.toml"))
    ap.add_argument("--runs", type=int, default=40,
                    help="tuning seeds B..B+runs-1 (B = TUNING_SEED_BASE = 10000)")
    ap.add_argument("--confirm-runs", type=int, default=20, dest="confirm_runs",
                    help="confirmation seeds B+100..B+100+confirm_runs-1 (B = TUNING_SEED_BASE)")
    ap.add_argument("--level", type=float, default=LEVEL_DEFAULT, help="stated |u| visibility level (fixed)")
    ap.add_argument("--fpr-design", type=float, default=0.008, dest="fpr_design", choices=(0.005, 0.008, 0.01),
                    help="empirical FPR the explicit thresholds are calibrated to on the tuning seeds "
                         "(below the 1 %% target, for the held-out seeds)")
    ap.add_argument("--extended-runs", type=int, default=100, dest="extended_runs",
                    help="final settings also on seeds B+100..B+100+N-1, nominal only (0: skip)")
    ap.add_argument("--replay", default=str(ROOT / "out" / "acc" / "runs" / "nominal_resilient"),
                    help="recorded `resmpc experiment` traces to replay the final detectors on, open loop "
                         "('' to skip; skipped if absent)")
    ap.add_argument("--out", default=str(ROOT / "build" / "detector_tuning"))
    ap.add_argument("--replay-only", action="store_true", dest="replay_only",
                    help="only replay the formulation's setting / quick look / the recommended setting (RECOMMENDED below) on --replay "
                         "-> OUT/replay.json (seconds)")
    a = ap.parse_args(argv)
    if a.replay and not Path(a.replay).is_dir():
        a.replay = ""
    if a.replay_only:
        ctx = Context(a.config, a.sets)
        cd = ctx.cfg.detector
        final = [setting("formulation (config)", np.diag(cd.Qf), np.diag(cd.Rf), np.diag(cd.P0), threshold=cd.threshold,
                         false_alarm=cd.false_alarm, window=cd.window, margin=cd.margin),
                 setting("Qf 1e-4 I, Rf 0.01 I (earlier quick look)", 1e-4, 0.01), dict(RECOMMENDED)]
        rep = replay_recorded(ctx, final, Path(a.replay), levels_for(ctx, a.level))
        Path(a.out).mkdir(parents=True, exist_ok=True)
        (Path(a.out) / "replay.json").write_text(json.dumps(rep, indent=1, default=_json_default) + "\n")
        print(replay_md(rep, a.replay))
        return 0
    t_start = time.perf_counter()
    ctx = Context(a.config, a.sets)
    levels = levels_for(ctx, a.level)
    key = f"{a.level:g}"
    from resmpc.runtime.control.detector import TUNING_SEED_BASE
    base = TUNING_SEED_BASE          # every seed this study looks at; experiments evaluate below it
    tune, confirm = list(range(base, base + a.runs)), list(range(base + 100, base + 100 + a.confirm_runs))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    say = lambda *x: print(*x, file=sys.stderr, flush=True)  # noqa: E731
    eps3 = float(ctx.eps_bar[2] ** 2 / 3)
    cfg_det = ctx.cfg.detector
    method = setting("formulation (config)", np.diag(cfg_det.Qf), np.diag(cfg_det.Rf), np.diag(cfg_det.P0),
                     threshold=cfg_det.threshold, false_alarm=cfg_det.false_alarm, window=cfg_det.window,
                     margin=cfg_det.margin)
    R_dw = [1.0, 1.0, 0.01]           # de-weighted delta_d, delta_v channels; a_h as in the formulation

    # -- stage 1: grid at the chi-square threshold (closed loop), ROC and null distribution ----------------
    grid = [method]
    for qf in (1e-3, 1e-4, 1e-5):
        for rname, rf in (("0.01 I", 0.01), ("eps^2/3 I", eps3), ("diag(1,1,0.01)", R_dw)):
            grid.append(setting(f"Qf {qf:g} I, Rf {rname}", qf, rf))
    for qf in (3e-4, 3e-5):
        grid.append(setting(f"Qf {qf:g} I, Rf diag(1,1,0.01)", qf, R_dw))
    stage1 = []
    for st in grid:
        e = evaluate(ctx, st, tune, "nominal", levels, with_free=True)
        stage1.append(e)
        m = e["metrics"]
        say(f"[grid] {st['name']:34s} FPR {m['fpr']:.4f} TPR_c {m['tpr_conditioned'][key]:.3f} "
            f"T@1% {e['at_empirical_fpr_1pct']['threshold']:.3g} -> TPR_c "
            f"{e['at_empirical_fpr_1pct']['tpr_conditioned'][key]:.3f}  ({e['seconds']:.0f} s)")

    # -- stage 2: explicit thresholds calibrated on the tuning seeds, re-run in the closed loop --------------
    stage2 = []
    for e in stage1[1:]:
        st = e["setting"]
        if st["Rf"] != [float(v) for v in R_dw] and st["Rf"] != [0.01] * 3:
            continue
        T = _round_up(e["threshold_at_empirical_fpr"][f"{a.fpr_design:g}"])
        st2 = dict(st, name=st["name"] + f", T {T:g}", threshold=T)
        e2 = evaluate(ctx, st2, tune, "nominal", levels, with_free=True, n_roc=0)
        stage2.append(e2)
        m = e2["metrics"]
        say(f"[T]    {st2['name']:42s} FPR {m['fpr']:.4f} TPR_c {m['tpr_conditioned'][key]:.3f} "
            f"({m['n_blocked_visible'][key]}) bound {m['tpr_conditioned']['bound']:.3f}  ({e2['seconds']:.0f} s)")
    ok = [e for e in stage2 if _meets(e["metrics"], key)]
    pool = ok or stage2
    best = max(pool, key=lambda e: (float(np.nan_to_num(e["metrics"]["tpr_conditioned"]["bound"], nan=-1.0)),
                                    -e["metrics"]["fpr"]))
    rec = dict(best["setting"])

    # -- stage 3: margin (closed loop only: detection is unchanged, q and the omega bet change) ------------
    stage3 = []
    for mg in (0.1, 0.2, 0.4):
        st3 = dict(rec, name=rec["name"] + f", margin {mg:g}", margin=mg)
        e3 = evaluate(ctx, st3, tune, "nominal", levels, with_free=False, n_roc=0)
        stage3.append(e3)
        m = e3["metrics"]
        say(f"[margin] {mg:g}: omega>omega_q {100 * m['exceed_frac']:.1f} %, cost {m['mean_cost']:.0f}, "
            f"fallback {m['fallback_steps']}, violations {m['violations']}")
    st3 = dict(rec, name=rec["name"] + ", P0 1 I", P0=[1.0] * 3)
    e3 = evaluate(ctx, st3, tune, "nominal", levels, with_free=True, n_roc=0)
    stage3.append(e3)
    say(f"[P0] 1 I: FPR {e3['metrics']['fpr']:.4f} (t<=2 s {e3['metrics']['fpr_pre_attack']:.4f})")
    oracle_t = evaluate(ctx, dict(rec, name="oracle omega (reference)", mode="oracle"), tune, "nominal", levels,
                        with_free=False, n_roc=0)

    # -- stage 4: held-out seeds, nominal + attack-free + stress ------------------------------------------
    quick = setting("Qf 1e-4 I, Rf 0.01 I (earlier quick look)", 1e-4, 0.01)
    final = [method, quick, dict(rec, name="RECOMMENDED: " + rec["name"])]
    confirm_nom, confirm_stress = [], []
    for st in final:
        e = evaluate(ctx, st, confirm, "nominal", levels, with_free=True, n_roc=40)
        confirm_nom.append(e)
        s = evaluate(ctx, st, confirm, "stress", levels, with_free=False, n_roc=0)
        confirm_stress.append(s)
        m, ms = e["metrics"], s["metrics"]
        say(f"[confirm] {st['name']:50s} nominal FPR {m['fpr']:.4f} TPR_c {m['tpr_conditioned'][key]:.3f} "
            f"({m['n_blocked_visible'][key]}) | stress FPR {ms['fpr']:.4f} TPR {ms['tpr']:.3f} "
            f"TPR_c {ms['tpr_conditioned'][key]:.3f} cost {ms['mean_cost']:.0f} viol {ms['violations']}")
    oracle_c = [evaluate(ctx, dict(rec, name=f"oracle omega (reference), {sc}", mode="oracle"), confirm, sc,
                         levels, with_free=False, n_roc=0) for sc in ("nominal", "stress")]

    extended = []
    if a.extended_runs > 0:
        ext = list(range(base + 100, base + 100 + a.extended_runs))
        for st in final:
            e = evaluate(ctx, st, ext, "nominal", levels, with_free=False, n_roc=0)
            extended.append(e)
            m = e["metrics"]
            say(f"[extended {ext[0]}..{ext[-1]}] {st['name']:50s} FPR {m['fpr']:.4f} TPR_c {m['tpr_conditioned'][key]:.3f} "
                f"({m['n_blocked_visible'][key]}, {m['runs_with_visible'][key]} runs)")
    replay = replay_recorded(ctx, final, Path(a.replay), levels) if a.replay else []

    wall = time.perf_counter() - t_start
    from resmpc.runtime.control.detector import chi2_threshold
    doc = {
        "command": "bench/detector_tuning.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "config": str(a.config), "sets": str(a.sets), "tuning_seeds": tune, "confirm_seeds": confirm,
        "levels": levels, "level_key": key, "target": {"fpr_max": TARGET_FPR, "tpr_conditioned_min": TARGET_TPR},
        "fpr_design": a.fpr_design, "chi2_threshold_1pct": chi2_threshold(0.01, ctx.cfg.n),
        "sensor_noise_var_additive": eps3,
        "stage1_grid_chi2_threshold": [_strip(e) for e in stage1],
        "stage2_explicit_threshold": [_strip(e) for e in stage2],
        "stage3_margin": [_strip(e) for e in stage3], "oracle_tuning": _strip(oracle_t),
        "recommended": {"setting": rec, "met_target_on_tuning_seeds": bool(ok)},
        "confirm_nominal": [_strip(e) for e in confirm_nom], "confirm_stress": [_strip(e) for e in confirm_stress],
        "confirm_oracle": [_strip(e) for e in oracle_c],
        "extended_nominal": [_strip(e) for e in extended], "replay_recorded": replay, "wall_seconds": wall,
    }
    (out / "tuning.json").write_text(json.dumps(doc, indent=1, default=_json_default) + "\n")
    md = [f"# Detector tuning ({ctx.cfg.name}, nominal scenario)", "",
          f"Command: `.venv/bin/python {doc['command']}` ({wall:.0f} s). Tuning seeds {tune[0]}..{tune[-1]}, "
          f"held-out seeds {confirm[0]}..{confirm[-1]}; one 20 s closed loop per seed (N_t = 1, exact clip, "
          "q from omega_hat + margin). Levels |u| for TPR_c: " +
          ", ".join(f"{k} = {v:.3g}" for k, v in levels.items()) + ". Target: FPR <= 1 %, TPR_c >= 90 % "
          f"at |u| >= {key}. (n, runs) = visible blocked sub-steps and the runs they come from.", "",
          table_md(stage1, key, "Stage 1: grid, chi-square threshold (tuning seeds)"),
          roc_md(stage1, key), null_md(stage1),
          table_md(stage2, key, f"Stage 2: explicit T calibrated to empirical FPR {a.fpr_design:g} (tuning seeds)"),
          table_md(stage3 + [oracle_t], key, "Stage 3: margin and P0, recommended detector (tuning seeds)"),
          table_md(confirm_nom, key, "Held-out seeds, nominal"), null_md(confirm_nom),
          table_md(confirm_stress + oracle_c, key, "Held-out seeds, stress (and oracle references)"),
          (table_md(extended, key, f"Extended held-out seeds {base + 100}..{base + 99 + a.extended_runs}, nominal (more visible "
                                   "blocked sub-steps)") if extended else ""),
          replay_md(replay, a.replay) if replay else "",
          "", f"Recommended: {json.dumps(rec)} (met the target on the tuning seeds: {bool(ok)})", ""]
    (out / "tuning.md").write_text("\n".join(md))
    say(f"wrote {out / 'tuning.json'} and {out / 'tuning.md'} ({wall:.0f} s)")
    return 0


def replay_recorded(ctx: Context, settings: list[dict], run_dir: Path, levels: dict) -> list[dict]:
    """Detectors replayed open loop on recorded closed-loop traces (e.g. `make demo`'s C-backend runs).

    As runtime/studies/experiment.py's variant replay: filter started at y[0], sub-steps of periods 0..K-2 with
    the input commanded in their period. Detection only (the recorded loop used the config's detector).
    """
    from resmpc.runtime.control.detector import ResidualDetector
    from resmpc.runtime.sim.simulator import load_trace_npz
    files = sorted(run_dir.glob("run_*.npz"))
    traces = [load_trace_npz(f) for f in files]
    out = []
    for st in settings:
        p = ctx.params(st)
        runs = []
        for tr in traces:
            K, S = len(tr.omega), ctx.S
            det = ResidualDetector(p, np.nan_to_num(np.asarray(tr.y[0], float)))
            n_proc = (K - 1) * S
            stat = np.array([det.step(tr.y_sub[j], tr.u_commanded[j // S]).statistic for j in range(n_proc)])
            runs.append({"stat": stat, "blocked": np.asarray(tr.blocked, bool)[:n_proc],
                         "u": np.repeat(np.abs(tr.u_commanded[:, 0]), S)[:n_proc]})
        stat = np.concatenate([r["stat"] for r in runs])
        blk = np.concatenate([r["blocked"] for r in runs])
        u = np.concatenate([r["u"] for r in runs])
        fl = stat > p.threshold
        lv = dict(levels, own=visibility_level(p))
        t = np.concatenate([(np.arange(len(r["stat"])) + 1) * (ctx.cfg.model.tau / ctx.S) for r in runs])
        pre = ~blk & (t <= float(ctx.cfg.simulation.attack_start) + 1e-12)
        sweep = []
        for T in sorted({p.threshold, 6.0, 7.0, 7.6, 8.0, 9.0, 10.0, 12.0}):
            f2 = stat > T
            sweep.append({"threshold": T, "fpr": _rate(f2 & ~blk, ~blk),
                          "tpr_conditioned": {k: _rate(f2 & blk & (u >= L), blk & (u >= L)) for k, L in levels.items()}})
        out.append({"setting": _jsonable_setting(st), "threshold": p.threshold, "runs": len(traces),
                    "fpr": _rate(fl & ~blk, ~blk), "tpr": _rate(fl & blk, blk),
                    "tpr_conditioned": {k: _rate(fl & blk & (u >= L), blk & (u >= L)) for k, L in lv.items()},
                    "n_blocked_visible": {k: int((blk & (u >= L)).sum()) for k, L in lv.items()},
                    "levels": lv, "fpr_pre_attack": _rate(fl & pre, pre),
                    "fpr_during_attack_phase": _rate(fl & ~blk & ~pre, ~blk & ~pre), "threshold_sweep": sweep})
    return out


def replay_md(rows: list[dict], where: str) -> str:
    lk = list(rows[0]["tpr_conditioned"])
    out = [f"### Replayed open loop on the recorded traces of {where} ({rows[0]['runs']} runs)", "",
           "| setting | T | FPR | TPR | " + " | ".join(f"TPR_c \\|u\\|>={k} (n)" for k in lk) + " |",
           "|" + "---|" * (4 + len(lk))]
    for r in rows:
        out.append("| " + " | ".join([r["setting"]["name"], f"{r['threshold']:.3g}", f"{r['fpr']:.4f}", f"{r['tpr']:.3f}"]
                                     + [f"{r['tpr_conditioned'][k]:.3f} ({r['n_blocked_visible'][k]})" for k in lk]) + " |")
    own = ", ".join(f"{r['setting']['name']}: {r['levels']['own']:.3g}" for r in rows)
    return "\n".join(out) + f"\n\n'own' = runtime/studies/experiment.py visibility_level() of that setting ({own}).\n"


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


if __name__ == "__main__":
    sys.exit(main())
