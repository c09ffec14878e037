"""resmpc.codegen.build: the one place CMake is invoked -- configure + build (+ install, + a self-contained
exported project) of a generated controller folder (`resmpc codegen --out DIR`).

    from resmpc.codegen import build
    r = build.build("gen", "build/c")                 # feedback="auto": every kind whose data is in gen
    r = build.build("gen", "build/c", feedback=("full",))   # exactly these N_t >= 2 kinds (error if impossible)
    build.install(r.build_dir, "prefix")              # cmake --install: lib/, include/resmpc/, lib/cmake/resmpc/
    build.export_project("gen", "ctl")                # a folder a firmware engineer can take elsewhere
    build.build_project("ctl", "build/ctl")           # any CMake project as given (an exported folder, ...)
    build.build_consumer("fw", "build/fw", "prefix")  # a firmware project using find_package(resmpc)
    build.build_fmu("gen", "build/fmu", name=..., ...)  # the FMI 2.0 binary of an FMU (resmpc.codegen.fmu)

Feedback kinds (the N_t >= 2 solvers): "full" = disturbance feedback (the paper's method, CMake option
RESMPC_WITH_DF), "fixed" = fixed feedback on DAQP (not in the paper, RESMPC_WITH_FF). The default "auto"
compiles every kind the generated folder has data for; a kind that is requested (or, under "auto", present)
but cannot be built raises BuildError -- a horizon is never dropped silently. This module always passes
RESMPC_WITH_DF / RESMPC_WITH_FF as ON or OFF (never CMake's AUTO) and checks that CMake configured what was
asked.

Where the files come from, in this order (`locate()`):
  CMake project  <package>/codegen/cmake_project/ (an installed wheel: copied there by setup.py's build_py
                 hook from the repository's CMakeLists.txt and cmake/) else the repository root (a checkout,
                 also an editable install)
  fixed C        <package>/codegen/c/ (package data, the same folder in a checkout)
  DAQP's C       the daqp_dir argument, else $RESMPC_DAQP_DIR, else <package>/codegen/daqp/ (an installed
                 wheel: the pinned, sha256-checked PyPI sdist, fetched by the install itself), else the
                 checkout's build/daqp_sdist/daqp-<version>/ (`make daqp`). Needed only for "full", "fixed"
                 and controllers with more than one input (the N_t = 1 vertex QP).

Every failure is a resmpc.errors.BuildError naming what is missing (CMake, DAQP's sources, generated files,
the project files) or the failing command with the end of its output.

Command line: `resmpc compile --gen GEN --out BUILD_DIR [--feedback auto|full,fixed|''] [--export DEST] [--install PREFIX]`
(runtime/cli/compile.py; `make codegen` uses it)
[--tests] [--jobs N] [--export DEST]

Nothing else in the repository's Python runs CMake (tests/project/test_layers.py checks it): tests, tools and
benches build through build() (targets, build_type, cmake_args), install(), build_project() and build_consumer().
"""
from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from resmpc.capi.status import FEEDBACK_KINDS, split_feedback
from resmpc.errors import BuildError
from resmpc.offline.daqp_settings import DAQP_SHA256, DAQP_VERSION

__all__ = ["BuildError", "BuildResult", "Locations", "DAQP_VERSION", "DAQP_SHA256", "FEEDBACK_KINDS", "locate",
           "project_dir", "fixed_dir", "daqp_dir", "generated_feedback", "build", "install", "export_project",
           "build_project", "build_consumer", "build_fmu", "fmu_source", "generated_prefix"]

# DAQP's C sources: the PyPI source distribution of this release, checked against this sha256 (the same pin as
# the Makefile's `make daqp`; setup.py reads both lines from here).

_KIND_NAME = {"full": "disturbance feedback (--feedback full, the paper's method)",
              "fixed": "fixed feedback on DAQP (--feedback fixed, not in the paper)"}
_KIND_OPTION = {"full": "RESMPC_WITH_DF", "fixed": "RESMPC_WITH_FF"}
_LIB_TARGETS = {"resmpc_shared": "shared", "resmpc_static": "static"}    # CMake target -> BuildResult field
# generated files of the core and of each kind (resmpc.codegen.generate's emitters)
CORE_FILES = ("resmpc_config.h", "resmpc_status.h", "resmpc_prefix.h", "resmpc_data.c")
KIND_FILES = {"full": ("resmpc_df_config.h", "resmpc_df_data.c"),
              "fixed": ("resmpc_ff_config.h", "resmpc_ff_data.c")}
_KIND_EXTRA = {"full": ("resmpc_df_manifest.json",), "fixed": ("resmpc_ff_manifest.json",)}

_HERE = Path(__file__).resolve().parent          # resmpc/codegen (installed) or codegen/ (checkout)


@dataclass(frozen=True)
class Locations:
    project: Path            # folder of CMakeLists.txt (+ cmake/)
    fixed: Path              # the fixed C (resmpc.h, ...)
    daqp: Path | None        # folder holding DAQP's csrc/ (None: not found)
    installed: bool          # True: from an installed package (cmake_project/), False: the checkout
    daqp_searched: tuple = ()


@dataclass(frozen=True)
class BuildResult:
    gen_dir: Path
    build_dir: Path
    shared: Path             # lib<prefix>.so
    static: Path             # lib<prefix>.a
    prefix: str              # the controller's C symbol prefix
    feedback: tuple          # the N_t >= 2 kinds compiled in
    daqp_dir: Path | None
    seconds: dict = field(default_factory=dict)   # {"configure": s, "build": s}
    precision: str = "double"  # resmpc_real: "double" or "single" (RESMPC_SINGLE_PRECISION)


# ---------------------------------------------------------------------------------------------- locations
def project_dir() -> Path:
    """The CMake project (CMakeLists.txt + cmake/*.cmake) of the installed package, else of the checkout."""
    inst = _HERE / "cmake_project"
    if (inst / "CMakeLists.txt").is_file():
        return inst
    root = _HERE.parent
    if (root / "CMakeLists.txt").is_file() and (root / "cmake" / "daqp.cmake").is_file():
        return root
    raise BuildError(f"resmpc's CMake project files are missing: neither {inst}/CMakeLists.txt (an installed "
                     f"package; reinstall resmpc from a wheel or the repository) nor {root}/CMakeLists.txt + "
                     f"cmake/daqp.cmake (a checkout) exist")


def fixed_dir() -> Path:
    """The fixed C sources and headers (codegen/c/, package data)."""
    d = _HERE / "c"
    if not (d / "resmpc.h").is_file():
        raise BuildError(f"resmpc's fixed C sources are missing: {d}/resmpc.h does not exist (reinstall resmpc)")
    return d


def _daqp_ok(d: Path) -> bool:
    return (d / "csrc" / "src" / "daqp.c").is_file() and (d / "csrc" / "include" / "daqp.h").is_file()


def _daqp_candidates(explicit=None) -> list[tuple[str, Path]]:
    if explicit is not None:
        return [("daqp_dir argument", Path(explicit))]
    c = []
    if os.environ.get("RESMPC_DAQP_DIR"):
        return [("$RESMPC_DAQP_DIR", Path(os.environ["RESMPC_DAQP_DIR"]))]
    c.append(("installed package data", _HERE / "daqp"))
    if not (_HERE / "cmake_project").is_dir():
        c.append(("checkout, `make daqp`", _HERE.parent / "build" / "daqp_sdist" / f"daqp-{DAQP_VERSION}"))
    return c


def daqp_dir(explicit=None) -> Path | None:
    """DAQP's unpacked sources (the folder holding csrc/), or None when none of the places has them.
    An explicit folder (argument or $RESMPC_DAQP_DIR) is the only place looked at."""
    for _, d in _daqp_candidates(explicit):
        if _daqp_ok(d):
            info = d / "DAQP_SOURCE.json"
            if info.is_file():
                v = json.loads(info.read_text()).get("version")
                if v != DAQP_VERSION:
                    raise BuildError(f"DAQP's sources in {d} are version {v}; this resmpc needs {DAQP_VERSION}")
            return d.resolve()
    return None


def locate(daqp=None) -> Locations:
    """Where the CMake project, the fixed C and DAQP's sources are (BuildError for the first two)."""
    proj = project_dir()
    return Locations(proj, fixed_dir(), daqp_dir(daqp), proj.name == "cmake_project",
                     tuple(f"{p} ({why})" for why, p in _daqp_candidates(daqp)))


# ---------------------------------------------------------------------------------------------- generated folder
def _gen_checked(gen_dir) -> Path:
    gen = Path(gen_dir).resolve()
    if not gen.is_dir():
        raise BuildError(f"generated folder {gen} does not exist: run `resmpc codegen --sets SETS --out {gen}`")
    missing = [f for f in CORE_FILES if not (gen / f).is_file()]
    if missing:
        raise BuildError(f"generated folder {gen} lacks {', '.join(missing)}: it is not the output of "
                         f"`resmpc codegen` (run `resmpc codegen --sets SETS --out {gen}`)")
    return gen


def _manifest(gen: Path) -> dict:
    p = gen / "resmpc_codegen.json"
    if not p.is_file():
        return {}
    try:
        return json.loads(p.read_text())
    except ValueError as e:
        raise BuildError(f"{p} is not valid JSON ({e}): regenerate the folder with `resmpc codegen`") from None


def generated_feedback(gen_dir) -> tuple:
    """The N_t >= 2 kinds the generated folder has data for: each kind whose files are there, plus each
    kind its manifest (resmpc_codegen.json) lists (whose files must then be there: build checks)."""
    gen = Path(gen_dir)
    listed = set(_manifest(gen).get("feedback", ()))
    return tuple(k for k in FEEDBACK_KINDS
                 if k in listed or all((gen / f).is_file() for f in KIND_FILES[k]))


def generated_prefix(gen_dir) -> str:
    """The C symbol prefix of a generated folder (its resmpc_prefix.h)."""
    return _prefix(_gen_checked(gen_dir))


def _prefix(gen: Path) -> str:
    m = re.search(r'#define RESMPC_PREFIX_NAME "([a-z0-9_]+)"', (gen / "resmpc_prefix.h").read_text())
    if not m:
        raise BuildError(f"{gen}/resmpc_prefix.h has no RESMPC_PREFIX_NAME: regenerate it with `resmpc codegen`")
    return m.group(1)


def _needs_vqp(gen: Path) -> bool:
    return re.search(r"#define RESMPC_HAVE_CLIP 0\b", (gen / "resmpc_config.h").read_text()) is not None


def _parse_feedback(feedback, gen: Path) -> tuple:
    if feedback is None or feedback == "auto":
        return generated_feedback(gen)
    kinds, bad = split_feedback(feedback)
    if bad:
        raise BuildError(f"unknown feedback kind(s) {bad}: use 'auto' or a list of {list(FEEDBACK_KINDS)}")
    return kinds


def _resolve(gen_dir, feedback, daqp) -> tuple[Path, tuple, Locations]:
    """The checked generated folder, the kinds to compile and the locations; BuildError when any kind
    cannot be built (its data or DAQP missing)."""
    gen = _gen_checked(gen_dir)
    kinds = _parse_feedback(feedback, gen)
    for k in kinds:
        missing = [f for f in KIND_FILES[k] if not (gen / f).is_file()]
        if missing:
            raise BuildError(f"{_KIND_NAME[k]} was requested but the generated folder {gen} lacks "
                             f"{', '.join(missing)}: run `resmpc codegen --sets SETS --out {gen} --feedback "
                             f"{','.join(kinds)}`, or build without '{k}'")
    loc = locate(daqp)
    needs = [_KIND_NAME[k] for k in kinds] + (["the N_t = 1 vertex QP (this controller has more than one input)"]
                                              if _needs_vqp(gen) else [])
    if needs and loc.daqp is None:
        raise BuildError(f"DAQP {DAQP_VERSION}'s C sources (csrc/src/daqp.c, csrc/include/daqp.h) are needed for "
                         f"{'; '.join(needs)} but are not in any of: {'; '.join(loc.daqp_searched)}. An installed "
                         f"resmpc ships them (reinstall it); in a checkout run `make daqp`; or pass daqp_dir / set "
                         f"RESMPC_DAQP_DIR")
    return gen, kinds, loc


# ---------------------------------------------------------------------------------------------- CMake
def _cmake() -> str:
    exe = shutil.which("cmake")
    if exe is None:
        raise BuildError("CMake (>= 3.16) was not found on PATH: install it (Debian: apt-get install cmake; "
                         "or pip install cmake) to build the C controller")
    return exe


def _run(cmd, what: str, cwd=None) -> subprocess.CompletedProcess:
    cmd = [str(c) for c in cmd]
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    except OSError as e:
        raise BuildError(f"{what}: cannot run {cmd[0]}: {e}") from None
    if p.returncode != 0:
        raise BuildError(f"{what} failed (exit {p.returncode}): {shlex.join(cmd)}\n{p.stdout[-4000:]}\n"
                         f"{p.stderr[-4000:]}")
    return p


def _build_cmd(cmake: str, bdir: Path, jobs: int, targets: list) -> list:
    return [cmake, "--build", bdir, "-j", str(int(jobs)), *(["--target", *targets] if targets else [])]


PRECISIONS = ("double", "single")


def check_precision(precision: str) -> str:
    """The floating type of a build: "double" (default) or "single" (BuildError otherwise)."""
    if precision not in PRECISIONS:
        raise BuildError(f"--precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    return precision


def _configure_args(gen: Path, kinds: tuple, loc: Locations, *, build_type: str, tests: bool,
                    budget_rounds, budget_work, precision: str = "double") -> list[str]:
    args = [f"-DCMAKE_BUILD_TYPE={build_type}", f"-DRESMPC_GENERATED_DIR={gen}", f"-DRESMPC_FIXED_DIR={loc.fixed}",
            f"-DRESMPC_WITH_DF={'ON' if 'full' in kinds else 'OFF'}",
            f"-DRESMPC_WITH_FF={'ON' if 'fixed' in kinds else 'OFF'}",
            f"-DRESMPC_BUILD_TESTS={'ON' if tests else 'OFF'}",
            f"-DRESMPC_SINGLE_PRECISION={'ON' if precision == 'single' else 'OFF'}"]
    if loc.daqp is not None:
        args.append(f"-DRESMPC_DAQP_DIR={loc.daqp}")
    if budget_rounds is not None:
        args.append(f"-DRESMPC_BUDGET_ROUNDS={int(budget_rounds)}")
    if budget_work is not None:
        args.append(f"-DRESMPC_BUDGET_WORK={int(budget_work)}")
    return args


def _check_configured(out: str, kinds: tuple, where) -> None:
    """CMake's status lines say what it configured: it must be exactly what was asked."""
    for k, line in (("full", r"RESMPC_WITH_DF=([01])"), ("fixed", r"RESMPC_WITH_FF=([01])")):
        m = re.search(line, out)
        got = m is not None and m.group(1) == "1"
        if got != (k in kinds):
            raise BuildError(f"CMake configured {_KIND_OPTION[k]}={int(got)} in {where} but "
                             f"{'' if k in kinds else 'no '}{_KIND_NAME[k]} was requested")


def build(gen_dir, build_dir, *, feedback="auto", jobs: int = 2, build_type: str = "Release", tests: bool = False,
          daqp_dir=None, budget_rounds=None, budget_work=None, cmake_args=(), targets=(),
          precision: str = "double") -> BuildResult:
    """Configure + build the controller of gen_dir in build_dir: lib<prefix>.so and lib<prefix>.a.

    feedback: "auto" (every kind the folder has data for) or a list / comma string of "full", "fixed"
    (exactly these; () = N_t = 1 only). tests: also the C unit tests (a checkout only: tests/c).
    cmake_args: extra configure arguments (after ours: a -D there wins, e.g. -DCMAKE_C_FLAGS=...).
    targets: build only these CMake targets (e.g. "resmpc_shared", "resmpc_ctest"); then only the libraries
    among them (resmpc_shared -> .so, resmpc_static -> .a) are checked to exist.
    precision: "double" (default) or "single" (resmpc_real = float, DAQP in single precision; GCC only, no C
    unit tests; docs/PRECISION.md)."""
    targets = [targets] if isinstance(targets, str) else list(targets)
    precision = check_precision(precision)
    if tests and precision == "single":
        raise BuildError("tests=True builds the C unit tests, which are written for the double build; "
                         "build the single-precision library without them")
    gen, kinds, loc = _resolve(gen_dir, feedback, daqp_dir)
    if precision == "single" and ("fixed" in kinds or _needs_vqp(gen)):
        raise BuildError("--precision single covers the N_t = 1 interval clip and the disturbance-feedback horizons "
                         "(docs/PRECISION.md): " + ("the fixed-feedback horizons have no float margin; build with "
                                                    "--feedback full" if "fixed" in kinds else
                                                    "this controller has more than one input (the N_t = 1 vertex "
                                                    "QP has no float margin)"))
    if tests and loc.installed:
        raise BuildError("tests=True needs the repository's tests/c (a checkout); the installed package has none")
    cmake = _cmake()
    bdir = Path(build_dir).resolve()
    t0 = time.perf_counter()
    p = _run([cmake, "-S", loc.project, "-B", bdir,
              *_configure_args(gen, kinds, loc, build_type=build_type, tests=tests, budget_rounds=budget_rounds,
                               budget_work=budget_work, precision=precision), *cmake_args], "CMake configure")
    _check_configured(p.stdout, kinds, bdir)
    t1 = time.perf_counter()
    _run(_build_cmd(cmake, bdir, jobs, targets), "CMake build")
    t2 = time.perf_counter()
    prefix = _prefix(gen)
    res = BuildResult(gen, bdir, bdir / f"lib{prefix}.so", bdir / f"lib{prefix}.a", prefix, kinds, loc.daqp,
                      {"configure": t1 - t0, "build": t2 - t1}, precision)
    wanted = (res.shared, res.static) if not targets else [getattr(res, _LIB_TARGETS[t]) for t in targets
                                                               if t in _LIB_TARGETS]
    for lib in wanted:
        if not lib.is_file():
            raise BuildError(f"CMake build in {bdir} succeeded but {lib.name} is not there")
    return res


def fmu_source() -> Path:
    """The FMI 2.0 wrapper of resmpc_control (codegen/fmi/resmpc_fmi2.c, package data)."""
    p = _HERE / "fmi" / "resmpc_fmi2.c"
    if not p.is_file():
        raise BuildError(f"resmpc's FMI wrapper is missing: {p} does not exist (reinstall resmpc)")
    return p


def build_fmu(gen_dir, build_dir, *, name: str, include_dir, fmi2_dir, suffix: str = ".so", feedback="auto",
              jobs: int = 2, daqp_dir=None, also_shared: bool = False) -> tuple[BuildResult, Path]:
    """Configure + build the FMU binary of gen_dir (CMake target resmpc_fmu, cmake/fmu.cmake): the module
    <name><suffix> from the FMI wrapper and the library's sources and flags. include_dir holds resmpc_fmu.h
    (resmpc.codegen.fmu writes it), fmi2_dir the standard's FMI 2.0 headers. also_shared: lib<prefix>.so too,
    in the same build. Returns (the build, the module's path)."""
    args = [f"-DRESMPC_FMU_NAME={name}", f"-DRESMPC_FMU_SOURCE={fmu_source()}",
            f"-DRESMPC_FMU_INCLUDE_DIR={Path(include_dir).resolve()}", f"-DRESMPC_FMI2_INCLUDE_DIR={Path(fmi2_dir).resolve()}"]
    res = build(gen_dir, build_dir, feedback=feedback, jobs=jobs, daqp_dir=daqp_dir, cmake_args=args,
                targets=("resmpc_fmu", "resmpc_shared") if also_shared else ("resmpc_fmu",))
    binary = res.build_dir / f"{name}{suffix}"
    if not binary.is_file():
        raise BuildError(f"CMake build in {res.build_dir} succeeded but the FMU binary {binary.name} is not there")
    return res, binary


def install(build_dir, prefix) -> Path:
    """cmake --install of a build: PREFIX/lib/lib<p>.{a,so}, PREFIX/include/resmpc/, PREFIX/lib/cmake/resmpc/
    (find_package(resmpc) with CMAKE_PREFIX_PATH=PREFIX)."""
    bdir = Path(build_dir).resolve()
    if not (bdir / "CMakeCache.txt").is_file():
        raise BuildError(f"{bdir} is not a CMake build folder (no CMakeCache.txt): build it first (build())")
    dest = Path(prefix).resolve()
    _run([_cmake(), "--install", bdir, "--prefix", dest], "CMake install")
    return dest


def build_project(src_dir, build_dir, *, cmake_args=(), targets=(), jobs: int = 2,
                  configure_only: bool = False) -> str:
    """Configure (+ build, unless configure_only) a CMake project as it is: an exported folder
    (export_project), a project that is not ours (build_consumer), or the repository's own project with raw
    -D options (tests of its CMake modules: AUTO, a missing DAQP). Returns the configure output (CMake's
    status lines); a failing configure or build raises BuildError with the end of its output."""
    src = Path(src_dir).resolve()
    if not (src / "CMakeLists.txt").is_file():
        raise BuildError(f"{src} is not a CMake project (no CMakeLists.txt)")
    cmake, targets = _cmake(), [targets] if isinstance(targets, str) else list(targets)
    bdir = Path(build_dir).resolve()
    p = _run([cmake, "-S", src, "-B", bdir, *cmake_args], f"CMake configure of {src}")
    if not configure_only:
        _run(_build_cmd(cmake, bdir, jobs, targets), f"CMake build of {src}")
    return p.stdout


def build_consumer(src_dir, build_dir, prefix_path, *, cmake_args=(), jobs: int = 2) -> Path:
    """Configure + build a project that consumes an installed controller (find_package(resmpc), with
    CMAKE_PREFIX_PATH = prefix_path, the prefix of install()); returns its build folder."""
    bdir = Path(build_dir).resolve()
    build_project(src_dir, bdir, cmake_args=[f"-DCMAKE_PREFIX_PATH={Path(prefix_path).resolve()}", *cmake_args],
                  jobs=jobs)
    return bdir


# ---------------------------------------------------------------------------------------------- export
_EXPORT_README = """\
# ResMPC controller `{prefix}` (exported by resmpc {version})

Everything needed to build this controller, and nothing else:

| folder / file | content |
|---|---|
| `generated_c/` | the generated data of this controller (`resmpc codegen`; feedback: {feedback}) |
| `c/` | ResMPC's fixed C sources (API: `c/resmpc.h`) |
| `daqp/` | {daqp} |
| `CMakeLists.txt`, `cmake/` | ResMPC's CMake project; `resmpc_export.cmake` pins the folders above and the feedback kinds |
| `SOURCES.txt`, `sources.mk` | the C sources and the compiler flags CMake uses, for other build systems |

    cmake -S . -B build && cmake --build build      # -> build/lib{prefix}.a, build/lib{prefix}.so
    cmake --install build --prefix P                 # -> find_package(resmpc) with CMAKE_PREFIX_PATH=P

Other build systems: compile the files of `SOURCES.txt` with the flags written there (or include
`sources.mk` in a Makefile: `RESMPC_OBJS`, `RESMPC_SOURCES`, `RESMPC_CFLAGS`, ...), link with `-lm`.
"""


def _flags_of(command: str, src: str) -> list[str]:
    """The compile flags of one compile_commands.json entry (no compiler, -o, -c, source)."""
    args = shlex.split(command)[1:]
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
            continue
        if a in ("-o", "-c"):
            skip = a == "-o"
            continue
        if a == src or a.endswith(".c") and Path(a).name == Path(src).name:
            continue
        out.append(a)
    return out


def _relflags(flags, dest: Path, var: str = "") -> list[str]:
    """Absolute paths inside dest -> relative (or $(var)-prefixed) ones; the order is kept."""
    out = []
    d = str(dest)
    for f in flags:
        for opt in ("-I", "-isystem"):
            if f.startswith(opt) and len(f) > len(opt):
                f = opt + f[len(opt):].strip()
        if d in f:
            f = f.replace(d + "/", var).replace(d, var.rstrip("/") or ".")
        out.append(f)
    return out


def export_project(gen_dir, dest, *, feedback="auto", daqp_dir=None, overwrite: bool = False) -> Path:
    """Write a self-contained folder for the controller of gen_dir: its generated data (generated_c/),
    the fixed C (c/), DAQP's sources when a compiled kind needs them (daqp/), the CMake project
    (CMakeLists.txt, cmake/, resmpc_export.cmake pinning the folders and the feedback kinds), and the plain
    list of sources and flags CMake uses (SOURCES.txt, sources.mk; read from a configure of the exported
    folder itself, CMAKE_EXPORT_COMPILE_COMMANDS). dest must not exist or be empty (overwrite: replaced)."""
    gen, kinds, loc = _resolve(gen_dir, feedback, daqp_dir)
    cmake = _cmake()
    dest = Path(dest).resolve()
    if dest.exists() and any(dest.iterdir()):
        if not overwrite:
            raise BuildError(f"export destination {dest} is not empty (pass overwrite=True to replace it)")
        shutil.rmtree(dest)
    dest.mkdir(parents=True, exist_ok=True)
    # the CMake project
    shutil.copy2(loc.project / "CMakeLists.txt", dest / "CMakeLists.txt")
    (dest / "cmake").mkdir()
    for f in sorted((loc.project / "cmake").iterdir()):
        if f.is_file() and f.suffix in (".cmake", ".in", ".map"):
            shutil.copy2(f, dest / "cmake" / f.name)
    # the generated data: the core and the compiled kinds (+ their manifests)
    (dest / "generated_c").mkdir()
    names = list(CORE_FILES) + ["resmpc_codegen.json"]
    for k in kinds:
        names += list(KIND_FILES[k]) + list(_KIND_EXTRA[k])
    for n in names:
        if (gen / n).is_file():
            shutil.copy2(gen / n, dest / "generated_c" / n)
    # the fixed C (all of it: headers are shared, CMake picks the sources)
    shutil.copytree(loc.fixed, dest / "c", ignore=shutil.ignore_patterns("__pycache__", "*.o"))
    need_daqp = bool(kinds) or _needs_vqp(gen)
    if need_daqp:
        for sub in ("csrc/src", "csrc/include"):
            (dest / "daqp" / sub).mkdir(parents=True)
            for f in sorted((loc.daqp / sub).iterdir()):
                if f.suffix in (".c", ".h"):
                    shutil.copy2(f, dest / "daqp" / sub / f.name)
        for extra in ("LICENSE", "DAQP_SOURCE.json"):
            if (loc.daqp / extra).is_file():
                shutil.copy2(loc.daqp / extra, dest / "daqp" / extra)
        if not (dest / "daqp" / "DAQP_SOURCE.json").is_file():
            (dest / "daqp" / "DAQP_SOURCE.json").write_text(json.dumps(
                {"name": "daqp", "version": DAQP_VERSION, "sdist_sha256": DAQP_SHA256,
                 "source": f"PyPI sdist daqp-{DAQP_VERSION}.tar.gz, csrc/"}, indent=1) + "\n")
    on = {k: ("ON" if k in kinds else "OFF") for k in FEEDBACK_KINDS}
    (dest / "resmpc_export.cmake").write_text(
        "# written by resmpc.codegen.build.export_project: this folder's defaults (read at the top of CMakeLists.txt;\n"
        "# -D on the cmake command line still wins)\n"
        'set(RESMPC_GENERATED_DIR "${CMAKE_CURRENT_LIST_DIR}/generated_c" CACHE PATH "generated data")\n'
        'set(RESMPC_FIXED_DIR "${CMAKE_CURRENT_LIST_DIR}/c" CACHE PATH "fixed C sources")\n'
        + ('set(RESMPC_DAQP_DIR "${CMAKE_CURRENT_LIST_DIR}/daqp" CACHE PATH "DAQP sources (csrc/)")\n' if need_daqp
           else "")
        + f'set(RESMPC_WITH_DF {on["full"]} CACHE STRING "disturbance-feedback horizons")\n'
        f'set(RESMPC_WITH_FF {on["fixed"]} CACHE STRING "fixed-feedback horizons (DAQP)")\n'
        'set(RESMPC_BUILD_TESTS OFF CACHE BOOL "C unit tests (not exported)")\n')
    from importlib.metadata import version   # the installed distribution's (the facade sits above codegen)
    (dest / "README.md").write_text(_EXPORT_README.format(
        prefix=_prefix(gen), version=version("resmpc"), feedback=", ".join(kinds) or "none (N_t = 1 only)",
        daqp=(f"DAQP {DAQP_VERSION}'s C sources (MIT licence, `daqp/LICENSE`; PyPI sdist sha256 {DAQP_SHA256})"
              if need_daqp else "(not needed by this controller: not exported)")))
    _write_source_lists(cmake, dest, kinds)
    return dest


def _write_source_lists(cmake: str, dest: Path, kinds: tuple) -> None:
    """SOURCES.txt and sources.mk from a configure of the exported folder (its compile_commands.json)."""
    with tempfile.TemporaryDirectory(prefix="resmpc_export_") as tmp:
        p = _run([cmake, "-S", dest, "-B", tmp, "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"], "CMake configure of the export")
        _check_configured(p.stdout, kinds, dest)
        cc = json.loads((Path(tmp) / "compile_commands.json").read_text())
    groups: dict[str, list] = {"ours": [], "daqp": []}
    for e in cc:
        out = e.get("output", "") or e["command"]
        if "resmpc_static.dir" not in out and "resmpc_daqp.dir" not in out:
            continue                                  # the shared library compiles the same files with -fPIC
        src = Path(e["file"]).resolve()
        rel = src.relative_to(dest).as_posix()
        flags = _flags_of(e["command"], e["file"])
        groups["daqp" if "resmpc_daqp.dir" in out else "ours"].append((rel, flags))
    if not groups["ours"]:
        raise BuildError(f"the export's compile_commands.json lists no source of resmpc_static ({dest})")
    lines = ["# ResMPC controller: the C sources and compiler flags of libresmpc (the static library), as CMake",
             "# compiles them; paths relative to this folder. Link the objects with -lm.", ""]
    mk = ["# ResMPC controller for Makefiles: include this file, then build $(RESMPC_OBJS) or compile",
          "# $(RESMPC_SOURCES) with $(RESMPC_CFLAGS) and $(RESMPC_DAQP_SOURCES) with $(RESMPC_DAQP_CFLAGS); link -lm.",
          "RESMPC_DIR ?= $(dir $(lastword $(MAKEFILE_LIST)))", ""]
    for g, var, title in (("ours", "RESMPC", "ResMPC sources (strict flags)"),
                          ("daqp", "RESMPC_DAQP", "DAQP sources (third-party; its own flags)")):
        items = sorted(groups[g])
        if not items:
            continue
        flag_sets = {tuple(f) for _, f in items}
        lines.append(f"## {title}")
        for rel, f in items:
            lines.append(f"{rel}\t{' '.join(_relflags(f, dest))}")
        lines.append("")
        common = list(items[0][1]) if len(flag_sets) == 1 else None
        mk.append(f"{var}_SOURCES = " + " ".join(f"$(RESMPC_DIR){rel}" for rel, _ in items))
        if common is None:                       # per-file flags differ: the first file's, noted
            common = list(items[0][1])
            mk.append(f"# note: the flags differ per file; SOURCES.txt has each file's own")
        mk.append(f"{var}_CFLAGS = " + " ".join(_relflags(common, dest, "$(RESMPC_DIR)")))
        mk.append("")
    mk += ["RESMPC_OBJS = $(RESMPC_SOURCES:.c=.o) $(RESMPC_DAQP_SOURCES:.c=.o)",
           "$(RESMPC_SOURCES:.c=.o): %.o: %.c",
           "\t$(CC) $(RESMPC_CFLAGS) -c $< -o $@"]
    if groups["daqp"]:
        mk += ["$(RESMPC_DAQP_SOURCES:.c=.o): %.o: %.c", "\t$(CC) $(RESMPC_DAQP_CFLAGS) -c $< -o $@"]
    mk.append("RESMPC_LIBS = -lm")
    (dest / "SOURCES.txt").write_text("\n".join(lines) + "\n")
    (dest / "sources.mk").write_text("\n".join(mk) + "\n")
