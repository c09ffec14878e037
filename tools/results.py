"""docs/RESULTS.md from the measurement artefacts: no number in it is typed by hand.

    python tools/results.py --collect     # copy the artefacts of the last runs into docs/results/, then render
    python tools/results.py               # render docs/RESULTS.md from docs/results/*.json
    python tools/results.py --check       # exit 1 unless docs/RESULTS.md is the rendering of docs/results/

Artefacts (`make results` collects whichever exist):
  summary.json  out/acc/summary.json       `make demo` (resmpc experiment: MPC vs resilient, detection, runtime)
  size.json     build/ecu/size.json        `make ecu` (flash / RAM of the ECU profiles, stack)
  ecu_replay.json build/ecu/replay_report.json `make ecu` (QEMU replay: bit-identity, instructions per call, step budget)
  fuzz.json     build/fuzz/fuzz.json       `make fuzz` (libFuzzer campaign per target)
  bench.json    build/bench/bench.json     `make bench` (online-step timing, C vs Python / Ipopt / OSQP)
  campaign.json build/campaign/summary.json `make campaign` (Monte-Carlo closed loops on Dask, per cell)
  fine_grid.json build/fine_grid/fine_grid.json `make grid-fine` (finer offline grid: wall, CPU, certified)
  df_prox_sweep.json build/prox_sweep/df_prox_sweep.json `make bench-prox` (DF work per step: proximal weight, order)
  ecu_exact.json build/ecu_exact/replay_report.json `make ecu-exact` (the QEMU replay without the work budget)
  precision.json build/precision/precision.json `make precision` (single vs double precision on the same states)
  value_acc.json, value_unstable_pendulum.json  out/<plant>/value/summary.json  `make demo` or `make value`
                                   (value table against the simple baselines, regions of attraction)
  regime_acc.json, regime_unstable_pendulum.json  out/<plant>/regime/regime.json  `make demo` or `make regime`
                                   (regime map; its figure regime.png is copied beside it as regime_<plant>.png)
  misra.json    build/misra/misra.json     `make misra` (MISRA C:2012 findings per rule, cppcheck's misra addon)
The page names each artefact's sha256 and says when one is missing; tests/project/test_results_doc.py re-renders it.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARTEFACTS = {  # name -> (where the run writes it, the command that makes it)
    "summary.json": (ROOT / "out" / "acc" / "summary.json", "make demo"),
    "size.json": (ROOT / "build" / "ecu" / "size.json", "make ecu"),
    "ecu_replay.json": (ROOT / "build" / "ecu" / "replay_report.json", "make ecu"),
    "fuzz.json": (ROOT / "build" / "fuzz" / "fuzz.json", "make fuzz"),
    "bench.json": (ROOT / "build" / "bench" / "bench.json", "make bench"),
    "campaign.json": (ROOT / "build" / "campaign" / "summary.json", "make campaign"),
    "fine_grid.json": (ROOT / "build" / "fine_grid" / "fine_grid.json", "make grid-fine"),
    "df_prox_sweep.json": (ROOT / "build" / "prox_sweep" / "df_prox_sweep.json", "make bench-prox"),
    "ecu_exact.json": (ROOT / "build" / "ecu_exact" / "replay_report.json", "make ecu-exact"),
    "precision.json": (ROOT / "build" / "precision" / "precision.json", "make precision"),
    "value_acc.json": (ROOT / "out" / "acc" / "value" / "summary.json", "make demo"),
    "value_unstable_pendulum.json": (ROOT / "out" / "unstable_pendulum" / "value" / "summary.json", "make demo"),
    "regime_acc.json": (ROOT / "out" / "acc" / "regime" / "regime.json", "make demo"),
    "regime_unstable_pendulum.json": (ROOT / "out" / "unstable_pendulum" / "regime" / "regime.json", "make demo"),
    "misra.json": (ROOT / "build" / "misra" / "misra.json", "make misra"),
}
# figures copied with their artefact (name of the figure in docs/results/ -> where the run writes it)
FIGURES = {"regime_acc.json": ("regime_acc.png", ROOT / "out" / "acc" / "regime" / "regime.png"),
           "regime_unstable_pendulum.json": ("regime_unstable_pendulum.png",
                                             ROOT / "out" / "unstable_pendulum" / "regime" / "regime.png")}
DEFAULT_DIR = ROOT / "docs" / "results"
DEFAULT_OUT = ROOT / "docs" / "RESULTS.md"


def _g(x, digits: int = 6) -> str:
    """A number as measured (no rounding beyond `digits` significant digits); '-' for None."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _table(head: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(_g(c) for c in r) + " |" for r in rows]
    return out + [""]


def _summary(d: dict) -> list[str]:
    out = [f"Config `{d.get('config')}`, {d.get('runs')} runs per scenario and controller, t_final "
           f"{_g(d.get('t_final'))} s, seed {d.get('seed')}, backend {d.get('backend')}, horizons "
           f"{d.get('horizons')}.", ""]
    rows = []
    for scen, s in sorted(d.get("scenarios", {}).items()):
        for ctl, v in sorted((k, v) for k, v in s.items() if isinstance(v, dict)):
            rows.append([scen, ctl, v.get("mean_cost"), v.get("violations"), v.get("infeasible_steps"),
                         v.get("fallback_steps")])
        rows.append([scen, "improvement of resilient over MPC [%]", s.get("improvement_pct"), "", "", ""])
    out += _table(["scenario", "controller", "mean cost", "violations", "infeasible steps", "fallback steps"], rows)
    det = d.get("detection", {})
    scal = [[k, v] for k, v in sorted(det.items()) if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if scal:
        out += ["Detection (nominal scenario):", ""] + _table(["quantity", "value"], scal)
    out += _selection(d.get("detection_conservative", {}))
    rt = d.get("runtime_us", {})
    if rt:
        lab = d.get("runtime_labels", {})
        out += ["Run time per control step (median, p95) [µs]:", ""]
        out += _table(["controller", "median", "p95", "samples"],
                      [[lab.get(k, k), v, d.get("runtime_us_p95", {}).get(k), d.get("runtime_samples", {}).get(k)]
                       for k, v in sorted(rt.items())])
    if d.get("paper"):
        out += [f"The paper reports (protocol not fully specified): {json.dumps(d['paper'], sort_keys=True)}.", ""]
    return out



def _selection(c: dict) -> list[str]:
    """The premise-holding grid-point selection beside the paper's (summary.json detection_conservative)."""
    if not c:
        return []
    out = [f"Grid-point selection `{c.get('selection')}` (NOT IN THE PAPER, `[detector] selection`) on the same "
           "seeds as the paper's selection; premise coverage = share of the blocked input (blocked sub-steps x |u|) "
           "in periods with omega <= omega_q of the grid point used:", ""]
    rows = [[k, v] for k, v in sorted(c.items()) if isinstance(v, (int, float, str)) and k != "selection"]
    for sub, v in sorted((k, v) for k, v in c.items() if isinstance(v, dict)):
        rows += [[f"{sub}: {k}", w] for k, w in sorted(v.items()) if isinstance(w, (int, float, str))]
    return out + _table(["quantity", "value"], rows)


def _size(d: dict) -> list[str]:
    lim = d.get("limits", {})
    out = [f"Target: {d.get('target', {}).get('cpu')} on `{d.get('target', {}).get('machine')}`; budget flash "
           f"{_g(lim.get('flash'))} B, RAM {_g(lim.get('ram'))} B; ECU profile `{d.get('ecu_profile_name')}`.", ""]
    rows = []
    for name, p in sorted(d.get("profiles", {}).items()):
        img, tot = p.get("image", {}), p.get("total", {})
        rows.append([name, tot.get("flash"), tot.get("ram"), img.get("flash"), img.get("ram"),
                     img.get("stack_peak_measured"), p.get("meets_targets")])
    out += _table(["profile", "library flash [B]", "library RAM [B]", "image flash [B]", "image RAM [B]",
                   "stack peak [B]", "meets the budget"], rows)
    df = d.get("with_df", {})
    if "df" in d.get("profiles", {}):
        out += ["The disturbance-feedback horizons are linked in profile `df` (the table above).", ""]
    elif df.get("measured"):
        t = df.get("total", {})
        out += [f"With the disturbance-feedback horizons (compiled for ARM, not linked): flash {_g(t.get('flash'))} B, "
                f"RAM {_g(t.get('ram'))} B; fits flash: {_g(df.get('fits_flash'))}, fits RAM: {_g(df.get('fits_ram'))}.", ""]
    else:
        out += [f"Disturbance-feedback horizons: not measured ({df.get('why', 'no data')}).", ""]
    return out


def _fuzz(d: dict) -> list[str]:
    rows = []
    for name, t in sorted(d.get("targets", {}).items()):
        cov = t.get("coverage", {})
        rows.append([name, t.get("seconds"), t.get("executions"), t.get("exec_per_sec"), cov.get("edges"),
                     cov.get("features"), t.get("crashes"), t.get("exit_code")])
    out = _table(["target", "seconds", "executions", "inputs/s", "edges", "features", "crashes", "exit code"], rows)
    return out + ["What the fuzzer found, and the fixes: CHANGELOG.md.", ""]


def _bench(d: dict) -> list[str]:
    """One row per measured step kind of bench.json's `overall` (the pure-C loop: min-of-k per state); a kind
    with a target but no verdict of its own is judged here against it (near-boundary states: the DF step's)."""
    def first(o, *keys):
        return next((o[k] for k in keys if o.get(k) is not None), None)

    def met(v, target, given):
        if given is not None:
            return given
        return None if v is None or target is None else v <= target

    rows, hists = [], []
    overall = d.get("overall", {})
    for kind, o in sorted(overall.items()):
        if kind.startswith("df_boundary") and isinstance(o, dict):   # the DF step's targets hold there too
            o = {**{k: overall.get("df", {}).get(k) for k in ("target_median_us", "target_max_us")}, **o}
        if not isinstance(o, dict) or not any(k.endswith("_us") for k in o):
            hists.append(f"{kind}: {json.dumps(o, sort_keys=True)}")
            continue
        med = first(o, "c_min_median_us", "min_median_us", "median_us")
        mx = first(o, "c_min_max_us", "min_max_us", "max_us")
        tm, tx = o.get("target_median_us"), o.get("target_max_us")
        rows.append([kind, o.get("n"), med, mx, tm, met(med, tm, o.get("meets_median")), tx,
                     met(mx, tx, o.get("meets_max"))])
    out = _table(["step", "calls", "C median [µs]", "C max [µs]", "target median [µs]", "met", "target max [µs]",
                  "met"], rows)
    out += [f"Horizon statuses: {h}." for h in hists] + ([""] if hists else [])
    host = d.get("meta", {}).get("host")
    if host:
        out += [f"Host: {json.dumps(host, sort_keys=True)}.", ""]
    return out


def _campaign(d: dict) -> list[str]:
    sp = d.get("spec", {})
    out = [f"Config `{sp.get('config')}`, library `{sp.get('lib')}`, engine {sp.get('engine')}, campaign seed "
           f"{d.get('seed')}, {d.get('runs_per_cell')} runs per cell, initial states in {_g(sp.get('ic_scale'))} of "
           f"the state box; {d.get('runs_computed')} runs on {d.get('workers')} workers in {_g(d.get('wall_seconds'))} s "
           f"wall ({_g(d.get('runs_computed_per_second'))} runs/s; {_g(d.get('runs_per_cpu_second'))} runs per task "
           f"CPU second).", ""]
    rows = [[c.get("name"), c.get("runs"), c.get("errors"), c.get("runs_with_violation"), c.get("violation_rate"),
             c.get("violation_rate_upper95"), c.get("cost", {}).get("p50"), c.get("cost", {}).get("p95"),
             c.get("fallback_steps_total")] for c in d.get("cells", [])]
    return out + _table(["cell", "runs", "errors", "runs with a violation", "violation rate",
                         "Clopper-Pearson 95 % upper bound", "cost p50", "cost p95", "fallback steps"], rows)


def _fine_grid(d: dict) -> list[str]:
    runs = d.get("runs", {})
    same = (f"sets.json identical for every worker count: {_g(d.get('identical'))}" if len(runs) > 1 else
            "one worker count measured, so no comparison of sets.json across worker counts here")
    out = [f"ACC grid n_omega = {d.get('n_omega')}, n_y = {d.get('n_y')}; {same}.", ""]
    rows = [[w, r.get("points"), r.get("certified"), r.get("wall_seconds"), r.get("worker_cpu_seconds"),
             r.get("loadavg_5min_after")] for w, r in sorted(runs.items())]
    return out + _table(["workers", "points", "certified", "wall [s]", "worker CPU [s]",
                         "machine load (5 min) after"], rows)


def _ecu_replay(d: dict) -> list[str]:
    out = [f"ECU profile `{d.get('ecu_profile')}`; replay OK: {_g(d.get('ok'))}. Guest instructions per call under QEMU "
           "(software double, except `df_f32`: single precision on the FPU); the step budget is the one the profile's "
           "controllers get at init (0 = no limit).", ""]
    rows = []
    for name, p in sorted(d.get("profiles", {}).items()):
        c, ins = p.get("comparison", {}), p.get("instructions", {}).get("by_kind", {})
        ctl, step, b = ins.get("CONTROL", {}), ins.get("STEP", {}), p.get("step_budget", {})
        rows.append([name, p.get("records"), c.get("doubles_not_bit_identical"), c.get("doubles_compared"),
                     ctl.get("median"), ctl.get("p90"), ctl.get("max"), step.get("max"), b.get("rounds"), b.get("work"),
                     b.get("control_calls_limited"), p.get("by_kind", {}).get("CONTROL")])
    out += _table(["profile", "calls", "doubles differing", "doubles compared", "resmpc_control median",
                   "p90", "max", "resmpc_step_ws max (no budget)", "budget rounds", "budget work",
                   "calls the budget stopped a horizon in", "resmpc_control calls"], rows)
    rows = []
    for name, p in sorted(d.get("profiles", {}).items()):
        ce = p.get("cycles_estimate")
        if not ce:
            continue
        ctl = ce.get("resmpc_control", {})
        rows.append([name, ce.get("static_mix", {}).get("cpi")] +
                    [ctl.get(k, {}).get(f) for k in ("median", "max") for f in ("ms_lower_bound", "ms_estimate")])
    if rows:
        out += ["Time per `resmpc_control` on a 168 MHz Cortex-M4F: the lower bound is one cycle per instruction; the "
                "estimate multiplies by the cycles per instruction of the library's static instruction mix with the "
                "Cortex-M4 TRM cycle counts (ecu/m4_cycles.py: every branch taken, zero-wait-state memory; not a "
                "measurement).", ""]
        out += _table(["profile", "CPI (static mix)", "median ms >=", "median ms est.", "max ms >=", "max ms est."], rows)
    return out


def _precision(d: dict) -> list[str]:
    m = d.get("meta", {})
    out = [f"Single vs double precision (bench/precision.py, docs/PRECISION.md): q {m.get('qs')}, {m.get('rays')} rays "
           f"per (q, N_t), offsets {m.get('offsets')}. Per horizon solve the status pair double -> single; du0 = "
           "|u0_double - u0_single| / (1 + |u0_double|) where both are OK.", ""]
    rows = []
    for k, v in d.get("horizons", {}).items():
        sp, du = v.get("status_pairs", {}), v.get("du0", {})
        rows.append([k, sum(sp.values()), ", ".join(f"{a}: {b}" for a, b in sp.items()), du.get("n"),
                     du.get("median"), du.get("max")])
    out += _table(["states", "solves", "status pairs", "both OK", "du0 median", "du0 max"], rows)
    st = d.get("steps", {})
    du = st.get("du", {})
    out += [f"Steps (resmpc_step_with(FULL)): chosen N_t double -> single {st.get('chosen_n_t_pairs')}; where both are "
            f"OK, |du| / (1 + |u|) median {_g(du.get('median'))}, max {_g(du.get('max'))} ({_g(du.get('n'))} steps).", ""]
    lp = d.get("lp_margin_of_single_ok")
    if lp:
        out += [f"LP margin (exact reference) of the {_g(lp.get('n'))} ray states the float library calls OK: max "
                f"{_g(lp.get('max'))}, positive (outside the exact region): {_g(lp.get('positive'))}.", ""]
    return out


def _df_prox_sweep(d: dict) -> list[str]:
    states = ", ".join(f"{k}: {v}" for k, v in sorted(d.get("states", {}).items()))
    out = [f"{d.get('what')}; states {states}. The first weights are the library's. \"choice differs\": steps whose "
           "chosen horizon differs from the library's weights in the same order; \"no verdict\": horizons ending in "
           "RESMPC_ERR_ITER / RESMPC_ERR_SOLVER.", ""]
    rows = []
    for v in d.get("variants", []):
        for key, r in v.get("results", {}).items():
            f, order = key.split(" ", 1)
            w = r.get("work", {})
            rows.append([v.get("eps_prox"), v.get("eps_prox_final"), f, order, w.get("median"), w.get("p99"),
                         w.get("max"), w.get("sum"), r.get("max_rounds"), r.get("no_verdict"), r.get("choice_differs")])
    return out + _table(["EPS_PROX", "EPS_PROX_FINAL", "states", "order", "work median", "p99", "max", "sum",
                         "most rounds", "no verdict", "choice differs"], rows)


def _value(d: dict) -> list[str]:
    """The value study's own rendering (runtime/studies/report_md.value_lines: the same text as VALUE.md)."""
    from resmpc.runtime.studies.report_md import value_lines
    return value_lines(d, level="###")


def _regime(d: dict) -> list[str]:
    m, ax = d.get("maps", {}), d.get("axes", {})
    out = [f"Config `{d.get('config')}`: {d.get('cells')} cells, {d.get('runs')} run(s) of {_g(d.get('t_final'))} s "
           f"per cell, seed {d.get('seed')}; command `{d.get('command')}`. Improvement = (MPC - resilient) / MPC in "
           "mean cost (resilient: detector mode, C library feedback "
           f"{d.get('feedback', 'not recorded')}, horizons {d.get('horizons', 'not recorded')}).", ""]
    rows = []
    for i, a in enumerate(ax.get("attack_start_s", [])):
        for j, c in enumerate(ax.get("ic_scale", [])):
            for k, w in enumerate(ax.get("intensity_omega", [])):
                rows.append([w, a, c, m["mean_cost_mpc"][i][j][k], m["mean_cost_resilient"][i][j][k],
                             m["improvement_pct"][i][j][k], m["violation_rate_mpc"][i][j][k],
                             m["violation_rate_resilient"][i][j][k], m["violation_rate_resilient_oracle"][i][j][k]])
    return out + _table(["omega", "attack start [s]", "x0 scale", "MPC mean cost", "resilient mean cost",
                         "improvement [%]", "MPC violation rate", "resilient violation rate",
                         "resilient (oracle) violation rate"], rows)


def _misra(d: dict) -> list[str]:
    """Findings per MISRA C:2012 rule (cppcheck's misra addon; one finding = one rule at one line), before and
    after, with each rule's category; what docs/MISRA.md does not cover."""
    b = d.get("before") or {}
    bc, ac = b.get("counts", {}), d.get("counts", {})
    cat = {f["rule"]: f["category"] for f in d.get("findings", [])}
    cat.update({r: c for r, c in (d.get("categories") or {}).items()})
    key = lambda r: tuple(int(x) for x in r.split("."))  # noqa: E731
    out = [f"cppcheck {d.get('cppcheck_version')} on {len(d.get('files', []))} files (`{d.get('command')}`), "
           f"commit `{d.get('commit')}`" + (f"; before: commit `{b.get('commit')}`" if b else "") + ".", ""]
    rows = [[r, d.get("categories", {}).get(r, cat.get(r, "-")), bc.get(r, 0) if b else "-", ac.get(r, 0)]
            for r in sorted(set(bc) | set(ac), key=key)]
    rows.append(["all", "", sum(bc.values()) if b else "-", sum(ac.values())])
    for k in ("Mandatory", "Required", "Advisory"):
        rows.append([k, "", (b.get("by_category") or {}).get(k, "-") if b else "-", d.get("by_category", {}).get(k)])
    out += _table(["rule", "category", "before", "after"], rows)
    und = d.get("undocumented", [])
    out += [f"Findings docs/MISRA.md does not cover: {len(und)}" + (": " + "; ".join(und) if und else "") + ".", ""]
    return out


SECTIONS = [("summary.json", "Closed-loop experiment (`make demo`)", _summary),
            ("size.json", "ECU footprint (`make ecu`)", _size),
            ("ecu_replay.json", "ECU replay (`make ecu`)", _ecu_replay),
            ("fuzz.json", "Fuzzing (`make fuzz`)", _fuzz),
            ("bench.json", "Online-step benchmark (`make bench`)", _bench),
            ("campaign.json", "Monte-Carlo campaign (`make campaign`)", _campaign),
            ("fine_grid.json", "Finer offline grid (`make grid-fine`)", _fine_grid),
            ("df_prox_sweep.json", "DF proximal weight and horizon order (`make bench-prox`)", _df_prox_sweep),
            ("ecu_exact.json", "ECU replay without the work budget (`make ecu-exact`)", _ecu_replay),
            ("precision.json", "Single vs double precision (`make precision`)", _precision),
            ("value_acc.json", "Value against the simple baselines: ACC (`make value`)", _value),
            ("value_unstable_pendulum.json", "Value against the simple baselines: unstable pendulum "
                                             "(`make value CONFIG=configs/unstable_pendulum.toml`)", _value),
            ("regime_acc.json", "Regime map: ACC (`make regime`)", _regime),
            ("regime_unstable_pendulum.json", "Regime map: unstable pendulum (`make plant2`)", _regime),
            ("misra.json", "MISRA C:2012 (`make misra`)", _misra)]


def render(art_dir: Path) -> str:
    """The page for the artefacts in art_dir (deterministic: the same files give the same bytes)."""
    art_dir = Path(art_dir)
    out = ["# Measured results", "",
           "Generated by `tools/results.py` (`make results`) from the artefacts in `docs/results/`; do not edit.",
           "Each section names its artefact and its sha256; a missing artefact is said so, not filled in.", ""]
    for name, title, fn in SECTIONS:
        out += [f"## {title}", ""]
        p = art_dir / name
        src, cmd = ARTEFACTS[name]
        if not p.is_file():
            out += [f"Not measured: `docs/results/{name}` is missing (run `{cmd}`, then `make results`).", ""]
            continue
        sha = hashlib.sha256(p.read_bytes()).hexdigest()
        out += [f"Artefact `docs/results/{name}` (from `{src.relative_to(ROOT)}`, `{cmd}`), sha256 `{sha}`.", ""]
        out += fn(json.loads(p.read_text()))
        fig = FIGURES.get(name)
        if fig is not None and (art_dir / fig[0]).is_file():
            fsha = hashlib.sha256((art_dir / fig[0]).read_bytes()).hexdigest()
            out += [f"![regime map](results/{fig[0]})", "", f"Figure `docs/results/{fig[0]}`, sha256 `{fsha}`.", ""]
    return "\n".join(out).rstrip() + "\n"


def collect(art_dir: Path) -> list[str]:
    """Copy the artefacts that exist into art_dir; returns their names."""
    art_dir.mkdir(parents=True, exist_ok=True)
    got = []
    for name, (src, _) in ARTEFACTS.items():
        if src.is_file():
            json.loads(src.read_text())                      # refuse a broken artefact
            shutil.copyfile(src, art_dir / name)
            got.append(name)
            fig = FIGURES.get(name)
            if fig is not None and fig[1].is_file():
                shutil.copyfile(fig[1], art_dir / fig[0])
    return got


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--artefacts", type=Path, default=DEFAULT_DIR)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--collect", action="store_true", help="copy the latest artefacts into --artefacts first")
    ap.add_argument("--check", action="store_true", help="exit 1 if --out is not the rendering of --artefacts")
    a = ap.parse_args(argv)
    if a.collect:
        print(f"results: collected {collect(a.artefacts) or 'nothing'} into {a.artefacts}")
    text = render(a.artefacts)
    if a.check:
        ok = a.out.is_file() and a.out.read_text() == text
        print(f"results: {a.out} {'matches' if ok else 'does NOT match'} {a.artefacts}")
        return 0 if ok else 1
    a.out.write_text(text)
    print(f"results: wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
