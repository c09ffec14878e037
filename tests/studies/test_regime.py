"""The regime map (runtime/studies/regime.py): shape, finite values, REGIME.md rendered from regime.json, bad arguments."""
from __future__ import annotations

import json

import numpy as np
import pytest

from resmpc.offline.config import load_config
from resmpc.runtime.studies.regime import METRICS, default_axes, parse_floats, run_regime
from resmpc.runtime.studies.report_md import check_report, render_regime


@pytest.fixture(scope="module")
def pend(configs_dir, tmp_path_factory):
    import cbuild
    from conftest import build_sets

    from resmpc.offline.artifact import load_sets
    d = tmp_path_factory.mktemp("regime_pend")
    path = build_sets("unstable_pendulum", d / "sets", jobs=1)
    lib = cbuild.build(path, d / "c")
    cfg = load_config(configs_dir / "unstable_pendulum.toml")
    return cfg, load_sets(path), path, lib.so


@pytest.fixture(scope="module")
def quick_map(pend, tmp_path_factory):
    cfg, sets, _, so = pend
    out = tmp_path_factory.mktemp("regime_out")
    s = run_regime(cfg, sets, out, starts=(0.0, 0.3), ic_scales=(0.5, 1.0), intensities=(0.2, 0.4, 0.6),
                   runs=2, t_final=0.8, lib_path=so, command="test", progress=False)
    return s, out


def test_map_shape_and_finite(quick_map):
    s, out = quick_map
    assert s["shape"] == [2, 2, 3] and s["cells"] == 12
    on_disk = json.loads((out / "regime.json").read_text())
    for key in METRICS + ("mean_cost_mpc", "mean_cost_resilient", "mean_cost_resilient_oracle"):
        v = np.asarray(on_disk["maps"][key])
        assert v.shape == (2, 2, 3) and np.all(np.isfinite(v)), key
    rates = np.asarray(on_disk["maps"]["violation_rate_mpc"])
    assert np.all((rates >= 0) & (rates <= 1)) and np.all(np.isin(rates * 2, [0, 1, 2]))  # 2 runs: k/2
    cm, cr = (np.asarray(on_disk["maps"][k]) for k in ("mean_cost_mpc", "mean_cost_resilient"))
    np.testing.assert_allclose(on_disk["maps"]["improvement_pct"], 100 * (cm - cr) / cm)
    assert (out / "regime.png").stat().st_size > 0
    # a harder attack on the same x0 and noise does not make the unstable plant cheaper to regulate (MPC)
    assert np.all(cm[:, :, 2] >= cm[:, :, 0] * 0.999)


def test_report_rendered_from_json(quick_map, tmp_path):
    s, out = quick_map
    text = (out / "REGIME.md").read_text()
    assert check_report(text, json.loads((out / "regime.json").read_text()), render_regime) == []
    lines = text.splitlines()
    row = next(i for i, ln in enumerate(lines) if ln.startswith("| 0.2 | 0 | 0.5 |"))
    lines[row] = lines[row].replace("| 0.2 | 0 | 0.5 |", "| 0.2 | 0 | 0.5 | 1 |", 1)   # planted edit
    assert check_report("\n".join(lines), s, render_regime)
    assert "seed 0" in text and "`test`" in text


@pytest.mark.parametrize("kw, match", [
    ({"runs": 0}, "runs"),
    ({"starts": (0.0, 5.0)}, "attack start"),
    ({"ic_scales": (1.5,)}, "scale"),
    ({"intensities": (0.25,)}, "multiple of 1/10"),
    ({"starts": (0.0, 0.0)}, "repeated"),
])
def test_bad_arguments(pend, tmp_path, kw, match):
    cfg, sets, _, so = pend
    with pytest.raises(ValueError, match=match):
        run_regime(cfg, sets, tmp_path, **{"t_final": 0.8, "runs": 1, "lib_path": so, "progress": False, **kw})


def test_parse_floats_and_cli_errors(pend, tmp_path, capsys):
    from resmpc.runtime.cli import main
    assert parse_floats("0, 1,2", "x") == (0.0, 1.0, 2.0)
    for bad in ("", "a,b", "1,nan"):
        with pytest.raises(ValueError):
            parse_floats(bad, "x")
    _, _, path, so = pend
    rc = main(["regime", "--config", "configs/unstable_pendulum.toml", "--sets", str(path), "--lib", str(so),
               "--out", str(tmp_path / "r"), "--starts", "0,x", "--quiet"])
    assert rc == 2 and "--starts" in capsys.readouterr().err
    rc = main(["regime", "--config", "configs/unstable_pendulum.toml", "--sets", str(path), "--lib", str(so),
               "--out", str(tmp_path / "r"), "--quick", "--t-final", "0.5", "--starts", "1", "--quiet"])
    assert rc == 2 and "attack start" in capsys.readouterr().err


def test_default_axes_on_the_control_grid(configs_dir):
    cfg = load_config(configs_dir / "acc.toml")
    a = default_axes(cfg, 4.0)
    assert a["starts"] == (0.0, 1.0, 2.0) and len(a["ic_scales"]) == 3 and len(a["intensities"]) == 2


def test_initial_states_do_not_depend_on_the_other_cells(pend, quick_map, tmp_path):
    """A one-cell map reproduces the matching cell of the bigger map (same x0, attack, noise -> same costs)."""
    cfg, sets, _, so = pend
    s, _ = quick_map
    one = run_regime(cfg, sets, tmp_path, starts=(0.3,), ic_scales=(1.0,), intensities=(0.4,), runs=2, t_final=0.8,
                     lib_path=so, command="test", progress=False)
    assert one["initial_conditions"]["1.0"] == s["initial_conditions"]["1.0"]
    for key in ("mean_cost_mpc", "mean_cost_resilient", "violation_rate_mpc"):
        assert one["maps"][key][0][0][0] == pytest.approx(s["maps"][key][1][1][1], rel=1e-9), key
