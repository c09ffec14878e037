"""Campaign records and summary (runtime/studies/campaign_records.py) and argument errors (campaign_spec.py)."""
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binom

from resmpc.offline.config import load_config
from resmpc.runtime.studies.campaign_records import clopper_pearson_upper, record_from_loop, error_record
from resmpc.runtime.studies.campaign_spec import CampaignError, CampaignSpec, spec_from_file
from resmpc.runtime.sim.simulator import count_violations

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_clopper_pearson_known_values():
    # k = 0: the bound solves (1 - p)^n = 0.05 (the "rule of three" 3/n is its approximation)
    assert clopper_pearson_upper(0, 10_000) == pytest.approx(1 - 0.05 ** (1 / 10_000), rel=1e-12)
    assert clopper_pearson_upper(0, 10_000) == pytest.approx(2.99526e-4, rel=1e-5)
    assert clopper_pearson_upper(0, 3) == pytest.approx(0.631597, rel=1e-5)
    # published two-sided 95 % Clopper-Pearson intervals (upper end = one-sided 97.5 %)
    assert clopper_pearson_upper(1, 10, 0.975) == pytest.approx(0.4450, abs=5e-5)
    assert clopper_pearson_upper(5, 10, 0.975) == pytest.approx(0.8129, abs=5e-5)
    assert clopper_pearson_upper(10, 10) == 1.0
    # the defining property: P(Bin(n, p_up) <= k) = 1 - confidence
    for k, n in ((3, 50), (17, 1000), (0, 7)):
        p = clopper_pearson_upper(k, n)
        assert binom.cdf(k, n, p) == pytest.approx(0.05, abs=1e-9)


@pytest.mark.parametrize("k,n", [(-1, 10), (11, 10), (0, 0)])
def test_clopper_pearson_rejects_bad_counts(k, n):
    with pytest.raises(ValueError):
        clopper_pearson_upper(k, n)


def test_record_violations_match_simulator_definition():
    cfg = load_config(CONFIGS / "acc.toml")
    rng = np.random.default_rng(3)
    K = 30
    x = rng.uniform(-50, 5, size=(K + 1, 3))
    x[4, 0] = 10.5      # delta_d above its bound 10 by 0.5
    x[9, 1] = -103.0    # delta_v below -100 by 3: the worst excess
    u = rng.uniform(-15, 15, size=(K, 1))
    u[2, 0] = 20.5
    y = x[:-1]
    rec = record_from_loop(cfg, {"j": 0}, x, y, u, np.zeros(K), np.full(K, 0.1), np.ones(K, int), 0, 0, 0.2)
    assert rec["violations"] == count_violations(cfg, x, u) == 3
    assert (rec["state_violations"], rec["input_violations"]) == (2, 1)
    assert rec["max_violation"] == pytest.approx(3.0) and rec["worst_state"] == 1
    assert rec["worst_violation_time"] == pytest.approx(9 * 0.2)
    assert rec["first_violation_time"] == pytest.approx(4 * 0.2)
    assert rec["omega_hat_mae"] == pytest.approx(0.1) and rec["omega_hat_under"] == pytest.approx(-0.1)
    Q, R = np.asarray(cfg.cost.Q, float), np.asarray(cfg.cost.R, float)
    assert rec["cost"] == pytest.approx(float(np.einsum("ki,ij,kj->", y, Q, y) + np.einsum("ki,ij,kj->", u, R, u)))
    e = error_record({"j": 1}, RuntimeError("boom"))
    assert e["error"] == "RuntimeError: boom" and np.isnan(e["cost"])


def _spec(**kw):
    base = dict(config=str(CONFIGS / "acc.toml"), sets=str(CONFIGS / "acc.toml"))
    base.update(kw)
    return CampaignSpec(**base)


@pytest.mark.parametrize("kw,word", [
    ({"runs": 0}, "--runs"), ({"seed": -1}, "--seed"), ({"chunk": 0}, "--chunk"),
    ({"scenarios": ("nominal", "bogus")}, "--scenarios"), ({"scenarios": ("stress", "stress")}, "--scenarios"),
    ({"modes": ("psychic",)}, "--modes"), ({"faults": ("gremlins",)}, "--faults"), ({"controller": "pid"}, "--controller"),
    ({"engine": "batch", "controller": "mpc"}, "--engine"), ({"backend": "python"}, "--engine"),
    ({"t_final": -1.0}, "--t-final"), ({"ic_scale": 1.5}, "--ic-scale"), ({"sets": "/nonexistent.json"}, "--sets"),
    ({"lib": "/nonexistent.so"}, "--lib"),
])
def test_bad_campaign_arguments_are_clear_errors(kw, word):
    with pytest.raises(CampaignError, match=word):
        _spec(**kw)


def test_cli_bad_arguments_exit_2(tmp_path, capsys):
    from resmpc.runtime.cli import main
    with pytest.raises(SystemExit) as e:          # an argparse type: one line, exit status 2
        main(["campaign", "--config", str(CONFIGS / "acc.toml"), "--sets", str(CONFIGS / "acc.toml"),
              "--runs", "0", "--out", str(tmp_path / "c")])
    assert e.value.code == 2
    assert "argument --runs: expected an integer >= 1, got '0'" in capsys.readouterr().err
    rc = main(["campaign", "--out", str(tmp_path / "c")])
    assert rc == 2 and "--config and --sets required" in capsys.readouterr().err


def test_spec_cells_chunks_and_campaign_file(tmp_path):
    s = _spec(runs=250, chunk=100, scenarios=("nominal", "stress"), modes=("oracle", "detector"))
    assert [c.name for c in s.cells] == ["nominal/oracle", "nominal/detector", "stress/oracle", "stress/detector"]
    assert s.chunks()[:3] == [(0, 0, 100), (0, 100, 200), (0, 200, 250)] and len(s.chunks()) == 12
    f = tmp_path / "c.toml"
    f.write_text(f'[campaign]\nconfig = "{CONFIGS / "acc.toml"}"\nsets = "{CONFIGS / "acc.toml"}"\n'
                 'runs = 7\nscenarios = ["stress"]\n')
    s2 = spec_from_file(f, seed=4)
    assert (s2.runs, s2.scenarios, s2.seed) == (7, ("stress",), 4)
    f.write_text('[campaign]\nrunz = 7\n')
    with pytest.raises(CampaignError, match="unknown key campaign.runz"):
        spec_from_file(f)
