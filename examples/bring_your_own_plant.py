"""Bring your own plant: a new TOML config -> offline sets -> generated C -> closed loop in C.

Uses only the public face `import resmpc` (README, "Bring your own plant"). The plant is a
mass-spring-damper (position, velocity; force input) under the same DoS / noise model as the
shipped configs. Run:

    python examples/bring_your_own_plant.py --out build/example
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import resmpc

CONFIG = """# mass-spring-damper: x = [position, velocity], u = force
name = "spring_damper"

[model]
form = "continuous"
A = [[0.0, 1.0], [-1.0, -0.5]]
B = [[0.0], [1.0]]
tau = 0.1
substeps = 10
discretization = "zoh"

[constraints]
x_min = [-4.0, -3.0]
x_max = [4.0, 3.0]
u_min = [-2.0]
u_max = [2.0]

[cost]
Q = [1.0, 1.0]
R = [0.5]
N = 3

[uncertainty]
form = "dos"
chi_bar = [0.005, 0.005]
eps_bar = [0.01, 0.01]
eta = [0.005, 0.005]
d_ext = [0.002, 0.002]
attack_model = "exact"

[grid]
n_omega = 4
omega_max = 0.6
n_y = 2

[simulation]
t_final = 4.0
attack_start = 1.0
omega_max = 0.3
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/example")
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    cfg_path = out / "spring_damper.toml"                       # 1. the plant, from scratch
    cfg_path.write_text(CONFIG)
    cfg = resmpc.load_config(cfg_path)

    sets = resmpc.compute_sets(cfg, out / "sets", jobs=1)       # 2. Algorithm 1 (offline)
    print(f"offline: {len(sets.certified)} of {len(sets.points)} grid points certified")

    resmpc.generate_c(sets, out / "gen")                        # 3. the C controller's data
    lib = resmpc.build_c(out / "gen", out / "c")                 #    + the fixed C, compiled
    ctl = resmpc.load_controller(sets, lib)                     # 4. Algorithm 2 online, in C
    q = sets.certified[0].q
    r = ctl.solver.solve(q, np.zeros(sets.n))
    print(f"C controller {lib.name}: at the origin, q = {q}: u = {r.u.tolist()}, N_t = {r.n_t}")

    # 5. closed loop under the DoS attack: the compiled C and the Python reference, same seeds
    c = resmpc.simulate(cfg, sets, out / "sim_c", runs=a.runs, backend="c", lib=lib)
    py = resmpc.simulate(cfg, sets, out / "sim_py", runs=a.runs, backend="python", horizons=[1])
    print(f"closed loop ({a.runs} runs): C mean cost {c['mean_cost']:.6g}, Python {py['mean_cost']:.6g}, "
          f"violations {c['violations']}, fallback steps {c['fallback_steps']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
