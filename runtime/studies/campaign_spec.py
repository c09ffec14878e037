"""What a Monte-Carlo campaign runs: a frozen, validated spec and the cells of its scenario mix.

A campaign is `runs` seeded replicates j = 0..runs-1 of every cell (scenario x mode x fault) of
the mix. Replicate j's random streams (initial state, plant realisation, attack, noise) depend on
(seed, j) only (runtime/studies/campaign.py `draw_run`), so the cells of one replicate are paired: the
nominal/oracle and nominal/detector runs of replicate j start from the same x0 on the same plant
with the same noise. A record is identified by (seed, cell, j).
"""
from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

__all__ = ["CampaignSpec", "Cell", "SCENARIOS", "MODES", "FAULTS", "FAULT_WINDOW", "ENGINES", "spec_from_file",
           "CampaignError"]

SCENARIOS = ("nominal", "stress", "none")
MODES = ("oracle", "detector")
# fault families (the window of runtime/studies/faults.py's run_fault: from 4 s to 10 s):
#   long_attack     the actuator link is also blocked on the first 80 % of every period (omega >= 0.8,
#                   above every certified omega_q of ACC);
#   blind_detector  the detector receives no sub-step data (n_sub = 0): omega_hat frozen
FAULTS = ("none", "long_attack", "blind_detector")
FAULT_WINDOW = (4.0, 10.0)
ENGINES = ("batch", "loop")
CONTROLLERS = ("resilient", "mpc")
BACKENDS = ("c", "python")


class CampaignError(ValueError):
    """A campaign argument that cannot describe a campaign (message names the argument)."""


@dataclass(frozen=True)
class Cell:
    """One combination of the mix: attack scenario, how the controller learns omega, engine-side fault."""
    scenario: str
    mode: str        # "oracle" | "detector" ("-" for the MPC baseline, which ignores omega)
    fault: str = "none"

    @property
    def name(self) -> str:
        return f"{self.scenario}/{self.mode}" + ("" if self.fault == "none" else f"/{self.fault}")


@dataclass(frozen=True)
class CampaignSpec:
    """Everything that determines a campaign's records (paths are resolved where the tasks run)."""
    config: str
    sets: str
    seed: int = 0
    runs: int = 100                       # replicates per cell
    scenarios: tuple[str, ...] = ("nominal",)
    modes: tuple[str, ...] = ("detector",)
    faults: tuple[str, ...] = ("none",)
    controller: str = "resilient"
    backend: str = "c"
    lib: str | None = None                # C library (default build/c/libresmpc.so)
    engine: str = "batch"                 # batch: runtime/sim/batch.py; loop: simulator.simulate per run
    t_final: float | None = None          # default [simulation] t_final
    ic_scale: float = 0.5                 # x0 uniform in ic_scale * state box ...
    ic_filter: bool = True                # ... kept when the controller is feasible at t = 0
    ic_max_tries: int = 1000              # candidates per run before the run fails (recorded)
    chunk: int = 100                      # runs per Dask task (= numpy batch of the batch engine)
    extra: dict = field(default_factory=dict, compare=False, hash=False)   # free-form notes

    def __post_init__(self):
        object.__setattr__(self, "scenarios", tuple(self.scenarios))
        object.__setattr__(self, "modes", tuple(self.modes))
        object.__setattr__(self, "faults", tuple(self.faults))
        self.validate()

    def validate(self) -> None:
        def bad(arg, want, got):
            raise CampaignError(f"campaign: --{arg} must be {want}, got {got!r}")
        if not isinstance(self.runs, int) or self.runs < 1:
            bad("runs", "a positive integer", self.runs)
        if not isinstance(self.seed, int) or self.seed < 0:
            bad("seed", "a non-negative integer", self.seed)
        if not isinstance(self.chunk, int) or self.chunk < 1:
            bad("chunk", "a positive integer", self.chunk)
        if not self.scenarios or any(s not in SCENARIOS for s in self.scenarios) \
                or len(set(self.scenarios)) != len(self.scenarios):
            bad("scenarios", f"distinct names from {', '.join(SCENARIOS)}", ",".join(self.scenarios))
        if self.controller not in CONTROLLERS:
            bad("controller", " or ".join(CONTROLLERS), self.controller)
        if self.controller == "resilient" and (not self.modes or any(m not in MODES for m in self.modes)
                                               or len(set(self.modes)) != len(self.modes)):
            bad("modes", f"distinct names from {', '.join(MODES)}", ",".join(self.modes))
        if not self.faults or any(f not in FAULTS for f in self.faults) or len(set(self.faults)) != len(self.faults):
            bad("faults", f"distinct names from {', '.join(FAULTS)}", ",".join(self.faults))
        if self.backend not in BACKENDS:
            bad("backend", " or ".join(BACKENDS), self.backend)
        if self.engine not in ENGINES:
            bad("engine", " or ".join(ENGINES), self.engine)
        if self.engine == "batch" and (self.backend != "c" or self.controller != "resilient"):
            bad("engine", "'loop' for the MPC baseline or the python backend (the batch engine steps the "
                "C controller)", self.engine)
        if self.t_final is not None and not (isinstance(self.t_final, (int, float)) and self.t_final > 0):
            bad("t-final", "a positive number of seconds", self.t_final)
        if not (isinstance(self.ic_scale, (int, float)) and 0 < self.ic_scale <= 1):
            bad("ic-scale", "in (0, 1] (fraction of the state box)", self.ic_scale)
        if not isinstance(self.ic_max_tries, int) or self.ic_max_tries < 1:
            bad("ic-max-tries", "a positive integer", self.ic_max_tries)
        for arg, path in (("config", self.config), ("sets", self.sets)):
            if not path or not Path(path).is_file():
                bad(arg, "an existing file", path)
        if self.backend == "c" and self.lib is not None and not Path(self.lib).is_file():
            bad("lib", "an existing C library (make codegen WITH_DF=0)", self.lib)

    @property
    def cells(self) -> tuple[Cell, ...]:
        modes = self.modes if self.controller == "resilient" else ("-",)
        return tuple(Cell(s, m, f) for s in self.scenarios for m in modes for f in self.faults)

    def chunks(self) -> list[tuple[int, int, int]]:
        """(cell index, first j, end j) of every task, in a fixed order."""
        return [(c, j0, min(j0 + self.chunk, self.runs)) for c in range(len(self.cells))
                for j0 in range(0, self.runs, self.chunk)]

    def to_json(self) -> dict:
        d = asdict(self)
        d.pop("extra")
        d["scenarios"], d["modes"], d["faults"] = list(self.scenarios), list(self.modes), list(self.faults)
        return d

    def with_(self, **kw) -> "CampaignSpec":
        return replace(self, **kw)


def spec_from_file(path: str | Path, **overrides) -> CampaignSpec:
    """CampaignSpec from a TOML file's [campaign] table (keys = CampaignSpec fields), then overrides.

    Relative config / sets / lib paths are taken relative to the file's folder.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise CampaignError(f"campaign: cannot read {path}: {e}") from None
    table = data.get("campaign")
    if not isinstance(table, dict):
        raise CampaignError(f"campaign: {path} has no [campaign] table")
    known = {f for f in CampaignSpec.__dataclass_fields__ if f != "extra"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise CampaignError(f"campaign: {path}: unknown key campaign.{unknown[0]} (known: {', '.join(sorted(known))})")
    for key in ("config", "sets", "lib"):
        if isinstance(table.get(key), str) and not Path(table[key]).is_absolute():
            table[key] = str(path.parent / table[key])
    table.update({k: v for k, v in overrides.items() if v is not None})
    return CampaignSpec(**table)
