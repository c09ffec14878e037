"""gcov line coverage of the fixed C (codegen/c/*.c) -> build/coverage/coverage.json, coverage.md.

    python tools/coverage.py [--gen generated_c] [--out build/coverage] [--sets build/acc/sets.json]

Three instrumented builds (--coverage -O0), each driven by ctest (tests/c: the validation paths, the
mock-DF dispatch, the detector regressions) and then from Python through the same libresmpc.so:
  ecu  ACC, RESMPC_WITH_DF=OFF, RESMPC_WITH_FF=ON (the ECU profile): `resmpc faults` (sensor spikes, frozen
       and NaN sensors, over-certified attack, blind detector, restarts, corrupted state) and a
       detector-mode `resmpc simulate` closed loop on the fixed-feedback horizons;
  df   ACC with the disturbance-feedback horizons: a detector-mode closed loop on them (resmpc_df.c);
  m2   configs/two_tank.toml (two inputs): a closed loop through the vertex QP (resmpc_vqp.c) and DF.
gcov then reports executed / executable lines per fixed source; a source in several builds counts with
its best-covered build (a lower bound of the union).
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

from resmpc.codegen import build
from resmpc.errors import BuildError

ROOT = Path(__file__).resolve().parents[1]
FIXED = ROOT / "codegen" / "c"


def run(cmd, **kw) -> subprocess.CompletedProcess:
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return p


def gcov_lines(bdir: Path) -> dict:
    """{source name: (executed, executable)} of the fixed C objects of the static library's target."""
    out = {}
    for gcda in sorted(bdir.rglob("*.gcda")):
        if "resmpc_shared.dir" not in str(gcda) and "resmpc_static.dir" not in str(gcda):
            continue
        src = gcda.name.replace(".gcda", "")
        src = src[:-2] if src.endswith(".o") else src
        if not (FIXED / src).is_file():
            continue
        obj = gcda.with_name(gcda.name[:-len(".gcda")] + ".o")     # CMake names objects <source>.c.o
        p = run(["gcov", "-n", "-o", obj, FIXED / src], cwd=bdir)
        m = re.search(r"File '[^']*" + re.escape(src) + r"'\s*\nLines executed:([\d.]+)% of (\d+)", p.stdout)
        if m:
            total = int(m.group(2))
            done = round(float(m.group(1)) * total / 100.0)
            e, t = out.get(src, (0, total))
            out[src] = (max(e, done), total)     # shared + static objects: the better-covered one counts
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gen", type=Path, default=ROOT / "generated_c")
    ap.add_argument("--sets", type=Path, default=ROOT / "build" / "acc" / "sets.json")
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "coverage")
    ap.add_argument("--daqp-dir", type=Path, default=ROOT / "build" / "daqp_sdist" / "daqp-0.11.0")
    a = ap.parse_args(argv)
    py = [sys.executable, "-m", "resmpc.runtime.cli"]
    acc_cfg, tt_cfg = ROOT / "configs" / "acc.toml", ROOT / "configs" / "two_tank.toml"
    tt_sets = a.out / "two_tank" / "sets.json"
    run([*py, "offline", "--config", tt_cfg, "--out", tt_sets.parent, "--jobs", "1"])
    run([*py, "codegen", "--sets", tt_sets, "--out", a.out / "gen_two_tank", "--feedback", "full,fixed", "--quiet"])

    def closed_loop(cfg, sets, lib, out, feedback, scenario="stress"):
        run([*py, "simulate", "--config", cfg, "--sets", sets, "--controller", "resilient", "--scenario", scenario,
             "--runs", "2", "--seed", "0", "--t-final", "6", "--backend", "c", "--lib", lib, "--mode", "detector",
             "--feedback", feedback, "--out", out, "--quiet"])

    files: dict = {}
    for name, gen, with_df, drive in (
            ("ecu", a.gen, "OFF", lambda lib: (
                run([*py, "faults", "--config", acc_cfg, "--sets", a.sets, "--out", a.out / "faults", "--lib", lib,
                     "--t-final", "8"]),
                closed_loop(acc_cfg, a.sets, lib, a.out / "sim", "fixed"))),
            ("df", a.gen, "ON", lambda lib: closed_loop(acc_cfg, a.sets, lib, a.out / "sim_df", "full")),
            ("m2", a.out / "gen_two_tank", "ON", lambda lib: closed_loop(tt_cfg, tt_sets, lib, a.out / "sim_m2", "full"))):
        bdir = a.out / f"build_{name}"
        for g in bdir.rglob("*.gcda"):
            g.unlink()
        try:                                  # DF as with_df, FF ON, the C unit tests (ctest below)
            build.build(gen, bdir, feedback=("full", "fixed") if with_df == "ON" else ("fixed",), jobs=2,
                        build_type="Debug", tests=True, daqp_dir=a.daqp_dir,
                        cmake_args=["-DCMAKE_C_FLAGS=--coverage -O0"])
        except BuildError as e:
            raise SystemExit(str(e)) from None
        run(["ctest", "--output-on-failure"], cwd=bdir)
        drive(bdir / "libresmpc.so")
        for src, (e, t) in gcov_lines(bdir).items():
            e0, t0 = files.get(src, (0, t))
            files[src] = (e, t) if e / max(t, 1) >= e0 / max(t0, 1) else (e0, t0)
    done, total = sum(e for e, _ in files.values()), sum(t for _, t in files.values())
    doc = {"drivers": ["ctest (tests/c) in every build", "ecu: resmpc faults --lib + detector closed loop (fixed)",
                       "df: detector closed loop on the DF horizons (ACC)",
                       "m2: detector closed loop, two_tank (vertex QP + DF)"],
           "build": "ecu: DF OFF, FF ON; df: DF ON, FF ON; m2: two_tank, DF ON, FF ON; all --coverage -O0",
           "files": {k: {"lines_executed": e, "lines": t, "percent": round(100.0 * e / t, 2) if t else None}
                     for k, (e, t) in sorted(files.items())},
           "total": {"lines_executed": done, "lines": total, "percent": round(100.0 * done / total, 2) if total else None}}
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "coverage.json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    md = ["# gcov line coverage of the fixed C (codegen/c)", "", f"Drivers: {'; '.join(doc['drivers'])}.", "",
          "| file | lines executed | lines | % |", "|---|---|---|---|"]
    md += [f"| {k} | {v['lines_executed']} | {v['lines']} | {v['percent']} |" for k, v in doc["files"].items()]
    md += [f"| total | {done} | {total} | {doc['total']['percent']} |", ""]
    (a.out / "coverage.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
