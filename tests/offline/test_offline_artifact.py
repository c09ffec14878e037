"""The offline artefact sets.json: determinism, documented keys, loader validation,
and the robust facts of the ACC certified grid."""
import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from resmpc.offline.artifact import ArtifactError, load_sets, parse_sets

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"

POINT_KEYS = {"q", "omega", "ynorm", "certified", "reason", "K", "QN", "delta", "wbar",
              "dA_vertices", "dB_vertices", "terminal", "iterations", "seconds", "i_omega", "i_y",
              "gain_design", "rho_max"}
TOP_KEYS = {"schema", "schema_version", "name", "config", "model", "constraints", "cost", "levels",
            "grid", "certified", "points", "content_sha256"}     # docs/SETS_SCHEMA.md


def _offline(config: str, out: Path, jobs: int) -> bytes:
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "resmpc.runtime.cli", "offline", "--config", str(CONFIGS / config),
           "--out", str(out), "--jobs", str(jobs), "--quiet"]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return (out / "sets.json").read_bytes()


@pytest.mark.slow
def test_offline_is_byte_deterministic(tmp_path, di_sets_path):
    a = _offline("double_integrator.toml", tmp_path / "a", jobs=1)
    b = _offline("double_integrator.toml", tmp_path / "b", jobs=1)
    c = _offline("double_integrator.toml", tmp_path / "c", jobs=2)
    assert a == b, "two runs with the same config differ"
    assert a == c, "jobs=1 and jobs=2 differ"
    # the session fixture (in-process run_grid + write_sets) writes the same bytes
    assert Path(di_sets_path).read_bytes() == a
    text = a.decode()
    assert str(tmp_path) not in text, "sets.json contains an output path"
    assert "seconds\": null" in text or "\"seconds\"" not in text   # no wall-clock timings


def _doc(path):
    return json.loads(Path(path).read_text())


@pytest.fixture(params=["acc", "di", "bj"])
def doc(request, acc_sets_path, di_sets_path, bj_sets_path):
    return _doc({"acc": acc_sets_path, "di": di_sets_path, "bj": bj_sets_path}[request.param])


def test_documented_keys_and_shapes(doc):
    assert TOP_KEYS <= set(doc)
    assert doc["schema_version"] == 2 and doc["schema"] == "resmpc.sets"
    # the content hash: sha256 of the compact key-sorted JSON without the hash field (docs/SETS_SCHEMA.md)
    body = {k: v for k, v in doc.items() if k != "content_sha256"}
    import hashlib
    assert doc["content_sha256"] == hashlib.sha256(
        json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    assert isinstance(doc["config"], dict) and {"model", "constraints", "cost", "uncertainty"} <= set(doc["config"])
    A, B = np.array(doc["model"]["A"]), np.array(doc["model"]["B"])
    n, m = B.shape
    assert A.shape == (n, n)
    pts, grid = doc["points"], doc["grid"]
    assert isinstance(grid, list) and len(grid) == len(pts) > 0
    n_y = len(doc["levels"]["ynorm"])
    for k, (g, p) in enumerate(zip(grid, pts)):
        assert set(g) == {"q", "omega", "ynorm"}
        assert g == {"q": p["q"], "omega": p["omega"], "ynorm": p["ynorm"]}
        missing = POINT_KEYS - set(p)
        assert not missing, f"point {k} lacks {sorted(missing)}"
        assert p["q"] == k == p["i_omega"] * n_y + p["i_y"]
        assert p["omega"] == doc["levels"]["omega"][p["i_omega"]]
        assert p["ynorm"] == doc["levels"]["ynorm"][p["i_y"]]
        assert isinstance(p["certified"], bool) and isinstance(p["reason"], str)
        assert isinstance(p["iterations"], int) and p["iterations"] >= 0
        assert np.array(p["K"]).shape == (m, n)
        assert np.array(p["delta"]).shape == (n,) and np.array(p["wbar"]).shape == (n,)
        assert np.all(np.array(p["wbar"]) >= np.array(p["delta"]))
        dA, dB = np.array(p["dA_vertices"]), np.array(p["dB_vertices"])
        assert dA.ndim == 3 and dA.shape[1:] == (n, n) and len(dA) >= 1
        assert dB.ndim == 3 and dB.shape[1:] == (n, m) and len(dB) >= 1
        if p["certified"]:
            assert p["reason"] == ""
            t = p["terminal"]
            assert {"H", "h", "facets", "vertices", "volume", "chebyshev_radius", "converged", "tol"} <= set(t)
            H, h = np.array(t["H"]), np.array(t["h"])
            assert H.ndim == 2 and H.shape == (len(h), n) and len(h) > n
            assert t["facets"] == len(h) and t["converged"] is True and t["volume"] > 0
            assert 0 < t["chebyshev_radius"] and np.array(t["vertices"]).shape[1] == n
            assert p["rho_max"] < 1 and p["gain_design"] in ("lqr", "place", "given")
            QN = np.array(p["QN"])
            assert QN.shape == (n, n) and np.allclose(QN, QN.T)
            assert np.linalg.eigvalsh(QN).min() > 0
        else:
            assert p["reason"], "an uncertified point must say why"
    assert doc["certified"] == [p["q"] for p in pts if p["certified"]]


def test_load_sets_roundtrip(acc_sets_path):
    s = load_sets(acc_sets_path)
    doc = _doc(acc_sets_path)
    assert s.schema_version == 2 and len(s.points) == len(doc["points"])
    assert load_sets(Path(acc_sets_path).parent).schema_version == 2      # directory accepted
    for p, d in zip(s.points, doc["points"]):
        assert p.q == d["q"] and p.certified == d["certified"]
        if p.certified:
            np.testing.assert_array_equal(p.H, np.array(d["terminal"]["H"]))
            np.testing.assert_array_equal(p.h, np.array(d["terminal"]["h"]))
            np.testing.assert_array_equal(p.K, np.array(d["K"]))
    np.testing.assert_array_equal(s.omegas, doc["levels"]["omega"])


def _write(tmp_path, doc, name="sets.json"):
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


@pytest.mark.parametrize("version", [1, 3, 0, None, "2"])
def test_load_sets_rejects_wrong_schema_version(version, di_sets_path, tmp_path):
    doc = _doc(di_sets_path)
    if version is None:
        del doc["schema_version"]
    else:
        doc["schema_version"] = version
    with pytest.raises(ArtifactError, match="schema_version"):
        load_sets(_write(tmp_path, doc))


def _del(doc, *keys):
    d = doc
    for k in keys[:-1]:
        d = d[k]
    del d[keys[-1]]


def _first_certified(doc):
    return next(i for i, p in enumerate(doc["points"]) if p["certified"])


@pytest.mark.parametrize("what", ["points", "model", "model.A", "model.B", "constraints.u_max", "cost.R",
                                  "levels.omega", "point.K", "point.dB_vertices", "point.terminal",
                                  "point.certified", "terminal.H", "terminal.h"])
def test_load_sets_rejects_missing_field(what, di_sets_path, tmp_path):
    doc = _doc(di_sets_path)
    i = _first_certified(doc)
    if what.startswith("point."):
        _del(doc, "points", i, what.split(".")[1])
        field = f"points[{i}].{what.split('.')[1]}"
    elif what.startswith("terminal."):
        _del(doc, "points", i, "terminal", what.split(".")[1])
        field = f"points[{i}].terminal.{what.split('.')[1]}"
    else:
        _del(doc, *what.split("."))
        field = what
    path = _write(tmp_path, doc)
    with pytest.raises(ArtifactError) as ei:
        load_sets(path)
    assert f"'{field}'" in str(ei.value) and str(path) in str(ei.value)


def test_load_sets_rejects_certified_point_without_terminal(di_sets_path):
    doc = _doc(di_sets_path)
    doc["points"][_first_certified(doc)]["terminal"] = None
    with pytest.raises(ArtifactError):
        parse_sets(copy.deepcopy(doc))


def test_load_sets_rejects_other_files(tmp_path):
    with pytest.raises(ArtifactError, match="cannot read"):
        load_sets(tmp_path / "nothing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ArtifactError, match="JSON"):
        load_sets(bad)
    with pytest.raises(ArtifactError, match="schema"):
        load_sets(_write(tmp_path, {"schema_version": 1, "points": []}, "other.json"))


# ------------------------------------------------------------------ ACC certified grid

def test_acc_certified_grid_robust_facts(acc_sets_path):
    doc = _doc(acc_sets_path)
    om, ys = doc["levels"]["omega"], doc["levels"]["ynorm"]
    np.testing.assert_allclose(om, np.linspace(0, 0.9, 10), atol=1e-15)
    assert len(ys) == 3
    cert = np.zeros((len(om), len(ys)), dtype=bool)
    for p in doc["points"]:
        cert[p["i_omega"], p["i_y"]] = p["certified"]
    print("certified (rows omega, cols ||y||):\n" + "\n".join(
        f"  omega={om[i]:.1f}: " + " ".join("x" if c else "." for c in cert[i]) for i in range(len(om))))
    assert cert[0].all(), "omega_q = 0 (no attack) must be certified at every ||y|| level"
    assert not cert[np.array(om) >= 0.8 - 1e-12].any(), "a point with omega_q >= 0.8 is certified"
    # monotone: certified (omega, y) => every smaller omega (same y) and smaller y (same omega)
    for i in range(len(om)):
        for j in range(len(ys)):
            if cert[i, j]:
                assert cert[:i + 1, j].all(), f"not monotone in omega at ||y|| level {j}"
                assert cert[i, :j + 1].all(), f"not monotone in ||y|| at omega level {i}"


def test_written_files_get_ordinary_permissions(tmp_path):
    """sets.json and the generated folder are readable by others like any new file (mkstemp/mkdtemp give 0600/0700)."""
    import os
    from resmpc.codegen.writer import write_files
    from resmpc.offline.artifact import write_atomic
    old = os.umask(0o022)
    try:
        write_atomic(tmp_path / "a.json", "{}\n")
        write_files({"x.h": "/* x */\n"}, tmp_path / "gen")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "gen").stat().st_mode & 0o777 == 0o755
