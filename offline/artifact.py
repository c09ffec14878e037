"""The offline artefact `sets.json` (schema in docs/SETS_SCHEMA.md): write, load, validate.

Byte-deterministic for a given config: no timestamps, no paths, no timings
(timings go to the companion `timing.json`), floats written with repr.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from resmpc.errors import ArtifactError

SCHEMA = "resmpc.sets"
SCHEMA_VERSION = 1




def _clean(v):
    """Plain JSON values: arrays to nested lists, non-finite floats to null."""
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def dumps(doc: dict) -> str:
    return json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_atomic(path: Path, text: str) -> None:
    """Write through a temporary file in the same folder, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


# ------------------------------------------------------------------ loading

@dataclass(frozen=True, eq=False)
class GridPointSets:
    q: int
    i_omega: int
    i_y: int
    omega: float
    ynorm: float
    certified: bool
    reason: str
    K: np.ndarray
    QN: np.ndarray
    delta: np.ndarray
    wbar: np.ndarray
    dA: np.ndarray
    dB: np.ndarray
    H: np.ndarray
    h: np.ndarray


@dataclass(frozen=True, eq=False)
class OfflineSets:
    schema_version: int
    name: str
    config: dict
    A: np.ndarray
    B: np.ndarray
    As: np.ndarray
    Bs: np.ndarray
    tau: float
    substeps: int
    x_min: np.ndarray
    x_max: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: int
    omegas: np.ndarray
    ynorms: np.ndarray
    points: list[GridPointSets]

    @property
    def certified(self) -> list[GridPointSets]:
        return [p for p in self.points if p.certified]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]


_POINT_FIELDS = ("q", "i_omega", "i_y", "omega", "ynorm", "certified", "reason", "K", "QN", "delta",
                 "wbar", "dA_vertices", "dB_vertices", "terminal")


def _need(d: dict, key: str, where: str, source: str):
    if not isinstance(d, dict) or key not in d:
        raise ArtifactError(f"{source}: missing field '{where}{key}'")
    return d[key]


def parse_sets(doc: dict, source: str = "<sets>") -> OfflineSets:
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ArtifactError(f"{source}: not a ResMPC sets file (field 'schema' must be '{SCHEMA}')")
    ver = doc.get("schema_version")
    if ver != SCHEMA_VERSION:
        raise ArtifactError(f"{source}: schema_version {ver!r} is not supported (expected {SCHEMA_VERSION});"
                            " re-run `resmpc offline`")
    md = _need(doc, "model", "", source)
    cons = _need(doc, "constraints", "", source)
    cost = _need(doc, "cost", "", source)
    lv = _need(doc, "levels", "", source)
    pts_raw = _need(doc, "points", "", source)
    arr = lambda v: np.array(v, dtype=float)  # noqa: E731
    A = arr(_need(md, "A", "model.", source))
    n = A.shape[0]
    points = []
    for i, p in enumerate(pts_raw):
        for f in _POINT_FIELDS:
            _need(p, f, f"points[{i}].", source)
        t = p["terminal"]
        certified = bool(p["certified"])
        if certified:
            _need(t, "H", f"points[{i}].terminal.", source)
            _need(t, "h", f"points[{i}].terminal.", source)
        H = arr(t["H"]) if t is not None else np.zeros((0, n))
        h = arr(t["h"]) if t is not None else np.zeros(0)
        points.append(GridPointSets(int(p["q"]), int(p["i_omega"]), int(p["i_y"]), float(p["omega"]),
                                    float(p["ynorm"]), certified, str(p["reason"]),
                                    arr(p["K"]), arr([[np.nan if x is None else x for x in r] for r in p["QN"]]),
                                    arr(p["delta"]), arr(p["wbar"]), arr(p["dA_vertices"]),
                                    arr(p["dB_vertices"]), H.reshape(-1, n), h))
    return OfflineSets(int(ver), str(doc.get("name", "")), doc.get("config", {}), A,
                       arr(_need(md, "B", "model.", source)), arr(_need(md, "As", "model.", source)),
                       arr(_need(md, "Bs", "model.", source)), float(_need(md, "tau", "model.", source)),
                       int(_need(md, "substeps", "model.", source)),
                       arr(_need(cons, "x_min", "constraints.", source)),
                       arr(_need(cons, "x_max", "constraints.", source)),
                       arr(_need(cons, "u_min", "constraints.", source)),
                       arr(_need(cons, "u_max", "constraints.", source)),
                       arr(_need(cost, "Q", "cost.", source)), arr(_need(cost, "R", "cost.", source)),
                       int(_need(cost, "N", "cost.", source)),
                       arr(_need(lv, "omega", "levels.", source)), arr(_need(lv, "ynorm", "levels.", source)),
                       points)


def load_sets(path: str | Path) -> OfflineSets:
    """Load and validate sets.json (a directory containing it is accepted too)."""
    path = Path(path)
    if path.is_dir():
        path = path / "sets.json"
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise ArtifactError(f"{path}: cannot read ({e.strerror}); run `resmpc offline` first") from None
    except json.JSONDecodeError as e:
        raise ArtifactError(f"{path}: not valid JSON ({e})") from None
    return parse_sets(doc, str(path))
