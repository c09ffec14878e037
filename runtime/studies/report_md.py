"""REPORT.md rendered from the summary.json it describes, and a checker for it (issue 14, item 6).

Every sentence with a number or a comparison is produced here from the summary dict only
(`render_experiment`, `render_worstcase`); words such as "above"/"below", "at chance",
"almost alike" are computed from the numbers, never written once. `check_report(text, summary,
render)` re-renders the report from the summary and lists every line that differs, and
independently re-checks every "a is above/below b" sentence numerically, so a report edited by
hand (or a stale report next to a newer summary) is caught.

    resmpc report check --summary out/acc/summary.json --report out/acc/REPORT.md
"""
from __future__ import annotations

import difflib
import re

__all__ = ["render_experiment", "render_worstcase", "render_regime", "render_value", "value_lines", "check_report",
           "comparison_errors", "compare_word", "RENDERERS"]

NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_CMP = re.compile(rf"({NUM})\)?(?:,? which)? is (above|below|equal to) (?:T = |the visibility level |)({NUM})")


def compare_word(a: float, b: float) -> str:
    """'above' | 'below' | 'equal to': the word a sentence 'a is ... b' must use."""
    return "above" if a > b else ("below" if a < b else "equal to")


def comparison_errors(text: str) -> list[str]:
    """Sentences 'a is above|below|equal to b' whose word contradicts the printed numbers."""
    bad = []
    for m in _CMP.finditer(text):
        a, word, b = float(m.group(1)), m.group(2), float(m.group(3))
        if compare_word(a, b) != word:
            bad.append(f"'{m.group(0)}': {a:g} is {compare_word(a, b)} {b:g}")
    return bad


def check_report(text: str, summary: dict, render) -> list[str]:
    """Problems of a report against its summary: lines that differ from render(summary), and wrong comparisons."""
    want = render(summary).splitlines()
    got = text.splitlines()
    probs = [f"line differs from the summary: {ln}" for ln in difflib.unified_diff(want, got, lineterm="", n=0)
             if ln.startswith(("+", "-")) and not ln.startswith(("+++", "---"))]
    return probs + [f"contradiction: {e}" for e in comparison_errors(text)]


def _pct(x: float) -> str:
    return f"{x:+.1f} %"


def _alike(imp: float) -> str:
    return "almost alike (|improvement| < 1 %)" if abs(imp) < 1.0 else (
        "differently: the resilient controller is cheaper" if imp > 0 else "differently: the MPC is cheaper")


def render_experiment(s: dict) -> str:
    """REPORT.md of `resmpc experiment` from its summary.json (runtime/studies/experiment.py)."""
    d, p, sc, rt = s["detection"], s["protocol"], s["scenarios"], s["runtime_us"]
    ds = s.get("detector_settings", {})
    v = s.get("detection_variant")
    thr_src = ("an explicit value from the config's [detector] threshold" if ds.get("threshold_source") == "explicit"
               else (f"the chi-square quantile with n degrees of freedom at false-alarm rate {ds.get('false_alarm')}"
                     if ds.get("kind", "chi2") == "chi2" else
                     f"the one-sided standard normal quantile at false-alarm rate {ds.get('false_alarm')}"))
    test = {"chi2": "chi-square test r' S^-1 r > T (the paper's)",
            "glr": "likelihood-ratio test input blocked vs applied, z > T (not in the paper)"}.get(ds.get("kind", "chi2"))
    qf, rf = ds.get("Qf_diag"), ds.get("Rf_diag")
    settings = ("the formulation defaults Q_f = R_f = 0.01 I (docs/FORMULATION.md §5)" if ds.get("method_defaults")
                else f"tuned settings Q_f = diag({qf}), R_f = diag({rf}) (not the formulation defaults 0.01 I)")
    lines = [
        f"# ResMPC experiment report: {s['config']}",
        "",
        "Paper §5 experiments with the residual detector in the loop: the resilient controller picks its grid",
        "point q from the detector's estimate omega_hat (not from the true attack), and is compared with a standard",
        "MPC (nominal model, CasADi + Ipopt) on the same initial conditions, attacks and noise.",
        f"Wall time of this experiment: {s['wall_seconds']:.0f} s.",
        "",
        "## Protocol",
        "",
        "\n".join(f"- **{k}**: {val}" for k, val in p.items()),
        "",
        "## Closed-loop cost (table.md / table.csv)",
        "",
        s["table_md"].rstrip("\n"),
        "",
        "Cost = sum over the run of y_k' Q y_k + u_k' R u_k (u the commanded input), averaged over the initial",
        "conditions. Improvement = (MPC - resilient) / MPC. Violations: control instants whose true state is outside",
        "X plus commanded inputs outside U."
        + (f" The paper's numbers (MPC {s['paper']['mpc_mean_cost']:.5g}, resilient {s['paper']['resilient_mean_cost']:.4g}, "
           f"{s['paper']['improvement_pct']:.0f} %) come from a" if s.get("paper") else ""),
        *(["protocol it does not fully specify; nothing here was tuned toward them."] if s.get("paper") else []),
        *[f"Warning: {w}" for w in s.get("warnings", [])],
        "",
    ]
    for scen in sc:
        r = sc[scen]
        lines.append(f"- {scen}: MPC {r['mpc']['mean_cost']:.4g}, resilient {r['resilient']['mean_cost']:.4g} "
                     f"({_pct(r['improvement_pct'])}); violations MPC {r['mpc']['violations']}, resilient "
                     f"{r['resilient']['violations']}.")
    lines += [
        "",
        "## Detection (detection.png, roc.png; nominal scenario, all runs pooled)",
        "",
        f"- detector: {test}; {settings}; threshold T = {d['threshold']:.4g}, {thr_src}; window {d['window']} "
        f"sub-steps, margin {d['margin']}",
        f"- per-sub-step FPR {d['fpr']:.4f}, TPR {d['tpr']:.4f} over {d['n_blocked']} blocked sub-steps",
        f"- conditioned TPR {d['tpr_conditioned']:.4f} over the {d['n_blocked_visible']} blocked sub-steps whose "
        f"commanded |u| >= {d['visibility_level']:.3g}"
        + ("" if d["tpr_conditioned_defined"] else " (none reached that level: the value 0 is a placeholder)"),
    ]
    if "roc_auc" in d:
        chance = abs(d["roc_auc"] - 0.5) < 0.05
        lines.append(f"- ROC area over all blocked sub-steps {d['roc_auc']:.3f} "
                     + ("(within 0.05 of 0.5: detection at chance)" if chance else "(not at chance)")
                     + f"; conditioned {d['roc_auc_conditioned']:.3f}")
    lines += [
        f"- median statistic on free sub-steps {d['statistic_median_free']:.3g}; on visible blocked sub-steps "
        f"{d['statistic_median_blocked_visible']:.3g}, which is "
        f"{compare_word(d['statistic_median_blocked_visible'], d['threshold'])} T = {d['threshold']:.3g}",
        f"- omega_hat error: mean |omega_hat - omega| of the period it observed {d['omega_mae']:.4f}; against the "
        f"period it was applied to {d['omega_mae_applied']:.4f}",
        f"- the true omega exceeded the omega_q used in {d['periods_omega_above_omega_q']} of {d['periods']} "
        f"periods, and omega_q = 0 was used in {d['periods_omega_q_zero']} (the guarantee of the sets does not "
        "cover the attack in the first kind)",
    ]
    if "omega_above_omega_q_weighted_by_blocked_u" in d:
        lines.append(f"- weighted by the input the attack removed (blocked sub-steps x |u|, total "
                     f"{d['blocked_u_removed']:.4g}), {100 * d['omega_above_omega_q_weighted_by_blocked_u']:.1f} % of "
                     f"it fell in periods whose true omega exceeded the omega_q used (unweighted: "
                     f"{100 * d['periods_omega_above_omega_q'] / max(1, d['periods']):.1f} % of the periods)")
    if "blocked_below_visibility_fraction" in d:
        lines.append(f"- commanded |u| on blocked sub-steps: median {d['blocked_abs_u_median']:.3g}, 99th percentile "
                     f"{d['blocked_abs_u_p99']:.3g}; {100 * d['blocked_below_visibility_fraction']:.1f} % of the "
                     f"blocked sub-steps had |u| below the visibility level {d['visibility_level']:.3g}")
    if v is not None:
        lines.append(f"- variant (not the configured setting, detection only, replayed on the same recorded data): "
                     f"Q_f x {v['Qf_scale']:g} gives FPR {v['fpr']:.4f}, TPR {v['tpr']:.4f}, conditioned TPR "
                     f"{v['tpr_conditioned']:.4f}")
    if "detection_unseen" in s:
        lines += ["", *_unseen_lines(s["detection_unseen"])]
    if "detection_conservative" in s:
        lines += ["", *_premise_lines(d, s["detection_conservative"])]
    imp = sc["nominal"]["improvement_pct"]
    lines += [
        "",
        "## Runtime (runtime.png; medians)",
        "",
        f"- MPC (CasADi + Ipopt): {rt['mpc']:.1f} us; resilient N = 1: {rt['resilient_N1']:.1f} us; "
        f"{s['runtime_labels']['resilient_N5']}: {rt['resilient_N5']:.1f} us (backend {s['backend']}).",
        "",
        "## What the numbers mean",
        "",
        f"- In the nominal scenario the two controllers behave {_alike(imp)}: {_pct(imp)}.",
    ]
    if "resilient_oracle" in sc["nominal"]:
        lines.append(f"- Reference (not the method): the resilient controller told the true omega (oracle) gives "
                     f"{_pct(sc['nominal']['improvement_pct_oracle'])} (nominal) and "
                     f"{_pct(sc['stress']['improvement_pct_oracle'])} (stress) against the MPC.")
    lines += [
        "- The stress scenario (whole control periods blocked, omega = 1) is outside the model's assumptions; no",
        "  certified grid point covers it.",
        "- Runtime is the solver call measured in this Python process on this machine, not on an embedded target.",
        "",
    ]
    if s.get("value"):
        lines += ["## Value against the simple baselines (value/VALUE.md, `make value`)", "",
                  *value_lines(s["value"], level="###")]
    return "\n".join(lines)


def _premise_lines(d: dict, c: dict) -> list[str]:
    """The 'premise of the guarantee' section: the paper's selection and the hold (NOT IN THE PAPER) side by side."""
    t = c["target"]
    rows = [("paper's: omega_hat + margin", d.get("premise_coverage", c["premise_coverage_paper"]),
             c["mean_cost_paper"], c["stress"]["premise_coverage_paper"], c["stress"]["mean_cost_paper"], "", ""),
            (f"hold (not in the paper): start {c.get('hold_start', 0.0):g}, boost {c['hold_boost']:g}, decay "
             f"{c['hold_decay']:g} per period",
             c["premise_coverage"], c["mean_cost"], c["stress"]["premise_coverage"], c["stress"]["mean_cost"],
             f"{c['cost_over_paper_pct']:+.2f} %", f"{c['stress']['cost_over_paper_pct']:+.2f} %")]
    out = ["## The premise of the guarantee: two grid-point selections (same seeds)", "",
           "The certificate of grid point q needs the true omega of the period <= omega_q. Premise coverage = the "
           "share of the blocked input (blocked sub-steps x |u| commanded) that fell in periods where it held. The hold "
           "selection (config [detector] selection = \"hold\", docs/GUIDE.md) starts at its start value, is raised to "
           "omega_hat + margin + boost after an alarm and falls by the decay per period; it runs in closed loops of its "
           "own (same initial states, attacks and noise) beside the paper's selection.", "",
           "| selection | premise coverage (nominal) | mean cost (nominal) | premise coverage (stress) | "
           "mean cost (stress) | cost vs paper's (nominal) | (stress) |", "|---|---|---|---|---|---|---|"]
    out += [f"| {r[0]} | {r[1]:.3f} | {r[2]:.6g} | {r[3]:.3f} | {r[4]:.6g} | {r[5]} | {r[6]} |" for r in rows]
    verdict = "meets" if c["meets_target"] else "does not meet"
    out += ["", f"Target (nominal): premise coverage >= {t['premise_coverage_min']} at <= "
            f"{t['cost_over_paper_pct_max']:g} % mean cost over the paper's selection: the hold {verdict} it "
            f"(coverage {c['premise_coverage']:.3f}, cost {c['cost_over_paper_pct']:+.2f} %; periods with omega > "
            f"omega_q: {c['periods_omega_above_omega_q']} of {c['periods']}, against "
            f"{d['periods_omega_above_omega_q']} of {d['periods']} with the paper's). The stress scenario blocks whole "
            "periods (omega = 1, above every omega_q): no selection can cover it."]
    return out


def _unseen_lines(u: dict) -> list[str]:
    """The 'detection on unseen seeds' section: both seed sets, definitions, one row per estimator, verdicts."""
    t = u["target"]
    out = ["## Detection on seeds the tuning never saw (nominal scenario)", "",
           f"Evaluation seeds: {u['evaluation_seeds']}. Tuning seeds: {u['tuning_seeds']}. The two sets share no "
           "seed (resmpc experiment refuses a seed >= 10000 or inside the config's tuning_seeds).",
           "Per sub-step, over the sub-steps the detector processed: FPR = alarms on unblocked sub-steps / unblocked "
           "sub-steps; TPR = alarms on blocked / blocked sub-steps; conditioned TPR = the same over the blocked "
           f"sub-steps whose commanded |u| >= {u['visibility_level']:.3g} (blocking a near-zero input changes "
           "nothing and cannot be seen). Weighted share = the removed input (blocked sub-steps x |u_k|) that fell "
           "in periods whose true omega exceeded the omega_q used.", "",
           "| estimator | T | FPR | TPR | conditioned TPR (n) | omega > omega_q (periods) | weighted by blocked \\|u\\| "
           f"| FPR <= {t['fpr_max']:g} and TPR_c >= {t['tpr_conditioned_min']:g} |",
           "|---|---|---|---|---|---|---|---|"]
    for r in u["rows"]:
        out.append(f"| {r['estimator']} | {r['threshold']:.4g} | {r['fpr']:.4f} | {r['tpr']:.4f} | "
                   f"{r['tpr_conditioned']:.4f} ({r['n_blocked_visible']}) | {r['periods_omega_above_omega_q']} of "
                   f"{r['periods']} | {100 * r['omega_above_omega_q_weighted_by_blocked_u']:.1f} % | "
                   f"{'met' if r['meets_target'] else 'not met'} |")
    out.append("")
    for r in u["rows"]:
        why = []
        if r["fpr"] > t["fpr_max"]:
            why.append(f"FPR {r['fpr']:.4f} is above {t['fpr_max']:g}")
        if r["tpr_conditioned"] < t["tpr_conditioned_min"]:
            why.append(f"conditioned TPR {r['tpr_conditioned']:.4f} is below {t['tpr_conditioned_min']:g}")
        if r["n_blocked_visible"] == 0:
            why.append("no blocked sub-step reached the |u| level")
        out.append(f"- {r['estimator']}: target " + ("met" if r["meets_target"] else "not met: " + "; ".join(why)) + ".")
    for _, b in sorted(u.get("np_bound", {}).items()):
        if b.get("n", 0) > 0:
            where = ("in its own innovation" if b["lag"] == 0
                     else f"in the innovations of sub-steps k..k+{b['lag']} (later sub-steps applied)")
            out.append(f"- Neyman-Pearson bound, lag {b['lag']}: a test that sees only the known mean shift -B_s u_k "
                       f"of a blocked sub-step k {where}, under the filter's S (d' in [{b['d_min']:.2f}, "
                       f"{b['d_max']:.2f}]), has at per-sub-step FPR {b['fpr']:g} a TPR of at most Phi(d' - z_(1-FPR)): "
                       f"on average {b['bound']:.3f} over the {b['n']} visible blocked sub-steps. A test whose "
                       "innovation also carries earlier, uncorrected blocked sub-steps of the same block (chi2), or "
                       "whose false-alarm rate varies with |u| (lag), is not bound by it.")
    if len(u["rows"]) > 1:
        out.append("- The replayed row keeps the in-loop trajectory (its omega_q bet is the grid point it would have "
                   "picked at the recorded states): a detection-only comparison on the same data.")
    return out


def render_worstcase(s: dict) -> str:
    """WORSTCASE.md of `resmpc worstcase` from its summary.json (runtime/studies/worstcase.py)."""
    lines = [f"# Worst case inside the certified budget: {s['config']}", "",
             s["table_md"].rstrip("\n"), ""]
    for a, d in s["results"].items():
        res = d.get("resilient_oracle", {})
        mpc = d.get("mpc", {})
        lines.append(f"- adversary {a}: the resilient controller (oracle) left X in {res.get('runs_with_violation')} "
                     f"of {res.get('runs')} runs, the MPC in {mpc.get('runs_with_violation')} of {mpc.get('runs')} "
                     f"(largest excess {mpc.get('max_excess', 0.0):.3g}); mean cost resilient "
                     f"{res.get('mean_cost', 0.0):.4g}, MPC {mpc.get('mean_cost', 0.0):.4g}, sat(K_q x) "
                     f"{d.get('saturated', {}).get('mean_cost', 0.0):.4g}.")
        det = d.get("resilient_detector")
        if det is not None:
            lines.append(f"  The detector-driven controller faced a capped adversary (mean omega {det['omega_mean']:.3f} "
                         f"against the MPC's {mpc.get('omega_mean', 0.0):.3f}); uncapped it left X in "
                         f"{d['resilient_detector_uncapped']['runs_with_violation']} of "
                         f"{d['resilient_detector_uncapped']['runs']} runs.")
        hold, hu = d.get("resilient_hold"), d.get("resilient_hold_uncapped")
        if hold is not None and hu is not None and det is not None:
            lines.append(f"  With the hold selection (not in the paper) the periods whose blocked sub-steps exceeded "
                         f"the certificate of the grid point used were {hold['periods_omega_above_omega_q']} of "
                         f"{hold['periods']} capped and {hu['periods_omega_above_omega_q']} uncapped (paper's "
                         f"selection: {det['periods_omega_above_omega_q']} capped, "
                         f"{d['resilient_detector_uncapped']['periods_omega_above_omega_q']} uncapped); uncapped it "
                         f"left X in {hu['runs_with_violation']} of {hu['runs']} runs, mean cost "
                         f"{hu['mean_cost']:.4g} (paper's: {d['resilient_detector_uncapped']['mean_cost']:.4g}).")
    lines += ["", f"Wall time {s['wall_seconds']:.0f} s.", ""]
    return "\n".join(lines)


def render_regime(s: dict) -> str:
    """REGIME.md of `resmpc regime` from its regime.json (runtime/studies/regime.py)."""
    ax = s["axes"]
    st, sc, ws = ax["attack_start_s"], ax["ic_scale"], ax["intensity_omega"]
    imp, vm, vr = (s["maps"][k] for k in ("improvement_pct", "violation_rate_mpc", "violation_rate_resilient"))
    lines = [f"# Regime map: {s['config']}", "",
             f"{s['cells']} cells (attack start {', '.join(f'{x:g}' for x in st)} s x initial-state scale "
             f"{', '.join(f'{x:g}' for x in sc)} x intensity omega {', '.join(f'{x:g}' for x in ws)}), "
             f"{s['runs']} seeded run(s) of {s['t_final']:g} s per cell (seed {s['seed']}; the same initial states, "
             "attacks and noise for both controllers). Improvement = (MPC - resilient) / MPC in mean cost; "
             "violation rate = fraction of runs that left X or U."
             + (f" Resilient controller: C library feedback {s['feedback']} (full = disturbance feedback, the paper's; "
                f"fixed = fixed feedback, not in the paper), horizons N_t = {s['horizons']}." if "feedback" in s else ""),
             "", f"Command: `{s['command']}`", "", "![regime map](regime.png)", "",
             "| omega | attack start [s] | x0 scale | MPC mean cost | resilient mean cost | improvement | "
             "MPC violation rate | resilient violation rate | resilient (oracle) violation rate |",
             "|---|---|---|---|---|---|---|---|---|"]
    for l, w in enumerate(ws):
        for i, a in enumerate(st):
            for j, c in enumerate(sc):
                lines.append(f"| {w:g} | {a:g} | {c:g} | {s['maps']['mean_cost_mpc'][i][j][l]:.5g} | "
                             f"{s['maps']['mean_cost_resilient'][i][j][l]:.5g} | {_pct(imp[i][j][l])} | "
                             f"{vm[i][j][l]:.2f} | {vr[i][j][l]:.2f} | "
                             f"{s['maps']['violation_rate_resilient_oracle'][i][j][l]:.2f} |")
    b = s["best_cell"]
    lines += ["", f"- Improvement ranges from {_pct(s['improvement_pct_min'])} to {_pct(s['improvement_pct_max'])}; "
              f"the resilient controller is cheaper in {s['cells_resilient_cheaper']} of {s['cells']} cells. "
              f"Best cell: omega {b['intensity_omega']:g}, attack start {b['attack_start_s']:g} s, x0 scale "
              f"{b['ic_scale']:g} ({_pct(b['improvement_pct'])}).",
              f"- The MPC left X or U in some run in {s['cells_mpc_violates']} of {s['cells']} cells, the resilient "
              f"controller in {s['cells_resilient_violates']} of {s['cells']} (detector) and "
              f"{s['cells_resilient_oracle_violates']} of {s['cells']} (oracle omega).",
              f"- {s['runs']} run(s) per cell: a cell's rate has a resolution of 1/{s['runs']}; read the map as "
              "where, not how much.", "", f"Wall time {s['wall_seconds']:.0f} s.", ""]
    return "\n".join(lines)


VALUE_LABELS = {"resilient_df": "resilient, disturbance feedback (oracle omega)",
                "resilient_df_detector": "resilient, disturbance feedback (detector omega_hat)",
                "resilient_ff": "resilient, fixed feedback (oracle omega; not in the paper)",
                "robust_fixed_q": "robust fixed q (most robust grid point)",
                "saturated": "sat(K_q x)", "mpc": "nominal MPC"}


def _cheaper(d: float) -> str:
    return "dearer" if d > 0 else ("cheaper" if d < 0 else "as costly")


def value_lines(v: dict, level: str = "##") -> list[str]:
    """The value table, the regions of attraction, why sat(K_q x) costs what it does, and where the MPC earns its
    place, all from the value study's summary (runtime/studies/value.py)."""
    advs = ", ".join(f"{a['name']} ({a['timing']}, lookahead {a['lookahead']})" for a in v["adversaries"])
    ro = v["roa"]
    lab = VALUE_LABELS
    has_cov = any("premise_coverage" in r for d in v["table"].values() for r in d.values())
    lines = [f"{v['runs']} seeded runs per cell (seed {v['seed']}), {v['t_final']:g} s ({v['periods']} periods) each; "
             f"the same initial states for every cell and controller (uniform in X scaled by {v['ic_scale']:g}, kept "
             f"when the resilient controller is feasible at the budget omega {v['omega_budget']:.3g}). Cells: the "
             f"scenarios {', '.join(v['scenarios'])} (random attacks) and the worst-case adversaries {advs}, each "
             f"at omega <= {v['omega_budget']:.3g} per period and not capped by the omega_q a controller used. "
             f"Horizons: disturbance feedback {v['horizons']['full']}, fixed feedback {v['horizons']['fixed']}.",
             "Left X = a run with a control instant whose true state is outside X; upper 95 % = the one-sided "
             "Clopper-Pearson bound of that rate. Cost = sum_k y_k' Q y_k + u_k' R u_k.",
             *([f"Command: `{v['command']}`"] if v.get("command") else []), "",
             f"{level} Value table", "",
             "| cell | controller | runs left X | upper 95 % | mean cost | p95 cost | region of attraction "
             + ("| premise coverage " if has_cov else "") + "|",
             "|---|---|---|---|---|---|---|" + ("---|" if has_cov else "")]
    for c in v["cells"]:
        for n in v["controllers"]:
            r, a = v["table"][c][n], ro["per_controller"][n]
            cov = (f" {r['premise_coverage']:.3f} |" if "premise_coverage" in r else " - |") if has_cov else ""
            lines.append(f"| {c} | {lab.get(n, n)} | {r['runs_violated']}/{r['runs']} | {r['violation_upper95']:.3f} | "
                         f"{r['mean_cost']:.5g} | {r['p95_cost']:.5g} | {a['volume']:.4g} ({100 * a['fraction']:.1f} %) |"
                         + cov)
    lines += ["", f"Region of attraction: the {ro['points']} states of a lattice of {ro['grid']} per axis over X "
              f"(volume {ro['box_volume']:.4g}), each run {ro['t_final']:g} s against adversary {ro['adversary']}; "
              "a state counts when the closed loop stays inside X; area (volume) = the counted fraction x the volume "
              f"of X. The resilient controller is feasible at the budget on {100 * ro['feasible_at_budget_fraction']:.1f} "
              "% of the lattice (value_roa.png).", ""]
    ex = {e["cell"]: e for e in v.get("explain_saturated", [])}
    if ex:
        lines += [f"{level} What sat(K_q x) saves or loses against the resilient controller", "",
                  "Difference = resilient (disturbance feedback, oracle) - sat(K_q x) in mean cost, split into its "
                  "terms (x_i: sum_k y_ki (Q y_k)_i; u: sum_k u_k' R u_k), into the first "
                  f"{100 * v['early_fraction']:.0f} % of the periods, and into the runs starting far out "
                  "(max_i |x0_i| / half-width_i > 0.5); a negative share is a part that goes the other way.", ""]
        for c in v["cells"]:
            e = ex.get(c)
            if e is None:
                continue
            terms = ", ".join(f"{t} {100 * e['share_terms'][t]:.0f} %" for t in v["term_names"])
            d = e["mean_difference"]
            lines.append(f"- {c}: the resilient controller is {_cheaper(d)} than sat(K_q x) (mean cost "
                         f"{e['ref_mean_cost']:.5g} against {e['saturated_mean_cost']:.5g}, difference {d:.4g}; "
                         f"sat(K_q x) cheaper in {e['runs_saturated_cheaper']} of {e['runs']} runs). Shares of the "
                         f"difference: {terms}; {100 * e['share_early']:.0f} % in the first "
                         f"{100 * v['early_fraction']:.0f} % of the periods; {100 * e['share_far']:.0f} % from the "
                         f"{e['runs_far']} runs starting far out (mean difference there {e['mean_difference_far']:.4g}, "
                         f"near the origin {e['mean_difference_near']:.4g}). At the end of the runs the state is at "
                         + ", ".join(f"|x{i + 1}| {a:.2f}" for i, a in enumerate(e["final_abs_ref"]))
                         + " of the half-width of X under the resilient controller and at "
                         + ", ".join(f"|x{i + 1}| {b:.2f}" for i, b in enumerate(e["final_abs_saturated"]))
                         + " under sat(K_q x)."
                         + (" The median over the runs of each run's median ||u_k|| / ||sat(K_q y_k)|| of the resilient "
                            f"controller is {e['ref_gain_ratio']:.2f}: it pushes "
                            f"{'less than' if e['ref_gain_ratio'] < 1 else 'at least as hard as'} the saturated gain at "
                            "the states it visits."
                            if e.get("ref_gain_ratio") is not None else ""))
        nb = v.get("explain_no_blocking")
        if nb is not None:
            blk = next((ex[c] for c in v["cells"] if c in ex and nb["cell"].startswith(c)), None)
            share = (nb["mean_difference"] / blk["mean_difference"]) if blk and blk["mean_difference"] else None
            verdict = ("" if share is None else
                       (" The blocked sub-steps make most of the gap: without them " if abs(share) < 0.2 else
                        " The gap is there without blocking too: without it ")
                       + f"the difference is {100 * share:.0f} % of the one with blocking.")
            lines.append(f"- {nb['cell']} (the same adversary with omega budget 0: worst-case model error, disturbance "
                         f"and sensor error, no blocked sub-step): mean cost resilient {nb['ref_mean_cost']:.5g}, "
                         f"sat(K_q x) {nb['saturated_mean_cost']:.5g} (difference {nb['mean_difference']:.4g}); final "
                         + ", ".join(f"|x{i + 1}| {a:.2f}" for i, a in enumerate(nb["final_abs_ref"]))
                         + " under the resilient controller." + verdict)
        lines.append("")
    ep = ro.get("earns_place")
    if ep is not None:
        lines += [f"{level} Where the MPC earns its place", ""]
        if ep["count"] > 0:
            eg = "; ".join("[" + ", ".join(f"{x:.3g}" for x in p) + "]" for p in ep["examples"])
            lines.append(f"- On {ep['count']} of {ep['points']} lattice states (volume {ep['volume']:.4g}) the resilient "
                         f"controller keeps the state inside X against adversary {ro['adversary']} and sat(K_q x) "
                         f"leaves X. Examples: {eg}.")
        else:
            lines.append(f"- No such region on this plant: none of the {ep['points']} lattice states that the resilient "
                         f"controller keeps inside X against adversary {ro['adversary']} leaves X under sat(K_q x).")
        lines.append(f"- The other way round (sat(K_q x) keeps the state inside X, the resilient controller does not): "
                     f"{ep['reverse_count']} of {ep['points']} lattice states (volume {ep['reverse_volume']:.4g}).")
        lines.append("")
    return lines


def render_value(s: dict) -> str:
    """VALUE.md of `resmpc value` from its summary.json (runtime/studies/value.py)."""
    return "\n".join([f"# Value table: {s['config']}", "", *value_lines(s),
                      "![lattice states kept inside X](value_roa.png)", "",
                      f"Wall time {s['wall_seconds']:.0f} s.", ""])


RENDERERS = {"experiment": render_experiment, "worstcase": render_worstcase, "regime": render_regime,
             "value": render_value}
