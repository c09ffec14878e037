"""The FMI 2.0 co-simulation FMU of a generated controller (resmpc.codegen.fmu, `resmpc fmu`), checked with fmpy.

One FMU of the ACC sets (N_t = 1 and a few disturbance-feedback horizons, so the cut pools in the
caller-owned state are exercised) and lib<prefix>.so from the same build:
- fmpy's validate_fmu finds no problem in the FMU, and packaging it again gives the same bytes;
- a closed loop in fmpy (the FMU as the controller, the truth plant, attack and noise of runtime/sim on one
  seed) commands the same inputs u, bit for bit, as the ctypes closed loop of the library (CController,
  detector mode: resmpc_control), and picks the same q and N_t;
- a master that reads the outputs after fmi2DoStep (one period late) gets the same sequence of every output
  as resmpc_control called through ctypes on the same measurements;
- a wrong GUID, a communication step that is not the control period and an n_sub out of range are refused.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.c, pytest.mark.slow]

try:
    import fmpy
    from fmpy.fmi2 import FMU2Slave
    from fmpy.validation import validate_fmu
except ImportError:      # the test extra installs it: a machine without it fails loudly, never a silent skip
    pytest.fail("fmpy is not installed: pip install -c constraints.txt -e '.[test]'", pytrace=False)

REPO = Path(__file__).resolve().parents[2]
PAIRS = {(q, 2) for q in (0, 3, 6, 9)} | {(0, 3), (3, 3)}   # the grid points the run below visits
K = 60            # control periods of the closed loop (12 s of ACC)
SEED = 7


@pytest.fixture(scope="module")
def fmu_build(acc, tmp_path_factory):
    """(the .fmu, lib<prefix>.so of the same build, FMUResult) for the ACC sets with the DF horizons of PAIRS."""
    from resmpc.codegen.fmu import package_fmu
    from resmpc.codegen.generate import generate_c
    work = tmp_path_factory.mktemp("fmu")
    generate_c(acc, work / "gen", feedback="full", only=PAIRS)
    r = package_fmu(acc, work / "resmpc_acc.fmu", gen_dir=work / "gen", build_dir=work / "build", also_shared=True)
    return r.path, r.build_dir / "libresmpc.so", r


class FMUController:
    """The runtime/sim controller interface (reset, step) on an FMU instance in fmpy: set y, y_sub, n_sub, read
    the outputs (direct feedthrough), then fmi2DoStep over one control period."""

    def __init__(self, path: Path, unzipdir: str, name: str = "ctl"):
        md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = sum(1 for v in md.modelVariables if v.name.startswith("y["))
        self.m = sum(1 for v in md.modelVariables if v.name.startswith("u["))
        self.tau = float(md.defaultExperiment.stepSize)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate()
        self.k, self.started = 0, False

    def reset(self):
        if self.started:
            self.fmu.reset()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.k, self.started = 0, True

    def set_inputs(self, y, y_sub):
        self.fmu.setReal([self.vr[f"y[{i + 1}]"] for i in range(self.n)], [float(v) for v in y])
        rows = 0 if y_sub is None else len(y_sub)
        if rows:
            self.fmu.setReal([self.vr[f"y_sub[{k + 1},{i + 1}]"] for k in range(rows) for i in range(self.n)],
                             [float(v) for v in np.asarray(y_sub, float).reshape(-1)])
        self.fmu.setInteger([self.vr["n_sub"]], [rows])

    def outputs(self) -> dict:
        u = self.fmu.getReal([self.vr[f"u[{j + 1}]"] for j in range(self.m)])
        om, cost = self.fmu.getReal([self.vr["omega_hat"], self.vr["cost"]])
        q, n_t, st, fl = self.fmu.getInteger([self.vr[k] for k in ("q", "n_t", "status", "flags")])
        return {"u": np.array(u), "omega_hat": om, "cost": cost, "q": q, "n_t": n_t, "status": st, "flags": fl}

    def do_step(self):
        self.fmu.doStep(currentCommunicationPoint=self.k * self.tau, communicationStepSize=self.tau)
        self.k += 1

    def step(self, y, y_sub, u_prev, omega_next):
        from resmpc.runtime.control.results import StepResult
        self.set_inputs(y, y_sub)
        o = self.outputs()
        self.do_step()
        return StepResult(u=o["u"], status="ok" if o["n_t"] > 0 else "fallback", n_t=o["n_t"], q=o["q"],
                          cost=o["cost"], omega_hat=o["omega_hat"])


def _closed_loop(controller, feasible=None):
    """One seeded ACC run (nominal DoS, noise) of runtime/sim with `controller`, from an initial state drawn as
    `resmpc simulate` draws them (feasible: its start filter): the Trace."""
    from resmpc.offline.config import load_config
    from resmpc.offline.model import discretize
    from resmpc.runtime.sim.closed_loop import IC_SCALE, scenario_attack
    from resmpc.runtime.sim.plant import make_plant
    from resmpc.runtime.sim.simulator import initial_conditions, simulate
    cfg = load_config(REPO / "configs" / "acc.toml")
    model = discretize(cfg)
    ss_ic, ss_plant, ss_run = np.random.SeedSequence(SEED).spawn(3)
    x0 = initial_conditions(cfg, 1, np.random.default_rng(ss_ic), feasible=feasible, scale=IC_SCALE)[0]
    plant = make_plant(cfg, model, np.random.default_rng(ss_plant))
    rng = np.random.default_rng(ss_run)
    attack = scenario_attack(cfg, "nominal", K, rng)
    return simulate(cfg, model, plant, controller, attack, x0, rng, oracle=False)


def _ctypes_loop(acc, so):
    from resmpc.runtime.control.cbinding import CController
    from resmpc.runtime.sim.closed_loop import feasible_at_start
    ctl = CController(acc, mode="detector", lib_path=so)
    return _closed_loop(ctl, feasible_at_start(ctl)), feasible_at_start(ctl)


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.uint64)


def test_fmu_validates_and_is_reproducible(acc, fmu_build, tmp_path):
    from resmpc.codegen.fmu import package_fmu
    path, _, r = fmu_build
    problems = validate_fmu(str(path))
    assert problems == [], problems
    import zipfile
    names = sorted(zipfile.ZipFile(path).namelist())
    assert names == ["binaries/linux64/resmpc_acc.so", "modelDescription.xml"]
    md = fmpy.read_model_description(str(path))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None and md.modelExchange is None
    assert float(md.defaultExperiment.stepSize) == pytest.approx(0.2, rel=0, abs=0)
    again = package_fmu(acc, tmp_path / "again.fmu", gen_dir=r.gen_dir, build_dir=r.build_dir)
    assert again.path.read_bytes() == path.read_bytes()


def test_fmpy_closed_loop_matches_ctypes_bit_for_bit(acc, fmu_build):
    path, so, _ = fmu_build
    ref, feasible = _ctypes_loop(acc, so)
    ctl = FMUController(path, fmpy.extract(str(path)))
    try:
        got = _closed_loop(ctl, feasible)
    finally:
        ctl.fmu.terminate()
        ctl.fmu.freeInstance()
    assert np.array_equal(_bits(got.u_commanded), _bits(ref.u_commanded)), \
        np.max(np.abs(got.u_commanded - ref.u_commanded))
    assert np.array_equal(got.q, ref.q) and np.array_equal(got.n_t, ref.n_t)
    assert np.array_equal(_bits(got.x), _bits(ref.x))
    # the run means something: the horizons and the detector were at work
    assert (ref.n_t >= 2).any() and (ref.n_t == 1).any(), ref.n_t
    assert ref.blocked.any()


def test_fmu_outputs_after_do_step_match_resmpc_control(acc, fmu_build):
    """A master that sets the inputs, steps, then reads (one period late) sees resmpc_control's outputs."""
    from resmpc.runtime.control.cbinding import CLibrary
    path, so, _ = fmu_build
    trace, _ = _ctypes_loop(acc, so)
    lib = CLibrary(so)
    state = lib.new_controller()
    ctl = FMUController(path, fmpy.extract(str(path)), name="late")
    ctl.reset()
    S = acc.substeps
    try:
        for k in range(K):
            y_sub = None if k == 0 else trace.y_sub[(k - 1) * S:k * S]
            c = lib.control(state, trace.y[k], y_sub)
            ctl.set_inputs(trace.y[k], y_sub)
            ctl.do_step()
            o = ctl.outputs()
            assert np.array_equal(_bits(o["u"]), _bits(c.u)), k
            assert (o["q"], o["n_t"], o["status"], o["flags"]) == (c.q, c.n_t, c.status, c.flags), k
            assert _bits([o["omega_hat"], o["cost"]]).tolist() == _bits([c.omega_hat, c.cost]).tolist(), k
    finally:
        ctl.fmu.terminate()
        ctl.fmu.freeInstance()


def test_fmu_refuses_what_it_cannot_do(fmu_build):
    from fmpy.fmi1 import FMICallException
    path, _, _ = fmu_build
    unz = fmpy.extract(str(path))
    md = fmpy.read_model_description(str(path))
    bad = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unz,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
    with pytest.raises(Exception, match="[Ii]nstantiat"):
        bad.instantiate()
    ctl = FMUController(path, unz, name="strict")
    ctl.reset()
    with pytest.raises(FMICallException):
        ctl.fmu.setInteger([ctl.vr["n_sub"]], [int(next(v for v in md.modelVariables if v.name == "n_sub").max) + 1])
    with pytest.raises(FMICallException):
        ctl.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=ctl.tau / 2)
    ctl.fmu.freeInstance()
