"""Bad input through the `resmpc` command line: one line `resmpc: error: ...`, exit 2, no output left behind.

Every row of CASES is one mistake a user can make (a broken config, an edited or foreign sets.json,
a config that does not belong to the sets, a wrong --lib, an out-of-domain number, an unusable --out).
Each runs through the CLI entry point (in-process `resmpc.runtime.cli.main` with stderr captured; the
rows marked `sub` in a subprocess, where Dask workers could add log noise) and must give exit status 2,
exactly one stderr line starting with `resmpc: error:` that matches the row's regex, no "Traceback",
and an --out that is absent or unchanged afterwards (the grid-certifies-nothing row writes its
informative sets.json and report.txt, and only those). test_python_api_* check that the library raises
resmpc.Error subclasses with the same messages.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
DI = CONFIGS / "double_integrator.toml"
TT = CONFIGS / "two_tank.toml"
HASH_FIELD = "content_sha256"


# ------------------------------------------------------------------ helpers

def seal(doc: dict) -> dict:
    """doc with its content hash recomputed (docs/SETS_SCHEMA.md: sha256 of the compact, key-sorted JSON of
    the document without the hash field), i.e. an edit that keeps the file's integrity check happy."""
    body = {k: v for k, v in doc.items() if k != HASH_FIELD}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return dict(body, **{HASH_FIELD: hashlib.sha256(text.encode()).hexdigest()})


def config_variant(text: str, path: Path, **repl) -> Path:
    """DI's config with the lines `key = ...` of repl replaced (first occurrence in file order)."""
    for key, value in repl.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text, count=1)
        assert n == 1, key
    path.write_text(text)
    return path


def snapshot(path: Path):
    """Comparable state of a path: None (absent), bytes of a file, or {relative path: bytes} of a directory."""
    if not path.exists():
        return None
    if path.is_file():
        return path.read_bytes()
    return {str(p.relative_to(path)): (p.read_bytes() if p.is_file() else None) for p in sorted(path.rglob("*"))}


def run_inprocess(argv: list[str], cwd: Path) -> tuple[object, str, str]:
    """(exit status | 'exception', stdout, stderr) of resmpc.runtime.cli.main(argv) run in cwd."""
    from resmpc.runtime.cli import main
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as e:
                rc = e.code if isinstance(e.code, int) else (0 if e.code is None else f"exit {e.code!r}")
                if not isinstance(e.code, int) and e.code is not None:
                    err.write(str(e.code) + "\n")
            except BaseException:              # noqa: BLE001 -- the point: record it as a traceback
                rc = "exception"
                err.write(traceback.format_exc())
    finally:
        os.chdir(old)
    return rc, out.getvalue(), err.getvalue()


def run_subprocess(argv: list[str], cwd: Path) -> tuple[object, str, str]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    p = subprocess.run([sys.executable, "-m", "resmpc.runtime.cli", *argv], cwd=cwd, capture_output=True,
                       text=True, timeout=180, env=env)
    return p.returncode, p.stdout, p.stderr


def classify(rc, err: str, pattern: str) -> str:
    """'one-line' (the contract), 'traceback', or 'wrong' (exit 0 / other status / other text)."""
    if "Traceback" in err or rc == "exception":
        return "traceback"
    lines = err.splitlines()
    if rc == 2 and len(lines) == 1 and lines[0].startswith("resmpc: error:") and re.search(pattern, lines[0]):
        return "one-line"
    return "wrong"


# ------------------------------------------------------------------ the inputs (built once per session)

@dataclass
class Env:
    root: Path
    di_sets: Path
    tt_sets: Path
    p: dict            # name -> path of a bad input file


def _bad_sets(root: Path, di_sets: Path) -> dict:
    doc = json.loads(di_sets.read_text())
    cq = doc["certified"][0]
    files = {}

    def put(name, d, sealed=True):
        p = root / f"{name}.json"
        p.write_text(json.dumps(seal(d) if sealed else d))
        files[name] = p

    def edit(name, fn, sealed=True):
        d = json.loads(json.dumps(doc))
        fn(d)
        put(name, d, sealed)

    raw = di_sets.read_text()
    (root / "truncated.json").write_text(raw[: len(raw) // 2])
    files["truncated"] = root / "truncated.json"
    # a number of a certified point's K changed, the file otherwise intact (hash not recomputed)
    edit("edited", lambda d: d["points"][cq]["K"][0].__setitem__(0, d["points"][cq]["K"][0][0] * 1.01), sealed=False)
    edit("edited_ver", lambda d: d.update(schema_version=1), sealed=False)
    put("foreign", {"schema": "acme.trajectory", "version": 3, "points": [[0, 1], [2, 3]]}, sealed=False)
    (root / "notjson.json").write_text("this is not json\n")
    files["notjson"] = root / "notjson.json"
    # the edits below recompute the hash: the content checks must catch them
    edit("nan_K", lambda d: d["points"][cq]["K"][0].__setitem__(0, None))
    edit("K_size", lambda d: d["points"][cq].update(K=[d["points"][cq]["K"][0][:1]]))
    edit("QN_size", lambda d: d["points"][cq].update(QN=d["points"][cq]["QN"][:1]))
    edit("delta_nan", lambda d: d["points"][cq]["delta"].__setitem__(0, None))
    edit("dA_shape", lambda d: d["points"][cq].update(dA_vertices=[[1.0, 2.0]]))
    edit("H_row", lambda d: d["points"][cq]["terminal"].update(H=d["points"][cq]["terminal"]["H"][1:]))
    edit("h_inf", lambda d: d["points"][cq]["terminal"]["h"].__setitem__(0, 1e400))
    edit("empty_terminal", lambda d: d["points"][cq]["terminal"].update(
        h=[-1.0] * len(d["points"][cq]["terminal"]["h"])))
    edit("u_max_top", lambda d: d["constraints"].update(u_max=[1e6]))
    edit("x_min_cfg", lambda d: d["config"]["constraints"].update(x_min=[-50.0, -3.0]))
    edit("missing_K", lambda d: d["points"][cq].pop("K"))

    def nothing(d):
        for p in d["points"]:
            p["certified"], p["reason"] = False, "empty set"
        d["certified"] = []
    edit("none_certified", nothing)
    # an unedited file with one row of a terminal set removed (H and h): the hash refuses it
    edit("row_removed", lambda d: d["points"][cq]["terminal"].update(H=d["points"][cq]["terminal"]["H"][1:],
                                                                     h=d["points"][cq]["terminal"]["h"][1:]),
         sealed=False)
    return files


def _bad_configs(root: Path) -> dict:
    t = DI.read_text()
    v = lambda name, **r: config_variant(t, root / f"{name}.toml", **r)  # noqa: E731
    return {
        "A_nan": v("A_nan", A="[[0.0, nan], [0.0, 0.0]]"),
        "A_inf": v("A_inf", A="[[0.0, 1.0], [-inf, 0.0]]"),
        "A_shape": v("A_shape", A="[[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
        "B_nan": v("B_nan", B="[[0.0], [nan]]"),
        "B_shape": v("B_shape", B="[[0.0], [1.0], [1.0]]"),
        "Q_nan": v("Q_nan", Q="[1.0, nan]"),
        "Q_shape": v("Q_shape", Q="[1.0, 1.0, 1.0]"),
        "R_inf": v("R_inf", R="[inf]"),
        "R_shape": v("R_shape", R="[[0.5, 0.0], [0.0, 0.5]]"),
        "xmin_nan": v("xmin_nan", x_min="[nan, -3.0]"),
        "umax_inf": v("umax_inf", u_max="[inf]"),
        "x_empty": v("x_empty", x_min="[6.0, -3.0]"),
        "u_empty": v("u_empty", u_min="[3.0]"),
        "xmax_shape": v("xmax_shape", x_max="[5.0, 3.0, 1.0]"),
        "nonstab": v("nonstab", A="[[0.1, 0.0], [0.0, 0.0]]"),
        "nocert": v("nocert", d_ext="[2.0, 2.0]"),
        "u3": v("u3", u_min="[-3.0]", u_max="[3.0]"),
        "N3": v("N3", N="3"),
        # the grid-point selection switch ([detector] selection, hold_boost, hold_decay)
        **{name: _with_detector(t, root / f"{name}.toml", line) for name, line in (
            ("sel_word", 'selection = "holdd"'), ("sel_number", "selection = 1"),
            ("hold_boost_neg", "hold_boost = -0.1"), ("hold_boost_big", "hold_boost = 1.5"),
            ("hold_decay_nan", "hold_decay = nan"), ("hold_decay_word", 'hold_decay = "slow"'),
            ("hold_start_neg", "hold_start = -1"))},
    }


def _with_detector(text: str, path: Path, line: str) -> Path:
    """DI's config with a [detector] table holding one line."""
    assert "[detector]" not in text
    path.write_text(text + f"\n[detector]\n{line}\n")
    return path


@pytest.fixture(scope="session")
def env(di_sets_path, tmp_path_factory) -> Env:
    from conftest import build_sets
    root = tmp_path_factory.mktemp("bad_input")
    tt = build_sets("two_tank", root / "tt", jobs=1)
    p = {**_bad_sets(root, Path(di_sets_path)), **_bad_configs(root)}
    (root / "lib.txt").write_text("not a library\n")
    p["lib_text"] = root / "lib.txt"
    (root / "member.txt").write_text("x\n")
    subprocess.run(["ar", "rc", str(root / "libresmpc.a"), str(root / "member.txt")], check=True)
    p["lib_static"] = root / "libresmpc.a"
    (root / "foreign.c").write_text("int foreign_answer(void) { return 42; }\n")
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(root / "libforeign.so"), str(root / "foreign.c")], check=True)
    p["lib_foreign"] = root / "libforeign.so"
    (root / "a_file").write_text("a file, not a directory\n")
    p["file"] = root / "a_file"
    return Env(root, Path(di_sets_path), tt, p)


@pytest.fixture(scope="session")
def di_libs(env, tmp_path_factory):
    """Two N_t = 1 C libraries of the DI sets: prefix 'other', and default prefix (of the DI sets)."""
    import cbuild
    from resmpc.codegen.generate import generate_c
    work = tmp_path_factory.mktemp("bad_input_c")
    own = cbuild.build(env.di_sets, work / "own")
    gen, bdir = work / "other" / "gen", work / "other" / "build"
    generate_c(env.di_sets, gen, feedback=(), prefix="other")
    from resmpc.codegen import build
    build.build(gen, bdir, feedback=(), tests=True)               # DF OFF, FF OFF (+ the C unit tests, as before)
    # the sets of another config (N = 3) and their config: the DI library is not theirs
    from resmpc.offline.compute import compute_sets
    from resmpc.offline.config import load_config
    n3 = compute_sets(load_config(env.p["N3"]), work / "n3", jobs=1).path
    return {"own": own.so, "other": next(bdir.glob("libother.so")), "n3_sets": n3}


# ------------------------------------------------------------------ the table

@dataclass(frozen=True)
class Case:
    id: str
    argv: object          # (env, out) -> list[str]
    pattern: str          # regex the one stderr line must match
    sub: bool = False     # run in a subprocess
    slow: bool = False
    leaves: tuple = ()    # files the failed command writes on purpose (informative), else nothing


def _offline(name, **kw):
    return lambda e, o: ["offline", "--config", str(e.p[name]), "--out", str(o), "--jobs", "1", "--quiet"]


def _codegen(name, *extra):
    return lambda e, o: ["codegen", "--sets", str(e.p[name]), "--out", str(o), "--feedback", "", "--quiet", *extra]


def _sim(*extra, config=None, sets=None):
    def argv(e, o):
        return ["simulate", "--config", str(e.p[config] if config else DI), "--controller", "resilient",
                "--sets", str(e.p[sets] if sets else e.di_sets), "--out", str(o), "--runs", "1", "--t-final", "0.2",
                "--quiet", *extra]
    return argv


def _cmd(cmd, *extra, config=None, sets=None):
    def argv(e, o):
        s = e.tt_sets if sets == "tt" else (e.p[sets] if sets else e.di_sets)
        return [cmd, "--config", str(e.p[config] if config else DI), "--sets", str(s), "--out", str(o), *extra]
    return argv


CASES = [
    # --- config matrices: NaN / Inf / shapes, empty boxes (offline)
    Case("A_nan", _offline("A_nan"), r"model\.A.*finite"),
    Case("A_inf", _offline("A_inf"), r"model\.A.*finite"),
    Case("A_shape", _offline("A_shape"), r"model\.A.*square"),
    Case("B_nan", _offline("B_nan"), r"model\.B.*finite"),
    Case("B_shape", _offline("B_shape"), r"model\.B"),
    Case("Q_nan", _offline("Q_nan"), r"cost\.Q"),
    Case("Q_shape", _offline("Q_shape"), r"cost\.Q"),
    Case("R_inf", _offline("R_inf"), r"cost\.R"),
    Case("R_shape", _offline("R_shape"), r"cost\.R"),
    Case("xmin_nan", _offline("xmin_nan"), r"constraints\.x_min.*finite"),
    Case("umax_inf", _offline("umax_inf"), r"constraints\.u_max.*finite"),
    Case("x_empty", _offline("x_empty"), r"constraints\.x_max.*non-empty"),
    Case("u_empty", _offline("u_empty"), r"constraints\.u_max.*non-empty"),
    Case("xmax_shape", _offline("xmax_shape"), r"constraints\.x_max"),
    Case("nonstab", _offline("nonstab"), r"stabilisable.*grid point q=0"),
    Case("nonstab_dask", lambda e, o: ["offline", "--config", str(e.p["nonstab"]), "--out", str(o), "--quiet"],
         r"stabilisable.*grid point q=0", sub=True, slow=True),     # starts a Dask cluster (~7 s)
    Case("nocert", _offline("nocert"), r"no grid point is certified", leaves=("report.txt", "sets.json", "timing.json")),
    Case("sel_word", _offline("sel_word"), r"detector\.selection.*one of 'paper', 'hold'.*'holdd'"),
    Case("sel_number", _offline("sel_number"), r"detector\.selection.*one of 'paper', 'hold'.*got 1"),
    Case("hold_boost_neg", _offline("hold_boost_neg"), r"detector\.hold_boost.*\[0\.0, 1\.0\].*-0\.1"),
    Case("hold_boost_big", _offline("hold_boost_big"), r"detector\.hold_boost.*\[0\.0, 1\.0\].*1\.5"),
    Case("hold_decay_nan", _offline("hold_decay_nan"), r"detector\.hold_decay.*finite number.*nan"),
    Case("hold_decay_word", _offline("hold_decay_word"), r"detector\.hold_decay.*finite number.*'slow'"),
    Case("hold_start_neg", _offline("hold_start_neg"), r"detector\.hold_start.*\[0\.0, 1\.0\].*-1"),
    Case("sim_selection", _sim("--mode", "detector", "--selection", "holdd"), r"--selection.*'holdd'"),
    # --- sets.json: truncated, edited, foreign, broken certificates (codegen)
    Case("truncated", _codegen("truncated"), r"truncated\.json: not valid JSON"),
    Case("notjson", _codegen("notjson"), r"notjson\.json: not valid JSON"),
    Case("edited", _codegen("edited"), r"edited\.json: .*content hash"),
    Case("row_removed", _codegen("row_removed"), r"row_removed\.json: .*content hash"),
    Case("old_version", _codegen("edited_ver"), r"edited_ver\.json: schema_version 1 is not supported"),
    Case("foreign", _codegen("foreign"), r"foreign\.json: not a ResMPC sets file"),
    Case("nan_K", _codegen("nan_K"), r"nan_K\.json: points\[\d+\]\.K.*finite"),
    Case("K_size", _codegen("K_size"), r"K_size\.json: points\[\d+\]\.K.*shape"),
    Case("QN_size", _codegen("QN_size"), r"QN_size\.json: points\[\d+\]\.QN.*shape"),
    Case("delta_nan", _codegen("delta_nan"), r"delta_nan\.json: points\[\d+\]\.delta.*finite"),
    Case("dA_shape", _codegen("dA_shape"), r"dA_shape\.json: points\[\d+\]\.dA_vertices.*shape"),
    Case("H_row", _codegen("H_row"), r"H_row\.json: points\[\d+\]\.terminal\.H.*shape"),
    Case("h_inf", _codegen("h_inf"), r"h_inf\.json: points\[\d+\]\.terminal\.h.*finite"),
    Case("empty_terminal", _codegen("empty_terminal"), r"empty_terminal\.json: points\[\d+\]\.terminal.*empty"),
    Case("u_max_top", _codegen("u_max_top"), r"u_max_top\.json: .*constraints\.u_max"),
    Case("x_min_cfg", _codegen("x_min_cfg"), r"x_min_cfg\.json: .*constraints\.x_min"),
    Case("missing_K", _codegen("missing_K"), r"missing_K\.json: missing field 'points\[\d+\]\.K'"),
    Case("codegen_none_certified", _codegen("none_certified"), r"certified"),
    Case("sim_none_certified", _sim(sets="none_certified"), r"none_certified\.json.*no grid point is certified"),
    Case("sim_edited", _sim(sets="edited"), r"edited\.json: .*content hash"),
    Case("sim_empty_terminal", _sim(sets="empty_terminal"), r"terminal.*empty"),
    Case("sets_missing", lambda e, o: ["codegen", "--sets", str(e.root / "nope.json"), "--out", str(o)],
         r"nope\.json: cannot read"),
    # --- config vs sets
    Case("sim_u_bounds", _sim(config="u3"), r"u3\.toml and sets .* differ in constraints\.u_max, constraints\.u_min"),
    Case("sim_m2_sets", lambda e, o: _sim()(e, o)[:5] + ["--sets", str(e.tt_sets)] + _sim()(e, o)[7:],
         r"double_integrator\.toml and sets .*sets\.json differ in .*model\.B"),
    Case("roa_u_bounds", _cmd("roa", "--samples", "5", config="u3"), r"differ in constraints\.u_max"),
    Case("worstcase_u_bounds", _cmd("worstcase", "--runs", "1", "--backend", "python", config="u3"),
         r"differ in constraints\.u_max"),
    Case("experiment_u_bounds", _cmd("experiment", "--runs", "1", "--backend", "python", config="u3"),
         r"differ in constraints\.u_max"),
    Case("faults_u_bounds", _cmd("faults", config="u3"), r"differ in constraints\.u_max"),
    Case("regime_u_bounds", _cmd("regime", "--runs", "1", config="u3"), r"differ in constraints\.u_max"),
    Case("paperclaim_u_bounds", _cmd("paperclaim", "--runs", "1", config="u3"), r"differ in constraints\.u_max"),
    Case("campaign_u_bounds", _cmd("campaign", "--runs", "1", "--backend", "python", "--engine", "loop",
                                      "--quiet", config="u3"),
         r"differ in constraints\.u_max"),
    # --- --lib
    Case("lib_missing", _sim("--backend", "c", "--lib", "/nonexistent/libresmpc.so"),
         r"/nonexistent/libresmpc\.so: .*(no such|does not exist|not found)"),
    Case("lib_static", lambda e, o: _sim("--backend", "c", "--lib", str(e.p["lib_static"]))(e, o),
         r"libresmpc\.a: .*static archive"),
    Case("lib_text", lambda e, o: _sim("--backend", "c", "--lib", str(e.p["lib_text"]))(e, o),
         r"lib\.txt: .*not a shared library"),
    Case("lib_foreign", lambda e, o: _sim("--backend", "c", "--lib", str(e.p["lib_foreign"]))(e, o),
         r"libforeign\.so: .*not a ResMPC controller"),
    # --- numbers
    Case("runs_0", _sim("--runs", "0"), r"--runs.*integer >= 1.*'0'"),
    Case("runs_neg", _sim("--runs", "-1"), r"--runs.*integer >= 1.*'-1'"),
    Case("runs_word", _sim("--runs", "ten"), r"--runs.*integer >= 1.*'ten'"),
    Case("t_final_neg", _sim("--t-final", "-1"), r"--t-final.*positive.*'-1'"),
    Case("t_final_zero", _sim("--t-final", "0"), r"--t-final.*positive.*'0'"),
    Case("t_final_nan", _sim("--t-final", "nan"), r"--t-final.*finite.*'nan'"),
    Case("t_final_inf", _sim("--t-final", "inf"), r"--t-final.*finite.*'inf'"),
    Case("seed_neg", _sim("--seed", "-1"), r"--seed.*integer >= 0.*'-1'"),
    Case("sim_jobs_0", _sim("--jobs", "0"), r"--jobs.*integer >= 1.*'0'"),
    Case("offline_jobs_0", lambda e, o: ["offline", "--config", str(DI), "--out", str(o), "--jobs", "0"],
         r"--jobs.*integer >= 1.*'0'"),
    Case("roa_samples_0", _cmd("roa", "--samples", "0"), r"--samples.*integer >= 1.*'0'"),
    Case("roa_q_neg", _cmd("roa", "--q", "-1"), r"--q.*integer >= 0.*'-1'"),
    Case("roa_slice_0", _cmd("roa", "--slice-grid", "1"), r"--slice-grid.*integer >= 2.*'1'"),
    Case("experiment_runs_0", _cmd("experiment", "--runs", "0"), r"--runs.*integer >= 1"),
    Case("experiment_vis_neg", _cmd("experiment", "--visibility-level", "-1"), r"--visibility-level.*positive"),
    Case("worstcase_runs_neg", _cmd("worstcase", "--runs", "-3"), r"--runs.*integer >= 1"),
    Case("worstcase_ic_scale", _cmd("worstcase", "--ic-scale", "0"), r"--ic-scale.*positive"),
    Case("worstcase_budget_nan", _cmd("worstcase", "--omega-budget", "nan"), r"--omega-budget.*finite"),
    Case("paperclaim_t_final", _cmd("paperclaim", "--t-final", "0"), r"--t-final.*positive"),
    Case("regime_runs_0", _cmd("regime", "--runs", "0"), r"--runs.*integer >= 1"),
    Case("faults_t_final", _cmd("faults", "--t-final", "-1"), r"--t-final.*positive"),
    Case("faults_seed", _cmd("faults", "--seed", "-2"), r"--seed.*integer >= 0"),
    Case("campaign_runs_0", _cmd("campaign", "--runs", "0"), r"--runs.*integer >= 1"),
    Case("campaign_chunk_0", _cmd("campaign", "--chunk", "0"), r"--chunk.*integer >= 1"),
    Case("campaign_workers_0", _cmd("campaign", "--workers", "0"), r"--workers.*integer >= 1"),
    Case("campaign_ic_scale", _cmd("campaign", "--ic-scale", "-0.5"), r"--ic-scale.*positive"),
    Case("sim_horizons", _sim("--horizons", "1,x"), r"--horizons.*integers"),
    # --- --out, --feedback, --prefix
    Case("codegen_out_file", lambda e, o: ["codegen", "--sets", str(e.di_sets), "--out", str(e.p["file"])],
         r"a_file: .*not a directory"),
    Case("codegen_out_under_file", lambda e, o: ["codegen", "--sets", str(e.di_sets), "--out",
                                                 str(e.p["file"] / "gen")], r"a_file/gen: .*(not a directory|cannot)"),
    Case("sim_out_under_file", lambda e, o: _sim()(e, o)[:7] + ["--out", str(e.p["file"] / "sim")] + _sim()(e, o)[9:],
         r"a_file/sim: .*(not a directory|cannot)"),
    Case("offline_out_under_file", lambda e, o: ["offline", "--config", str(DI), "--out", str(e.p["file"] / "o"),
                                                 "--jobs", "1", "--quiet"], r"a_file/o: .*(not a directory|cannot)"),
    Case("codegen_feedback", lambda e, o: ["codegen", "--sets", str(e.di_sets), "--out", str(o), "--feedback", "fulll"],
         r"--feedback.*fulll"),
    Case("codegen_prefix", lambda e, o: ["codegen", "--sets", str(e.di_sets), "--out", str(o), "--prefix", "1bad"],
         r"prefix.*1bad"),
    Case("codegen_prefix_dash", lambda e, o: ["codegen", "--sets", str(e.di_sets), "--out", str(o), "--prefix", "a-b"],
         r"prefix.*a-b"),
    # --- C libraries of another prefix / other sets (real builds)
    Case("lib_other_prefix", lambda e, o: _sim("--backend", "c", "--lib", str(e.libs["other"]))(e, o),
         r"libother\.so: .*prefix", slow=True),
    Case("lib_other_sets", lambda e, o: ["simulate", "--config", str(e.p["N3"]), "--controller", "resilient",
                                         "--sets", str(e.libs["n3_sets"]), "--out", str(o), "--runs", "1",
                                         "--backend", "c", "--lib", str(e.libs["own"]), "--quiet"],
         r"libresmpc\.so: .*other sets", slow=True),
]


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=[pytest.mark.slow] if c.slow else [])
                                  for c in CASES])
def test_bad_input_is_one_line(case, env, tmp_path, request):
    if case.slow:
        env.libs = request.getfixturevalue("di_libs")
    out = tmp_path / "out"
    argv = case.argv(env, out)
    outs = [Path(a) for i, a in enumerate(argv) if i and argv[i - 1] == "--out"]
    before = {o: snapshot(o) for o in outs}
    rc, stdout, err = (run_subprocess if case.sub else run_inprocess)(argv, tmp_path)
    kind = classify(rc, err, case.pattern)
    assert kind == "one-line", f"{case.id}: {kind} (exit {rc}):\n{err[-3000:]}"
    assert "Traceback" not in stdout
    for o in outs:
        if case.leaves:
            assert sorted(p.name for p in o.iterdir()) == sorted(case.leaves), case.id
        else:
            assert snapshot(o) == before[o], f"{case.id}: {o} was changed"


def test_table_is_big_enough():
    assert len(CASES) >= 40 and len({c.id for c in CASES}) == len(CASES)


# ------------------------------------------------------------------ the Python API: same errors, same messages

def _cli_line(argv, tmp_path) -> str:
    rc, _, err = run_inprocess(argv, tmp_path)
    assert rc == 2, err
    return err.strip().removeprefix("resmpc: error: ")


def test_python_api_same_errors(env, tmp_path):
    import resmpc
    cases = [
        (lambda: resmpc.load_sets(env.p["edited"]), resmpc.ArtifactError, _codegen("edited")),
        (lambda: resmpc.load_sets(env.p["nan_K"]), resmpc.ArtifactError, _codegen("nan_K")),
        (lambda: resmpc.generate_c(env.p["empty_terminal"], tmp_path / "g"), resmpc.ArtifactError,
         _codegen("empty_terminal")),
        (lambda: resmpc.simulate(env.p["u3"], env.di_sets, tmp_path / "s", runs=1), resmpc.ArtifactError,
         _sim(config="u3")),
        (lambda: resmpc.load_config(env.p["A_nan"]), resmpc.ConfigError, _offline("A_nan")),
        (lambda: resmpc.load_controller(env.di_sets, env.p["lib_text"]), resmpc.LibraryError,
         _sim("--backend", "c", "--lib", str(env.p["lib_text"]))),
        (lambda: resmpc.compute_sets(env.p["nonstab"], tmp_path / "ns"), resmpc.ConfigError, _offline("nonstab")),
    ]
    for call, cls, argv in cases:
        with pytest.raises(cls) as ei:
            call()
        assert str(ei.value) == _cli_line(argv(env, tmp_path / "out"), tmp_path)
    assert not (tmp_path / "s").exists() and not (tmp_path / "g").exists() and not (tmp_path / "ns").exists()


@pytest.mark.parametrize("kw, field", [({"runs": 0}, "runs"), ({"runs": -1}, "runs"), ({"seed": -1}, "seed"),
                                       ({"t_final": -1.0}, "t_final"), ({"t_final": float("nan")}, "t_final")])
def test_python_api_numbers(env, tmp_path, kw, field):
    import resmpc
    with pytest.raises(resmpc.UsageError, match=rf"^{field}: expected (an integer|a positive finite number)"):
        resmpc.simulate(DI, env.di_sets, tmp_path / "s", **kw)
    assert not (tmp_path / "s").exists()


def test_python_compute_sets_nothing_certified(env, tmp_path):
    """compute_sets writes the informative artefact, then raises (the CLI exits 2 with the same line)."""
    import resmpc
    with pytest.raises(resmpc.ArtifactError, match="no grid point is certified") as ei:
        resmpc.compute_sets(env.p["nocert"], tmp_path / "nc")
    assert (tmp_path / "nc" / "sets.json").is_file() and (tmp_path / "nc" / "report.txt").is_file()
    assert str(tmp_path / "nc" / "sets.json") in str(ei.value)
