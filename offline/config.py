"""Problem configuration: TOML file -> validated, frozen dataclasses.

Every user mistake raises `ConfigError` naming the file, the field and what was
expected, so the CLI can print one line instead of a traceback (docs/FORMULATION.md §1).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from resmpc.errors import Error


class ConfigError(Error, ValueError):
    """A problem file is malformed; the message names file, field and expectation."""

    def __init__(self, source: str, fieldname: str, expected: str, got: Any = None):
        self.source = source
        self.field = fieldname
        self.expected = expected
        msg = f"{source}: field '{fieldname}': expected {expected}"
        if got is not None:
            text = repr(got)
            msg += f", got {text if len(text) < 80 else text[:77] + '...'}"
        super().__init__(msg)


@dataclass(frozen=True, eq=False)
class ModelConfig:
    form: str                 # "continuous" | "discrete"
    A: np.ndarray             # continuous A_c or discrete A_tau
    B: np.ndarray
    tau: float                # control period [s]
    substeps: int             # plant / detector sub-steps per control period
    discretization: str       # "zoh" | "euler" (continuous form only)
    mismatch: str = "bound"   # "bound": add the model/truth mismatch to d_bar; "ignore": paper-faithful


@dataclass(frozen=True, eq=False)
class ConstraintConfig:
    x_min: np.ndarray
    x_max: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray


@dataclass(frozen=True, eq=False)
class CostConfig:
    Q: np.ndarray
    R: np.ndarray
    N: int


@dataclass(frozen=True, eq=False)
class DosUncertaintyConfig:
    """The paper's noise / model-error / attack description (docs/FORMULATION.md §2)."""
    chi_bar: np.ndarray       # multiplicative measurement noise bound (diagonal)
    eps_bar: np.ndarray       # additive measurement noise bound
    eta: np.ndarray           # Lipschitz constants of the unmodeled dynamics
    d_ext: np.ndarray         # external input-disturbance bound
    attack_model: str         # "exact" | "averaged"
    form: str = "dos"


@dataclass(frozen=True, eq=False)
class PolytopicUncertaintyConfig:
    """User-given uncertainty (Bujarbaruah et al. 2021 form): vertices and boxes."""
    dA_vertices: np.ndarray   # (nA, n, n)
    dB_vertices: np.ndarray   # (nB, n, m)
    w_max: np.ndarray         # additive box |w| <= w_max
    wbar: np.ndarray | None   # net-additive bound for N_t > 1 (None: computed)
    form: str = "polytopic"


@dataclass(frozen=True, eq=False)
class GridConfig:
    n_omega: int
    omega_max: float
    n_y: int


@dataclass(frozen=True, eq=False)
class GainConfig:
    design: str               # "lqr" | "place" | "given"
    shared: bool              # one gain for all omega levels (nests terminal sets)
    shared_omega: float       # omega used for the shared LQR design
    K: np.ndarray | None      # given gain, u = K x
    poles: np.ndarray | None  # closed-loop poles for "place"


@dataclass(frozen=True, eq=False)
class TerminalConfig:
    max_iter: int
    tol: float                # containment / redundancy tolerance (scaled units)


# the omega a resilient controller selects its grid point with ([detector] selection; offline/detection.py)
SELECTIONS = ("paper", "hold")


@dataclass(frozen=True, eq=False)
class DetectorConfig:
    Qf: np.ndarray
    Rf: np.ndarray
    P0: np.ndarray
    false_alarm: float
    threshold: float | None   # None: chi-square quantile for false_alarm
    window: int               # moving-average window [sub-steps]
    margin: float             # added to omega-hat before picking the grid level
    visibility_level: float | None = None   # |u| above which a blocked sub-step counts as visible
                                            # (conditioned TPR); None: from the filter (experiment.py)
    kind: str = "chi2"        # "chi2": r' S^-1 r > T; "glr": input-blocked vs input-applied likelihood ratio;
                              # "lag": fixed-lag likelihood ratio over L later sub-steps (NOT IN THE PAPER)
    tuning_seeds: tuple[int, int] | None = None   # [first, end) seeds the threshold was tuned on (provenance)
    alt_threshold: float | None = None   # threshold of the other kind (chi2 <-> glr), replayed for comparison
    lag: int = 0              # kind "lag": sub-steps after sub-step k whose innovations decide it (1..substeps)
    compare: dict | None = None   # {kind: threshold} of per-sub-step tests (chi2, glr) replayed for comparison
    selection: str = "paper"  # omega used for the grid point: "paper" (omega_hat + margin) or "hold" (NOT IN THE
                              # PAPER: alarm-triggered hold with slow decay, offline/detection.py)
    hold_boost: float = 0.1   # "hold": added to omega_hat + margin while the window holds an alarm
    hold_decay: float = 0.002  # "hold": the held omega drops by this much per control period
    hold_start: float = 0.5   # "hold": the held omega at a (re)start, before any evidence


@dataclass(frozen=True, eq=False)
class SimulationConfig:
    t_final: float
    attack_start: float
    omega_min: float          # nominal scenario: per-period omega range
    omega_max: float
    stress_period: float
    stress_min: float
    stress_max: float


@dataclass(frozen=True, eq=False)
class ProblemConfig:
    name: str
    source: str
    model: ModelConfig
    constraints: ConstraintConfig
    cost: CostConfig
    uncertainty: DosUncertaintyConfig | PolytopicUncertaintyConfig
    grid: GridConfig
    gain: GainConfig
    terminal: TerminalConfig
    detector: DetectorConfig
    simulation: SimulationConfig
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def n(self) -> int:
        return self.model.A.shape[0]

    @property
    def m(self) -> int:
        return self.model.B.shape[1]


# --------------------------------------------------------------------------
# field readers


class _Section:
    """Reads typed fields from one TOML table and rejects unknown keys."""

    def __init__(self, source: str, name: str, table: Any, allowed: set[str]):
        self.source, self.name = source, name
        if table is None:
            table = {}
        if not isinstance(table, dict):
            raise ConfigError(source, name, "a table [" + name + "]", table)
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise ConfigError(source, f"{name}.{unknown[0]}" if name else unknown[0],
                              "one of the known keys " + ", ".join(sorted(allowed)), "unknown key")
        self.table = table

    def path(self, key: str) -> str:
        return f"{self.name}.{key}" if self.name else key

    def has(self, key: str) -> bool:
        return key in self.table

    def _get(self, key: str, default: Any):
        if key in self.table:
            return self.table[key]
        if default is _REQUIRED:
            raise ConfigError(self.source, self.path(key), "a value (required field is missing)")
        return default

    def number(self, key: str, default: Any = None, *, positive=False, nonneg=False,
               lo=None, hi=None) -> float:
        v = self._get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(self.source, self.path(key), "a finite number", v)
        v = float(v)
        if positive and v <= 0:
            raise ConfigError(self.source, self.path(key), "a positive number", v)
        if nonneg and v < 0:
            raise ConfigError(self.source, self.path(key), "a non-negative number", v)
        if lo is not None and v < lo or hi is not None and v > hi:
            raise ConfigError(self.source, self.path(key), f"a number in [{lo}, {hi}]", v)
        return v

    def integer(self, key: str, default: Any = None, *, minimum: int = 1) -> int:
        v = self._get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise ConfigError(self.source, self.path(key), f"an integer >= {minimum}", v)
        return int(v)

    def choice(self, key: str, options: tuple[str, ...], default: Any = None) -> str:
        v = self._get(key, default)
        if v not in options:
            raise ConfigError(self.source, self.path(key), "one of " + ", ".join(map(repr, options)), v)
        return v

    def seed_range(self, key: str) -> tuple[int, int]:
        """A half-open seed range [first, end) with 0 <= first < end."""
        v = self._get(key, _REQUIRED)
        if (not isinstance(v, list) or len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, int) for x in v)
                or not 0 <= v[0] < v[1]):
            raise ConfigError(self.source, self.path(key), "[first, end) integers with 0 <= first < end", v)
        return int(v[0]), int(v[1])

    def boolean(self, key: str, default: Any = None) -> bool:
        v = self._get(key, default)
        if not isinstance(v, bool):
            raise ConfigError(self.source, self.path(key), "true or false", v)
        return v

    def array(self, key: str, shape: tuple, default: Any = None, *, nonneg=False,
              positive=False, what: str | None = None) -> np.ndarray:
        """Numeric array of the given shape (None entries in shape are free)."""
        v = self._get(key, default)
        desc = what or _shape_text(shape)
        if not _all_numbers(v):
            raise ConfigError(self.source, self.path(key), desc + " (numbers only, no strings or booleans)", v)
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(self.source, self.path(key), desc, v) from None
        if a.dtype == object or a.ndim != len(shape) or any(
                s is not None and s != t for s, t in zip(shape, a.shape)):
            raise ConfigError(self.source, self.path(key), desc, f"shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(self.source, self.path(key), desc + " of finite numbers", v)
        if nonneg and np.any(a < 0):
            raise ConfigError(self.source, self.path(key), desc + " with non-negative entries", v)
        if positive and np.any(a <= 0):
            raise ConfigError(self.source, self.path(key), desc + " with positive entries", v)
        return a

    def weight(self, key: str, dim: int, default: Any = None, *, definite: bool) -> np.ndarray:
        """A symmetric weight: a dim x dim matrix or a length-dim diagonal."""
        v = self._get(key, default)
        what = f"a {dim}x{dim} symmetric matrix or a length-{dim} diagonal"
        if not _all_numbers(v):
            raise ConfigError(self.source, self.path(key), what + " (numbers only, no strings or booleans)", v)
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(self.source, self.path(key), what, v) from None
        if a.ndim == 0:
            a = a.reshape(1)
        if a.ndim == 1 and a.shape[0] == dim:
            a = np.diag(a)
        if a.shape != (dim, dim) or not np.all(np.isfinite(a)):
            raise ConfigError(self.source, self.path(key), what + " of finite numbers", v)
        if not np.allclose(a, a.T, atol=1e-12):
            raise ConfigError(self.source, self.path(key), what + " (it is not symmetric)", v)
        ev = np.linalg.eigvalsh(a)
        if definite and ev.min() <= 1e-12 * max(1.0, ev.max()):
            raise ConfigError(self.source, self.path(key), "a positive definite matrix", v)
        if not definite and ev.min() < -1e-12 * max(1.0, ev.max()):
            raise ConfigError(self.source, self.path(key), "a positive semidefinite matrix", v)
        return a


_REQUIRED = object()


def _all_numbers(v) -> bool:
    """True for a number or (nested) list of numbers; booleans and strings are not numbers."""
    if isinstance(v, (list, tuple)):
        return all(_all_numbers(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _shape_text(shape: tuple) -> str:
    dims = ["n" if s is None else str(s) for s in shape]
    if len(shape) == 1:
        return f"a list of {dims[0]} numbers"
    return "a " + "x".join(dims) + " nested list"


# --------------------------------------------------------------------------


_TOP = {"name", "model", "constraints", "cost", "uncertainty", "grid", "gain",
        "terminal", "detector", "simulation"}


def load_config(path: str | Path) -> ProblemConfig:
    """Read and validate a problem file; raise ConfigError on any mistake."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(source, "<file>", "a readable TOML file", str(e)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(source, "<syntax>", "valid TOML", str(e)) from None
    return parse_config(data, source)


def parse_config(data: dict, source: str = "<config>") -> ProblemConfig:
    """Validate an already-parsed TOML document."""
    top = _Section(source, "", data, _TOP)
    name = top._get("name", "problem")
    if not isinstance(name, str) or not name.isidentifier():
        raise ConfigError(source, "name", "an identifier-like string (letters, digits, _)", name)

    s = _Section(source, "model", data.get("model", _missing(source, "model", data)),
                 {"form", "A", "B", "tau", "substeps", "discretization", "mismatch"})
    form = s.choice("form", ("continuous", "discrete"), "continuous")
    A = s.array("A", (None, None), _REQUIRED, what="a square n x n nested list")
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise ConfigError(source, "model.A", "a square n x n nested list", f"shape {A.shape}")
    B = s.array("B", (n, None), _REQUIRED, what=f"a {n} x m nested list (one row per state)")
    m = B.shape[1]
    if m == 0:
        raise ConfigError(source, "model.B", "at least one input column", f"shape {B.shape}")
    model = ModelConfig(form, A, B, s.number("tau", _REQUIRED, positive=True),
                        s.integer("substeps", 20), s.choice("discretization", ("zoh", "euler"), "zoh"),
                        s.choice("mismatch", ("bound", "ignore"), "bound"))

    s = _Section(source, "constraints", data.get("constraints", _missing(source, "constraints", data)),
                 {"x_min", "x_max", "u_min", "u_max"})
    x_min, x_max = s.array("x_min", (n,), _REQUIRED), s.array("x_max", (n,), _REQUIRED)
    u_min, u_max = s.array("u_min", (m,), _REQUIRED), s.array("u_max", (m,), _REQUIRED)
    for lo, hi, key in ((x_min, x_max, "x"), (u_min, u_max, "u")):
        if np.any(hi <= lo):
            raise ConfigError(source, f"constraints.{key}_max",
                              f"every entry strictly above constraints.{key}_min (non-empty box)",
                              hi.tolist())
        if not (np.all(lo < 0) and np.all(hi > 0)):
            raise ConfigError(source, f"constraints.{key}_min",
                              "a box with the origin in its interior (min < 0 < max)", lo.tolist())
    cons = ConstraintConfig(x_min, x_max, u_min, u_max)

    s = _Section(source, "cost", data.get("cost", _missing(source, "cost", data)), {"Q", "R", "N"})
    cost = CostConfig(s.weight("Q", n, _REQUIRED, definite=False), s.weight("R", m, _REQUIRED, definite=True),
                      s.integer("N", _REQUIRED))

    unc_table = data.get("uncertainty", _missing(source, "uncertainty", data))
    uform = unc_table.get("form", "dos") if isinstance(unc_table, dict) else "dos"
    if uform == "polytopic":
        s = _Section(source, "uncertainty", unc_table, {"form", "dA_vertices", "dB_vertices", "w_max", "wbar"})
        dA = s.array("dA_vertices", (None, n, n), _REQUIRED, what=f"a list of {n}x{n} matrices")
        dB = s.array("dB_vertices", (None, n, m), _REQUIRED, what=f"a list of {n}x{m} matrices")
        if dA.shape[0] == 0 or dB.shape[0] == 0:
            raise ConfigError(source, "uncertainty.dA_vertices", "at least one vertex in each list", "empty")
        wbar = s.array("wbar", (n,), nonneg=True) if s.has("wbar") else None
        unc = PolytopicUncertaintyConfig(dA, dB, s.array("w_max", (n,), _REQUIRED, nonneg=True), wbar)
    else:
        s = _Section(source, "uncertainty", unc_table,
                     {"form", "chi_bar", "eps_bar", "eta", "d_ext", "attack_model"})
        s.choice("form", ("dos", "polytopic"), "dos")
        chi = s.array("chi_bar", (n,), _REQUIRED, nonneg=True)
        if np.any(chi >= 1):
            raise ConfigError(source, "uncertainty.chi_bar", "entries in [0, 1) (I - chi_bar invertible)",
                              chi.tolist())
        unc = DosUncertaintyConfig(chi, s.array("eps_bar", (n,), _REQUIRED, nonneg=True),
                                   s.array("eta", (n,), _REQUIRED, nonneg=True),
                                   s.array("d_ext", (n,), _REQUIRED, nonneg=True),
                                   s.choice("attack_model", ("exact", "averaged"), "exact"))

    s = _Section(source, "grid", data.get("grid"), {"n_omega", "omega_max", "n_y"})
    grid = GridConfig(s.integer("n_omega", 10), s.number("omega_max", 0.9, lo=0.0, hi=1.0),
                      s.integer("n_y", 3))

    s = _Section(source, "gain", data.get("gain"), {"design", "shared", "shared_omega", "K", "poles"})
    design = s.choice("design", ("lqr", "place", "given"), "lqr")
    K = s.array("K", (m, n), _REQUIRED) if design == "given" else None
    poles = s.array("poles", (n,), _REQUIRED) if design == "place" else None
    if poles is not None and np.any(np.abs(poles) >= 1):
        raise ConfigError(source, "gain.poles", "discrete-time poles inside the unit circle", poles.tolist())
    gain = GainConfig(design, s.boolean("shared", False),
                      s.number("shared_omega", grid.omega_max / 2, lo=0.0, hi=1.0), K, poles)

    s = _Section(source, "terminal", data.get("terminal"), {"max_iter", "tol"})
    term = TerminalConfig(s.integer("max_iter", 300), s.number("tol", 1e-7, positive=True))

    s = _Section(source, "detector", data.get("detector"),
                 {"Qf", "Rf", "P0", "false_alarm", "threshold", "window", "margin", "visibility_level", "kind",
                  "tuning_seeds", "alt_threshold", "lag", "compare", "selection", "hold_boost", "hold_decay",
                  "hold_start"})
    kind = s.choice("kind", ("chi2", "glr", "lag"), "chi2")
    if kind == "lag":
        lag = s.integer("lag", 1, minimum=1)
        if lag > model.substeps:
            raise ConfigError(source, s.path("lag"), f"an integer in [1, substeps = {model.substeps}]", lag)
        if not s.has("threshold"):
            raise ConfigError(source, s.path("threshold"), 'a value for kind = "lag" (calibrated: '
                              'bench/detector_calibrate.py)')
    elif s.has("lag"):
        raise ConfigError(source, s.path("lag"), 'no value unless kind = "lag"', s.table["lag"])
    else:
        lag = 0
    compare = None
    if s.has("compare"):
        compare = s.table["compare"]
        if (not isinstance(compare, dict) or any(k not in ("chi2", "glr") for k in compare)
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0
                       for v in compare.values())):
            raise ConfigError(source, s.path("compare"), "a table {chi2 = T, glr = T} of positive thresholds",
                              compare)
        compare = {str(k): float(v) for k, v in compare.items()}
    det = DetectorConfig(s.weight("Qf", n, [0.01] * n, definite=False),
                         s.weight("Rf", n, [0.01] * n, definite=True),
                         s.weight("P0", n, [0.1] * n, definite=False),
                         s.number("false_alarm", 0.01, lo=1e-12, hi=0.5),
                         s.number("threshold", positive=True) if s.has("threshold") else None,
                         s.integer("window", model.substeps),
                         s.number("margin", 0.0, nonneg=True),
                         s.number("visibility_level", positive=True) if s.has("visibility_level") else None,
                         kind,
                         s.seed_range("tuning_seeds") if s.has("tuning_seeds") else None,
                         s.number("alt_threshold") if s.has("alt_threshold") else None, lag, compare,
                         s.choice("selection", SELECTIONS, "paper"),
                         s.number("hold_boost", 0.1, lo=0.0, hi=1.0),
                         s.number("hold_decay", 0.002, lo=0.0, hi=1.0),
                         s.number("hold_start", 0.5, lo=0.0, hi=1.0))

    s = _Section(source, "simulation", data.get("simulation"),
                 {"t_final", "attack_start", "omega_min", "omega_max", "stress_period",
                  "stress_min", "stress_max"})
    sim = SimulationConfig(s.number("t_final", 20.0, positive=True), s.number("attack_start", 2.0, nonneg=True),
                           s.number("omega_min", 0.0, lo=0.0, hi=1.0),
                           s.number("omega_max", 0.4, lo=0.0, hi=1.0),
                           s.number("stress_period", 1.0, positive=True),
                           s.number("stress_min", 0.2, lo=0.0, hi=1.0),
                           s.number("stress_max", 0.6, lo=0.0, hi=1.0))
    if sim.omega_max < sim.omega_min:
        raise ConfigError(source, "simulation.omega_max", "a value >= simulation.omega_min", sim.omega_max)
    return ProblemConfig(name, source, model, cons, cost, unc, grid, gain, term, det, sim, data)


def _missing(source: str, key: str, data: dict):
    if key not in data:
        raise ConfigError(source, key, f"a table [{key}] (required section is missing)")
    return data[key]


def config_to_dict(cfg: ProblemConfig) -> dict:
    """The resolved configuration as plain JSON-able values (defaults filled in)."""
    def conv(v):
        if isinstance(v, np.ndarray):
            return v.tolist()
        if hasattr(v, "__dataclass_fields__"):
            return {k: conv(getattr(v, k)) for k in v.__dataclass_fields__ if k not in ("raw", "source")}
        return v
    return conv(cfg)
