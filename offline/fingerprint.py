"""The identity of an OfflineSets artefact as the C controller sees it.

The generator compiles this hash into the library (resmpc_sets_fingerprint) and the binding
compares it, so a library is never driven with sets it was not generated from.
"""
from __future__ import annotations

import hashlib

import numpy as np

from resmpc.offline.detection import detector_design

__all__ = ["sets_fingerprint"]


def sets_fingerprint(sets) -> str:
    """sha256 of everything the generated controller is built from (compiled into the library as
    resmpc_sets_fingerprint, so a binding can check that a library belongs to an OfflineSets)."""
    h = hashlib.sha256()

    def add(tag: str, a) -> None:
        a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
        h.update(f"{tag}:{a.shape};".encode())
        h.update(np.nan_to_num(a, nan=0.0).tobytes())

    for tag in ("A", "B", "Q", "R", "x_min", "x_max", "u_min", "u_max", "omegas", "ynorms"):
        add(tag, getattr(sets, tag))
    h.update(f"N:{int(sets.N)};".encode())
    det = detector_design(sets.config["detector"], sets.n)
    for tag in ("As", "Bs"):
        add(tag, getattr(sets, tag))
    for tag in ("Qf", "Rf", "P0", "threshold", "margin"):
        add("det_" + tag, getattr(det, tag))
    h.update(f"substeps:{int(sets.substeps)};window:{det.window};".encode())
    if det.kind != "chi2":                      # (chi2 libraries keep their fingerprint)
        h.update(f"det_kind:{det.kind};".encode())
    if det.kind == "lag":
        h.update(f"det_lag:{det.lag};".encode())
    if det.selection != "paper":                # (libraries of the paper's selection keep their fingerprint)
        h.update(f"det_selection:{det.selection};".encode())
        add("det_hold_boost", det.hold_boost)
        add("det_hold_decay", det.hold_decay)
        add("det_hold_start", det.hold_start)
    for p in sets.points:
        h.update(f"q{p.q}:{p.i_omega},{p.i_y},{int(bool(p.certified))};".encode())
        add("omega", p.omega)
        add("ynorm", p.ynorm)
        if p.certified:
            for tag in ("K", "QN", "delta", "wbar", "dA", "dB", "H", "h"):
                add(tag, getattr(p, tag))
    return h.hexdigest()
