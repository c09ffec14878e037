"""One source of status codes and flags; the binding's struct layout check.

(a) resmpc_status.h is rendered from resmpc.capi.status and the compiled resmpc_status_name (fixed
C, a switch over the macros) names every Status as the enum does; (b) the ctypes binding compares
its structs with the sizeof/offsetof table the library exports and refuses a library built from an
edited header (a planted extra field) with a LayoutError naming the struct.
"""
from __future__ import annotations

import re
import shutil

import pytest

import cbuild
from resmpc.codegen.generate import FIXED_SOURCES, fixed_c_dir, generate_c
from resmpc.capi.status import ControlFlag, Feedback, Status
from resmpc.runtime.control.cbinding import CONTROL_FLAGS, STATUS_NAMES, CLibrary, LayoutError

pytestmark = [pytest.mark.c]


def _shared_lib(gen, fixed, out):
    objs = []
    for src in (gen / "resmpc_data.c", *(fixed / f for f in FIXED_SOURCES)):
        o = out.parent / f"{out.stem}_{src.stem}.o"
        cbuild.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC",
                    "-I", gen, "-I", fixed, "-c", src, "-o", o])
        objs.append(o)
    cbuild.run(["cc", "-shared", "-o", out, *objs, "-lm"])
    return out


@pytest.fixture(scope="module")
def di_gen(di_sets_path, tmp_path_factory):
    cbuild.need_toolchain()
    gen = tmp_path_factory.mktemp("layout") / "gen"
    generate_c(di_sets_path, gen, feedback=())
    return gen


def test_status_header_is_the_enum(di_gen, tmp_path):
    text = (di_gen / "resmpc_status.h").read_text()
    got = {m.group(1): int(m.group(2)) for m in re.finditer(r"#define RESMPC_(\w+)\s+(\d+)", text)}
    want = {s.name: int(s) for s in Status} | {f.name: int(f) for f in ControlFlag} | \
           {f"FEEDBACK_{f.name}": int(f) for f in Feedback}
    assert got == want
    assert STATUS_NAMES == {int(s): f"RESMPC_{s.name}" for s in Status}
    assert set(CONTROL_FLAGS) == {int(f) for f in ControlFlag}
    lib = CLibrary(_shared_lib(di_gen, fixed_c_dir(), tmp_path / "libok.so"))
    assert {int(s): lib.status_name(int(s)) for s in Status} == STATUS_NAMES     # the C switch agrees
    assert lib.status_name(len(Status)) == "RESMPC_UNKNOWN"


def test_layout_matches_and_a_planted_mismatch_is_refused(di_gen, tmp_path):
    ok = CLibrary(_shared_lib(di_gen, fixed_c_dir(), tmp_path / "libok.so"))
    lay = ok.layout()
    assert lay["solution"] > 0 and all(k in lay for k in ("control_result.step", "controller.lag", "budget.work",
                                                          "warm.n_t_last"))
    assert all(k in lay for k in ("controller.selection", "controller.hold_boost", "controller.hold_decay",
                                  "controller.omega_held"))         # the grid-point selection (caller-owned)
    assert len(lay) == 58
    fixed = tmp_path / "c_edited"
    shutil.copytree(fixed_c_dir(), fixed)
    h = fixed / "resmpc.h"
    text = h.read_text()
    planted = text.replace("    int iterations;        /* solver iterations (0 for the N_t = 1 clip) */\n",
                           "    int iterations;        /* solver iterations (0 for the N_t = 1 clip) */\n"
                           "    double planted;\n", 1)
    assert planted != text
    h.write_text(planted)
    bad = _shared_lib(di_gen, fixed, tmp_path / "libbad.so")
    with pytest.raises(LayoutError, match=r"solution: library \d+, binding \d+"):
        CLibrary(bad)
