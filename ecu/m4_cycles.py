"""Cycles per instruction of a profile's library on a Cortex-M4F, estimated from its instruction mix (not measured).

QEMU counts instructions, not cycles. This estimate weighs every instruction of the library's functions in the
linked image (arm-none-eabi-objdump -d, functions from the library objects) with its cycle count from the
Cortex-M4 Technical Reference Manual (ARM DDI 0439, 3.3.1 "Cortex-M4 instruction set summary") and the FPU's
(7.2.3): data processing, MUL, VFP add/sub/mul/compare/move 1; LDR/STR 2 (1 when pipelined after another load or
store: counted 1.5); LDM/STM/PUSH/POP and VLDM/VSTM/VPUSH/VPOP 1 + registers; taken branch 1 + 1..3 for the
pipeline refill (counted 3, i.e. every branch taken, an upper estimate); SDIV/UDIV 2..12 (7); VDIV.F32 and
VSQRT.F32 14; VCVT 1. It is a static mix (each instruction of the code once), not the executed one, and it
assumes zero-wait-state memory (an STM32F4 at 168 MHz runs its flash with 5 wait states behind the ART
accelerator, which hides most of them for straight-line code). So cycles ~ instructions x CPI is an estimate with
that caveat; instructions / f_clk is the hard lower bound (at least one cycle each).

  .venv/bin/python ecu/m4_cycles.py --profile df_f32 [--out build/ecu]     -> OUT/PROFILE/cycles_estimate.json
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
F_CLK = 168e6


def cycles(mnemonic: str, operands: str) -> float:
    """Cycle count of one Thumb-2 / FPv4 instruction (TRM numbers, see the module docstring)."""
    m = mnemonic.lower().split(".")[0]
    if m in ("vdiv", "vsqrt"):
        return 14.0
    if m in ("sdiv", "udiv"):
        return 7.0
    if m in ("push", "pop", "ldm", "ldmia", "ldmdb", "stm", "stmia", "stmdb", "vpush", "vpop", "vldmia", "vstmia",
             "vldmdb", "vstmdb", "vldm", "vstm"):
        regs = operands[operands.find("{") + 1:operands.find("}")]
        n = 0
        for part in filter(None, (p.strip() for p in regs.split(","))):
            a = re.findall(r"\d+", part)
            n += int(a[1]) - int(a[0]) + 1 if "-" in part and len(a) == 2 else 1
        return 1.0 + max(n, 1)
    if re.match(r"^(ldr|str|vldr|vstr|ldrd|strd|ldrb|strb|ldrh|strh|ldrsb|ldrsh|ldrex|strex)", m):
        return 1.5
    if re.match(r"^(b|bl|blx|bx|cbz|cbnz|tbb|tbh)$", m) or re.match(r"^b(eq|ne|cs|cc|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|hs|lo)$", m):
        return 3.0
    return 1.0


def function_names(objs) -> set[str]:
    names = set()
    for o in objs:
        p = subprocess.run(["arm-none-eabi-nm", "--defined-only", str(o)], capture_output=True, text=True, check=True)
        names |= {ln.split()[-1] for ln in p.stdout.splitlines() if len(ln.split()) == 3 and ln.split()[1] in "tT"}
    return names


def mix(elf: Path, names: set[str]) -> dict:
    """Instruction and cycle totals over the named functions of the ELF (static: each instruction once)."""
    p = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)], capture_output=True,
                       text=True, check=True)
    cur, n, cyc, by = None, 0, 0.0, {}
    for ln in p.stdout.splitlines():
        h = re.match(r"^[0-9a-f]+ <(.+)>:$", ln)
        if h:
            cur = h.group(1) if h.group(1) in names else None
            continue
        if cur is None:
            continue
        t = re.match(r"^\s+[0-9a-f]+:\s+(\S+)\s*(.*)$", ln)
        if not t or t.group(1).startswith("."):
            continue
        c = cycles(t.group(1), t.group(2))
        n += 1
        cyc += c
        k = t.group(1).split(".")[0]
        by[k] = by.get(k, 0) + 1
    return {"instructions": n, "cycles": cyc, "cpi": cyc / n if n else None,
            "top_mnemonics": dict(sorted(by.items(), key=lambda kv: -kv[1])[:15])}


def estimate(out: Path, profile: str) -> dict:
    d = out / profile
    objs = sorted((d / "lib").glob("*.o")) + sorted((d / "daqp").glob("*.o"))
    m = mix(d / "resmpc_ecu.elf", function_names(objs))
    rep = json.loads((d / "replay_report.json").read_text())
    ctl = rep["instructions"]["by_kind"].get("CONTROL", {})
    ms = {k: {"instructions": ctl.get(k), "ms_lower_bound": ctl[k] / F_CLK * 1e3,
              "ms_estimate": ctl[k] * m["cpi"] / F_CLK * 1e3} for k in ("median", "p90", "max") if k in ctl}
    doc = {"profile": profile, "f_clk_hz": F_CLK, "static_mix": m, "resmpc_control": ms,
           "how": __doc__.split("\n\n")[1].replace("\n", " ")}
    (d / "cycles_estimate.json").write_text(json.dumps(doc, indent=1) + "\n")
    return doc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="df_f32")
    ap.add_argument("--out", default=str(REPO / "build" / "ecu"))
    ap.add_argument("--update-report", action="store_true",
                    help="also write it into OUT/PROFILE/replay_report.json and OUT/replay_report.json (what "
                         "ecu_tool.py does after each replay)")
    a = ap.parse_args(argv)
    doc = estimate(Path(a.out), a.profile)
    if a.update_report:
        est = {k: v for k, v in doc.items() if k != "how"}
        for path, keys in ((Path(a.out) / a.profile / "replay_report.json", ()),
                           (Path(a.out) / "replay_report.json", ("profiles", a.profile))):
            if not path.is_file():
                continue
            rep = json.loads(path.read_text())
            node = rep
            for k in keys:
                node = node.get(k, {})
            if keys and not node:
                continue
            node["cycles_estimate"] = est
            path.write_text(json.dumps(rep, indent=1, sort_keys=True, default=float) + "\n")
    print(json.dumps({k: v for k, v in doc.items() if k != "how"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
