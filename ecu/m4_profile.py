"""Where the Cortex-M4F spends its instructions: a sampling profile of the ECU replay (`make ecu-profile`).

    .venv/bin/python ecu/m4_profile.py [--profile df] [--out build/ecu] [--gen generated_c] [--daqp-dir DIR]
                                       [--interval 0.002] [--top 25] [--record I --repeat R]

Needs `make ecu` first (it reuses that run's replay, OUT/P/replay_data.c). The profile's firmware is built
again with -Os -fno-inline into OUT/P/m4prof/ (static helpers keep their own names) and run under
qemu-system-arm with the HMP monitor on a unix socket; the program counter is read every --interval s of
wall time. A sample inside a toolchain routine (libgcc's software double, newlib) is charged to the
function of ours that called it: the link register when it points into our code, else the first Thumb
return address of ours among the top stack words (the routines push lr before using it as a scratch
register). QEMU translates code and models no cycles, so wall-time samples estimate shares of executed
instructions; the run itself is deterministic, the sample times are not.
--record I profiles one stateless record of that replay (a STEP or SOLVE call, index I of OUT/P/replay.json)
executed R times in a row instead (build in OUT/P/m4prof_record/), e.g. the slowest `resmpc_step`.
-> OUT/P/m4_profile.json (m4_profile_record_I.json; per function: samples in its own code, and with the
toolchain routines it called) and a table on stdout.

Our own sampler because Debian's QEMU 7.2 ships no TCG plugins (hotblocks/howvec) and the replay of the DF
profile executes ~10^10 instructions, far too many for -d exec logging.
"""
from __future__ import annotations

import argparse
import bisect
import collections
import json
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ecu_tool as E  # noqa: E402

RAM_START = 0x20000000            # ecu/ecu.ld: flash below, RAM from here (return addresses are in flash)


def text_symbols(elf: Path) -> tuple[list[int], list[str]]:
    """Start addresses (sorted) and names of the ELF's code symbols."""
    out = E.run(["arm-none-eabi-nm", "-n", "--defined-only", elf]).stdout
    syms = sorted((int(a[0], 16), a[-1]) for a in (ln.split() for ln in out.splitlines())
                  if len(a) >= 3 and a[-2] in "tTwW")
    return [a for a, _ in syms], [n for _, n in syms]


def sample(elf: Path, work: Path, interval: float, timeout: float = 900.0) -> list[tuple[int, int, list[int]]]:
    """(pc, lr, top stack words) every `interval` s while the firmware runs under QEMU."""
    sock = work / "monitor.sock"
    sock.unlink(missing_ok=True)
    cmd = E.qemu_command(elf, work / "firmware_output.txt")
    cmd[cmd.index("-monitor") + 1] = f"unix:{sock},server,nowait"
    cmd.append("-S")                  # start stopped: the monitor is connected before the firmware runs, so even a
                                      # run shorter than the sampler's start-up gets its samples
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not sock.exists() and proc.poll() is None and time.monotonic() - t0 < 10:
        time.sleep(0.01)
    samples = []
    try:
        mon = socket.socket(socket.AF_UNIX)
        mon.connect(str(sock))
        mon.settimeout(5)

        def ask(line: str) -> str:
            mon.sendall((line + "\n").encode())
            buf = b""
            while not buf.endswith(b"(qemu) "):
                chunk = mon.recv(65536)
                if not chunk:
                    raise ConnectionResetError
                buf += chunk
            return buf.decode(errors="replace")

        ask("")
        ask("cont")
        while proc.poll() is None and time.monotonic() - t0 < timeout:
            regs = re.search(r"R13=([0-9a-f]{8}) R14=([0-9a-f]{8}) R15=([0-9a-f]{8})", ask("info registers"))
            if regs:
                sp, lr, pc = (int(g, 16) for g in regs.groups())
                words = ask(f"x /12wx 0x{sp:08x}").split("\n", 1)[-1]
                stack = [int(w, 16) for w in re.findall(r"0x([0-9a-f]{8})(?!:)", words)]
                samples.append((pc, lr, stack))
            time.sleep(interval)
    except (ConnectionResetError, BrokenPipeError, socket.timeout, OSError):
        pass                          # QEMU exits when the firmware ends: the monitor goes away
    finally:
        proc.wait(timeout=timeout)
    return samples


def attribute(samples, addrs: list[int], names: list[str], ours: set[str], handlers: set[str]) -> dict:
    """Self and with-toolchain-routine sample counts per function of ours; toolchain routine counts.
    handlers (the fault/reset handlers at the lowest addresses) are never callers: a small odd integer
    on the stack would land there."""
    def fn(a: int) -> str | None:
        i = bisect.bisect_right(addrs, a & ~1) - 1
        return names[i] if i >= 0 else None

    def caller(lr: int, stack: list[int]) -> str:
        for a in [lr, *stack]:
            if a & 1 and a < RAM_START and fn(a) in ours and fn(a) not in handlers:
                return fn(a)
        return "(unattributed)"

    own, incl, lib = collections.Counter(), collections.Counter(), collections.Counter()
    for pc, lr, stack in samples:
        f = fn(pc) or "(unknown)"
        if f in ours:
            own[f] += 1
            incl[f] += 1
        else:
            lib[f] += 1
            incl[caller(lr, stack)] += 1
    return {"own": own, "incl": incl, "lib": lib}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default=E.DEFAULT_PROFILE, choices=sorted(E.PROFILES))
    ap.add_argument("--out", type=Path, default=E.REPO / "build" / "ecu")
    ap.add_argument("--gen", type=Path, default=E.REPO / "generated_c")
    ap.add_argument("--daqp-dir", type=Path, default=None)
    ap.add_argument("--interval", type=float, default=0.002, help="wall seconds between samples")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--record", type=int, default=None, help="profile this STEP/SOLVE record of the replay alone")
    ap.add_argument("--repeat", type=int, default=100, help="times the --record call is executed")
    a = ap.parse_args(argv)
    out = a.out / a.profile
    replay_c = out / "replay_data.c"
    if not replay_c.exists():
        print(f"m4_profile: {replay_c} missing: run `make ecu` first", file=sys.stderr)
        return 2
    work = out / ("m4prof" if a.record is None else "m4prof_record")
    work.mkdir(parents=True, exist_ok=True)
    if a.record is not None:
        records = json.loads((out / "replay.json").read_text())["records"]
        if not 0 <= a.record < len(records) or records[a.record]["kind"] not in ("STEP", "SOLVE"):
            print(f"m4_profile: --record {a.record} is not a STEP or SOLVE record of {out / 'replay.json'} "
                  f"({len(records)} records)", file=sys.stderr)
            return 2
        fingerprint = re.search(r'ecu_replay_fingerprint\[65\] = "([0-9a-f]{64})"', replay_c.read_text()).group(1)
        replay_c = work / "replay_data.c"
        E.write_replay_c([records[a.record]] * max(1, a.repeat), E.record_kinds(), fingerprint, replay_c)
    daqp = E.daqp_dir(a.gen, a.daqp_dir) if E.PROFILES[a.profile]["with_ff"] or E.PROFILES[a.profile]["with_df"] else None
    budget = E.profile_budget(a.profile)            # the controllers of `make ecu`'s replay had this budget
    E.run(["make", "-C", E.ECU_DIR, "-j2", f"PROFILE={a.profile}", f"GEN={a.gen.resolve()}", f"BUILD={work.resolve()}",
           f"REPLAY={replay_c.resolve()}", "OPT=-Os -fno-inline", *([f"DAQP={daqp}"] if daqp else []),
           f"BUDGET_ROUNDS={budget[0]}", f"BUDGET_WORK={budget[1]}", "all"])
    elf = work / "resmpc_ecu.elf"
    ours = E.nm_defined(sorted(work.glob("*/*.o")))
    addrs, names = text_symbols(elf)
    samples = sample(elf, work, a.interval)
    if not samples:
        print("m4_profile: no samples (did QEMU start?)", file=sys.stderr)
        return 1
    r = attribute(samples, addrs, names, ours, E.nm_defined([work / "fw" / "startup.o"]))
    n = len(samples)
    rows = [{"function": f, "own": r["own"][f] / n, "with_toolchain_routines": k / n} for f, k in r["incl"].most_common()]
    report = {"profile": a.profile, "record": a.record, "repeat": a.repeat if a.record is not None else None,
              "samples": n, "interval_s": a.interval, "build": "-Os -fno-inline",
              "toolchain_routine_share": sum(r["lib"].values()) / n,
              "toolchain_routines": {f: k / n for f, k in r["lib"].most_common()}, "functions": rows}
    dest = out / ("m4_profile.json" if a.record is None else f"m4_profile_record_{a.record}.json")
    dest.write_text(json.dumps(report, indent=1) + "\n")
    what = "the replay" if a.record is None else f"record {a.record} x {a.repeat}"
    print(f"m4_profile[{a.profile}]: {what}: {n} samples; {100 * report['toolchain_routine_share']:.1f} % in "
          f"toolchain routines (software double, libm); -> {dest}")
    print(f"  {'with routines':>13} {'own code':>9}  function")
    for row in rows[:a.top]:
        print(f"  {100 * row['with_toolchain_routines']:12.1f}% {100 * row['own']:8.1f}%  {row['function']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
