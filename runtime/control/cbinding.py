"""ctypes binding to the generated C controller (build/c/libresmpc.so) and a controller on it.

    lib = CLibrary()                         # build/c/libresmpc.so, or $RESMPC_LIB, or a path
    r = lib.step(q, x0)                      # resmpc_step: CStep(u, n_t, status, ..., status_h, cost_h)
    s = lib.solve(q, n_t, x0)                # resmpc_solve: CSolution(u, cost, status, iterations)
    st = lib.new_controller()                # caller-owned resmpc_controller (Kalman filter + alarms)
    c = lib.control(st, y, y_sub)            # resmpc_control: detector + selection + step (Algorithm 2)

Thin by design: argtypes/restype declared for every entry point, x0 passed as a
C-contiguous float64 numpy array through np.ctypeslib.ndpointer (no copy when it is
one already), one preallocated result struct per CLibrary (not thread-safe).
Error statuses (RESMPC_ERR_*, >= 3) raise `ResmpcError(status, name)`, which also
carries the defined fallback input the C code wrote (`.u`) and the raw result;
RESMPC_OK / RESMPC_INFEASIBLE / RESMPC_FALLBACK are ordinary results.

`CSolver` gives the C library ReferenceSolver's interface (solve(q, x0) ->
AdaptiveResult, solve_one, feasible; StateOutsideX / ValueError for x0 outside X /
non-finite), and `CController` is runtime/control/resilient.py's ResilientController on it: in oracle
mode the Python select_point picks q and the per-step optimisation runs in C (the
`solver=` hook); in detector mode the whole online step (filter, alarms, omega_hat,
selection, all horizons, fallback) is the C `resmpc_control`, as on the ECU.
Both refuse a library that was generated from other sets (fingerprint check), and CLibrary refuses a
library whose struct layouts (sizeof / offsetof exported as resmpc_layout) differ from the ctypes
structs declared here (`LayoutError`). Status codes and flags are resmpc.capi.status's enums, the
same ones that render the C header. `prefix` selects a controller generated with `--prefix NAME`.
"""
from __future__ import annotations

import ctypes
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from resmpc.offline.detection import SELECTIONS
from resmpc.offline.fingerprint import sets_fingerprint
from resmpc.capi.status import FLAG_WORDS, ControlFlag, Feedback, Status
from resmpc.capi.symbols import DEFAULT_PREFIX, check_prefix
from resmpc.errors import LibraryError

from resmpc.runtime.control.reference import AdaptiveResult, QPSolution, StateOutsideX, fallback_input, tie_choice
from resmpc.runtime.control.resilient import ResilientController
from resmpc.runtime.control.results import StepResult

__all__ = ["ResmpcError", "LayoutError", "LibraryError", "SetsMismatchError", "NotAControllerError", "CLibrary", "CSolution",
           "CStep", "CControl", "CSolver", "CController", "STATUS_NAMES", "CONTROL_FLAGS", "default_library_path",
           "load_library", "parse_step_budget", "library_usable"]

STATUS_NAMES = {int(s): s.c_name for s in Status}
# resmpc_control_result.flags bits (resmpc_status.h) -> the words of runtime/control/resilient.py's info['flags']
CONTROL_FLAGS = {int(f): FLAG_WORDS[f] for f in ControlFlag}
OK, INFEASIBLE, FALLBACK = Status.OK, Status.INFEASIBLE, Status.FALLBACK
FIRST_ERROR = Status.ERR_NONFINITE
# reason words of a fallback step, by the C status behind it
_FALLBACK_REASON = {Status.FALLBACK: "no N_t feasible", Status.ERR_NONFINITE: "non-finite measurement",
                    Status.ERR_OUTSIDE_X: "x0 outside X", Status.ERR_ARG: "bad sub-step count"}
# per-horizon status words of the Python reference (runtime/control/reference.py) for the info dicts
_H_STATUS = {Status.OK: "ok", Status.INFEASIBLE: "infeasible", Status.ERR_BAD_HORIZON: "bad_horizon",
             Status.ERR_ITER: "iteration_limit", Status.ERR_SOLVER: "solver_error"}


def parse_step_budget(value) -> tuple[int, int] | None:
    """A step budget (resmpc_budget: DF rounds, work) from None, "ROUNDS,WORK" or a pair of integers >= 0
    (0 = no limit); ValueError naming the expected form otherwise."""
    if value is None:
        return None
    try:
        parts = value.split(",") if isinstance(value, str) else list(value)
        r, w = (int(str(v).strip()) for v in parts)
    except (ValueError, TypeError):
        raise ValueError(f"step budget must be ROUNDS,WORK (two integers >= 0), got {value!r}") from None
    if r < 0 or w < 0:
        raise ValueError(f"step budget must be ROUNDS,WORK (two integers >= 0), got {value!r}")
    return r, w


class LayoutError(LibraryError):
    """The library's struct layout (resmpc_layout) differs from the binding's ctypes structs."""


class SetsMismatchError(LibraryError, ValueError):
    """The library was generated from other sets (its resmpc_sets_fingerprint differs)."""


class NotAControllerError(LibraryError, ValueError):
    """A shared library without the ResMPC symbols under the asked prefix."""


def _unloadable(path: Path, err: OSError) -> LibraryError:
    """Why ctypes cannot load path, in one line (static archive, not ELF, other)."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as e:
        return LibraryError(f"{path}: cannot read the library ({e.strerror})")
    if head.startswith(b"!<arch>"):
        return LibraryError(f"{path}: is a static archive (.a), not a shared library; pass the lib<prefix>.so "
                            "of the same build")
    if not head.startswith(b"\x7fELF"):
        return LibraryError(f"{path}: is not a shared library (no ELF header); pass the lib<prefix>.so that "
                            "`make codegen` / resmpc.build_c builds")
    return LibraryError(f"{path}: cannot be loaded as a shared library ({str(err).splitlines()[0]})")


class ResmpcError(RuntimeError):
    """The C controller returned an error status (RESMPC_ERR_*).

    status: the C status code; name: its name (e.g. 'RESMPC_ERR_OUTSIDE_X');
    u: the fallback input the C code wrote; result: the CSolution / CStep.
    """

    def __init__(self, status: int, name: str, u=None, result=None, call: str = ""):
        self.status, self.name, self.u, self.result = int(status), name, u, result
        super().__init__(f"{call}: {name} ({status})" if call else f"{name} ({status})")


@dataclass(frozen=True)
class CSolution:
    u: np.ndarray
    cost: float
    status: int
    iterations: int

    @property
    def name(self) -> str:
        return STATUS_NAMES.get(self.status, "RESMPC_UNKNOWN")


@dataclass(frozen=True)
class CStep:
    u: np.ndarray
    n_t: int
    status: int
    q: int
    cost: float
    status_h: tuple
    cost_h: tuple

    @property
    def name(self) -> str:
        return STATUS_NAMES.get(self.status, "RESMPC_UNKNOWN")


@dataclass(frozen=True)
class CControl:
    """resmpc_control's result (residual, statistic, alarm: the n_sub processed sub-steps)."""
    u: np.ndarray
    status: int
    n_t: int
    q: int
    flags: int
    cost: float
    omega_hat: float
    omega: float
    ynorm: float
    statistic: np.ndarray
    alarm: np.ndarray
    residual: np.ndarray
    step: CStep

    @property
    def name(self) -> str:
        return STATUS_NAMES.get(self.status, "RESMPC_UNKNOWN")

    @property
    def flag_words(self) -> list[str]:
        return [w for b, w in CONTROL_FLAGS.items() if self.flags & b]


FEEDBACK_NAMES = {int(f): f.word for f in Feedback if f.word}


def _fb_code(feedback) -> int:
    return int(Feedback.from_word(feedback))


class _LayoutEntry(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char * 32), ("value", ctypes.c_ulong)]


def check_layout(exported: dict[str, int], structs: dict[str, type]) -> None:
    """LayoutError unless every struct's sizeof and field offsets equal the library's exported values."""
    diff = []
    for key, cls in structs.items():
        want = {key: ctypes.sizeof(cls)} | {f"{key}.{f[0]}": getattr(cls, f[0]).offset for f in cls._fields_}
        for k, v in want.items():
            if k not in exported:
                diff.append(f"{k}: not exported by the library")
            elif int(exported[k]) != int(v):
                diff.append(f"{k}: library {exported[k]}, binding {v}")
    if diff:
        raise LayoutError("the C library's struct layout differs from runtime/control/cbinding.py's ctypes structs ("
                          + "; ".join(diff) + "); rebuild the library from this checkout (make codegen) or "
                          "update the binding")


def default_library_path(prefix: str = DEFAULT_PREFIX) -> Path:
    """$RESMPC_LIB, else build/c/lib<prefix>.so of the current folder (what `make codegen` builds in a checkout);
    never a path inside the installed package."""
    env = os.environ.get("RESMPC_LIB")
    if env:
        return Path(env)
    return Path.cwd() / "build" / "c" / f"lib{prefix}.so"


class _Symbols:
    """The library's symbols under its prefix: .resmpc_step -> <prefix>_step."""

    def __init__(self, lib, prefix: str):
        self._lib, self._prefix = lib, prefix

    def name(self, default_name: str) -> str:
        return self._prefix + default_name[len(DEFAULT_PREFIX):]

    def __getattr__(self, default_name: str):
        try:
            return getattr(self._lib, self.name(default_name))
        except AttributeError:
            raise AttributeError(f"the library has no symbol {self.name(default_name)} (prefix {self._prefix!r}: "
                                 "generated with another --prefix?)") from None


class CLibrary:
    """The generated controller loaded with ctypes (prefix: its `resmpc codegen --prefix`)."""

    def __init__(self, path: str | Path | None = None, prefix: str = DEFAULT_PREFIX):
        try:
            self.prefix = check_prefix(prefix)
        except ValueError as e:
            raise LibraryError(str(e)) from None
        self.path = Path(path) if path is not None else default_library_path(prefix)
        if not self.path.exists():
            raise LibraryError(f"{self.path}: no such library (no compiled controller there); build one with "
                               "`resmpc build --config CONFIG --out DIR` (DIR/c/lib<prefix>.so) and pass --lib")
        if not self.path.is_file():
            raise LibraryError(f"{self.path}: is not a file (a directory?); pass the lib<prefix>.so")
        try:
            raw = ctypes.CDLL(str(self.path))
        except OSError as e:
            raise _unloadable(self.path, e) from None
        self._raw = raw
        lib = _Symbols(raw, self.prefix)
        self._lib = lib
        sym = lib.name
        try:
            dims = (ctypes.c_int * 8).in_dll(raw, sym("resmpc_dimensions"))
        except ValueError:
            others = sorted({name[:-len("_dimensions")] for name in _exported_names(self.path)
                             if name.endswith("_dimensions") and name != sym("resmpc_dimensions")})
            hint = (f" (it has the prefix {', '.join(map(repr, others))}: pass --prefix / prefix=)" if others else "")
            raise NotAControllerError(f"{self.path}: has no symbol {sym('resmpc_dimensions')}: not a ResMPC "
                                      f"controller with prefix {self.prefix!r}{hint}") from None
        self.n, self.m, self.nq, self.N, self.n_omega, self.n_y, self.substeps, self.window = (int(v) for v in dims)
        self.fingerprint = ctypes.cast(ctypes.addressof(ctypes.c_char.in_dll(raw, sym("resmpc_sets_fingerprint"))),
                                       ctypes.c_char_p).value.decode("ascii")
        self.certified = np.array(list((ctypes.c_ubyte * self.nq).in_dll(raw, sym("resmpc_certified"))), bool)
        real_bytes = _real_bytes(raw, sym, self.path)
        real = ctypes.c_float if real_bytes == 4 else ctypes.c_double
        #: the library's floating type (resmpc_real: double, or float in a RESMPC_SINGLE_PRECISION build); x0 and
        #: y are converted to it (a float64 state is rounded to the nearest float32 in a single-precision build)
        self.real_bytes, self.real = real_bytes, real
        self.dtype = np.dtype(np.float32 if real_bytes == 4 else np.float64)
        self.precision = "single" if real_bytes == 4 else "double"
        box = lambda name, k: np.array(list((real * k).in_dll(raw, sym(name))))  # noqa: E731
        self.x_min, self.x_max = box("resmpc_x_min", self.n), box("resmpc_x_max", self.n)
        self.u_min, self.u_max = box("resmpc_u_min", self.m), box("resmpc_u_max", self.m)
        nu, N = self.m, self.N

        class _Solution(ctypes.Structure):
            _fields_ = [("u", real * nu), ("cost", real), ("status", ctypes.c_int),
                        ("iterations", ctypes.c_int)]

        class _Step(ctypes.Structure):
            _fields_ = [("u", real * nu), ("n_t", ctypes.c_int), ("status", ctypes.c_int),
                        ("q", ctypes.c_int), ("cost", real), ("status_h", ctypes.c_int * N),
                        ("cost_h", real * N)]

        n, S, W = self.n, self.substeps, self.window
        self.lag = int(ctypes.c_int.in_dll(raw, sym("resmpc_det_lag")).value)   # kind "lag": L, else 0
        L1 = self.lag + 1

        class _Lag(ctypes.Structure):
            _fields_ = [("n_pending", ctypes.c_int), ("ok", ctypes.c_ubyte * L1), ("r", real * (L1 * n)),
                        ("W", real * (L1 * n * n)), ("IK", real * (L1 * n * n)),
                        ("b", real * (L1 * n))]

        wc = int(self.layout().get("const.df_warm_cuts", 0))    # absent: an older library (the check refuses it)
        if wc < 1:
            raise LayoutError(f"{self.path} exports no const.df_warm_cuts: built from an older code generation; "
                              "rebuild it (make codegen)")

        class _DFWarm(ctypes.Structure):
            _fields_ = [("q", ctypes.c_int), ("n_t", ctypes.c_int), ("n_cuts", ctypes.c_int),
                        ("row", ctypes.c_int * wc), ("signs", ctypes.c_ulonglong * wc),
                        ("y", real * wc)]

        class _Warm(ctypes.Structure):
            _fields_ = [("h", _DFWarm * max(N - 1, 1)),          # RESMPC_WARM_POOLS: horizons 2..N
                        ("n_t_last", ctypes.c_int)]

        class _Budget(ctypes.Structure):
            _fields_ = [("rounds", ctypes.c_int), ("work", ctypes.c_int)]

        class _Controller(ctypes.Structure):
            _fields_ = [("magic", ctypes.c_uint), ("started", ctypes.c_int), ("n_flags", ctypes.c_int),
                        ("head", ctypes.c_int), ("x", real * n), ("P", real * (n * n)),
                        ("u_prev", real * nu), ("alarm", ctypes.c_ubyte * W), ("lag", _Lag),
                        ("warm", _Warm), ("budget", _Budget), ("selection", ctypes.c_int),
                        ("hold_boost", real), ("hold_decay", real),
                        ("omega_held", real)]

        class _Control(ctypes.Structure):
            _fields_ = [("u", real * nu), ("status", ctypes.c_int), ("n_t", ctypes.c_int),
                        ("q", ctypes.c_int), ("flags", ctypes.c_int), ("cost", real),
                        ("omega_hat", real), ("omega", real), ("ynorm", real),
                        ("n_sub", ctypes.c_int), ("statistic", real * S), ("alarm", ctypes.c_ubyte * S),
                        ("residual", real * (S * n)), ("step", _Step)]

        self.ControllerState = _Controller
        self.WarmState = _Warm
        self.Budget = _Budget
        self._check_layout(dict(solution=_Solution, step_result=_Step, controller=_Controller,
                                control_result=_Control, warm=_Warm, df_warm=_DFWarm, budget=_Budget))
        x_t = np.ctypeslib.ndpointer(dtype=self.dtype, ndim=1, shape=(self.n,), flags="C_CONTIGUOUS")
        lib.resmpc_solve_with.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, x_t, ctypes.POINTER(_Solution)]
        lib.resmpc_solve_with.restype = ctypes.c_int
        lib.resmpc_step_with.argtypes = [ctypes.c_int, ctypes.c_int, x_t, ctypes.POINTER(_Step)]
        lib.resmpc_step_with.restype = ctypes.c_int
        lib.resmpc_step_ws.argtypes = [ctypes.POINTER(_Warm), ctypes.c_int, ctypes.c_int, x_t, ctypes.POINTER(_Step)]
        lib.resmpc_step_ws.restype = ctypes.c_int
        lib.resmpc_step_budget.argtypes = [ctypes.POINTER(_Warm), ctypes.c_int, ctypes.c_int, x_t,
                                           ctypes.POINTER(_Budget), ctypes.POINTER(_Step)]
        lib.resmpc_step_budget.restype = ctypes.c_int
        lib.resmpc_warm_reset.argtypes = [ctypes.POINTER(_Warm)]
        lib.resmpc_warm_reset.restype = ctypes.c_int
        for f in ("resmpc_has_ff", "resmpc_default_feedback"):
            getattr(lib, f).argtypes = []
            getattr(lib, f).restype = ctypes.c_int
        lib.resmpc_status_name.argtypes = [ctypes.c_int]
        lib.resmpc_status_name.restype = ctypes.c_char_p
        lib.resmpc_has_df.argtypes = []
        lib.resmpc_has_df.restype = ctypes.c_int
        lib.resmpc_controller_init.argtypes = [ctypes.POINTER(_Controller)]
        lib.resmpc_controller_init.restype = ctypes.c_int
        ysub_t = np.ctypeslib.ndpointer(dtype=self.dtype, ndim=2, flags="C_CONTIGUOUS")
        lib.resmpc_control.argtypes = [ctypes.POINTER(_Controller), x_t, ysub_t, ctypes.c_int,
                                       ctypes.POINTER(_Control)]
        lib.resmpc_control.restype = ctypes.c_int
        self._ctl = _Control()
        self._ctl_p = ctypes.byref(self._ctl)
        self._no_sub = np.zeros((1, self.n), self.dtype)
        self.threshold = float(real.in_dll(raw, sym("resmpc_det_threshold")).value)
        self.margin = float(real.in_dll(raw, sym("resmpc_det_margin")).value)
        # the grid-point selection resmpc_controller_init puts in the state ([detector] selection of the sets)
        self.selection = SELECTIONS[int(ctypes.c_int.in_dll(raw, sym("resmpc_det_selection")).value)]
        self.hold_boost = float(real.in_dll(raw, sym("resmpc_det_hold_boost")).value)
        self.hold_decay = float(real.in_dll(raw, sym("resmpc_det_hold_decay")).value)
        self.hold_start = float(real.in_dll(raw, sym("resmpc_det_hold_start")).value)
        self._sol, self._step = _Solution(), _Step()
        self._sol_p, self._step_p = ctypes.byref(self._sol), ctypes.byref(self._step)
        self.has_df = bool(lib.resmpc_has_df())
        self.has_ff = bool(lib.resmpc_has_ff())
        # what RESMPC_FEEDBACK_DEFAULT (resmpc_step, resmpc_control) resolves to: "full", "fixed" or None
        self.default_feedback = FEEDBACK_NAMES.get(int(lib.resmpc_default_feedback()))

    def layout(self) -> dict[str, int]:
        """The library's exported struct layout {"solution": sizeof, "solution.u": offsetof, ...}."""
        try:
            count = int(ctypes.c_int.in_dll(self._raw, self._lib.name("resmpc_layout_count")).value)
            table = (_LayoutEntry * count).in_dll(self._raw, self._lib.name("resmpc_layout"))
        except ValueError:
            raise LayoutError(f"{self.path} exports no struct layout ({self._lib.name('resmpc_layout')}): built from "
                              "an older code generation; rebuild it (make codegen)") from None
        return {e.name.decode("ascii"): int(e.value) for e in table}

    def _check_layout(self, structs: dict) -> None:
        check_layout(self.layout(), structs)

    @property
    def horizons(self) -> list[int]:
        """Horizons of the default feedback (resmpc_step / resmpc_control): 1..N, or [1] without N_t >= 2."""
        return self.horizons_for(None)

    def horizons_for(self, feedback: str | None) -> list[int]:
        """Horizons compiled in for feedback "full" (DF), "fixed" (FF) or None (the default)."""
        kind = self.default_feedback if feedback is None else feedback
        have = {"full": self.has_df, "fixed": self.has_ff}.get(kind, False)
        return list(range(1, self.N + 1)) if have else [1]

    def status_name(self, status: int) -> str:
        return self._lib.resmpc_status_name(int(status)).decode("ascii")

    def _x(self, x0) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):   # float build: |x| > FLT_MAX rounds to inf (IEEE)
            x = np.ascontiguousarray(x0, dtype=self.dtype)     # no copy for a C-contiguous array of the real type
        if x.ndim != 1:
            x = x.reshape(-1)
        if x.shape != (self.n,):
            raise ValueError(f"x0 must have shape ({self.n},), got {np.shape(x0)}")
        return x

    def solve(self, q: int, n_t: int, x0, *, raise_errors: bool = True, feedback: str | None = None) -> CSolution:
        """resmpc_solve_with(feedback, q, n_t, x0): one horizon (feedback None: the library default)."""
        st = self._lib.resmpc_solve_with(_fb_code(feedback), int(q), int(n_t), self._x(x0), self._sol_p)
        s = self._sol
        r = CSolution(np.array(s.u[:], float), float(s.cost), int(st), int(s.iterations))
        if raise_errors and st >= FIRST_ERROR:
            raise ResmpcError(st, r.name, r.u, r, f"resmpc_solve(q={q}, n_t={n_t})")
        return r

    def step(self, q: int, x0, *, raise_errors: bool = True, feedback: str | None = None, warm=None,
             budget: tuple[int, int] | None = None) -> CStep:
        """resmpc_step_with(feedback, q, x0): all horizons, least cost, fallback. warm: a new_warm() state:
        resmpc_step_ws, the DF horizons started from (and updating) its cut pools. budget: (rounds, work)
        of the DF horizons together, 0 = no limit (resmpc_step_budget; warm may be None)."""
        if budget is not None:
            b = self.Budget(*(int(v) for v in budget))
            st = self._lib.resmpc_step_budget(ctypes.byref(warm) if warm is not None else None, _fb_code(feedback),
                                              int(q), self._x(x0), ctypes.byref(b), self._step_p)
        elif warm is None:
            st = self._lib.resmpc_step_with(_fb_code(feedback), int(q), self._x(x0), self._step_p)
        else:
            st = self._lib.resmpc_step_ws(ctypes.byref(warm), _fb_code(feedback), int(q), self._x(x0), self._step_p)
        s = self._step
        r = CStep(np.array(s.u[:], float), int(s.n_t), int(st), int(s.q), float(s.cost),
                  tuple(int(v) for v in s.status_h), tuple(float(v) for v in s.cost_h))
        if raise_errors and st >= FIRST_ERROR:
            raise ResmpcError(st, r.name, r.u, r, f"resmpc_step(q={q})")
        return r

    def new_warm(self):
        """A fresh caller-owned resmpc_warm (ctypes struct): empty cut pools."""
        w = self.WarmState()
        rc = self._lib.resmpc_warm_reset(ctypes.byref(w))
        if rc != OK:
            raise ResmpcError(rc, STATUS_NAMES.get(rc, "RESMPC_UNKNOWN"), call="resmpc_warm_reset")
        return w

    def new_controller(self):
        """A fresh caller-owned resmpc_controller (ctypes struct), initialised."""
        st = self.ControllerState()
        self.controller_init(st)
        return st

    def controller_init(self, state) -> None:
        rc = self._lib.resmpc_controller_init(ctypes.byref(state))
        if rc != OK:
            raise ResmpcError(rc, STATUS_NAMES.get(rc, "RESMPC_UNKNOWN"), call="resmpc_controller_init")

    def control(self, state, y, y_sub=None) -> CControl:
        """resmpc_control(state, y, y_sub, n_sub): one period of Algorithm 2 in C.

        y_sub: the (n_sub, n) sub-step measurements of the period that ended (None: 0 sub-steps).
        Never raises for a C status (the result carries it; u is always the input to apply)."""
        if y_sub is None:
            ys, k = self._no_sub, 0
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                ys = np.ascontiguousarray(y_sub, dtype=self.dtype).reshape(-1, self.n)
            k = ys.shape[0]
            if k == 0:
                ys = self._no_sub
        st = self._lib.resmpc_control(ctypes.byref(state), self._x(y), ys, int(k), self._ctl_p)
        c = self._ctl
        s = c.step
        step = CStep(np.array(s.u[:], float), int(s.n_t), int(s.status), int(s.q), float(s.cost),
                     tuple(int(v) for v in s.status_h), tuple(float(v) for v in s.cost_h))
        ns = int(c.n_sub)
        return CControl(np.array(c.u[:], float), int(st), int(c.n_t), int(c.q), int(c.flags), float(c.cost),
                        float(c.omega_hat), float(c.omega), float(c.ynorm), np.array(c.statistic[:ns], float),
                        np.array(c.alarm[:ns], bool), np.array(c.residual[:ns * self.n], float).reshape(ns, self.n),
                        step)

    def check_sets(self, sets) -> None:
        """ValueError unless this library was generated from `sets`."""
        fp = sets_fingerprint(sets)
        if fp != self.fingerprint:
            raise SetsMismatchError(f"{self.path}: was generated from other sets (fingerprint {self.fingerprint[:12]}..., "
                                    f"these sets {fp[:12]}...); regenerate it: resmpc codegen --sets SETS --out "
                                    "generated_c")


def _real_bytes(raw, sym, path: Path) -> int:
    """sizeof(resmpc_real) from the library's self-description (resmpc_real_bytes: 8 double, 4 float)."""
    try:
        rb = int(ctypes.c_int.in_dll(raw, sym("resmpc_real_bytes")).value)
    except ValueError:
        raise LayoutError(f"{path}: exports no {sym('resmpc_real_bytes')} (its floating type is unknown): built from an "
                          "older code generation; rebuild it (make codegen)") from None
    if rb not in (4, 8):
        raise LayoutError(f"{path}: resmpc_real_bytes = {rb}: neither float (4) nor double (8)")
    return rb


def _exported_names(path: Path) -> list[str]:
    """Dynamic symbol names of an ELF shared library (nm -D; [] when nm is missing or fails)."""
    import shutil
    import subprocess
    if shutil.which("nm") is None:
        return []
    try:
        p = subprocess.run(["nm", "-D", "--defined-only", str(path)], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return []
    return [ln.split()[-1] for ln in p.stdout.splitlines() if ln.strip()]


_LIBS: dict[tuple[str, str], CLibrary] = {}


def load_library(path: str | Path | None = None, prefix: str = DEFAULT_PREFIX) -> CLibrary:
    """CLibrary for path (cached per resolved path: ctypes cannot unload a library)."""
    p = str((Path(path) if path is not None else default_library_path(prefix)).resolve())
    if (p, prefix) not in _LIBS:
        _LIBS[(p, prefix)] = CLibrary(p, prefix=prefix)
    return _LIBS[(p, prefix)]


class CSolver:
    """The C library behind ReferenceSolver's interface (for ResilientController's solver hook).

    horizons: None = every horizon the library has (1..N with the DF solvers, else [1]).
    A set equal to that runs resmpc_step (choice and fallback in C); a proper subset
    runs resmpc_solve per horizon with the same tie rule in Python. A horizon the
    library does not have is a ValueError.
    """

    def __init__(self, sets, *, horizons=None, lib: CLibrary | None = None, lib_path: str | Path | None = None,
                 feedback: str | None = None):
        self.lib = lib if lib is not None else load_library(lib_path)
        self.lib.check_sets(sets)
        self.sets = sets
        _fb_code(feedback)
        self.feedback = feedback if feedback is not None else self.lib.default_feedback
        avail = self.lib.horizons_for(self.feedback)
        if feedback is not None and horizons is None and int(sets.N) >= 2 and avail == [1]:
            # asked for a kind of N_t >= 2 horizons the library does not have: refused, never N_t = 1 in silence
            raise LibraryError(f"{self.lib.path} has no {feedback!r} horizons N_t = 2..{int(sets.N)} (built without "
                               f"{'RESMPC_WITH_DF' if feedback == 'full' else 'RESMPC_WITH_FF'}): rebuild with "
                               f"`resmpc build --feedback {feedback}`, or ask for the horizons N_t = 1 only")
        hs = list(avail) if horizons is None else sorted({int(h) for h in horizons})
        missing = [h for h in hs if h not in avail]
        if not hs or missing:
            why = {"full": "RESMPC_WITH_DF", "fixed": "RESMPC_WITH_FF"}.get(self.feedback, "RESMPC_WITH_DF / _FF")
            raise ValueError(f"horizons {missing or hs} are not in the C library {self.lib.path} for feedback "
                             f"{self.feedback!r} (it has {avail}; built without {why})")
        self.horizons = hs
        self._fb = self.feedback if self.feedback in ("full", "fixed") else None
        self._use_step = hs == avail

    def _raise_input_error(self, e: ResmpcError, x0) -> None:
        """The reference's exceptions for invalid x0 (so ResilientController's handling applies)."""
        if e.status == Status.ERR_OUTSIDE_X:
            x = np.asarray(x0, float).reshape(-1)
            lo, hi = self.sets.x_min, self.sets.x_max
            bad = [(i, float(x[i]), float(lo[i]), float(hi[i])) for i in range(len(x))
                   if x[i] < lo[i] - 1e-9 or x[i] > hi[i] + 1e-9]
            raise StateOutsideX(x, bad) from e
        if e.status == Status.ERR_NONFINITE:
            raise ValueError(f"x0 has non-finite entries: {np.asarray(x0, float).tolist()}") from e
        raise ValueError(str(e)) from e

    def _qpsol(self, h: int, status: int, cost: float, u) -> QPSolution:
        word = _H_STATUS.get(status, STATUS_NAMES.get(status, "RESMPC_UNKNOWN"))
        ok = status == OK
        return QPSolution(h, word, cost if ok else float("nan"),
                          np.asarray(u, float).reshape(1, -1) if ok else None, None, None, 0.0, STATUS_NAMES.get(status, ""))

    def solve_one(self, q: int, n_t: int, x0, *, checked: bool = False) -> QPSolution:
        try:
            s = self.lib.solve(q, n_t, x0, feedback=self._fb)
        except ResmpcError as e:
            if e.status == Status.ERR_BAD_HORIZON or e.status >= Status.ERR_ITER:   # a result, not an input error
                return self._qpsol(n_t, e.status, 0.0, e.u)
            self._raise_input_error(e, x0)
        return self._qpsol(n_t, s.status, s.cost, s.u)

    def solve(self, q: int, x0) -> AdaptiveResult:
        t0 = time.perf_counter()
        if self._use_step:
            try:
                r = self.lib.step(q, x0, feedback=self._fb)
            except ResmpcError as e:
                self._raise_input_error(e, x0)
            sols = {h: self._qpsol(h, r.status_h[h - 1], r.cost_h[h - 1], r.u) for h in self.horizons}
            dt = time.perf_counter() - t0
            if r.status == FALLBACK:
                return AdaptiveResult(r.u, "fallback", 0, float("nan"), q, sols, dt)
            return AdaptiveResult(r.u, "ok", r.n_t, r.cost, q, sols, dt)
        sols = {h: self.solve_one(q, h, x0) for h in self.horizons}
        ok = [(s.cost, h) for h, s in sols.items() if s.status == "ok"]
        dt = time.perf_counter() - t0
        if not ok:
            u = fallback_input(self.sets, self.sets.points[q], np.asarray(x0, float))
            return AdaptiveResult(u, "fallback", 0, float("nan"), q, sols, dt)
        h = tie_choice({h: c for c, h in ok})
        return AdaptiveResult(np.array(sols[h].v[0], float), "ok", h, sols[h].cost, q, sols, dt)

    def feasible(self, q: int, x0) -> bool:
        try:
            return any(self.solve_one(q, h, x0).status == "ok" for h in self.horizons)
        except ValueError:
            return False


class CController(ResilientController):
    """ResilientController (runtime/control/resilient.py) with the per-step solve in the generated C.

    Same arguments as ResilientController (mode 'oracle' | 'detector', detector, margin),
    plus horizons (see CSolver), lib / lib_path (default build/c/libresmpc.so), step_budget
    (detector mode: the resmpc_budget (rounds, work) put in the controller state at every reset;
    None keeps the library's compiled default), selection (detector mode: "paper" | "hold" put in the state at
    every reset, with hold_boost / hold_decay of `detector` when given, else the compiled ones; None: the library's).
    """

    def __init__(self, sets, *, mode: str = "oracle", horizons=None, lib: CLibrary | None = None,
                 lib_path: str | Path | None = None, detector=None, margin: float | None = None,
                 feedback: str | None = None, step_budget=None, selection: str | None = None):
        self.step_budget = parse_step_budget(step_budget)
        self._selection = None                # detector mode: (selection, hold_boost, hold_decay) of the state
        if self.step_budget is not None and mode != "detector":
            raise ValueError("step_budget applies to resmpc_control, i.e. mode='detector'")
        solver = CSolver(sets, horizons=horizons, lib=lib, lib_path=lib_path, feedback=feedback)
        lib = solver.lib
        if mode == "detector":
            if solver.horizons != [1] and solver.feedback != lib.default_feedback:
                raise ValueError(f"detector mode runs resmpc_control, which uses the library's default feedback "
                                 f"({lib.default_feedback!r}); feedback {feedback!r} needs a library built with "
                                 "only that kind (e.g. RESMPC_WITH_DF=OFF for 'fixed')")
            from resmpc.runtime.control.detector import detector_params_from_sets
            compiled = detector_params_from_sets(sets)
            if detector is not None and not _same_detector(detector, compiled):
                raise ValueError("the C library runs the detector compiled from its sets (threshold "
                                 f"{compiled.threshold:.6g}, window {compiled.window}); these detector parameters "
                                 "differ: change [detector] in the config, re-run `resmpc offline` and `make codegen`")
            if margin is not None and abs(float(margin) - lib.margin) > 1e-12:
                raise ValueError(f"margin {margin} differs from the compiled detector margin {lib.margin}; "
                                 "regenerate the library from sets with that margin")
            if solver.horizons != lib.horizons:
                raise ValueError("detector mode runs resmpc_control, i.e. every horizon of the library "
                                 f"({lib.horizons}); horizons={horizons} cannot be restricted")
            src = detector if detector is not None else compiled
            selection = selection or lib.selection
            self._selection = (SELECTIONS.index(selection), float(src.hold_boost), float(src.hold_decay),
                               float(src.hold_start)) if selection == "hold" else \
                (0, lib.hold_boost, lib.hold_decay, lib.hold_start)
            detector = replace(compiled, selection=selection, hold_boost=self._selection[1],
                               hold_decay=self._selection[2], hold_start=self._selection[3]) \
                if selection in SELECTIONS else compiled
            margin = lib.margin
        super().__init__(sets, mode=mode, horizons=solver.horizons, detector=detector,
                         margin=0.0 if margin is None else margin, solver=solver, selection=selection)
        self.horizons = solver.horizons
        self.lib = lib
        self.state = lib.new_controller()
        self._set_budget()
        self.last_control: CControl | None = None

    def _set_budget(self) -> None:
        if self.step_budget is not None:
            self.state.budget.rounds, self.state.budget.work = self.step_budget
        if self._selection is not None:       # detector mode: the selection of this controller
            (self.state.selection, self.state.hold_boost, self.state.hold_decay,
             self.state.omega_held) = self._selection

    def reset(self) -> None:
        super().reset()
        self.lib.controller_init(self.state)
        self._set_budget()
        self.last_control = None

    def step(self, y, y_sub, u_prev, omega_next) -> StepResult:
        if self.mode != "detector":
            return super().step(y, y_sub, u_prev, omega_next)
        y = np.asarray(y, float).reshape(-1)
        if y.shape != (self.sets.n,):
            raise ValueError(f"y must have shape ({self.sets.n},), got {y.shape}")
        t0 = time.perf_counter()
        c = self.lib.control(self.state, y, y_sub)
        dt = time.perf_counter() - t0
        self.last_control = c
        words = c.flag_words
        sel = [w for w in words if w in ("omega_above_certified", "ynorm_above_grid", "no_certified_point")]
        st = c.step
        statuses = {h: _H_STATUS.get(st.status_h[h - 1], STATUS_NAMES.get(st.status_h[h - 1], "RESMPC_UNKNOWN"))
                    for h in self.horizons}
        costs = {h: (st.cost_h[h - 1] if st.status_h[h - 1] == OK else float("nan")) for h in self.horizons}
        ok = c.n_t > 0
        # why no horizon was applied: the step's own status (a state reset, RESMPC_ERR_STATE, still ran a step)
        why = c.status if c.status == Status.ERR_ARG else st.status
        reason = "" if ok else ("no certified grid point for this ||y|| level" if "no_certified_point" in words
                                else _FALLBACK_REASON.get(why, STATUS_NAMES.get(why, "RESMPC_UNKNOWN")))
        info = {"omega": c.omega, "ynorm": c.ynorm, "q": c.q, "flags": sel,
                "omega_flag": "omega_above_certified" if "omega_above_certified" in sel else "",
                "reason": reason, "statuses": statuses, "costs": costs, "seconds": dt,
                "det_statistic": c.statistic.tolist(), "det_flag": c.alarm.tolist(),
                "c_status": c.name, "c_flags": words}
        return self._done(info, StepResult(u=c.u, status="ok" if ok else "fallback", n_t=c.n_t, q=c.q,
                                           cost=c.cost if ok else float("nan"), omega_hat=c.omega))


def _same_detector(a, b) -> bool:
    return (a.window == b.window and a.kind == b.kind and a.lag == b.lag
            and abs(a.threshold - b.threshold) <= 1e-12 * (1 + abs(b.threshold))
            and all(np.allclose(getattr(a, k), getattr(b, k), rtol=1e-12, atol=1e-15)
                    for k in ("As", "Bs", "Qf", "Rf", "P0")))


def library_usable(sets, lib_path) -> tuple[bool, str]:
    """(True, path) when the library at lib_path (None: the default) loads and belongs to sets, else
    (False, why): the studies run the Python reference instead and say so."""
    path = Path(lib_path) if lib_path else default_library_path()
    if not path.exists():
        return False, f"{path} not found (build the controller first: `resmpc build`)"
    try:
        load_library(path).check_sets(sets)
    except (OSError, ValueError, LibraryError) as err:
        return False, str(err)
    return True, str(path)
