"""libFuzzer campaign for the generated C controller (`make fuzz` -> build/fuzz/fuzz.json).

    python tests/fuzz/fuzz.py [--targets ecu control n1 df] [--seconds 600 | --runs N] [--seed 1] [--out build/fuzz] [--fresh]

Targets (the harness tests/fuzz/fuzz_resmpc.c built three ways, plus tests/fuzz/fuzz_control.c):
  ecu      the default ECU profile "ff" (RESMPC_WITH_DF=0, RESMPC_WITH_FF=1): the generated sources of
           RESMPC_SOURCES in CMakeLists.txt + resmpc_ff.c + DAQP's csrc (build/daqp_sdist, `make daqp`)
  n1       the ECU profile "n1" (RESMPC_WITH_DF=0, RESMPC_WITH_FF=0): N_t = 1 (clip) only
  control  the ff profile with fuzz_control.c: resmpc_control episodes (Kalman-filter state corrupted
           between steps, never initialised, NaN/Inf/spike/frozen/dropout sub-step data), resmpc_select
  df       the host library's configuration (RESMPC_WITH_DF=1, RESMPC_WITH_FF=1): also the DF
           constraint-generation solver codegen/c/resmpc_df.c on generated_c/resmpc_df_data.c (as
           cmake/df_ref.cmake), on the same DAQP core
  control_df  fuzz_control.c in the df configuration: resmpc_control with the DF horizons and their warm
           cut pools (the state corrupted between periods as for control)
Our sources, the harness and DAQP are compiled with clang -O2 -g -fsanitize=fuzzer-no-link,address,undefined
-fno-sanitize-recover=all (ours also with -std=c99 -pedantic -Wall -Wextra -Werror; the numeric cores
resmpc_df.c, resmpc_ff.c and DAQP without compare tracing, -fno-sanitize-coverage=trace-cmp); linked with
-fsanitize=fuzzer,address,undefined: any ASan/UBSan report or harness assertion aborts.

The seed corpus is generated at run time (`write_seeds`, seeded, deterministic) into OUT/<target>/seeds;
new units go to OUT/<target>/corpus (kept across runs; --fresh empties it), crash inputs to
OUT/<target>/crashes/, the libFuzzer log to OUT/<target>/fuzz.log. OUT/fuzz.json gets one entry per
target run (entries of targets not run this time are kept). Exit code 1 when any run found a crash.
One libFuzzer process (no -jobs/-workers): the machine has two cores shared with other work.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import hashlib
import json
import os
import random
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
GEN = ROOT / "generated_c"
FIXED = ROOT / "codegen" / "c"        # the fixed C, compiled against GEN's generated data
HARNESSES = {"ecu": "fuzz_resmpc.c", "n1": "fuzz_resmpc.c", "df": "fuzz_resmpc.c", "control": "fuzz_control.c",
             "control_df": "fuzz_control.c"}
MAX_LENS = {"ecu": 64, "n1": 64, "df": 64, "control": 2048, "control_df": 2048}   # flags + q + n_t + NX * 9 + kind = 41 bytes
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
CFLAGS = ["-g", "-fno-omit-frame-pointer", *SANITIZE]
COVERAGE = ["-O2", "-fsanitize=fuzzer-no-link"]      # libFuzzer's guidance; -O2: 933 vs 690 exec/s (DF, 60 s)
# The numeric cores (resmpc_df.c, resmpc_ff.c, DAQP) keep edge counters but not compare tracing: their integer
# compares are loop bounds and counters over computed values, which libFuzzer's compare operands cannot steer,
# and tracing them made the DF target 5x slower (600 corpus units replayed in 5.4 s against 1.1 s, same coverage).
NUMERIC = COVERAGE + ["-fno-sanitize-coverage=trace-cmp"]
LDFLAGS = ["-fsanitize=fuzzer", *SANITIZE]
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
CC = "clang"
FZ_N_SPECIAL = 32     # tests/fuzz/fuzz_input.h


class FuzzError(RuntimeError):
    """Toolchain or input missing: the caller reports it (pytest.fail, exit code 2)."""


def toolchain_problem() -> str | None:
    """None when clang links a -fsanitize=fuzzer,address,undefined program, else what is missing."""
    if shutil.which(CC) is None:
        return f"{CC} not found: install clang (Debian: clang) -- tools/setup_system.sh does"
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "t.c"
        src.write_text("#include <stdint.h>\n#include <stddef.h>\n"
                       "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\n"
                       "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n")
        p = subprocess.run([CC, *CFLAGS, *COVERAGE, *LDFLAGS, str(src), "-o", str(Path(d) / "t")],
                           capture_output=True, text=True)
        if p.returncode != 0:
            return ("clang cannot link a libFuzzer + ASan + UBSan program (the compiler-rt runtimes, "
                    "Debian: libclang-rt-14-dev, are missing?):\n" + p.stderr[-2000:])
    return None


def header_int(name: str) -> int:
    m = re.search(rf"#define {name} (\d+)", (GEN / "resmpc_config.h").read_text())
    if not m:
        raise FuzzError(f"{GEN / 'resmpc_config.h'}: no #define {name}")
    return int(m.group(1))


# --------------------------------------------------------------------------- build


def library_sources() -> list[Path]:
    """The sources of the library without the optional solver modules: the list RESMPC_SOURCES of
    CMakeLists.txt (generated resmpc_data.c; fixed resmpc_clip.c, resmpc_step.c, resmpc_control.c, resmpc_detector.c, ...)."""
    m = re.search(r"set\(RESMPC_SOURCES(.*?)\)", (ROOT / "CMakeLists.txt").read_text(), re.S)
    dirs = {"RESMPC_GENERATED_DIR": GEN, "RESMPC_FIXED_DIR": FIXED}
    found = re.findall(r"\$\{(RESMPC_GENERATED_DIR|RESMPC_FIXED_DIR)\}/([\w.]+\.c)", m.group(1)) if m else []
    if not found:
        raise FuzzError("CMakeLists.txt: no set(RESMPC_SOURCES ...) list of sources")
    return [dirs[d] / f for d, f in found]


def daqp_dir() -> Path | None:
    """DAQP's unpacked sdist (`make daqp`) for the fixed-feedback horizons, None without resmpc_ff.c."""
    manifest = GEN / "resmpc_ff_manifest.json"
    if not (GEN / "resmpc_ff_data.c").exists() or not manifest.exists():
        return None
    version = json.loads(manifest.read_text()).get("daqp_version", "0.11.0")
    d = ROOT / "build" / "daqp_sdist" / f"daqp-{version}" / "csrc"
    if not (d / "src" / "daqp.c").exists():
        raise FuzzError(f"DAQP {version}'s C sources are not in {d}: run `make daqp` (part of `make setup`)")
    return d


def ff_sources() -> tuple[list[tuple[Path, list[str]]], list[str]]:
    """resmpc_ff.c (ours, strict) + DAQP's sources (third party, sanitized and coverage-instrumented:
    its active-set loop is microseconds, so libFuzzer may steer through it), and -D/-I flags."""
    d = daqp_dir()
    if d is None:
        return [], ["-DRESMPC_WITH_FF=0"]
    srcs = [(FIXED / "resmpc_ff.c", NUMERIC + STRICT), (GEN / "resmpc_ff_data.c", COVERAGE + STRICT)]
    srcs += [(f, NUMERIC + ["-std=gnu99", "-w"]) for f in sorted((d / "src").glob("*.c"))]
    return srcs, ["-DRESMPC_WITH_FF=1", "-isystem", str(d / "include")]


def sources(target: str, out: Path) -> tuple[list[tuple[Path, list[str]]], list[str]]:
    """[(source, per-file flags)], common include/define flags."""
    ours = library_sources()
    harness = HERE / HARNESSES[target]
    if target == "n1":                              # clip only: ECU profile n1
        srcs = [(f, COVERAGE + STRICT) for f in ours + [harness]]
        return srcs, ["-I", str(GEN), "-I", str(FIXED), "-DRESMPC_WITH_DF=0", "-DRESMPC_WITH_FF=0"]
    ff, ff_flags = ff_sources()
    if target in ("ecu", "control"):                # the default ECU profile: clip + fixed feedback (DAQP)
        srcs = [(f, COVERAGE + STRICT) for f in ours + [harness]] + ff
        return srcs, ["-I", str(GEN), "-I", str(FIXED), "-DRESMPC_WITH_DF=0", *ff_flags]
    if target not in ("df", "control_df"):
        raise FuzzError(f"unknown target {target!r} ({', '.join(sorted(HARNESSES))})")
    if not (GEN / "resmpc_df_data.c").exists():
        raise FuzzError(f"{GEN / 'resmpc_df_data.c'} missing: the DF target needs `make codegen` (WITH_DF=1)")
    if not ff:
        raise FuzzError("the DF target needs DAQP's C sources (`make daqp`) and resmpc_ff.c (`make codegen`)")
    srcs = [(f, COVERAGE + STRICT) for f in ours + [GEN / "resmpc_df_data.c", harness]]
    srcs.append((FIXED / "resmpc_df.c", NUMERIC + STRICT))
    srcs += ff                                      # the host library's configuration: DF + FF (DAQP's core)
    return srcs, ["-I", str(GEN), "-I", str(FIXED), "-DRESMPC_WITH_DF=1", *ff_flags]


def build(target: str, out: Path, jobs: int = 2) -> tuple[Path, float]:
    """Compile (objects cached by source mtime + flags) and link OUT/<target>/fuzz_<target>."""
    problem = toolchain_problem()
    if problem:
        raise FuzzError(problem)
    t0 = time.monotonic()
    srcs, common = sources(target, out)
    exe = compile_link(target, srcs, common, out, jobs)
    return exe, time.monotonic() - t0


def compile_link(target: str, srcs: list[tuple[Path, list[str]]], common: list[str], out: Path,
                 jobs: int = 2) -> Path:
    """OUT/<target>/fuzz_<target> from srcs; objects cached in OUT/obj, named by source and flags
    (targets with the same configuration share them)."""
    obj = out / "obj"
    obj.mkdir(parents=True, exist_ok=True)
    (out / target).mkdir(parents=True, exist_ok=True)
    newest_header = max(h.stat().st_mtime for h in [*GEN.glob("*.h"), *FIXED.glob("*.h"), *HERE.glob("*.h")])

    def compile_one(item):
        src, flags = item
        cmd = [CC, *CFLAGS, *flags, *common, "-c", str(src)]
        tag = hashlib.sha256(("\0".join(cmd) + str(src)).encode()).hexdigest()[:12]
        o = obj / f"{src.stem}-{tag}.o"
        if not o.exists() or o.stat().st_mtime < max(src.stat().st_mtime, newest_header):
            p = subprocess.run([*cmd, "-o", str(o) + ".tmp"], capture_output=True, text=True)
            if p.returncode != 0:
                raise FuzzError(f"compiling {src} failed:\n{p.stderr[-4000:]}")
            Path(str(o) + ".tmp").replace(o)
        return o

    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, jobs)) as ex:
        objs = list(ex.map(compile_one, srcs))
    digest = hashlib.sha256()
    for src, _ in srcs:
        if src.parent in (GEN, FIXED, HERE):
            digest.update(src.name.encode() + b"\0" + src.read_bytes())
    (out / target / "sources.sha256").write_text(digest.hexdigest() + "\n")
    exe = out / target / f"fuzz_{target}"
    p = subprocess.run([CC, *LDFLAGS, *map(str, objs), "-lm", "-o", str(exe)], capture_output=True, text=True)
    if p.returncode != 0:
        raise FuzzError(f"linking {exe} failed:\n{p.stderr[-4000:]}")
    return exe


# --------------------------------------------------------------------------- seeds


def _coord(mode: int, payload: int) -> bytes:
    return bytes([mode]) + struct.pack("<Q", payload & (2**64 - 1))


def _raw(x: float) -> bytes:
    return _coord(0, struct.unpack("<Q", struct.pack("<d", x))[0])


def _unit(frac: float) -> int:                       # fz_unit() inverse: top 53 bits
    return int(frac * 2**53) << 11


def seed_inputs(seed: int = 0) -> list[bytes]:
    """Deterministic seed inputs in the fuzz_input.h format (they need no table values)."""
    nx, nq, n = header_int("RESMPC_NX"), header_int("RESMPC_NQ"), header_int("RESMPC_N")
    rng = random.Random(seed)

    def flags(qmode, ntmode, extra=None):
        e = rng.getrandbits(4) if extra is None else extra      # NULL probes, prefill, direct DF
        return bytes([qmode | (ntmode << 2) | (e << 4)])

    def i32(v):
        return struct.pack("<i", v)

    def box():
        return _coord(1, _unit(rng.random()))

    def ball():
        return _coord(4, (_unit(rng.random()) & ~0xff) | rng.randrange(10))

    out = []
    for i in range(nq):                                       # every certified point, every horizon
        h = i % n                                             # (feedback kind: DEFAULT, FULL, FIXED)
        out.append(flags(2, 2) + i32(i) + i32(h) + b"".join(_raw(0.0) for _ in range(nx)) + bytes([i % 3]))
        out.append(flags(2, 2) + i32(i) + i32(h) + b"".join(ball() for _ in range(nx)) + bytes([(i + 1) % 3]))
        out.append(flags(2, 2) + i32(i) + i32(rng.randrange(n)) + b"".join(box() for _ in range(nx)))
    for kind in (-1, 3, -2**31, 2**31 - 1):                   # unknown feedback kinds: RESMPC_ERR_ARG
        out.append(flags(2, 2) + i32(rng.randrange(nq)) + i32(rng.randrange(n)) + b"".join(ball() for _ in range(nx))
                   + bytes([3]) + i32(kind))
    for k in range(FZ_N_SPECIAL):                             # each special value in each coordinate
        s = k % nx
        xs = [ball() for _ in range(nx)]
        xs[s] = _coord(3, k)
        out.append(flags(2, 2) + i32(rng.randrange(nq)) + i32(rng.randrange(n)) + b"".join(xs))
    for s in range(nx):                                       # both bounds, +- a few tol/4
        for side in (0, 1):
            for k in (-8, -4, -1, 0, 1, 4, 8):
                xs = [ball() for _ in range(nx)]
                xs[s] = _coord(2, (side << 8) | (k + 128))
                out.append(flags(2, 1) + i32(rng.randrange(nq)) + i32(rng.randrange(n + 3)) + b"".join(xs))
    for q in (-1, nq, -2**31, 2**31 - 1, 0):                  # raw q / n_t extremes
        for h in (0, -1, n + 1, -2**31, 2**31 - 1, 1):
            out.append(flags(0, 0) + i32(q) + i32(h) + b"".join(ball() for _ in range(nx)))
    for x in (float("nan"), float("inf"), -float("inf"), 5e-324, -0.0, 1.7976931348623157e308, 1e300):
        out.append(flags(2, 2) + i32(rng.randrange(nq)) + i32(0) + b"".join(_raw(x) for _ in range(nx)))
    out.append(b"")                                          # all-zero padding
    return out


def control_seed_inputs(seed: int = 0) -> list[bytes]:
    """Deterministic episodes in the fuzz_control.c format."""
    nx, n_sub_max = header_int("RESMPC_NX"), header_int("RESMPC_SUBSTEPS")
    rng = random.Random(seed)

    def ball(k=None):
        return _coord(4, (_unit(rng.random()) & ~0xff) | (rng.randrange(1, 4) if k is None else k))

    def state():
        return b"".join(ball() for _ in range(nx))

    def step(n_corrupt=0, mode=1, corruptions=b"", n_sub=None, raw_n_sub=None, y_null=False, ys_null=False,
             amp=None, row=b""):
        op = n_corrupt | (mode << 2) | (0x10 if raw_n_sub is not None else 0) | (0x20 if ys_null else 0) \
            | (0x40 if y_null else 0)
        b = bytes([op]) + corruptions + state()
        b += struct.pack("<i", raw_n_sub) if raw_n_sub is not None else bytes([n_sub_max if n_sub is None else n_sub])
        b += struct.pack("<I", rng.getrandbits(32)) + bytes([rng.randrange(2, 7) if amp is None else amp,
                                                             rng.randrange(256)])
        if mode == 2:
            b += row or state()
        return b + ball(0) + ball(0)                          # (omega, ||y||) for resmpc_select

    def episode(steps, flags=0, raw=b""):
        return bytes([flags, len(steps) - 1]) + raw + b"".join(steps)

    out = [episode([step() for _ in range(8)])]               # quiet sensor, small steps
    for amp in range(8):                                      # noise from the whole box down to 1e-7 of it
        out.append(episode([step(amp=amp) for _ in range(4)], flags=rng.randrange(4) << 1))
    out.append(episode([step(mode=0) for _ in range(4)]))     # frozen sensor
    for k in range(FZ_N_SPECIAL):                             # a spike / NaN / Inf row
        row = b"".join(_coord(3, k) if s == k % nx else ball() for s in range(nx))
        out.append(episode([step(), step(mode=2, row=row), step()]))
    out.append(episode([step(mode=3) for _ in range(4)]))     # dropouts
    for kind in range(4):                                     # each corruption kind, several targets
        for idx in range(0, 256, 37):
            if kind == 0:
                c = bytes([kind, idx, 1 << rng.randrange(8)])
            elif kind == 1:
                c = bytes([kind, idx]) + _coord(3, rng.randrange(FZ_N_SPECIAL))
            elif kind == 2:
                c = bytes([kind, idx]) + struct.pack("<i", rng.choice([-1, 0, 1, 2, 20, 21, 2**31 - 1, -2**31]))
            else:
                c = bytes([kind, idx, rng.choice([0, 1, 2, 255])])
            out.append(episode([step(), step(n_corrupt=1, corruptions=c), step()]))
    for n_sub in (-1, n_sub_max + 1, -2**31, 2**31 - 1):      # bad n_sub: ERR_ARG, state untouched
        out.append(episode([step(), step(raw_n_sub=n_sub), step()]))
    out.append(episode([step(), step(y_null=True), step(ys_null=True), step(n_sub=0), step()], flags=8))
    for _ in range(4):                                        # never initialised: raw bytes
        out.append(episode([step(), step()], flags=1, raw=bytes(rng.getrandbits(8) for _ in range(256))))
    return out


def write_seeds(directory: Path, seed: int = 0, target: str = "ecu") -> int:
    directory.mkdir(parents=True, exist_ok=True)
    for f in directory.glob("seed-*"):
        f.unlink()
    inputs = control_seed_inputs(seed) if target.startswith("control") else seed_inputs(seed)
    for i, data in enumerate(inputs):
        (directory / f"seed-{i:04d}").write_bytes(data)
    return len(inputs)


# --------------------------------------------------------------------------- run

_STATUS = re.compile(r"^#(\d+)\s+(\w+)\s+cov: (\d+) ft: (\d+) corp: (\d+)/(\d+)(\w+)", re.M)
_STAT = re.compile(r"^stat::(\w+):\s+(\d+)", re.M)
_UNIT = {"b": 1, "Kb": 1024, "Mb": 1024**2}
CRASH_PREFIXES = ("crash-", "leak-", "timeout-", "oom-")


def fuzz_env() -> dict:
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = ("abort_on_error=1:detect_leaks=1:strict_string_checks=1:"
                           "detect_stack_use_after_return=1:check_initialization_order=1")
    env["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1"
    sym = shutil.which("llvm-symbolizer") or shutil.which("llvm-symbolizer-14")
    if sym:
        env["ASAN_SYMBOLIZER_PATH"] = sym
    return env


def run(exe: Path, workdir: Path, *, seconds: float | None = None, runs: int | None = None, seed: int = 1,
        timeout_s: int = 60, fresh: bool = False, log_name: str = "fuzz.log", target: str = "ecu") -> dict:
    """One libFuzzer process on workdir/corpus (+ workdir/seeds); returns the figures."""
    corpus, seeds, crashes = workdir / "corpus", workdir / "seeds", workdir / "crashes"
    if fresh and corpus.exists():
        shutil.rmtree(corpus)
    corpus.mkdir(parents=True, exist_ok=True)
    crashes.mkdir(parents=True, exist_ok=True)
    n_seeds = write_seeds(seeds, target=target)
    max_len = MAX_LENS[target]
    before = {f.name for f in crashes.iterdir()}
    corpus_before = sum(1 for _ in corpus.iterdir())
    cmd = [str(exe), f"-seed={seed}", f"-max_len={max_len}", f"-timeout={timeout_s}", "-print_final_stats=1",
           f"-artifact_prefix={crashes}/"]
    if seconds is not None:
        cmd.append(f"-max_total_time={int(seconds)}")
    if runs is not None:
        cmd.append(f"-runs={int(runs)}")
    cmd += [str(corpus), str(seeds)]
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True,
                       env=fuzz_env())
    wall = time.monotonic() - t0
    log = p.stdout + p.stderr
    (workdir / log_name).write_text(log)
    status = _STATUS.findall(log)
    stats = {k: int(v) for k, v in _STAT.findall(log)}
    new = sorted(f.name for f in crashes.iterdir() if f.name not in before and f.name.startswith(CRASH_PREFIXES))
    last = status[-1] if status else None
    execs = stats.get("number_of_executed_units", int(last[0]) if last else 0)
    return {
        "executable": str(exe.relative_to(ROOT) if exe.is_relative_to(ROOT) else exe),
        "command": " ".join(cmd[1:]),
        "exit_code": p.returncode,
        "seconds": round(wall, 1),
        "executions": execs,
        "exec_per_sec": round(execs / wall) if wall else 0,
        "exec_per_sec_libfuzzer": stats.get("average_exec_per_sec"),
        "crashes": len(new),
        "crash_inputs": [str((crashes / f).relative_to(ROOT) if crashes.is_relative_to(ROOT) else crashes / f)
                         for f in new],
        "coverage": {"edges": int(last[2]) if last else None, "features": int(last[3]) if last else None},
        "corpus": {"units": int(last[4]) if last else None,
                   "bytes": int(last[5]) * _UNIT.get(last[6], 1) if last else None,
                   "files_before": corpus_before, "files_after": sum(1 for _ in corpus.iterdir()),
                   "seeds": n_seeds},
        "new_units_added": stats.get("new_units_added"),
        "slowest_unit_s": stats.get("slowest_unit_time_sec"),
        "peak_rss_mb": stats.get("peak_rss_mb"),
        "seed": seed,
        "failure": [ln for ln in log.splitlines() if ln.startswith(("resmpc fuzz:", "SUMMARY:", "==")) or
                    "runtime error:" in ln or ln.startswith("ERROR:")][:12],
        "log_tail": log[-3000:] if (new or p.returncode != 0) else "",
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", nargs="+", default=["ecu"], choices=sorted(HARNESSES))
    ap.add_argument("--seconds", type=float, default=None, help="per target (-max_total_time)")
    ap.add_argument("--runs", type=int, default=None, help="per target (-runs)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=int, default=120, help="libFuzzer -timeout per input, seconds")
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "fuzz")
    ap.add_argument("--fresh", action="store_true", help="start from the seeds only (empty the corpus)")
    ap.add_argument("--jobs", type=int, default=2, help="compile jobs (the fuzzer itself: one process)")
    a = ap.parse_args(argv)
    if a.seconds is None and a.runs is None:
        a.seconds = 600
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    report_path = out / "fuzz.json"
    report = json.loads(report_path.read_text()) if report_path.exists() else {}
    report.setdefault("targets", {})
    found = 0
    for t in a.targets:
        try:
            exe, build_s = build(t, out, a.jobs)
        except FuzzError as e:
            print(f"fuzz: error: {e}", file=sys.stderr)
            return 2
        print(f"fuzz: {t}: built {exe} in {build_s:.0f} s; fuzzing "
              f"{f'{a.seconds:.0f} s' if a.seconds is not None else f'{a.runs} runs'}", flush=True)
        r = run(exe, out / t, seconds=a.seconds, runs=a.runs, seed=a.seed, timeout_s=a.timeout, fresh=a.fresh,
                target=t)
        r["build_seconds"] = round(build_s, 1)
        r["sources_sha256"] = (out / t / "sources.sha256").read_text().strip()   # generated_c + harness
        r["profile"] = {"ecu": "ECU profile ff (RESMPC_WITH_DF=0, RESMPC_WITH_FF=1): resmpc_solve(_with), "
                               "resmpc_step(_with)",
                        "n1": "ECU profile n1 (RESMPC_WITH_DF=0, RESMPC_WITH_FF=0): resmpc_solve(_with), resmpc_step(_with)",
                        "control": "ECU profile ff: resmpc_control episodes with corrupted state, resmpc_select",
                        "control_df": "host build (RESMPC_WITH_DF=1, RESMPC_WITH_FF=1): resmpc_control episodes "
                                      "with corrupted state and the DF warm pools, resmpc_select",
                        "df": "host build (RESMPC_WITH_DF=1 every generated (q, N_t), RESMPC_WITH_FF=1): "
                              "resmpc_solve(_with), resmpc_step(_with), resmpc_df_solve"}[t]
        r["harness"] = f"tests/fuzz/{HARNESSES[t]}"
        r["sanitizers"] = "fuzzer,address,undefined -fno-sanitize-recover=all"
        r["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
        report["targets"][t] = r
        found += r["crashes"]
        print(f"fuzz: {t}: {r['executions']} executions in {r['seconds']} s ({r['exec_per_sec']}/s), "
              f"coverage {r['coverage']['edges']} edges / {r['coverage']['features']} features, "
              f"corpus {r['corpus']['units']} units, crashes {r['crashes']} {r['crash_inputs']}, "
              f"libFuzzer exit {r['exit_code']}", flush=True)
        if r["exit_code"] != 0 and not r["crashes"]:
            print(r["log_tail"], file=sys.stderr)
            found += 1
    report_path.write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    print(f"fuzz: wrote {report_path}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
