"""Human-readable offline report: one line per grid point (docs/FORMULATION.md §3)."""
from __future__ import annotations

from .grid import GridPointResult


def report_table(name: str, results: list[GridPointResult], wall: float | None = None) -> str:
    lines = [f"ResMPC offline report: {name}",
             f"{'q':>3} {'omega':>6} {'||y||':>7} {'cert':>4} {'gain':>5} {'rho_max':>7} {'iter':>4} "
             f"{'facets':>6} {'volume':>11} {'cheb_r':>8} {'time_s':>7}  K / reason"]
    for r in results:
        u, g, t = r.unc, r.gain, r.terminal
        facets = len(t.h) if t is not None and r.certified else 0
        vol = f"{t.volume:11.4g}" if t is not None and r.certified else f"{'-':>11}"
        cheb = f"{t.chebyshev_radius:8.3g}" if t is not None and r.certified else f"{'-':>8}"
        tail = "K=" + " ".join(f"{k:.4g}" for k in g.K.ravel()) if r.certified else r.reason
        lines.append(f"{u.q:>3} {u.omega:6.3f} {u.ynorm:7.2f} {'yes' if r.certified else 'no':>4} "
                     f"{g.design:>5} {g.rho_max:7.4f} {0 if t is None else t.iterations:>4} {facets:>6} "
                     f"{vol} {cheb} {0.0 if t is None else t.seconds:7.2f}  {tail}")
    cert = [r for r in results if r.certified]
    lines.append(f"certified: {len(cert)} of {len(results)} grid points")
    if cert:
        levels = {}
        for r in cert:
            levels.setdefault(r.unc.ynorm, []).append(r.unc.omega)
        for y in sorted(levels):
            lines.append(f"  ||y||_q = {y:8.2f}: certified up to omega_q = {max(levels[y]):.3f}")
        f = [len(r.terminal.h) for r in cert]
        lines.append(f"  facets {min(f)}..{max(f)}")
    if wall is not None:
        lines.append(f"wall time {wall:.1f} s")
    return "\n".join(lines)
