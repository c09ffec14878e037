"""Campaign records (one row per closed-loop run, Parquet via pyarrow) and the campaign summary.

Record fields (all runs; a run that raised has error != "" and NaN / -1 elsewhere):
  seed, cell, j                 identity: campaign seed, cell index, replicate (runtime/studies/campaign_spec.py)
  scenario, mode, fault         the cell
  x0                            initial state (list)
  cost                          closed-loop cost (simulator.simulate's definition)
  violations                    state instants k = 1..K outside X + commanded inputs outside U
                                (simulator.count_violations, tolerance 1e-9)
  state_violations, input_violations   the two parts of `violations`
  max_violation                 largest excess of a state beyond its bound over k = 1..K (0: none),
                                in that state's unit; worst_state its index (-1: none),
                                worst_violation_time the instant (s)
  first_violation_time          first instant k tau with a state outside X (NaN: none)
  fallback_steps, non_ok_steps  steps without an applied horizon (n_t = 0), steps with status != ok
  omega_above_certified_steps   steps whose omega exceeded the largest certified omega_q
  mean_n_t                      mean applied horizon (fallback counted as 0)
  omega_hat_mae                 mean |omega_sel_k - omega_k| over k (omega_sel: what the controller
                                selected with, omega_hat + margin in detector mode; omega_k the true
                                blocked fraction of the period it is applied in); 0 in oracle mode
  omega_hat_under               max over k of omega_k - omega_sel_k (how far it under-estimated; <= 0: never)
  error                         "" or "ExceptionType: message" of a run that raised

Summary per cell: runs, errors, runs with a violation, their rate and its exact one-sided 95 %
Clopper-Pearson upper bound (scipy.stats.beta), cost quantiles, the worst runs.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from resmpc.runtime.sim.simulator import VIOLATION_TOL

__all__ = ["SCHEMA", "record_from_loop", "error_record", "write_part", "read_part", "read_records",
           "clopper_pearson_upper", "summarize", "summary_text"]

SCHEMA = pa.schema([
    ("seed", pa.int64()), ("cell", pa.int32()), ("j", pa.int64()),
    ("scenario", pa.string()), ("mode", pa.string()), ("fault", pa.string()),
    ("x0", pa.list_(pa.float64())),
    ("cost", pa.float64()), ("violations", pa.int32()), ("state_violations", pa.int32()),
    ("input_violations", pa.int32()), ("max_violation", pa.float64()), ("worst_state", pa.int32()),
    ("worst_violation_time", pa.float64()), ("first_violation_time", pa.float64()),
    ("fallback_steps", pa.int32()), ("non_ok_steps", pa.int32()),
    ("omega_above_certified_steps", pa.int32()), ("mean_n_t", pa.float64()),
    ("omega_hat_mae", pa.float64()), ("omega_hat_under", pa.float64()),
    ("error", pa.string()),
])


def record_from_loop(cfg, ident: dict, x: np.ndarray, y: np.ndarray, u: np.ndarray, omega: np.ndarray,
                     omega_sel: np.ndarray, n_t: np.ndarray, non_ok: int, above: int, tau: float) -> dict:
    """One run's record from its closed-loop arrays: x (K+1, n), y (K, n), u (K, m), per-step (K,) rest.

    Same cost and violation definitions as runtime/simulator.simulate (so the batch and the
    per-run engines give the same record for the same loop).
    """
    c = cfg.constraints
    Q, R = np.asarray(cfg.cost.Q, float), np.asarray(cfg.cost.R, float)
    cost = float((np.einsum("ki,ij,kj->k", y, Q, y) + np.einsum("ki,ij,kj->k", u, R, u)).sum())
    xs = x[1:]
    excess = np.maximum(np.maximum(c.x_min - xs, xs - c.x_max), 0.0)      # (K, n)
    bad_x = np.any(excess > VIOLATION_TOL, axis=1)
    bad_u = np.any((u < c.u_min - VIOLATION_TOL) | (u > c.u_max + VIOLATION_TOL), axis=1)
    if bad_x.any():
        k, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
        worst, w_state, w_time = float(excess[k, i]), int(i), float((k + 1) * tau)
        first = float((int(np.argmax(bad_x)) + 1) * tau)
    else:
        worst, w_state, w_time, first = 0.0, -1, float("nan"), float("nan")
    err = np.asarray(omega_sel, float) - np.asarray(omega, float)
    return {**ident, "x0": [float(v) for v in x[0]], "cost": cost,
            "violations": int(bad_x.sum() + bad_u.sum()), "state_violations": int(bad_x.sum()),
            "input_violations": int(bad_u.sum()), "max_violation": worst, "worst_state": w_state,
            "worst_violation_time": w_time, "first_violation_time": first,
            "fallback_steps": int(np.sum(np.asarray(n_t) == 0)), "non_ok_steps": int(non_ok),
            "omega_above_certified_steps": int(above), "mean_n_t": float(np.mean(n_t)),
            "omega_hat_mae": float(np.mean(np.abs(err))), "omega_hat_under": float(np.max(-err)),
            "error": ""}


def error_record(ident: dict, exc: BaseException, x0=None) -> dict:
    """Record of a run that raised: its identity, the error text, NaN / -1 / 0 elsewhere."""
    nan = float("nan")
    return {**ident, "x0": [] if x0 is None else [float(v) for v in x0], "cost": nan, "violations": -1,
            "state_violations": -1, "input_violations": -1, "max_violation": nan, "worst_state": -1,
            "worst_violation_time": nan, "first_violation_time": nan, "fallback_steps": -1, "non_ok_steps": -1,
            "omega_above_certified_steps": -1, "mean_n_t": nan, "omega_hat_mae": nan, "omega_hat_under": nan,
            "error": f"{type(exc).__name__}: {exc}"[:2000]}


def write_part(path: Path, records: list[dict]) -> None:
    """Write records to path atomically (tmp file + rename): a part file on disk is always complete."""
    table = pa.Table.from_pylist(records, schema=SCHEMA)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)


def read_part(path: Path) -> pa.Table:
    return pq.read_table(path, schema=SCHEMA)


def read_records(paths) -> pa.Table:
    """All parts concatenated, sorted by (cell, j): the same table whatever order they were computed in."""
    tables = [read_part(Path(p)) for p in paths]
    t = pa.concat_tables(tables) if tables else SCHEMA.empty_table()
    return t.sort_by([("cell", "ascending"), ("j", "ascending")])


def clopper_pearson_upper(k: int, n: int, confidence: float = 0.95) -> float:
    """Exact one-sided Clopper-Pearson upper bound on a binomial rate: k events in n trials.

    The p with P(Bin(n, p) <= k) = 1 - confidence, i.e. the Beta(k + 1, n - k) quantile at
    `confidence`; 1 when k = n (and for k = 0 it is 1 - (1 - confidence)^(1/n)).
    """
    from scipy.stats import beta
    if not (isinstance(n, (int, np.integer)) and n >= 1 and 0 <= k <= n):
        raise ValueError(f"clopper_pearson_upper: need 0 <= k <= n, n >= 1; got k={k}, n={n}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if k == n:
        return 1.0
    return float(beta.ppf(confidence, k + 1, n - k))


def summarize(table: pa.Table, spec, replay_cmd) -> dict:
    """JSON-able summary per cell (see the module docstring); replay_cmd(cell, j) -> command string."""
    d = table.to_pydict()
    cells = []
    for c_idx, cell in enumerate(spec.cells):
        rows = [i for i, c in enumerate(d["cell"]) if c == c_idx]
        ok = [i for i in rows if d["error"][i] == ""]
        viol = [i for i in ok if d["violations"][i] > 0]
        costs = np.array([d["cost"][i] for i in ok], float)
        q = (lambda p: float(np.quantile(costs, p))) if costs.size else (lambda p: float("nan"))
        worst = sorted(ok, key=lambda i: (-d["max_violation"][i], -d["violations"][i], -d["cost"][i], d["j"][i]))[:5]
        n_ok = len(ok)
        cells.append({
            "cell": c_idx, "name": cell.name, "scenario": cell.scenario, "mode": cell.mode, "fault": cell.fault,
            "runs": len(rows), "errors": len(rows) - n_ok,
            "runs_with_violation": len(viol),
            "violation_rate": (len(viol) / n_ok) if n_ok else float("nan"),
            "violation_rate_upper95": clopper_pearson_upper(len(viol), n_ok) if n_ok else float("nan"),
            "violations_total": int(sum(d["violations"][i] for i in ok)),
            "fallback_steps_total": int(sum(d["fallback_steps"][i] for i in ok)),
            "omega_hat_mae_mean": float(np.mean([d["omega_hat_mae"][i] for i in ok])) if ok else float("nan"),
            "cost": {"mean": float(costs.mean()) if costs.size else float("nan"), "min": q(0.0), "p05": q(0.05),
                     "p50": q(0.5), "p95": q(0.95), "p99": q(0.99), "max": q(1.0)},
            "worst_runs": [{"j": int(d["j"][i]), "violations": int(d["violations"][i]),
                            "max_violation": float(d["max_violation"][i]), "worst_state": int(d["worst_state"][i]),
                            "first_violation_time": _num(d["first_violation_time"][i]), "cost": float(d["cost"][i]),
                            "replay": replay_cmd(c_idx, int(d["j"][i]))} for i in worst],
            "first_errors": [{"j": int(d["j"][i]), "error": d["error"][i]} for i in rows if d["error"][i]][:5],
        })
    return {"seed": spec.seed, "runs_per_cell": spec.runs, "spec": spec.to_json(), "cells": cells}


def _num(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def summary_text(s: dict, wall: float | None = None) -> str:
    """The one-screen summary printed at the end of a campaign."""
    lines = [f"campaign seed {s['seed']}: {s['runs_per_cell']} runs per cell"
             + (f", {wall:.1f} s wall" if wall is not None else "")
             + (f", {s['runs_computed']} runs computed on {s['workers']} workers: {s['runs_computed_per_second']:.1f} "
                f"runs/s, {s['runs_per_cpu_second']:.1f} runs per task CPU second"
                if s.get("runs_computed_per_second") and s.get("runs_per_cpu_second") else "")]
    lines.append(f"{'cell':30s} {'runs':>6s} {'err':>4s} {'viol.runs':>9s} {'rate':>8s} {'CP95 up':>9s} "
                 f"{'cost p50':>10s} {'cost p95':>10s} {'cost max':>10s} {'fallback':>8s}")
    for c in s["cells"]:
        lines.append(f"{c['name']:30s} {c['runs']:6d} {c['errors']:4d} "
                     f"{c['runs_with_violation']:9d} {c['violation_rate']:8.4f} {c['violation_rate_upper95']:9.2e} "
                     f"{c['cost']['p50']:10.4g} {c['cost']['p95']:10.4g} {c['cost']['max']:10.4g} "
                     f"{c['fallback_steps_total']:8d}")
    for c in s["cells"]:
        if c["worst_runs"] and (c["worst_runs"][0]["violations"] > 0 or c is s["cells"][0]):
            w = c["worst_runs"][0]
            what = (f"violations {w['violations']} (max {w['max_violation']:.3g} on x{w['worst_state']})"
                    if w["violations"] > 0 else "no violation")
            lines.append(f"worst {c['name']}: j={w['j']} {what}, cost {w['cost']:.4g}")
            lines.append(f"  replay: {w['replay']}")
        for e in c["first_errors"][:1]:
            lines.append(f"error {c['name']} j={e['j']}: {e['error'][:150]}")
    return "\n".join(lines)
