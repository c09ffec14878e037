"""Terminal gains and weights (docs/FORMULATION.md §3): conventions, Lyapunov weight, shared-gain nesting."""
import dataclasses

import numpy as np
import pytest
from scipy.optimize import linprog

from resmpc.offline.config import load_config
from resmpc.offline.gains import design_gain, lqr, terminal_weight
from resmpc.offline.grid import run_grid
from resmpc.offline.model import discretize


def test_lqr_convention_and_terminal_weight():
    cfg = load_config("configs/acc.toml")
    m = discretize(cfg)
    K, P = lqr(m.A, m.B, cfg.cost.Q, cfg.cost.R)
    Acl = m.A + m.B @ K                        # u = K x
    assert np.max(np.abs(np.linalg.eigvals(Acl))) < 1
    QN = terminal_weight(m.A, m.B, K, cfg.cost.Q, cfg.cost.R)
    # the Lyapunov weight of the LQR closed loop is the Riccati solution
    np.testing.assert_allclose(QN, P, rtol=1e-8)
    np.testing.assert_allclose(Acl.T @ QN @ Acl - QN + cfg.cost.Q + K.T @ cfg.cost.R @ K, 0, atol=1e-8)


def test_pole_placement_convention():
    cfg = load_config("configs/bujarbaruah2021.toml")
    m = discretize(cfg)
    g = design_gain(m.A, m.B, cfg.cost.Q, cfg.cost.R, np.zeros((1, 2, 2)), np.zeros((1, 2, 1)),
                    design="place", omega=0.0, poles=cfg.gain.poles)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(m.A + m.B @ g.K).real), [0.745, 0.75], atol=1e-10)


def _contained(Hin, hin, Hout, hout, tol=1e-6) -> bool:
    """{Hin x <= hin} subset of {Hout x <= hout}, by one LP per outer row."""
    for a, b in zip(Hout, hout):
        r = linprog(-a, A_ub=Hin, b_ub=hin, bounds=[(None, None)] * Hin.shape[1], method="highs")
        if r.status != 0 or -r.fun > b + tol:
            return False
    return True


@pytest.mark.slow
def test_shared_gain_nests_terminal_sets():
    """One K per ||y|| level: a set invariant for larger omega is invariant for smaller omega."""
    cfg = load_config("configs/double_integrator.toml")
    cfg = dataclasses.replace(cfg, gain=dataclasses.replace(cfg.gain, shared=True, shared_omega=0.4))
    _, res = run_grid(cfg, jobs=1, progress=None)
    cert = [r for r in res if r.certified]
    assert len(cert) >= 4
    for y in sorted({r.unc.i_y for r in cert}):
        level = sorted((r for r in cert if r.unc.i_y == y), key=lambda r: r.unc.omega)
        for lo, hi in zip(level, level[1:]):
            np.testing.assert_allclose(lo.gain.K, hi.gain.K)
            assert _contained(hi.terminal.H, hi.terminal.h, lo.terminal.H, lo.terminal.h), \
                (lo.unc.q, hi.unc.q)


def test_unstabilizable_vertex_is_reported():
    """omega = 1 makes B + dB = 0 a vertex: no robust gain, the point is uncertified with a reason."""
    cfg = load_config("configs/double_integrator.toml")
    cfg = dataclasses.replace(cfg, grid=dataclasses.replace(cfg.grid, n_omega=2, omega_max=1.0, n_y=1))
    _, res = run_grid(cfg, jobs=1, progress=None)
    top = res[-1]
    assert top.unc.omega == 1.0 and not top.certified
    assert "no stabilizing gain" in top.reason or "empty" in top.reason
    assert res[0].certified


if __name__ == "__main__":
    pytest.main([__file__, "-q"])
