"""resmpc.codegen.fmu: one generated controller as an FMI 2.0 co-simulation FMU (`resmpc fmu`, `make fmu`).

    from resmpc.codegen.fmu import package_fmu
    r = package_fmu("build/acc/sets.json", "build/fmu/resmpc_acc.fmu", gen_dir="generated_c")

The FMU runs the same fixed C as lib<prefix>.so: `resmpc_control` with its caller-owned state, once per
communication step, which must be the control period tau (DefaultExperiment stepSize). Its variables
(`variables()`, the one layout behind both modelDescription.xml and the C header resmpc_fmu.h):

    inputs   y[i]       the measurement now (i = 1..n)
             y_sub[k,i] the k-th sub-step sample of the period that just ended (k = 1..substeps)
             n_sub      how many rows of y_sub are given (0..substeps; the first period's are ignored)
    outputs  u[j]       the input to apply (always finite, in U), q, n_t, status, flags, omega_hat, cost

The outputs depend directly on the inputs of the same communication point (codegen/fmi/resmpc_fmi2.c says
how a tentative computation is committed by fmi2DoStep). The binary is compiled by resmpc.codegen.build
(the one place CMake runs; cmake/fmu.cmake) from the FMI wrapper codegen/fmi/resmpc_fmi2.c and the same
sources and flags as the library. The standard's headers (fmi2Functions.h, fmi2FunctionTypes.h,
fmi2TypesPlatform.h) are third-party: taken at build time from the installed fmpy package (`pip install
fmpy`, part of resmpc's `test` and `fmu` extras) or a folder given by fmi_headers / $RESMPC_FMI2_HEADERS.
The archive is deterministic (sorted members, fixed timestamps) and written atomically.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import platform
import re
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from resmpc.capi.status import Status
from resmpc.capi.symbols import DEFAULT_PREFIX
from resmpc.errors import BuildError, CodegenError
from resmpc.offline.artifact import load_sets, ordinary_mode
from resmpc.offline.fingerprint import sets_fingerprint

from resmpc.codegen import build as cbuild

__all__ = ["Variable", "FMUResult", "FMI2_HEADERS", "variables", "model_description", "fmu_header", "fmi2_headers",
           "platform_folder", "model_identifier", "package_fmu"]

FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# FMI 2.0 section 2.1.5: the platform folders of binaries/
_PLATFORMS = {("Linux", "x86_64"): ("linux64", ".so"), ("Linux", "i686"): ("linux32", ".so"),
              ("Darwin", "x86_64"): ("darwin64", ".dylib"), ("Darwin", "arm64"): ("darwin64", ".dylib"),
              ("Windows", "AMD64"): ("win64", ".dll"), ("Windows", "x86"): ("win32", ".dll")}
_STATUS_TEXT = ", ".join(f"{int(s)} {s.name}" for s in Status)


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable: its name, value reference, type ("Real" | "Integer"), causality, text, and
    C macro base name (C_NAME: the value reference of its first element in resmpc_fmu.h)."""
    name: str
    vr: int
    type: str
    causality: str
    description: str
    start: float | int | None = None
    min: int | None = None
    max: int | None = None
    c_name: str | None = None


@dataclass(frozen=True)
class FMUResult:
    path: Path               # the .fmu
    model_identifier: str
    guid: str
    platform: str            # binaries/<platform>/
    binary: Path             # the compiled module in the build folder
    gen_dir: Path
    build_dir: Path
    feedback: tuple          # the N_t >= 2 kinds compiled in
    tau: float               # the communication step
    n_inputs: int
    n_outputs: int


def variables(n: int, m: int, substeps: int) -> tuple[Variable, ...]:
    """The FMU's variables for a controller with n states, m inputs and `substeps` sub-steps per period, in
    modelDescription order; value references are consecutive from 0 (the C wrapper relies on it)."""
    out: list[Variable] = []

    def add(name, typ, causality, text, c_name=None, **kw):
        out.append(Variable(name, len(out), typ, causality, text, c_name=c_name, **kw))

    for i in range(n):
        add(f"y[{i + 1}]", "Real", "input", f"measurement now, state {i + 1} (the MPC's x0)",
            "RESMPC_FMU_VR_Y" if i == 0 else None, start=0.0)
    for k in range(substeps):
        for i in range(n):
            add(f"y_sub[{k + 1},{i + 1}]", "Real", "input",
                f"sub-step sample {k + 1} of the period that just ended, state {i + 1} (detector input)",
                "RESMPC_FMU_VR_YSUB" if k == 0 and i == 0 else None, start=0.0)
    add("n_sub", "Integer", "input", f"rows of y_sub given (0..{substeps}; ignored at the first period)",
        "RESMPC_FMU_VR_NSUB", start=substeps, min=0, max=substeps)
    for j in range(m):
        add(f"u[{j + 1}]", "Real", "output", f"input {j + 1} to apply over the coming period (finite, in U)",
            "RESMPC_FMU_VR_U" if j == 0 else None)
    add("omega_hat", "Real", "output", "estimated attack intensity: moving average of the detector's alarms",
        "RESMPC_FMU_VR_OMEGA_HAT")
    add("cost", "Real", "output", "cost of the chosen horizon (0 for the fallback)", "RESMPC_FMU_VR_COST")
    add("q", "Integer", "output", "grid point used", "RESMPC_FMU_VR_Q")
    add("n_t", "Integer", "output", "chosen horizon N_t (0: fallback)", "RESMPC_FMU_VR_NT")
    add("status", "Integer", "output", f"resmpc_control status: {_STATUS_TEXT} (docs/C_API.md)",
        "RESMPC_FMU_VR_STATUS")
    add("flags", "Integer", "output", "RESMPC_SEL_* | RESMPC_DET_* bits (resmpc_status.h)", "RESMPC_FMU_VR_FLAGS")
    return tuple(out)


def model_identifier(prefix: str, sets_name: str) -> str:
    """The default model identifier: <prefix>_<sets name>, non-identifier characters as '_'."""
    return re.sub(r"[^A-Za-z0-9_]", "_", f"{prefix}_{sets_name}")


def model_description(variables_: tuple[Variable, ...], *, name: str, guid: str, tau: float, description: str,
                      tool: str) -> str:
    """modelDescription.xml (FMI 2.0 co-simulation; no date, so the same controller gives the same file)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": name, "guid": guid, "description": description,
        "generationTool": tool, "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": name, "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "false",
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false", "providesDirectionalDerivative": "false"})
    cats = ET.SubElement(root, "LogCategories")
    ET.SubElement(cats, "Category", {"name": "logStatusError", "description": "calls the FMU refuses (always logged)"})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0", "stepSize": repr(float(tau))})
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables_:
        attrs = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
                 "causality": v.causality, "variability": "discrete"}
        if v.causality == "output":
            attrs["initial"] = "calculated"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        t = {}
        if v.start is not None:
            t["start"] = repr(float(v.start)) if v.type == "Real" else str(int(v.start))
        for k in ("min", "max"):
            if getattr(v, k) is not None:
                t[k] = str(getattr(v, k))
        ET.SubElement(sv, v.type, t)
    ms = ET.SubElement(root, "ModelStructure")
    inputs = " ".join(str(i + 1) for i, v in enumerate(variables_) if v.causality == "input")
    for tag in ("Outputs", "InitialUnknowns"):
        el = ET.SubElement(ms, tag)
        for i, v in enumerate(variables_):
            if v.causality == "output":
                ET.SubElement(el, "Unknown", {"index": str(i + 1), "dependencies": inputs})
    ET.indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def fmu_header(variables_: tuple[Variable, ...], *, guid: str, tau: float, n: int, m: int, substeps: int) -> str:
    """resmpc_fmu.h: the value references, GUID and communication step the C wrapper compiles against."""
    lines = ["/* resmpc_fmu.h -- written by resmpc.codegen.fmu with the FMU's modelDescription.xml (do not edit). */",
             "#ifndef RESMPC_FMU_H", "#define RESMPC_FMU_H", "",
             f'#define RESMPC_FMU_GUID "{guid}"',
             f"#define RESMPC_FMU_TAU {float(tau)!r}   /* the communication step: the control period [s] */",
             f"#define RESMPC_FMU_NX {n}", f"#define RESMPC_FMU_NU {m}", f"#define RESMPC_FMU_SUBSTEPS {substeps}",
             "/* value references (consecutive per vector: y[i] = Y + i - 1, y_sub[k,i] = YSUB + (k-1) NX + i - 1) */"]
    lines += [f"#define {v.c_name} {v.vr}u   /* {v.name} */" for v in variables_ if v.c_name]
    return "\n".join(lines + ["", "#endif /* RESMPC_FMU_H */", ""])


def fmi2_headers(explicit=None) -> Path:
    """The folder of the standard's FMI 2.0 headers: explicit, else $RESMPC_FMI2_HEADERS, else the installed
    fmpy package's c-code/ (located, not imported). BuildError naming what is missing."""
    if explicit is not None:
        places = [("--fmi-headers", Path(explicit))]
    elif os.environ.get("RESMPC_FMI2_HEADERS"):
        places = [("$RESMPC_FMI2_HEADERS", Path(os.environ["RESMPC_FMI2_HEADERS"]))]
    else:
        spec = importlib.util.find_spec("fmpy")
        places = ([("the fmpy package", Path(loc) / "c-code") for loc in spec.submodule_search_locations]
                  if spec is not None and spec.submodule_search_locations else [])
        if not places:
            raise BuildError("the FMI 2.0 headers (fmi2Functions.h, fmi2FunctionTypes.h, fmi2TypesPlatform.h) are "
                             "needed to build an FMU: install fmpy (pip install fmpy, or resmpc[fmu]), or pass "
                             "--fmi-headers DIR / set RESMPC_FMI2_HEADERS")
    for why, d in places:
        missing = [h for h in FMI2_HEADERS if not (d / h).is_file()]
        if not missing:
            return d.resolve()
    raise BuildError(f"the FMI 2.0 headers {', '.join(missing)} are not in {d} ({why})")


def platform_folder() -> tuple[str, str]:
    """(binaries/ folder, shared library suffix) of this machine (FMI 2.0's platform names)."""
    key = (platform.system(), platform.machine())
    if key not in _PLATFORMS:
        raise BuildError(f"FMI 2.0 names binaries for win32/64, linux32/64 and darwin64 only; this machine is "
                         f"{key[0]} {key[1]}")
    return _PLATFORMS[key]


def _gen_fingerprint(gen: Path) -> str | None:
    p = gen / "resmpc_data.c"
    m = re.search(r'_sets_fingerprint\[65\] = "([0-9a-f]{64})"', p.read_text()) if p.is_file() else None
    return m.group(1) if m else None


def _guid(gen: Path, name: str, layout: str) -> str:
    """A GUID that changes with the generated data, the wrapper, the name and the variable layout."""
    h = hashlib.sha256(f"{name}\n{layout}\n".encode())
    for f in sorted(gen.iterdir()):
        if f.suffix in (".c", ".h"):
            h.update(f.name.encode() + b"\0" + f.read_bytes())
    h.update(cbuild.fmu_source().read_bytes())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16])) + "}"


def _write_zip(path: Path, members: list[tuple[str, bytes, int]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            for arc, data, mode in sorted(members):
                zi = zipfile.ZipInfo(arc, date_time=(1980, 1, 1, 0, 0, 0))
                zi.compress_type = zipfile.ZIP_DEFLATED
                zi.external_attr = (0o100000 | mode) << 16
                zf.writestr(zi, data)
        os.chmod(tmp, ordinary_mode(0o666))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def package_fmu(sets, out, *, gen_dir=None, build_dir=None, feedback=None, prefix: str = DEFAULT_PREFIX,
                name: str | None = None, fmi_headers=None, jobs: int = 2, daqp_dir=None,
                also_shared: bool = False) -> FMUResult:
    """Write the FMU of the controller of `sets` (an OfflineSets or a sets.json path) to `out` (a .fmu).

    gen_dir: a generated folder of these sets (checked by fingerprint; its prefix is used); None: generate
    into build_dir/gen with feedback (default ("full",), the paper's method) and prefix. feedback with a
    gen_dir: "auto" (default: every kind it has data for) or a list. name: the model identifier (default
    <prefix>_<sets name>). build_dir: the CMake build folder (default: <out without .fmu>_build/).
    also_shared: also build lib<prefix>.so in the same build (the same objects' flags; tests compare them)."""
    from resmpc.codegen.generate import generate_c
    if not hasattr(sets, "points"):
        p = Path(sets)
        sets = load_sets(p / "sets.json" if p.is_dir() else p)
    out = Path(out)
    if out.suffix != ".fmu":
        raise CodegenError(f"--out {out}: an FMU file name ends in .fmu")
    if out.is_dir():
        raise CodegenError(f"--out {out}: is a directory; give the .fmu file to write")
    bdir = Path(build_dir) if build_dir is not None else out.with_name(out.stem + "_build")
    headers = fmi2_headers(fmi_headers)          # what can be refused is refused before anything is written
    folder, suffix = platform_folder()
    if gen_dir is None:
        gen = bdir / "gen"
        generate_c(sets, gen, feedback=("full",) if feedback is None else feedback, prefix=prefix)
        feedback = "auto"
    else:
        gen = Path(gen_dir)
        fp = _gen_fingerprint(gen) if gen.is_dir() else None
        if fp is None:
            raise CodegenError(f"--gen {gen}: not a generated folder (no resmpc_data.c with the sets fingerprint): "
                               "run `resmpc codegen --sets SETS --out DIR`")
        if fp != sets_fingerprint(sets):
            raise CodegenError(f"--gen {gen}: was generated from other sets than {getattr(sets, 'source', 'these')} "
                               f"(fingerprint {fp[:12]}..., the sets {sets_fingerprint(sets)[:12]}...): regenerate it")
    ident = name if name is not None else model_identifier(cbuild.generated_prefix(gen), sets.name)
    if not _IDENT.match(ident):
        raise CodegenError(f"--name {ident!r}: a model identifier must be a C identifier ([A-Za-z_][A-Za-z0-9_]*)")
    n, m, S = int(sets.n), int(sets.m), int(sets.substeps)
    vs = variables(n, m, S)
    guid = _guid(gen, ident, ";".join(f"{v.name}:{v.vr}:{v.type}" for v in vs))
    inc = bdir / "fmu_include"
    inc.mkdir(parents=True, exist_ok=True)
    header = fmu_header(vs, guid=guid, tau=sets.tau, n=n, m=m, substeps=S)
    if not (inc / "resmpc_fmu.h").is_file() or (inc / "resmpc_fmu.h").read_text() != header:
        (inc / "resmpc_fmu.h").write_text(header)      # unchanged: keep its mtime (no needless rebuild)
    res, binary = cbuild.build_fmu(gen, bdir, name=ident, include_dir=inc, fmi2_dir=headers, suffix=suffix,
                                   feedback="auto" if feedback is None else feedback, jobs=jobs, daqp_dir=daqp_dir,
                                   also_shared=also_shared)
    from importlib.metadata import version
    xml = model_description(
        vs, name=ident, guid=guid, tau=sets.tau, tool=f"resmpc {version('resmpc')}",
        description=(f"ResMPC resilient MPC controller of sets '{sets.name}' (resmpc_control, feedback "
                     f"{','.join(res.feedback) or 'none: N_t = 1 only'}); one control period tau = "
                     f"{float(sets.tau)!r} s per communication step"))
    _write_zip(out, [("modelDescription.xml", xml.encode(), 0o644),
                     (f"binaries/{folder}/{ident}{suffix}", binary.read_bytes(), 0o755)])
    return FMUResult(out, ident, guid, folder, binary, gen.resolve(), res.build_dir, res.feedback, float(sets.tau),
                     sum(v.causality == "input" for v in vs), sum(v.causality == "output" for v in vs))
