"""One install, any folder: resmpc.codegen.build (the one place CMake is invoked), the exported self-contained
controller folder, and the wheel installed into a fresh venv outside the repository running the whole chain
(offline -> codegen --feedback full -> build_c -> load_controller + step -> cmake --install -> find_package).

The plant is written here (a small DC-motor position servo, not in configs/), with a 2-point grid so that
`resmpc offline` takes seconds.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import numpy as np
import pytest

import cbuild

REPO = cbuild.REPO

DC_MOTOR = """\
# DC-motor position servo: angle [rad], angular velocity [rad/s]; normalised voltage input
name = "dc_motor_servo"

[model]
form = "continuous"
A = [[0.0, 1.0], [0.0, -2.0]]
B = [[0.0], [4.0]]
tau = 0.1
substeps = 5
discretization = "zoh"

[constraints]
x_min = [-3.0, -4.0]
x_max = [3.0, 4.0]
u_min = [-1.0]
u_max = [1.0]

[cost]
Q = [1.0, 0.1]
R = [0.1]
N = 3

[uncertainty]
form = "dos"
chi_bar = [0.005, 0.005]
eps_bar = [0.01, 0.01]
eta = [0.005, 0.005]
d_ext = [0.002, 0.002]
attack_model = "exact"

[grid]
n_omega = 2
omega_max = 0.4
n_y = 1

[simulation]
t_final = 2.0
attack_start = 0.5
omega_max = 0.2
"""

# a firmware main: one resmpc_control period from a state, 0 only for an OK step with a finite input in U
CONTROL_MAIN = r"""
#include <math.h>
#include <stdio.h>
#include "resmpc.h"
int main(void)
{
    static resmpc_controller ctrl;
    static resmpc_control_result out;
    double y[RESMPC_NX] = {0.5, -0.2};
    double y_sub[RESMPC_SUBSTEPS * RESMPC_NX];
    int i;
    for (i = 0; i < RESMPC_SUBSTEPS * RESMPC_NX; ++i) y_sub[i] = y[i % RESMPC_NX];
    if (resmpc_controller_init(&ctrl) != RESMPC_OK) return 2;
    if (resmpc_control(&ctrl, y, y_sub, RESMPC_SUBSTEPS, &out) != RESMPC_OK) return 3;
    if (!isfinite(out.u[0]) || out.u[0] < -1.0 || out.u[0] > 1.0 || out.n_t < 1) return 4;
    printf("status=%s n_t=%d q=%d u0=%.17g has_df=%d\n", resmpc_status_name(out.status), out.n_t, out.q, out.u[0],
           resmpc_has_df());
    return 0;
}
"""


def readme_blocks(text: str) -> tuple[list[str], str]:
    """The shell commands and the Python script of the README's "Bring your own plant" section."""
    sec = text.split("## Bring your own plant", 1)[1].split("\n## ", 1)[0]
    sh = sec.split("```sh\n", 1)[1].split("```", 1)[0]
    py = sec.split("```python\n", 1)[1].split("```", 1)[0]
    return [ln for ln in sh.splitlines() if ln.strip() and not ln.startswith("#")], py


def _run(cmd, cwd=None, env=None, timeout=600) -> subprocess.CompletedProcess:
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}")
    return p


@pytest.fixture(scope="module")
def dcm(tmp_path_factory):
    """(sets path, generated folder with --feedback full) of the DC-motor servo, computed in the checkout."""
    import resmpc
    d = tmp_path_factory.mktemp("dcm")
    (d / "dc_motor.toml").write_text(DC_MOTOR)
    resmpc.compute_sets(d / "dc_motor.toml", d / "sets", jobs=1)
    resmpc.generate_c(d / "sets" / "sets.json", d / "gen", feedback=("full",))
    return d / "sets" / "sets.json", d / "gen"


# ------------------------------------------------------------------------------------------ the build module
def test_pins_agree():
    """One DAQP pin: the build module's, the FF/DF emitters' and the Makefile's (`make daqp`)."""
    from resmpc.codegen import build
    from resmpc.offline import daqp_settings
    assert build.DAQP_VERSION == daqp_settings.DAQP_VERSION
    mk = (REPO / "Makefile").read_text()
    assert f"DAQP_VERSION ?= {build.DAQP_VERSION}" in mk and f"DAQP_SHA256  ?= {build.DAQP_SHA256}" in mk


def test_build_errors_name_what_is_missing(dcm, tmp_path, monkeypatch):
    from resmpc.codegen import build
    from resmpc.errors import BuildError, Error
    assert issubclass(BuildError, Error)
    sets_path, gen = dcm
    # a folder without DF data, full feedback asked
    n1 = tmp_path / "n1"
    from resmpc import generate_c
    generate_c(sets_path, n1, feedback=())
    assert build.generated_feedback(n1) == () and build.generated_feedback(gen) == ("full",)
    with pytest.raises(BuildError, match=r"disturbance feedback.*lacks resmpc_df_config.h, resmpc_df_data.c"):
        build.build(n1, tmp_path / "b", feedback=("full",))
    # the manifest says full but the data is gone: under "auto" an error, never a silent drop
    broken = tmp_path / "broken"
    shutil.copytree(gen, broken)
    (broken / "resmpc_df_data.c").unlink()
    with pytest.raises(BuildError, match="resmpc_df_data.c"):
        build.build(broken, tmp_path / "b")
    # no DAQP sources where they are looked for
    with pytest.raises(BuildError, match=r"DAQP 0\.11\.0's C sources .* needed for disturbance feedback"):
        build.build(gen, tmp_path / "b", daqp_dir=tmp_path / "nowhere")
    # not a generated folder
    with pytest.raises(BuildError, match="lacks resmpc_config.h"):
        build.build(tmp_path, tmp_path / "b")
    with pytest.raises(BuildError, match="unknown feedback"):
        build.build(gen, tmp_path / "b", feedback=("dfx",))
    # no CMake
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(BuildError, match=r"CMake \(>= 3.16\) was not found"):
        build.build(gen, tmp_path / "b")
    assert not (tmp_path / "b").exists()


def _defined(lib: Path) -> list[str]:
    out = _run(["nm", "-g", "--defined-only", lib]).stdout
    return sorted(line.split()[-1] for line in out.splitlines() if len(line.split()) == 3)


def _sections(lib: Path, work: Path) -> dict:
    """{object name: bytes of its .text and .rodata*} of our own objects in a static library."""
    work.mkdir(parents=True)
    _run(["ar", "x", lib.resolve()], cwd=work)
    out = {}
    for o in sorted(work.glob("*.o")):
        if not o.name.startswith("resmpc_"):
            continue
        heads = _run(["objdump", "-h", o]).stdout
        names = sorted(set(re.findall(r"^\s*\d+\s+(\.text\S*|\.rodata\S*)", heads, re.M)))
        blob = b""
        for s in names:
            dump = work / f"{o.name}{s}.bin"
            _run(["objcopy", "-O", "binary", f"--only-section={s}", o, dump])
            blob += s.encode() + b"\0" + dump.read_bytes()
        out[o.name] = blob
    return out


@pytest.mark.slow
@pytest.mark.c
def test_export_builds_alone_and_matches(dcm, tmp_path):
    """export_project: the folder, moved elsewhere (the original deleted), builds alone with cmake and from its
    sources.mk; same exported symbols, byte-identical code/rodata of our objects and identical resmpc_step
    outputs as the in-repository build; build_c builds the DF horizons of a --feedback full folder."""
    import resmpc
    from resmpc.codegen import build
    from resmpc.runtime.control.cbinding import CLibrary
    cbuild.need_toolchain()
    sets_path, gen = dcm
    lib = resmpc.build_c(gen, tmp_path / "repo_build")
    exp = build.export_project(gen, tmp_path / "export")
    for rel in ("CMakeLists.txt", "cmake/daqp.cmake", "resmpc_export.cmake", "SOURCES.txt", "sources.mk",
                "generated_c/resmpc_df_data.c", "c/resmpc.h", "c/resmpc_df.c", "daqp/csrc/src/daqp.c",
                "daqp/LICENSE", "daqp/DAQP_SOURCE.json", "README.md"):
        assert (exp / rel).is_file(), rel
    assert not (exp / "tests").exists()
    moved = tmp_path / "elsewhere" / "controller"
    shutil.copytree(exp, moved)
    shutil.rmtree(exp)
    text = "".join(p.read_text() for p in (moved / "SOURCES.txt", moved / "sources.mk", moved / "resmpc_export.cmake"))
    assert str(tmp_path / "export") not in text and str(REPO) not in text
    bdir = tmp_path / "moved_build"
    cfg = build.build_project(moved, bdir, cmake_args=["-DCMAKE_BUILD_TYPE=Release"])
    assert "RESMPC_WITH_DF=1" in cfg and "RESMPC_WITH_FF=1" not in cfg, cfg
    assert str(REPO) not in (bdir / "CMakeCache.txt").read_text().replace(f"CMAKE_COMMAND:INTERNAL=", "")
    ours, theirs = lib.parent / "libresmpc.a", bdir / "libresmpc.a"
    assert _defined(ours) == _defined(theirs) and "resmpc_df_solve" in _defined(theirs)
    a, b = _sections(ours, tmp_path / "obj_repo"), _sections(theirs, tmp_path / "obj_moved")
    assert sorted(a) == sorted(b) and "resmpc_df.c.o" in a, (sorted(a), sorted(b))
    diff = [k for k in a if a[k] != b[k]]
    assert not diff, f"object code differs between the repository build and the exported one: {diff}"
    # the same outputs through ctypes, on a few states
    from resmpc.offline.artifact import load_sets
    sets = load_sets(sets_path)
    l1, l2 = CLibrary(lib), CLibrary(bdir / "libresmpc.so")
    assert l1.has_df and l2.has_df
    rng = np.random.default_rng(0)
    for q in np.flatnonzero(l1.certified):
        for _ in range(4):
            x0 = rng.uniform(-0.5, 0.5, sets.n) * np.asarray(sets.x_max, float)
            r1, r2 = l1.step(int(q), x0), l2.step(int(q), x0)
            assert (r1.status, r1.n_t) == (r2.status, r2.n_t) and np.array_equal(r1.u, r2.u)
    # other build systems: sources.mk alone builds a working static library
    fw = tmp_path / "firmware"
    fw.mkdir()
    (fw / "main.c").write_text(CONTROL_MAIN)
    (fw / "Makefile").write_text(
        f"include {moved}/sources.mk\n"
        "app: main.c libctl.a\n\t$(CC) $(RESMPC_CFLAGS) main.c libctl.a $(RESMPC_LIBS) -o app\n"
        "libctl.a: $(RESMPC_OBJS)\n\t$(AR) rcs $@ $^\n")
    _run(["make", "-C", fw, "-j", "2", "app"])
    out = _run([fw / "app"]).stdout
    assert "status=RESMPC_OK" in out and "has_df=1" in out, out


# ------------------------------------------------------------------------------------------ the wheel
def _tracked_copy(dest: Path) -> None:
    """The repository's files (tracked + new, not ignored: no build/, no .venv) -> dest."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, capture_output=True,
                         check=True).stdout.decode()
    for rel in filter(None, out.split("\0")):
        src = REPO / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


CHAIN = r"""
import json, sys, time
from pathlib import Path
import numpy as np
t = {}
t0 = time.perf_counter()
import resmpc
from resmpc.codegen import build
loc = build.locate()
res = {"resmpc": resmpc.__file__, "project": str(loc.project), "fixed": str(loc.fixed), "daqp": str(loc.daqp),
       "installed": loc.installed}
t0 = time.perf_counter()
lib = resmpc.build_c("gen", "c")
t["build_c (cmake configure + build, DF)"] = time.perf_counter() - t0
t0 = time.perf_counter()
sets = resmpc.load_sets("sets/sets.json")
ctl = resmpc.load_controller(sets, lib, mode="detector")
ctl.reset()
y = np.array([0.5, -0.2])
r = ctl.step(y, np.tile(y, (sets.substeps, 1)), np.zeros(sets.m), None)
t["load_controller + 1 step"] = time.perf_counter() - t0
t0 = time.perf_counter()
for _ in range(200):
    ctl.step(y, np.tile(y, (sets.substeps, 1)), np.asarray(r.u), None)
res["us_per_step"] = (time.perf_counter() - t0) / 200 * 1e6
t0 = time.perf_counter()
build.install("c", "prefix")
t["cmake --install (build.install)"] = time.perf_counter() - t0
res.update(lib=str(lib), horizons=list(ctl.lib.horizons), has_df=ctl.lib.has_df, status=r.status, n_t=r.n_t,
           u=[float(v) for v in r.u], times=t)
print("RESULT " + json.dumps(res))
"""


@pytest.mark.slow
@pytest.mark.c
def test_wheel_installs_and_runs_the_chain_outside_the_repo(tmp_path):
    """pip wheel of the repository's files (no build/: DAQP must come from the install itself), installed into a
    fresh venv outside the repository (its dependencies from this venv's site-packages by a .pth line, the
    editable resmpc of this venv is not visible there); there: resmpc offline -> codegen --feedback full ->
    resmpc.build_c -> load_controller + one step; cmake --install; a C program through find_package(resmpc)
    calling resmpc_control. Prints the time of every stage."""
    cbuild.need_toolchain()
    assert REPO not in tmp_path.parents
    times: dict[str, float] = {}

    def timed(name, cmd, **kw):
        t0 = time.perf_counter()
        p = _run(cmd, **kw)
        times[name] = time.perf_counter() - t0
        return p

    src, wheels = tmp_path / "src", tmp_path / "wheels"
    src.mkdir()
    _tracked_copy(src)
    assert not (src / "build").exists()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "RESMPC_DAQP_DIR", "RESMPC_DAQP_SDIST",
                                                            "VIRTUAL_ENV")}
    timed("pip wheel . --no-deps (isolated build env, DAQP sdist download + sha256)",
          [sys.executable, "-m", "pip", "wheel", "--no-deps", "--disable-pip-version-check", "-w", wheels, src],
          env=env)
    whl = sorted(wheels.glob("resmpc-*.whl"))
    assert len(whl) == 1, whl
    import zipfile
    names = set(zipfile.ZipFile(whl[0]).namelist())
    for rel in ("resmpc/codegen/build.py", "resmpc/errors.py", "resmpc/codegen/c/resmpc.h",
                "resmpc/codegen/cmake_project/CMakeLists.txt", "resmpc/codegen/cmake_project/cmake/df_cg.cmake",
                "resmpc/codegen/cmake_project/cmake/resmpcConfig.cmake.in", "resmpc/codegen/daqp/csrc/src/daqp.c",
                "resmpc/codegen/daqp/csrc/include/daqp.h", "resmpc/codegen/daqp/LICENSE",
                "resmpc/codegen/daqp/DAQP_SOURCE.json", "resmpc/codegen/fmi/resmpc_fmi2.c",
                "resmpc/codegen/cmake_project/cmake/fmu.cmake", "resmpc/codegen/cmake_project/cmake/fmu.map"):
        assert rel in names, rel
    info = json.loads(zipfile.ZipFile(whl[0]).read("resmpc/codegen/daqp/DAQP_SOURCE.json"))
    from resmpc.codegen import build
    assert info["version"] == build.DAQP_VERSION and info["sdist_sha256"] == build.DAQP_SHA256
    # the fresh venv; this venv's site-packages as plain sys.path entries (no .pth of theirs runs: no editable finder)
    venv = tmp_path / "venv"
    timed("python -m venv (fresh, outside the repository)", [sys.executable, "-m", "venv", "--without-pip", venv])
    vpy = venv / "bin" / "python"
    site = Path(_run([vpy, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    ours = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    (site / "zz_test_deps.pth").write_text("\n".join(ours) + "\n")
    timed("pip install --no-deps the wheel", [sys.executable, "-m", "pip", "--python", vpy, "install", "--no-deps",
                                              "--no-index", "--disable-pip-version-check", whl[0]], env=env)
    work = tmp_path / "work"
    work.mkdir()
    (work / "dc_motor.toml").write_text(DC_MOTOR)
    venv_env = dict(env, PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}")
    exe = venv / "bin" / "resmpc"
    assert exe.is_file()
    timed("resmpc offline (2 grid points)", [exe, "offline", "--config", "dc_motor.toml", "--out", "sets",
                                             "--jobs", "1"], cwd=work, env=venv_env)
    timed("resmpc codegen --feedback full", [exe, "codegen", "--sets", "sets/sets.json", "--out", "gen",
                                             "--feedback", "full"], cwd=work, env=venv_env)
    (work / "chain.py").write_text(CHAIN)
    t0 = time.perf_counter()
    out = _run([vpy, "chain.py"], cwd=work, env=venv_env).stdout
    wall = time.perf_counter() - t0
    res = json.loads(next(line for line in out.splitlines() if line.startswith("RESULT "))[7:])
    # the installed package, its own project files and DAQP: nothing from the repository
    for k in ("resmpc", "project", "fixed", "daqp"):
        assert Path(res[k]).resolve().is_relative_to(site.resolve()), (k, res[k])
    assert res["installed"] and res["project"].endswith("codegen/cmake_project")
    assert str(REPO) not in (work / "c" / "CMakeCache.txt").read_text()
    assert res["has_df"] and res["horizons"] == [1, 2, 3], res
    assert res["status"] in ("ok", "fallback") and res["n_t"] >= 1 and abs(res["u"][0]) <= 1.0, res
    times.update(res["times"])
    times["python start-up + imports (chain.py, rest)"] = wall - sum(res["times"].values())
    # a firmware project linked through find_package(resmpc)
    proj = work / "firmware"
    proj.mkdir()
    (proj / "main.c").write_text(CONTROL_MAIN)
    (proj / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.16)\nproject(firmware C)\nfind_package(resmpc 0.1 REQUIRED)\n"
        "if(NOT resmpc_WITH_DF)\n  message(FATAL_ERROR \"resmpc_WITH_DF is not set\")\nendif()\n"
        "add_executable(firmware main.c)\ntarget_link_libraries(firmware PRIVATE resmpc::static)\n")
    timed("find_package consumer: cmake configure + build (the installed build.build_consumer)",
          [vpy, "-c", "import sys; from resmpc.codegen import build; build.build_consumer(*sys.argv[1:])",
           proj, work / "fw_build", work / "prefix"], cwd=work, env=venv_env)
    fw = _run([work / "fw_build" / "firmware"])
    assert "status=RESMPC_OK" in fw.stdout and "has_df=1" in fw.stdout, fw.stdout
    # the README's own "Bring your own plant" commands and script, as written there, with this plant as my.toml
    sh, py = readme_blocks((REPO / "README.md").read_text())
    byo = tmp_path / "byo"
    byo.mkdir()
    (byo / "my.toml").write_text(DC_MOTOR)
    for line in sh:
        timed(f"README: {' '.join(line.split()[:2])} ...", ["bash", "-c", line], cwd=byo, env=venv_env)
    (byo / "readme_script.py").write_text(py)
    timed("README: the Python script (plain, no __main__ guard)", [vpy, "readme_script.py"], cwd=byo, env=venv_env)
    my = byo / "build" / "my"
    sim = json.loads((my / "sim" / "summary.json").read_text())
    assert sim["backend"] == "c" and sim["mode"] == "detector" and sim["horizons"] == [1, 2, 3], sim
    assert json.loads((my / "sim_mpc" / "summary.json").read_text())["controller"] == "mpc"
    assert (my / "experiment" / "REPORT.md").is_file() and (my / "campaign" / "summary.json").is_file()
    assert json.loads((my / "sim_py" / "summary.json").read_text())["backend"] == "c"
    total = sum(times.values())
    lines = [f"  {v:7.1f} s  {k}" for k, v in times.items()]
    print("\ninstall chain (wheel -> fresh venv -> offline -> codegen -> build_c -> step -> install -> "
          f"find_package), {total:.1f} s total; {res['us_per_step']:.0f} us per detector-mode step via ctypes:\n"
          + "\n".join(lines), file=sys.__stdout__)
