"""The offline artefact `sets.json` (schema in docs/SETS_SCHEMA.md): write, load, validate.

Byte-deterministic for a given config: no timestamps, no paths, no timings
(timings go to the companion `timing.json`), floats written with repr.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from resmpc.errors import ArtifactError

SCHEMA = "resmpc.sets"
# 2: the content hash `content_sha256` (required; version 1 files have none and are refused)
SCHEMA_VERSION = 2
HASH_FIELD = "content_sha256"
# the config sections the sets are computed from: a config that differs in one of them is not the sets' config
# (name, detector and simulation may differ: they do not change the sets)
SETS_SECTIONS = ("model", "constraints", "cost", "uncertainty", "grid", "gain", "terminal")


def content_hash(doc: dict) -> str:
    """sha256 of the canonical content of a sets document: its JSON without the hash field, keys sorted,
    compact separators (docs/SETS_SCHEMA.md), so the hash does not depend on the file's indentation."""
    body = {k: v for k, v in doc.items() if k != HASH_FIELD}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def seal(doc: dict) -> dict:
    """doc with its content hash (re)computed: what sets_document writes, and what a deliberate edit of a
    sets document (tests, tools) must call before writing it back."""
    body = {k: v for k, v in doc.items() if k != HASH_FIELD}
    return dict(body, **{HASH_FIELD: content_hash(body)})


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


def ordinary_mode(bits: int) -> int:
    """bits (0o666 for a file, 0o777 for a folder) less the process umask: what open()/mkdir() would give."""
    umask = os.umask(0)          # reading the umask means setting it; restored at once
    os.umask(umask)
    return bits & ~umask


def write_atomic(path: Path, text: str) -> None:
    """Write through a temporary file in the same folder, then rename; the file gets the permissions of an
    ordinary new file (0666 less the umask), not mkstemp's private 0600."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".")
    os.fchmod(fd, ordinary_mode(0o666))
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
    source: str = "<sets>"          # the file it was read from (error messages)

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


def _nulls(v, where: str, source: str) -> np.ndarray:
    """A nested list whose nulls (non-finite values as written) become NaN."""
    def conv(x):
        if isinstance(x, list):
            return [conv(y) for y in x]
        return np.nan if x is None else x
    try:
        return np.array(conv(v), dtype=float)
    except (TypeError, ValueError):
        raise ArtifactError(f"{source}: field '{where}' must be a numeric array (nested lists of numbers)") from None


def _check_array(source: str, where: str, a, shape: tuple, finite: bool = True) -> None:
    """ArtifactError naming the field unless a has `shape` (None entries free) and, if finite, finite entries."""
    a = np.asarray(a)
    text = "(" + ", ".join("k" if s is None else str(s) for s in shape) + ")"
    if a.ndim != len(shape) or any(s is not None and s != t for s, t in zip(shape, a.shape)):
        raise ArtifactError(f"{source}: {where}: expected shape {text}, got shape {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        raise ArtifactError(f"{source}: {where}: expected finite numbers, got a non-finite entry "
                            f"(null, NaN or Inf) at index {tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])}")


def _chebyshev_radius(H: np.ndarray, h: np.ndarray) -> float:
    """Radius of the largest ball in {x : H x <= h} (capped at 1; <= 0 or NaN: empty or flat)."""
    if np.all(h > 0):
        return 1.0                      # the origin is an interior point
    from scipy.optimize import linprog
    nrm = np.linalg.norm(H, axis=1)
    n = H.shape[1]
    res = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.c_[H, nrm], b_ub=h,
                  bounds=[(None, None)] * n + [(None, 1.0)], method="highs")
    return float(-res.fun) if res.status == 0 else float("nan")


def validate_sets(sets: OfflineSets) -> None:
    """ArtifactError (one line, naming the file and the field) unless every matrix of the sets has its shape and
    finite entries, every certified point's terminal set is non-empty and the constraints / cost equal the copies
    in the embedded config. parse_sets calls it; codegen calls it again for an OfflineSets built in memory."""
    src = sets.source
    n, m = sets.n, sets.m
    for where, a, shape in (("model.B", sets.B, (n, None)), ("model.As", sets.As, (n, n)),
                            ("model.Bs", sets.Bs, (n, m)), ("constraints.x_min", sets.x_min, (n,)),
                            ("constraints.x_max", sets.x_max, (n,)), ("constraints.u_min", sets.u_min, (m,)),
                            ("constraints.u_max", sets.u_max, (m,)), ("cost.Q", sets.Q, (n, n)),
                            ("cost.R", sets.R, (m, m)), ("levels.omega", sets.omegas, (None,)),
                            ("levels.ynorm", sets.ynorms, (None,)), ("model.A", sets.A, (n, n))):
        _check_array(src, where, a, shape)
    if m == 0:
        raise ArtifactError(f"{src}: model.B: expected at least one input column, got shape {sets.B.shape}")
    if sets.N < 1:
        raise ArtifactError(f"{src}: cost.N: expected an integer >= 1, got {sets.N}")
    for key in ("x", "u"):
        lo, hi = getattr(sets, f"{key}_min"), getattr(sets, f"{key}_max")
        if np.any(hi <= lo):
            raise ArtifactError(f"{src}: constraints.{key}_max: expected every entry above constraints.{key}_min "
                                "(non-empty box)")
    cfg = sets.config if isinstance(sets.config, dict) else {}
    for sec, keys in (("constraints", ("x_min", "x_max", "u_min", "u_max")), ("cost", ("Q", "R", "N"))):
        for k in keys:
            top = getattr(sets, k)
            emb = cfg.get(sec, {}).get(k) if isinstance(cfg.get(sec), dict) else None
            try:
                same = emb is not None and np.array_equal(np.asarray(emb, dtype=float), np.asarray(top, dtype=float))
            except (TypeError, ValueError):
                same = False
            if not same:
                raise ArtifactError(f"{src}: {sec}.{k} differs from config.{sec}.{k} (the embedded config): "
                                    "the file was edited; re-run `resmpc offline`")
    if len(sets.points) != len(sets.omegas) * len(sets.ynorms):
        raise ArtifactError(f"{src}: points: expected {len(sets.omegas)} x {len(sets.ynorms)} grid points "
                            f"(levels.omega x levels.ynorm), got {len(sets.points)}")
    for i, p in enumerate(sets.points):
        w = f"points[{i}]."
        if p.q != i:
            raise ArtifactError(f"{src}: {w}q: expected {i} (points in q order), got {p.q}")
        _check_array(src, w + "K", p.K, (m, n), finite=p.certified)
        _check_array(src, w + "QN", p.QN, (n, n), finite=p.certified)
        _check_array(src, w + "delta", p.delta, (n,), finite=p.certified)
        _check_array(src, w + "wbar", p.wbar, (n,), finite=p.certified)
        _check_array(src, w + "dA_vertices", p.dA, (None, n, n), finite=p.certified)
        _check_array(src, w + "dB_vertices", p.dB, (None, n, m), finite=p.certified)
        if not p.certified:
            continue
        if p.dA.shape[0] == 0 or p.dB.shape[0] == 0:
            raise ArtifactError(f"{src}: {w}dA_vertices / dB_vertices: expected at least one vertex each")
        _check_array(src, w + "terminal.h", p.h, (None,))
        _check_array(src, w + "terminal.H", p.H, (len(p.h), n))
        if len(p.h) == 0:
            raise ArtifactError(f"{src}: {w}terminal: a certified point needs a terminal set (H, h has no rows)")
        r = _chebyshev_radius(p.H, p.h)
        if not r > 1e-12:
            raise ArtifactError(f"{src}: {w}terminal: the terminal set {{x : H x <= h}} of a certified point is "
                                f"empty (Chebyshev radius {r:.3g}); re-run `resmpc offline`")


def config_differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """Dotted paths where two plain config dicts (config_to_dict) differ; arrays compared exactly."""
    diffs = []
    for k in sorted(set(a) | set(b)):
        path = f"{prefix}{k}"
        if k not in a or k not in b:
            diffs.append(path)
            continue
        x, y = a[k], b[k]
        if isinstance(x, dict) and isinstance(y, dict):
            diffs += config_differences(x, y, path + ".")
        elif x != y:
            try:
                xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
                same = xa.shape == ya.shape and np.array_equal(xa, ya, equal_nan=True)
            except (TypeError, ValueError):
                same = False
            if not same:
                diffs.append(path)
    return diffs


def check_matches(cfg, sets: OfflineSets) -> None:
    """ArtifactError naming the differing fields unless the config `cfg` (a ProblemConfig) is the one the sets
    were computed from (the sections SETS_SECTIONS of sets.config); the one check of every command and API
    function that takes both a config and sets."""
    from .config import config_to_dict
    mine = json.loads(json.dumps(_clean(config_to_dict(cfg))))
    theirs = sets.config if isinstance(sets.config, dict) else {}
    diffs = config_differences({k: mine.get(k) for k in SETS_SECTIONS}, {k: theirs.get(k) for k in SETS_SECTIONS})
    if diffs:
        raise ArtifactError(f"config {cfg.source} and sets {sets.source} differ in {', '.join(diffs)}: the sets were "
                            "computed from another config; re-run `resmpc offline` for this config")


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
    def arr(v, where=""):
        try:
            return np.array(v, dtype=float)             # null (a non-finite value as written) -> NaN
        except (TypeError, ValueError):
            raise ArtifactError(f"{source}: field '{where}' must be a numeric array "
                                "(nested lists of numbers)") from None
    A = arr(_need(md, "A", "model.", source), "model.A")
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ArtifactError(f"{source}: model.A: expected a square n x n matrix, got shape {A.shape}")
    n = A.shape[0]
    if not isinstance(pts_raw, list):
        raise ArtifactError(f"{source}: field 'points' must be a list of grid point records")
    points = []
    for i, p in enumerate(pts_raw):
        for f in _POINT_FIELDS:
            _need(p, f, f"points[{i}].", source)
        t = p["terminal"]
        certified = bool(p["certified"])
        if t is not None and not isinstance(t, dict):
            raise ArtifactError(f"{source}: field 'points[{i}].terminal' must be null or a table")
        if certified:
            _need(t, "H", f"points[{i}].terminal.", source)
            _need(t, "h", f"points[{i}].terminal.", source)
        where = f"points[{i}]."
        H = arr(t["H"], where + "terminal.H") if t is not None else np.zeros((0, n))
        h = arr(t["h"], where + "terminal.h") if t is not None else np.zeros(0)
        if H.size == 0:
            H = H.reshape(0, n)
        points.append(GridPointSets(int(p["q"]), int(p["i_omega"]), int(p["i_y"]), float(p["omega"]),
                                    float(p["ynorm"]), certified, str(p["reason"]),
                                    arr(p["K"], where + "K"), _nulls(p["QN"], where + "QN", source),
                                    arr(p["delta"], where + "delta"), arr(p["wbar"], where + "wbar"),
                                    arr(p["dA_vertices"], where + "dA_vertices"),
                                    arr(p["dB_vertices"], where + "dB_vertices"), H, h))
    sets = OfflineSets(int(ver), str(doc.get("name", "")), doc.get("config", {}), A,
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
                       points, source)
    if not isinstance(sets.config, dict) or any(not isinstance(sets.config.get(k), dict) for k in SETS_SECTIONS):
        raise ArtifactError(f"{source}: field 'config' must hold the resolved config sections "
                            f"{', '.join(SETS_SECTIONS)}")
    validate_sets(sets)
    want = doc.get(HASH_FIELD)
    if want is None:
        raise ArtifactError(f"{source}: missing field '{HASH_FIELD}' (the content hash); re-run `resmpc offline`")
    if want != content_hash(doc):
        raise ArtifactError(f"{source}: content hash does not match ({HASH_FIELD} {str(want)[:12]}..., content "
                            f"{content_hash(doc)[:12]}...): the file was edited or damaged after `resmpc offline` "
                            "wrote it; re-run `resmpc offline`")
    return sets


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
