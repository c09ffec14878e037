"""Detector threshold calibration on the declared tuning seeds (issue 14), for either test kind.

    .venv/bin/python bench/detector_calibrate.py --config configs/acc.toml --sets build/acc/sets.json \
        --runs 40 --kinds chi2,glr,lag --lags 1,2,3 --out build/detector_calibrate/acc   # ~10 min on 2 cores

Not part of `make test`. Seeds B..B+runs-1 with B = runtime.detector.TUNING_SEED_BASE (10000): one seeded
closed loop per seed (nominal scenario, config t_final; exactly bench/detector_tuning.py's run protocol:
SeedSequence(s).spawn(3) -> initial condition, plant, run), the resilient controller in mode 'detector' on the
Python reference with horizons [1] and the exact clip (N_t = 1), the config's Q_f, R_f, P_0, window, margin.
`resmpc experiment` evaluates on seeds < B (it refuses others), so its detection figures are on unseen seeds.

Per kind (chi2, glr, and lag once per --lags entry L; lag is NOT IN THE PAPER, runtime/control/detector.py):
1. closed loops at the kind's default threshold T_0 (chi-square / normal quantile of the config's false_alarm;
   lag: LAG_T0 = 1, a log-likelihood ratio has no closed-form null quantile here);
2. the detector replayed open loop on those traces (filter started at y[0], sub-steps of periods 0..K-2 with the
   input commanded in their period, as runtime/studies/experiment.py scores them) over T: chi2 reads the threshold off
   the recorded statistic, glr is replayed per T (its decision feedback makes the statistic depend on T) and
   bisected; T* = the smallest T with per-sub-step FPR <= --fpr-design, rounded UP to 2 significant digits;
3. closed loops at T* on the same tuning seeds: FPR, TPR, conditioned TPR, the omega > omega_q share (periods
   and weighted by the blocked |u|) -> what the config comment may quote as tuning-seed figures.
Definitions as runtime/control/detector.py detection_quality: FPR = alarms on unblocked sub-steps / unblocked sub-steps,
TPR = alarms on blocked / blocked, conditioned TPR = the same over blocked sub-steps with |u_commanded| >= the
visibility level (config visibility_level, else runtime/studies/experiment.py visibility_level of the filter).
Outputs OUT/calibration.json, OUT/calibration.md; prints the [detector] lines to use.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from detector_tuning import Context, _round_up  # noqa: E402


def closed_loop(ctx: Context, params, seed: int, margin: float):
    """One seeded nominal closed loop with the detector params in the loop (Trace)."""
    from resmpc.runtime.control.resilient import ResilientController
    from resmpc.runtime.sim.closed_loop import scenario_attack
    from resmpc.runtime.sim.simulator import simulate
    x0, plant, ss_run = ctx.seed_data(seed)
    rng = np.random.default_rng(ss_run)
    attack = scenario_attack(ctx.cfg, "nominal", ctx.K, rng)
    ctl = ResilientController(ctx.sets, solver=ctx.base.solver, mode="detector", detector=params, margin=margin)
    return simulate(ctx.cfg, ctx.model, plant, ctl, attack, x0, rng, oracle=False)


def replay(params, traces, S: int) -> list[np.ndarray]:
    """Per-trace alarms of the detector replayed open loop (as runtime/studies/experiment.py scores sub-steps), aligned to
    the sub-step each decision is about (kind "lag": the last `lag` sub-steps stay undecided)."""
    from resmpc.runtime.control.detector import replay as det_replay
    out = []
    for tr in traces:
        J = (len(tr.omega) - 1) * S
        out.append(det_replay(params, tr.y[0], tr.y_sub[:J], np.repeat(np.asarray(tr.u_commanded, float), S, axis=0)[:J])[1])
    return out


def rates(flags: list[np.ndarray], traces, S: int, level: float) -> dict:
    """FPR, TPR, conditioned TPR over the scored sub-steps of the traces."""
    from resmpc.runtime.control.detector import detection_quality
    blk = np.concatenate([np.asarray(tr.blocked, bool)[:len(f)] for f, tr in zip(flags, traces)])
    u = np.concatenate([np.repeat(np.asarray(tr.u_commanded, float), S, axis=0)[:len(f)]
                        for f, tr in zip(flags, traces)])
    return detection_quality(np.concatenate(flags), blk, u, level)


def bet(traces, sets, S: int) -> dict:
    """Periods whose true omega exceeded the omega_q used: share of periods and share of the removed |u|."""
    n = above = 0
    w_all = w_above = 0.0
    for tr in traces:
        removed = np.abs(np.asarray(tr.u_commanded, float)).max(axis=1) * np.asarray(tr.omega, float) * S
        for k, q in enumerate(tr.q):
            if int(q) < 0:
                continue
            a = bool(tr.omega[k] > sets.points[int(q)].omega + 1e-12)
            n += 1
            above += a
            w_all += removed[k]
            w_above += removed[k] if a else 0.0
    return {"periods": n, "periods_above": above, "fraction_above": above / n if n else 0.0,
            "weighted_fraction_above": w_above / w_all if w_all > 0 else 0.0}


LAG_T0 = 1.0    # kind "lag": stage-1 threshold (log-likelihood ratio 1: no closed-form null quantile)


def calibrate(ctx: Context, kind: str, seeds: list[int], fpr_design: float, level: float, say, lag: int = 0) -> dict:
    from resmpc.runtime.control.detector import detector_params
    base = dataclasses.replace(detector_params(ctx.cfg, ctx.model), kind=kind, lag=lag if kind == "lag" else 0)
    from resmpc.offline.detection import chi2_threshold, glr_threshold
    fa = float(ctx.cfg.detector.false_alarm)
    T0 = chi2_threshold(fa, ctx.cfg.n) if kind == "chi2" else (glr_threshold(fa) if kind == "glr" else LAG_T0)
    kind_name = f"lag L={lag}" if kind == "lag" else kind
    margin = float(ctx.cfg.detector.margin)
    S = ctx.S
    t0 = time.perf_counter()
    p0 = dataclasses.replace(base, threshold=T0)
    traces = [closed_loop(ctx, p0, s, margin) for s in seeds]
    say(f"[{kind_name}] stage 1: {len(seeds)} closed loops at T_0 = {T0:.4g} ({time.perf_counter() - t0:.0f} s)")

    def fpr_at(T):
        return rates(replay(dataclasses.replace(base, threshold=T), traces, S), traces, S, level)

    if kind == "chi2":
        from resmpc.runtime.control.detector import ResidualDetector
        stat, free = [], []
        for tr in traces:
            K = len(tr.omega)
            det = ResidualDetector(p0, np.nan_to_num(np.asarray(tr.y[0], float)))
            stat.extend(det.step(tr.y_sub[j], tr.u_commanded[j // S]).statistic for j in range((K - 1) * S))
            free.extend(~np.asarray(tr.blocked, bool)[:(K - 1) * S])
        s = np.sort(np.asarray(stat)[np.asarray(free, bool)])
        k = int(math.floor(fpr_design * len(s)))
        T = float(s[len(s) - k - 1])
    else:                                   # bisection: FPR(T) falls with T
        lo, hi = 0.0, 10.0
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            if fpr_at(mid)["fpr"] <= fpr_design:
                hi = mid
            else:
                lo = mid
        T = hi
    T = _round_up(T)
    open_loop = fpr_at(T)
    say(f"[{kind_name}] stage 2: T* = {T:g} (open loop FPR {open_loop['fpr']:.4f}, TPR_c {open_loop['tpr_conditioned']:.3f})")
    p = dataclasses.replace(base, threshold=T)
    traces2 = [closed_loop(ctx, p, s, margin) for s in seeds]
    flags = replay(p, traces2, S)           # = the in-loop alarms (same filter, same data, started at y[0])
    cl = rates(flags, traces2, S, level)
    b = bet(traces2, ctx.sets, S)
    say(f"[{kind_name}] stage 3: closed loop at T* FPR {cl['fpr']:.4f} TPR {cl['tpr']:.3f} TPR_c {cl['tpr_conditioned']:.3f} "
        f"({cl['n_blocked_visible']}) omega>omega_q {b['fraction_above']:.3f} weighted {b['weighted_fraction_above']:.3f}"
        f" ({time.perf_counter() - t0:.0f} s)")
    from resmpc.runtime.control.detector import np_bound
    J = lambda tr: (len(tr.omega) - 1) * S  # noqa: E731
    u_runs = [np.repeat(np.asarray(tr.u_commanded, float), S, axis=0)[:J(tr)] for tr in traces2]
    b_runs = [np.asarray(tr.blocked, bool)[:J(tr)] for tr in traces2]
    bounds = {f"lag_{L}": np_bound(base, u_runs, b_runs, level, lag=L) for L in sorted({0, lag})}
    return {"kind": kind_name, "lag": lag, "np_bound": bounds, "T0": T0, "threshold": T, "open_loop": open_loop, "closed_loop": cl, "bet": b,
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    from resmpc.runtime.control.detector import TUNING_SEED_BASE, detector_params
    from resmpc.runtime.studies.experiment import visibility_level
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--sets", required=True)
    ap.add_argument("--runs", type=int, default=40, help="tuning seeds B..B+runs-1 (B = TUNING_SEED_BASE)")
    ap.add_argument("--kinds", default="chi2,glr", help="chi2, glr, lag (lag: once per --lags entry)")
    ap.add_argument("--lags", default="1,2,3", help="kind lag: the lags L calibrated (each its own T)")
    ap.add_argument("--fpr-design", type=float, default=0.005, dest="fpr_design",
                    help="FPR the threshold is calibrated to on the tuning seeds (below the 1 %% target)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    say = lambda *x: print(*x, file=sys.stderr, flush=True)  # noqa: E731
    ctx = Context(a.config, a.sets)
    lv = ctx.cfg.detector.visibility_level
    level = float(lv) if lv is not None else visibility_level(detector_params(ctx.cfg, ctx.model))
    seeds = list(range(TUNING_SEED_BASE, TUNING_SEED_BASE + a.runs))
    t0 = time.perf_counter()
    jobs = [(k, L) for k in a.kinds.split(",") for L in ([int(x) for x in a.lags.split(",")] if k == "lag" else [0])]
    res = [calibrate(ctx, k, seeds, a.fpr_design, level, say, lag=L) for k, L in jobs]
    doc = {"command": "bench/detector_calibrate.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "config": a.config, "tuning_seeds": [seeds[0], seeds[-1] + 1], "fpr_design": a.fpr_design,
           "visibility_level": level, "results": res, "wall_seconds": time.perf_counter() - t0}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "calibration.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    md = [f"# Detector calibration ({ctx.cfg.name})", "",
          f"`.venv/bin/python {doc['command']}` ({doc['wall_seconds']:.0f} s); tuning seeds [{seeds[0]}, {seeds[-1] + 1}), "
          f"nominal, |u| level {level:.3g}, FPR design {a.fpr_design:g}.", "",
          "| kind | T_0 | T* | FPR | TPR | TPR_c (n) | NP bound lag 0 / lag L | omega > omega_q | weighted by blocked \\|u\\| |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in res:
        c, b = r["closed_loop"], r["bet"]
        md.append(f"| {r['kind']} | {r['T0']:.4g} | {r['threshold']:g} | {c['fpr']:.4f} | {c['tpr']:.3f} | "
                  f"{c['tpr_conditioned']:.3f} ({c['n_blocked_visible']}) | "
                  + " / ".join(f"{v['bound']:.3f}" for _, v in sorted(r["np_bound"].items())) + f" | {b['fraction_above']:.3f} | "
                  f"{b['weighted_fraction_above']:.3f} |")
    (out / "calibration.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    print(f"[detector] tuning_seeds = [{seeds[0]}, {seeds[-1] + 1}]; " +
          "; ".join(f"{r['kind']}: threshold = {r['threshold']:g}" for r in res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
