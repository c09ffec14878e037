"""ECU build and emulated run (issue 6): ecu/ecu_tool.py end to end in a temporary directory.

The ECU profiles ff (N_t = 1 clip + the fixed-feedback horizons N_t = 2..N on DAQP, RESMPC_WITH_DF=0
RESMPC_WITH_FF=1) and n1 (N_t = 1 only) -- and the firmware in ecu/ are
cross-compiled for a Cortex-M4F (arm-none-eabi-gcc), run under qemu-system-arm (mps2-an386,
semihosting, -icount), and every output of every recorded call is compared with the same profile
built for the host (CMake RESMPC_WITH_DF=OFF, RESMPC_WITH_FF=ON/OFF), recorded from that host
library. A machine without the cross toolchain, QEMU or DAQP's sources (`make daqp`) fails these
tests (never a silent skip): `make setup` provides them. The ARM compile of the DF horizons (part
of `make ecu`, ~1 min) is left out here (with_df=False) to keep this file ~25 s; so is the default profile df
(the same firmware and tool with the DF horizons, ~2 min of QEMU replay): `make ecu` runs it (docs/ECU.md).
"""
from __future__ import annotations

import importlib.util
import json
import re
import subprocess
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ecu, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]


def _load_tool():
    spec = importlib.util.spec_from_file_location("ecu_tool", REPO / "ecu" / "ecu_tool.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ecu_tool = _load_tool()


def need_tools() -> None:
    miss = ecu_tool.missing_tools()
    if miss:
        pytest.fail(f"{', '.join(miss)} not available: run `make setup` (installs gcc-arm-none-eabi, "
                    "libnewlib-arm-none-eabi, qemu-system-arm, cmake); the ECU tests never skip")


def need_daqp() -> Path:
    try:
        return ecu_tool.daqp_dir(REPO / "generated_c")
    except RuntimeError as e:
        pytest.fail(f"{e} -- the ECU tests never skip")


def _committed_fingerprint() -> str:
    text = (REPO / "generated_c" / "resmpc_data.c").read_text()
    return re.search(r'resmpc_sets_fingerprint\[65\] = "([0-9a-f]{64})"', text).group(1)


@pytest.fixture(scope="module")
def ecu_sets(request) -> Path:
    """build/acc/sets.json when generated_c/ was generated from it, else the session's ACC sets."""
    from resmpc.offline.fingerprint import sets_fingerprint
    from resmpc.offline.artifact import load_sets
    p = REPO / "build" / "acc" / "sets.json"
    if p.exists():
        try:
            if sets_fingerprint(load_sets(p)) == _committed_fingerprint():
                return p
        except Exception:        # an unreadable / old-schema file: fall back to a fresh offline run
            pass
    return request.getfixturevalue("acc_sets_path")


PROFILES = ("ff", "n1")


@pytest.fixture(scope="module")
def ecu_all(ecu_sets, tmp_path_factory):
    """Both profiles (ff first, the ECU profile) in one run_all; (combined report, OUT)."""
    need_tools()
    need_daqp()
    work = tmp_path_factory.mktemp("ecu")
    out = work / "ecu"
    try:
        rep = ecu_tool.run_all(ecu_sets, REPO / "generated_c", out, work / "ecu_host", runs=2, seed=0,
                               profile="ff", with_df=False, jobs=2)
    except RuntimeError as e:
        pytest.fail(f"ECU build/run failed: {e}")
    return rep, out


@pytest.fixture(params=PROFILES)
def ecu_run(request, ecu_all):
    """(that profile's report, OUT/<profile>, profile)."""
    rep, out = ecu_all
    p = request.param
    assert p in rep["profiles"], rep["profiles_run"]
    return rep["profiles"][p], out / p, p


def test_cross_toolchain_and_qemu_present():
    need_tools()
    p = subprocess.run(["qemu-system-arm", "-M", "help"], capture_output=True, text=True, timeout=30)
    assert ecu_tool.QEMU_MACHINE in p.stdout, f"qemu-system-arm has no {ecu_tool.QEMU_MACHINE} machine"


def test_daqp_sources_present_or_loud_error(tmp_path):
    d = need_daqp()
    assert (d / "csrc" / "src" / "daqp.c").exists()
    with pytest.raises(RuntimeError, match="make daqp"):
        ecu_tool.daqp_dir(REPO / "generated_c", tmp_path / "no_daqp")
    # the cross build refuses profile ff without DAQP, and an unknown profile
    for args, word in ((["PROFILE=ff", f"DAQP={tmp_path / 'no_daqp'}"], "make daqp"), (["PROFILE=xx"], "PROFILE")):
        p = subprocess.run(["make", "-n", "-C", REPO / "ecu", f"BUILD={tmp_path / 'b'}", *args, "lib"],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode != 0 and word in p.stderr, (args, p.stderr)


def test_combined_report(ecu_all):
    rep, out = ecu_all
    assert rep["ecu_profile"] == "ff" and rep["profiles_run"] == ["ff", "n1"]
    assert rep["ok"], rep["problems"]
    assert json.loads((out / "replay_report.json").read_text())["ok"] is True


def test_firmware_matches_host_library(ecu_run):
    rep, _, prof = ecu_run
    assert rep["profile"] == prof
    fw, cmp = rep["firmware"], rep["comparison"]
    assert fw["qemu_exit"] == 0 and fw["harness_errors"] == [], fw
    assert fw["end"] == {"records": rep["records"], "errors": 0}, fw["end"]
    assert fw["fingerprint"] == rep["library_fingerprint"]
    assert rep["closed_loop_records"] >= 400 and rep["edge_records"] >= 200, rep["by_kind"]
    assert {"STEP", "SOLVE"} <= set(rep["by_kind"])
    if ecu_tool.has_control(REPO / "generated_c"):
        assert {"CONTROL_INIT", "CONTROL"} <= set(rep["by_kind"]), "resmpc_control exists but was not replayed"
    # every integer field (return value, status, n_t, q, status_h, flags, state) equal, doubles within 1e-9
    assert cmp["mismatches"] == 0, cmp["first_mismatches"]
    assert all(k["mismatched_records"] == 0 for k in cmp["per_kind"].values()), cmp["per_kind"]
    assert cmp["max_abs_du"] <= ecu_tool.DU_TARGET, cmp["max_abs_du"]
    # the rebuilt calls are the closed loops' calls: the host replay gives the commanded inputs exactly
    assert rep["loop_consistency"]["checked_steps"] >= 400
    assert rep["loop_consistency"]["max_abs_du_vs_trace"] == 0.0
    # the firmware was built with the profile's switches: D line has_df, has_ff, default feedback
    assert fw["dims"][4:7] == ([0, 1, 2] if prof == "ff" else [0, 0, 0]), fw["dims"]
    if prof == "ff":
        # DAQP really ran on the target: horizons N_t >= 2 solved (OK) and chosen in the closed loops
        assert rep["horizons"] == [1, 2, 3, 4, 5]
        assert rep["status_n_t_ge_2"].get("0", 0) >= 500, rep["status_n_t_ge_2"]
        assert sum(v for k, v in rep["chosen_n_t"].items() if int(k) >= 2) >= 50, rep["chosen_n_t"]
    else:
        assert rep["horizons"] == [1] and set(rep["chosen_n_t"]) <= {"0", "1"}, rep["chosen_n_t"]
    assert rep["ok"], rep["problems"]


def test_edge_inputs_reach_every_validation_path(ecu_run):
    _, out, prof = ecu_run
    d = json.loads((out / "replay.json").read_text())
    rets = {(r["kind"], h["ret"][0]) for r, h in zip(d["records"], d["host"])}
    for st in (0, 2, 3, 4, 5):                   # OK, FALLBACK, NONFINITE, OUTSIDE_X, BAD_Q
        assert ("STEP", st) in rets, (st, sorted(rets))
    for st in (0, 1, 5, 6):                      # OK, INFEASIBLE, BAD_Q, BAD_HORIZON
        assert ("SOLVE", st) in rets, (st, sorted(rets))
    hi = {h["ret"][0] for r, h in zip(d["records"], d["host"]) if r["kind"] == "SOLVE" and 2 <= r["i1"] <= 5}
    assert hi == ({0, 1} if prof == "ff" else {6}), hi     # FF solved / infeasible; n1: BAD_HORIZON
    if ecu_tool.has_control(REPO / "generated_c"):
        assert ("CONTROL", 10) in rets and ("CONTROL", 11) in rets, sorted(rets)   # ERR_ARG, ERR_STATE


def test_size_report_and_budget(ecu_run):
    _, pout, prof = ecu_run
    s = json.loads((pout.parent / "size.json").read_text())
    assert {"target", "limits", "units", "ecu_profile", "ecu_profile_name", "profiles", "with_df"} <= set(s)
    assert s["ecu_profile_name"] == "ff" and s["ecu_profile"] == s["profiles"]["ff"]
    ep = s["profiles"][prof]
    ours = ["resmpc_data.o", "resmpc_clip.o", "resmpc_step.o"] + (["resmpc_ff.o"] if prof == "ff" else [])
    third = ["auxiliary.o", "daqp.o", "factorization.o"] if prof == "ff" else []
    assert sorted(k for k in ep["objects"] if k.startswith("daqp/")) == ["daqp/" + n for n in third]
    for name in ["lib/" + n for n in ours] + ["daqp/" + n for n in third]:
        assert {"text", "data", "bss", "flash", "ram"} <= set(ep["objects"][name]), name
    assert {"text", "data", "bss", "flash", "ram"} <= set(ep["total"])
    if prof == "n1":
        assert ep["total"]["ram"] == 0, "the library itself must need no RAM (const tables, caller-owned state)"
    else:
        # the only RAM: resmpc_ff.c's static DAQP workspace (.bss); DAQP's own objects have none
        ff = ep["objects"]["lib/resmpc_ff.o"]
        assert ep["total"]["ram"] == ff["bss"] == ff["ram"] and 0 < ff["bss"] <= 4096, ff
        assert ep["total_daqp"]["ram"] == 0 and 0 < ep["total_daqp"]["flash"] <= 32 * 1024, ep["total_daqp"]
        assert ep["image"]["flash"] > s["profiles"]["n1"]["image"]["flash"]
    img = ep["image"]
    assert img["flash"] <= s["limits"]["flash"] == 1024 * 1024, img["flash"]
    assert img["ram"] <= s["limits"]["ram"] == 64 * 1024, img["ram"]
    assert ep["meets_targets"] is True
    assert img["linker_memory_usage"]["FLASH"] == img["flash"] and img["linker_memory_usage"]["RAM"] == img["ram"]
    assert 0 < img["stack_peak_measured"] < img["stack_reserved"]
    assert {"STEP", "SOLVE"} <= set(img["stack_peak_by_kind"])
    assert max(img["stack_peak_by_kind"].values()) == img["stack_peak_measured"]
    assert "measured" in s["with_df"]


def test_instruction_counts(ecu_run):
    rep, _, prof = ecu_run
    ins = rep["instructions"]
    assert ins["measured"] is True
    assert abs(ins["instructions_per_tick"] - 40.0) < 1.0, ins["instructions_per_tick"]   # -icount shift=0, 25 MHz
    st = ins["closed_loop_by_kind"]["STEP"]
    assert st["n"] >= 400 and 0 < st["median"] <= st["max"] < 2 ** 24 * 40, st


def test_no_heap_no_stdio_in_the_cross_compiled_library(ecu_run):
    _, out, prof = ecu_run
    lib = sorted((out / "lib").glob("*.o")) + sorted((out / "daqp").glob("*.o"))
    assert {p.name for p in lib} >= {"resmpc_data.o", "resmpc_clip.o", "resmpc_step.o"}
    if prof == "ff":
        assert {p.name for p in lib} >= {"resmpc_ff.o", "daqp.o", "auxiliary.o", "factorization.o"}
    chk = ecu_tool.symbol_check(lib, out / "resmpc_ecu.elf")
    assert chk["forbidden"] == {}, chk["forbidden"]
    assert chk["unexpected"] == {}, chk["unexpected"]           # only libgcc, memcpy/memset, sqrt besides its own
    assert chk["elf_forbidden_defined"] == [], chk["elf_forbidden_defined"]
    # the harness may print (semihosting) but not allocate, and uses no stdio either
    fw = ecu_tool.nm_undefined(sorted((out / "fw").glob("*.o")))
    heap = {"malloc", "calloc", "realloc", "free", "_sbrk", "printf", "puts", "fwrite"}
    assert not {o: sorted(set(u) & heap) for o, u in fw.items() if set(u) & heap}


def test_make_ecu_target_runs_the_tool():
    p = subprocess.run(["make", "-n", "ecu", "ECU_OUT=/tmp/x", "ECU_HOST=/tmp/y"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert "ecu/ecu_tool.py all" in p.stdout and "--out /tmp/x" in p.stdout, p.stdout
    assert "--profile df" in p.stdout and "--daqp-dir build/daqp_sdist/daqp-" in p.stdout, p.stdout


def _load_profiler():
    spec = importlib.util.spec_from_file_location("m4_profile", REPO / "ecu" / "m4_profile.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_profiler_charges_toolchain_routines_to_their_caller():
    prof = _load_profiler()
    addrs, names = [0x40, 0x100, 0x200, 0x300], ["fault_report", "df_row", "daqp_ldp", "__aeabi_dadd"]
    ours, handlers = {"fault_report", "df_row", "daqp_ldp"}, {"fault_report"}
    samples = [(0x110, 0, []),                          # own code of df_row
               (0x310, 0x205, []),                      # dadd, lr into daqp_ldp
               (0x310, 0x311, [0x41, 0x20001000, 0x103]),   # lr is the routine's own scratch: first caller on the stack
               (0x310, 0x0, [0x7, 0x12])]               # nothing of ours: unattributed
    r = prof.attribute(samples, addrs, names, ours, handlers)
    assert r["own"] == {"df_row": 1}
    assert r["incl"] == {"df_row": 2, "daqp_ldp": 1, "(unattributed)": 1}
    assert r["lib"] == {"__aeabi_dadd": 3}


def test_profiler_on_the_replay(ecu_all):
    """make ecu-profile's tool on profile ff of this run: samples, shares that add up, our functions named."""
    _, out = ecu_all
    prof = _load_profiler()
    assert prof.main(["--profile", "ff", "--out", str(out), "--daqp-dir", str(need_daqp()), "--interval", "0.002"]) == 0
    rep = json.loads((out / "ff" / "m4_profile.json").read_text())
    assert rep["samples"] >= 100, rep["samples"]
    assert 0.0 < rep["toolchain_routine_share"] < 1.0
    fns = {f["function"]: f for f in rep["functions"]}
    assert abs(sum(f["with_toolchain_routines"] for f in rep["functions"]) - 1.0) < 1e-9
    assert abs(sum(f["own"] for f in rep["functions"]) + rep["toolchain_routine_share"] - 1.0) < 1e-9
    assert fns.get("(unattributed)", {"with_toolchain_routines": 0.0})["with_toolchain_routines"] < 0.2, fns
    # the clip's work is in its helpers since the split (resmpc_clip_solve itself is a few instructions)
    assert any(f.startswith("daqp_") for f in fns) and {"resmpc_clip_solve", "clip_interval"} & set(fns), sorted(fns)[:20]
    assert "fault_report" not in fns
    # one stateless record repeated: the slowest STEP of the replay; a record that is not one is refused
    records = json.loads((out / "ff" / "replay.json").read_text())["records"]
    rep_ff = json.loads((out / "ff" / "replay_report.json").read_text())
    steps = [i for i, r in enumerate(records) if r["kind"] == "STEP"]
    assert steps and rep_ff["ok"]
    i = steps[len(steps) // 2]
    assert prof.main(["--profile", "ff", "--out", str(out), "--record", str(i), "--repeat", "2000"]) == 0
    one = json.loads((out / "ff" / f"m4_profile_record_{i}.json").read_text())
    assert one["record"] == i and one["repeat"] == 2000 and one["samples"] > 0
    init = next(i for i, r in enumerate(records) if r["kind"] == "CONTROL_INIT")
    assert prof.main(["--profile", "ff", "--out", str(out), "--record", str(init)]) == 2
    assert prof.main(["--profile", "ff", "--out", str(out), "--record", str(len(records))]) == 2
