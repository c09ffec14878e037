"""Fault injection in closed loop on the generated C controller (runtime/studies/faults.py, issue #6).

Every fault: the input is finite and in U at every step; the fault is reported by a C status or
flag; violations of X on the true state are counted (expected 0 on these runs: the printed
summary shows where they occur otherwise).
"""
from __future__ import annotations

import pytest

from resmpc.runtime.studies.faults import FAULTS, run_fault

# what each fault must make the controller report (C status names / flag words)
EXPECTED = {
    "spikes": ("RESMPC_ERR_OUTSIDE_X", "omega_above_certified"),
    "frozen": ("det_frozen_sensor",),
    "nan": ("RESMPC_ERR_NONFINITE", "det_nonfinite_measurement"),
    "long_attack": ("omega_above_certified",),
    "blind_detector": ("det_no_substeps",),
    "restart": ("det_first",),
    "corrupt_state": ("RESMPC_ERR_STATE", "det_state_reset"),
}


@pytest.fixture(scope="session")
def acc_cfg(configs_dir):
    from resmpc.offline.config import load_config
    return load_config(configs_dir / "acc.toml")


@pytest.mark.parametrize("fault", FAULTS)
def test_fault_keeps_inputs_in_U_and_is_reported(fault, acc, acc_cfg, cacc):
    r = run_fault(acc_cfg, acc, fault, lib_path=cacc.so, seed=1, t_final=14.0)
    print(f"{fault}: statuses {r['statuses']}, flags {r['flags']}, X violations {r['state_violations']} "
          f"at {r['violation_times']}, omega true max {r['omega_true_max']:.2f}, omega_hat max {r['omega_hat_max']:.2f}")
    assert r["inputs_finite"] and r["inputs_in_U"]
    seen = set(r["statuses"]) | set(r["flags"])
    for word in EXPECTED.get(fault, ()):
        assert word in seen, (fault, word, seen)
    if fault == "none":
        assert not ({"RESMPC_ERR_STATE", "RESMPC_ERR_NONFINITE", "RESMPC_ERR_OUTSIDE_X"} & seen)
        assert not ({"det_frozen_sensor", "det_no_substeps", "det_state_reset"} & seen)
    assert r["state_violations"] == 0, r["violation_times"]
