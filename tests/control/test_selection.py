"""The grid-point selection switch ([detector] selection; NOT IN THE PAPER: "hold").

hold_omega (offline/detection.py) is what resilient.py and resmpc_control compute; these check its properties
on random alarm-rate sequences, the config switch and its defaults, and that the switch reaches the controller.
"""
from __future__ import annotations

import numpy as np
import pytest

from resmpc.offline.config import load_config
from resmpc.offline.detection import detector_design, hold_omega


def _run(w_hats, margin, boost, decay):
    held, out = 0.0, []
    for w in w_hats:
        held = hold_omega(float(w), margin, held, boost, decay)
        out.append(held)
    return np.array(out)


@pytest.mark.parametrize("seed", range(5))
def test_hold_bounds_the_paper_selection_and_decays_slowly(seed):
    rng = np.random.default_rng(seed)
    w = np.where(rng.random(300) < 0.3, rng.integers(0, 21, 300) / 20.0, 0.0)     # alarm rates of a 20-sub-step window
    margin, boost, decay = 0.05, 0.1, 0.004
    h = _run(w, margin, boost, decay)
    paper = w + margin
    assert np.all(h >= paper)                                        # never below the paper's omega
    assert np.all(h[w > 0] >= paper[w > 0] + boost - 1e-15)          # + boost while the window holds an alarm
    assert np.all(np.diff(h) >= -decay - 1e-15)                      # falls at most `decay` per period
    quiet = np.nonzero(w == 0)[0]
    quiet = quiet[quiet > 0]
    # without an alarm: exactly the decayed previous value, or the margin floor
    np.testing.assert_array_equal(h[quiet], np.maximum(h[quiet - 1] - decay, margin))


def test_hold_without_boost_and_decay_is_the_running_maximum():
    w = np.array([0.0, 0.1, 0.3, 0.0, 0.2, 0.0])
    np.testing.assert_array_equal(_run(w, 0.0, 0.0, 0.0), np.maximum.accumulate(w))


def test_paper_is_the_default_and_sets_without_the_switch_read_as_paper(configs_dir):
    cfg = load_config(configs_dir / "acc.toml")
    assert cfg.detector.selection == "paper"
    d = detector_design({"Qf": [[1.0]], "Rf": [[1.0]], "P0": [[1.0]], "threshold": 1.0, "window": 4, "margin": 0.0,
                         "false_alarm": 0.01}, 1)                    # a sets.json written before the switch
    assert (d.selection, d.hold_boost, d.hold_decay) == ("paper", 0.0, 0.0)
    with pytest.raises(ValueError, match="selection"):
        detector_design({"Qf": [[1.0]], "Rf": [[1.0]], "P0": [[1.0]], "threshold": 1.0, "window": 4, "margin": 0.0,
                         "false_alarm": 0.01, "selection": "max"}, 1)


def test_config_switch_reaches_the_controller(configs_dir, tmp_path):
    from resmpc.offline.model import discretize
    from resmpc.runtime.control.detector import detector_params
    text = (configs_dir / "acc.toml").read_text().replace("margin = 0.0 ", 'selection = "hold"\nhold_boost = 0.2\n'
                                                          "hold_decay = 0.01\nmargin = 0.0 ", 1)
    (tmp_path / "c.toml").write_text(text)
    cfg = load_config(tmp_path / "c.toml")
    p = detector_params(cfg, discretize(cfg))
    assert (p.selection, p.hold_boost, p.hold_decay) == ("hold", 0.2, 0.01)
