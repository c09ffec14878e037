"""The one source of the C controller's status codes, result flags and feedback kinds.

`Status`, `ControlFlag` and `Feedback` are what the ctypes binding (runtime/control/cbinding.py) compares
against, and `render_status_header(prefix)` writes them as the C header resmpc_status.h, so the C
macros and the Python values cannot drift apart (tests/c/test_c_layout.py checks the compiled library).
"""
from __future__ import annotations

import enum

__all__ = ["Status", "ControlFlag", "Feedback", "FEEDBACK_KINDS", "split_feedback", "STATUS_DOC", "FLAG_DOC", "FLAG_WORDS", "render_status_header"]


class Status(enum.IntEnum):
    """Return status of every entry point (C macro RESMPC_<name>)."""
    OK = 0
    INFEASIBLE = 1
    FALLBACK = 2
    ERR_NONFINITE = 3
    ERR_OUTSIDE_X = 4
    ERR_BAD_Q = 5
    ERR_BAD_HORIZON = 6
    ERR_ITER = 7
    ERR_SOLVER = 8
    ERR_NULL = 9
    ERR_ARG = 10
    ERR_STATE = 11
    DOMINATED = 12
    BUDGET = 13

    @property
    def c_name(self) -> str:
        """The C macro name of the default prefix (what resmpc_status_name returns)."""
        return f"RESMPC_{self.name}"

    @property
    def is_error(self) -> bool:
        """RESMPC_ERR_*: the call could not compute a solution (the defined fallback input was written)."""
        return Status.ERR_NONFINITE <= self <= Status.ERR_STATE


STATUS_DOC = {
    Status.OK: "solved",
    Status.INFEASIBLE: "the problem has no solution at x0",
    Status.FALLBACK: "resmpc_step: no N_t feasible, fallback K_q x0 saturated to U",
    Status.ERR_NONFINITE: "NaN/Inf in an input",
    Status.ERR_OUTSIDE_X: "x0 outside the state box X",
    Status.ERR_BAD_Q: "q out of range or not certified",
    Status.ERR_BAD_HORIZON: "n_t outside 1..N or not generated",
    Status.ERR_ITER: "iteration cap reached",
    Status.ERR_SOLVER: "solver failure (setup, numerical)",
    Status.ERR_NULL: "NULL pointer argument",
    Status.ERR_ARG: "bad argument: resmpc_control n_sub outside 0..RESMPC_SUBSTEPS (or y_sub NULL); "
                    "resmpc_*_with an unknown feedback kind",
    Status.ERR_STATE: "resmpc_control: the controller state was invalid (corrupted or never initialised); "
                      "it was re-initialised at y and this step computed",
    Status.DOMINATED: "resmpc_step: a horizon stopped early because a lower bound on its cost shows a cheaper "
                      "horizon wins (status_h only; cost_h holds the bound)",
    Status.BUDGET: "resmpc_step: a horizon not solved within the step's work budget (resmpc_budget; status_h only)",
}


class ControlFlag(enum.IntFlag):
    """Bits of resmpc_control_result.flags (C macro RESMPC_<name>)."""
    SEL_OMEGA_ABOVE = 1
    SEL_YNORM_ABOVE = 2
    SEL_NO_POINT = 4
    DET_NONFINITE = 8
    DET_RESET = 16
    DET_NUMERIC = 32
    DET_FIRST = 64
    DET_FROZEN = 128
    DET_NO_DATA = 256
    SEL_BUDGET = 512


FLAG_DOC = {
    ControlFlag.SEL_OMEGA_ABOVE: "omega above the largest certified omega_q of the ||y|| level",
    ControlFlag.SEL_YNORM_ABOVE: "||y|| above the largest level (or y not finite)",
    ControlFlag.SEL_NO_POINT: "no certified point at the level: fallback of the most robust point",
    ControlFlag.DET_NONFINITE: "a sub-step measurement was NaN/Inf or |y_i| > 1e12: update skipped, no alarm",
    ControlFlag.DET_RESET: "the state was invalid: re-initialised at y (status RESMPC_ERR_STATE)",
    ControlFlag.DET_NUMERIC: "S not positive definite or the estimate overflowed: re-initialised at y",
    ControlFlag.DET_FIRST: "first step after init: the filter started at y, omega_hat = 0",
    ControlFlag.DET_FROZEN: "the period's sub-step measurements are bit-identical (frozen sensor)",
    ControlFlag.DET_NO_DATA: "no sub-step measurements after the first step: omega_hat not updated",
    ControlFlag.SEL_BUDGET: "the step's work budget stopped a horizon (status_h RESMPC_BUDGET): the choice is among the others",
}

# the words of runtime/control/resilient.py's info['flags'] / info['c_flags'] for each bit
FLAG_WORDS = {
    ControlFlag.SEL_OMEGA_ABOVE: "omega_above_certified", ControlFlag.SEL_YNORM_ABOVE: "ynorm_above_grid",
    ControlFlag.SEL_NO_POINT: "no_certified_point", ControlFlag.DET_NONFINITE: "det_nonfinite_measurement",
    ControlFlag.DET_RESET: "det_state_reset", ControlFlag.DET_NUMERIC: "det_numeric_reset",
    ControlFlag.DET_FIRST: "det_first", ControlFlag.DET_FROZEN: "det_frozen_sensor",
    ControlFlag.DET_NO_DATA: "det_no_substeps", ControlFlag.SEL_BUDGET: "step_budget",
}


class Feedback(enum.IntEnum):
    """Which problem solves the horizons N_t >= 2 (C macro RESMPC_FEEDBACK_<name>)."""
    DEFAULT = 0
    FULL = 1
    FIXED = 2

    @classmethod
    def from_word(cls, word: str | None) -> "Feedback":
        """None -> DEFAULT, "full" -> FULL, "fixed" -> FIXED; ValueError otherwise."""
        table = {None: cls.DEFAULT, "full": cls.FULL, "fixed": cls.FIXED}
        if word not in table:
            raise ValueError(f"feedback must be 'full', 'fixed' or None (library default), got {word!r}")
        return table[word]

    @property
    def word(self) -> str | None:
        return {Feedback.FULL: "full", Feedback.FIXED: "fixed"}.get(self)


def _block(prefix: str, items, width: int) -> list[str]:
    return [f"#define {prefix}{name:<{width}} {int(value):>3}   /* {doc} */" for name, value, doc in items]


def render_status_header(banner: str) -> str:
    """resmpc_status.h: every status, flag and feedback macro (prefix renaming: resmpc_config.h)."""
    w = max(len(s.name) for s in Status)
    lines = [banner, "#ifndef RESMPC_STATUS_H", "#define RESMPC_STATUS_H", "",
             "/* Status codes (docs/C_API.md), rendered from resmpc.capi.status.Status. */"]
    lines += _block("RESMPC_", [(s.name, s.value, STATUS_DOC[s]) for s in Status], w)
    lines += ["", "/* resmpc_control_result.flags bits (resmpc.capi.status.ControlFlag). */"]
    w = max(len(f.name) for f in ControlFlag)
    lines += _block("RESMPC_", [(f.name, f.value, FLAG_DOC[f]) for f in ControlFlag], w)
    lines += ["", "/* feedback kinds of resmpc_solve_with / resmpc_step_with (resmpc.capi.status.Feedback):",
              " * FULL = disturbance feedback (the paper), FIXED = feedback fixed from K_q (NOT IN THE PAPER),",
              " * DEFAULT = FULL when compiled in, else FIXED when compiled in, else N_t = 1 only. */"]
    lines += [f"#define RESMPC_FEEDBACK_{f.name:<7} {int(f.value)}" for f in Feedback]
    lines += ["", "#endif /* RESMPC_STATUS_H */", ""]
    return "\n".join(lines)


# the words of the N_t >= 2 kinds (generated data, CMake build, the command line): "full" = disturbance feedback
# (the paper's method), "fixed" = fixed feedback from K_q (not in the paper)
FEEDBACK_KINDS = ("full", "fixed")


def split_feedback(feedback) -> tuple[tuple[str, ...], list[str]]:
    """(kinds in FEEDBACK_KINDS order, unknown words) of a comma string or a sequence of words (None: none)."""
    if feedback is None:
        return (), []
    words = feedback.split(",") if isinstance(feedback, str) else list(feedback)
    words = [w.strip() for w in words if w.strip()]
    return tuple(k for k in FEEDBACK_KINDS if k in words), [w for w in words if w not in FEEDBACK_KINDS]
