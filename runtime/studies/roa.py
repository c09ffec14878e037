"""Region of attraction of the robust MPC: states from which some N_t is feasible.

    resmpc roa --config C [--sets S] [--q Q] --samples K [--seed S] --out DIR

Samples K seeded states uniformly in the state box X (plus, for n > 2, a
lattice on each coordinate plane through the origin for the slice figures), solves every
N_t = 1..N at grid point q with the Python reference, and writes DIR/roa.json
(feasible fraction of the sampled box per N_t and for the adaptive controller,
the feasible points, the convex-hull volume of the feasible points, and
fraction * box volume) and DIR/roa.png.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from resmpc.offline.polytope import vertices, volume

from resmpc.runtime.control.reference import ReferenceSolver


def estimate_roa(sets, q: int, samples: int, seed: int, *, feedback: str = "full",
                 progress=None) -> dict:
    """ROA statistics at grid point q from `samples` seeded uniform states in X."""
    from resmpc.checks import run_args
    run_args(seed=seed, samples=samples)
    rng = np.random.default_rng(seed)
    lo, hi = sets.x_min, sets.x_max
    X = lo + (hi - lo) * rng.random((samples, sets.n))
    solver = ReferenceSolver(sets, feedback=feedback)
    feas = {h: np.zeros(samples, dtype=bool) for h in solver.horizons}
    for i, x in enumerate(X):
        for h in solver.horizons:
            feas[h][i] = solver.solve_one(q, h, x).status == "ok"
        if progress is not None and (i + 1) % max(1, samples // 50) == 0:
            progress.write(f"\r  roa q={q}: {i + 1}/{samples} samples")
            progress.flush()
    if progress is not None:
        progress.write("\n")
    box_vol = float(np.prod(hi - lo))
    any_feas = np.any(np.array([feas[h] for h in solver.horizons]), axis=0)
    p = sets.points[q]
    V = vertices(p.H, p.h)
    per = {}
    for h in solver.horizons:
        pts = X[feas[h]]
        per[str(h)] = {"fraction": float(feas[h].mean()), "count": int(feas[h].sum()),
                       "hull_volume": volume(pts), "fraction_volume": float(feas[h].mean()) * box_vol}
    return {
        "q": q, "omega": p.omega, "ynorm": p.ynorm, "samples": samples, "seed": seed,
        "feedback": feedback, "sampling": "uniform in the state box X",
        "box_volume": box_vol,
        "per_horizon": per,
        "adaptive": {"fraction": float(any_feas.mean()), "count": int(any_feas.sum()),
                     "hull_volume": volume(X[any_feas]),
                     "fraction_volume": float(any_feas.mean()) * box_vol},
        "terminal_set": {"facets": int(len(p.h)), "volume": volume(V), "vertices": V.tolist()},
        "points": X.tolist(),
        "feasible": {str(h): feas[h].tolist() for h in solver.horizons},
        "_X": X, "_feas": feas, "_V": V,
    }


def slice_samples(sets, grid: int) -> list[tuple[tuple[int, int], np.ndarray]]:
    """A grid x grid lattice on each coordinate plane through the origin (n > 2 only)."""
    out = []
    for i, j in list(itertools.combinations(range(sets.n), 2))[:3]:
        a = np.linspace(sets.x_min[i], sets.x_max[i], grid)
        b = np.linspace(sets.x_min[j], sets.x_max[j], grid)
        P = np.zeros((grid * grid, sets.n))
        P[:, i], P[:, j] = np.repeat(a, grid), np.tile(b, grid)
        out.append(((i, j), P))
    return out


def slice_feasibility(sets, q: int, grid: int, *, feedback: str = "full") -> list[dict]:
    """Feasibility per N_t on the coordinate-plane lattices (for the n > 2 figures)."""
    solver = ReferenceSolver(sets, feedback=feedback)
    res = []
    for (i, j), P in slice_samples(sets, grid):
        feas = {h: np.array([solver.solve_one(q, h, x).status == "ok" for x in P]) for h in solver.horizons}
        res.append({"plane": [i, j], "points": P, "feasible": feas})
    return res


def plot_roa(sets, res: dict, path: Path) -> None:
    """2-D: feasible samples per N_t, terminal set and X; n > 2: slices through the origin."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X, feas, V = res["_X"], res["_feas"], res["_V"]
    n = sets.n
    pairs = [(0, 1)] if n == 2 else list(itertools.combinations(range(n), 2))[:3]
    fig, axes = plt.subplots(1, len(pairs), figsize=(6 * len(pairs), 5), squeeze=False)
    hs = sorted(feas)
    colors = plt.cm.viridis(np.linspace(0.1, 0.9, len(hs)))
    slices = res.get("_slices") or []
    for k_ax, (ax, (i, j)) in enumerate(zip(axes[0], pairs)):
        if n == 2:
            P, F = X, feas
        else:  # lattice on the coordinate plane through the origin
            P, F = slices[k_ax]["points"], slices[k_ax]["feasible"]
        for k, (h, c) in enumerate(zip(hs, colors)):   # N_t = 1 biggest marker, at the bottom
            m = F[h]
            ax.scatter(P[m, i], P[m, j], s=4 + 5 * (len(hs) - k), color=c, label=f"N_t = {h} feasible")
        if len(V) > n:
            try:
                hull = ConvexHull(V[:, [i, j]])
                P = V[:, [i, j]][hull.vertices]
                ax.fill(P[:, 0], P[:, 1], fill=False, edgecolor="red", lw=1.5, label="terminal set (projection)")
            except QhullError:
                pass
        ax.set_xlim(sets.x_min[i], sets.x_max[i])
        ax.set_ylim(sets.x_min[j], sets.x_max[j])
        ax.set_xlabel(f"x{i + 1}")
        ax.set_ylabel(f"x{j + 1}")
        ax.set_title(f"ROA at q={res['q']}" + ("" if n == 2 else " (slice: other states = 0)"))
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
