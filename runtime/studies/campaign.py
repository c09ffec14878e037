"""Monte-Carlo campaigns: seeded closed loops as Dask tasks, per-run records in Parquet, a summary.

    run_campaign(spec, out)          # embedded LocalCluster (offline/cluster.py), or scheduler= / client=

Protocol of one run (seed, cell, j), the same in both engines:
- SeedSequence(seed, spawn_key=(j,)) is split into (initial state, plant, run) streams;
- x0 = simulator.initial_conditions (uniform in ic_scale * the state box, kept when the
  controller is feasible at t = 0 for the grid point of omega = 0: some horizon feasible);
- the plant realisation (Delta directions) from plant.make_plant on the plant stream;
- on the run stream: the scenario's attack (closed_loop.scenario_attack; "none" = no attack),
  then simulate()'s noise and disturbance draws;
- the cell's fault family (campaign_spec.FAULTS) acts in the window FAULT_WINDOW without
  drawing random numbers: long_attack adds blocked sub-steps to the attack, blind_detector
  withholds the sub-step data from the controller.
So a record depends on (seed, cell, j) and the spec only: not on the chunking, the worker
count or the scheduler. engine "batch" steps a chunk of runs together (runtime/sim/batch.py);
engine "loop" runs simulator.simulate per run (any controller / backend; the reference).

Engine faults: each chunk is one Dask task whose result is written as its own Parquet part
(atomic rename) as soon as it arrives; a lost worker's tasks are re-run by Dask; a run that
raises becomes a record with its error text; Ctrl-C / SIGTERM leaves the parts written so
far, and `resume=True` computes only the missing chunks. At the end the parts are merged into
records.parquet (sorted by cell, j) and summarised (summary.json, summary.txt).
"""
from __future__ import annotations

import json
import shlex
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path
from uuid import uuid4

import numpy as np

from resmpc.offline.artifact import check_matches, load_sets, write_atomic
from resmpc.offline.config import load_config
from resmpc.offline.model import discretize

from resmpc.runtime.sim.attack import AttackSchedule, n_periods_for, no_attack
from resmpc.runtime.studies.campaign_records import error_record, read_part, read_records, record_from_loop, summarize, summary_text, \
    write_part
from resmpc.runtime.studies.campaign_spec import FAULT_WINDOW, CampaignError, CampaignSpec
from resmpc.runtime.sim.plant import make_plant
from resmpc.runtime.sim.closed_loop import feasible_at_start, scenario_attack
from resmpc.runtime.sim.simulator import initial_conditions, simulate

__all__ = ["draw_run", "run_chunk", "run_one", "run_campaign", "replay_command", "CampaignInterrupted"]


class CampaignInterrupted(KeyboardInterrupt):
    """SIGINT / SIGTERM during a campaign: the parts written so far are complete; resume to finish."""


class CampaignContext:
    """What every run of a task needs, loaded once per task (config, model, sets, controller pieces)."""

    def __init__(self, spec: CampaignSpec):
        self.spec = spec
        self.cfg = load_config(spec.config)
        self.model = discretize(self.cfg)
        self.sets = load_sets(spec.sets)
        check_matches(self.cfg, self.sets)
        self.K = n_periods_for(float(self.cfg.simulation.t_final if spec.t_final is None else spec.t_final),
                               self.cfg.model.tau)
        # make_plant once: the runs' plants differ only in the Delta directions (draw_run)
        self.plant = make_plant(self.cfg, self.model, np.random.default_rng(0))
        self.lib = None
        if spec.backend == "c" and spec.controller == "resilient":
            from resmpc.runtime.control.cbinding import CSolver, load_library
            self.lib = load_library(spec.lib)
            self.lib.check_sets(self.sets)
            ic_solver = CSolver(self.sets, lib=self.lib, feedback=None)
        else:
            from resmpc.runtime.control.resilient import ResilientController
            ic_solver = ResilientController(self.sets).solver
        self.feasible = feasible_at_start(_Feas(self.sets, ic_solver)) if spec.ic_filter else None


class _Feas:
    """The two attributes closed_loop.feasible_at_start reads."""

    def __init__(self, sets, solver):
        self.sets, self.solver = sets, solver


def draw_run(ctx: CampaignContext, scenario: str, j: int, fault: str = "none"):
    """(x0, plant, attack, rng) of replicate j (module docstring); rng is left at simulate()'s first draw."""
    ss_ic, ss_plant, ss_run = np.random.SeedSequence(ctx.spec.seed, spawn_key=(int(j),)).spawn(3)
    x0 = initial_conditions(ctx.cfg, 1, np.random.default_rng(ss_ic), feasible=ctx.feasible,
                            scale=ctx.spec.ic_scale, max_tries=ctx.spec.ic_max_tries)[0]
    plant = _with_directions(ctx.plant, np.random.default_rng(ss_plant))
    rng = np.random.default_rng(ss_run)
    attack = no_attack(ctx.K, plant.substeps) if scenario == "none" else scenario_attack(ctx.cfg, scenario, ctx.K, rng)
    if fault == "long_attack":
        attack = _long_attack(attack, *fault_periods(ctx))
    return x0, plant, attack, rng


def fault_periods(ctx: CampaignContext) -> tuple[int, int]:
    """Control periods [k0, k1) of the fault window."""
    tau = ctx.cfg.model.tau
    return tuple(min(ctx.K, int(round(t / tau))) for t in FAULT_WINDOW)


def _long_attack(attack: AttackSchedule, k0: int, k1: int) -> AttackSchedule:
    """The attack plus the first 80 % of every period in [k0, k1) blocked (runtime/studies/faults.py's long_attack)."""
    S = attack.substeps
    blocked = np.array(attack.blocked, bool)
    for k in range(k0, k1):
        blocked[k * S:k * S + int(round(0.8 * S))] = True
    return AttackSchedule(blocked, blocked.reshape(-1, S).mean(axis=1), S)


class _Blind:
    """Controller wrapper: no sub-step data (y_sub = None) in periods [k0, k1) (blind_detector)."""

    def __init__(self, inner, k0: int, k1: int):
        self.inner, self.k0, self.k1, self.k = inner, k0, k1, 0

    @property
    def infos(self):
        return getattr(self.inner, "infos", [])

    def reset(self):
        self.inner.reset()
        self.k = 0

    def step(self, y, y_sub, u_prev, omega_next):
        blind = self.k0 <= self.k < self.k1
        self.k += 1
        return self.inner.step(y, None if blind else y_sub, u_prev, omega_next)


def _with_directions(template, rng: np.random.Generator):
    """make_plant(cfg, model, rng) without redoing its rng-free part: the same draw of the unit
    vectors v_i (its only use of rng) on a plant made once (tests/sim/test_campaign_batch.py checks
    that this equals make_plant)."""
    V = rng.standard_normal((template.n, template.n))
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    V.setflags(write=False)
    return replace(template, V=V)


def _ident(spec: CampaignSpec, c: int, j: int) -> dict:
    cell = spec.cells[c]
    return {"seed": spec.seed, "cell": c, "j": int(j), "scenario": cell.scenario, "mode": cell.mode,
            "fault": cell.fault}


def _controller(ctx: CampaignContext, mode: str):
    """The per-run controller of the loop engine (simulator's Controller protocol)."""
    spec = ctx.spec
    if spec.controller == "mpc":
        from resmpc.runtime.sim.simulator import BaselineController
        return BaselineController(ctx.cfg, ctx.model)
    if spec.backend == "c":
        from resmpc.runtime.control.cbinding import CController
        return CController(ctx.sets, mode=mode, lib=ctx.lib, feedback=None)
    from resmpc.runtime.control.resilient import ResilientController
    kw = {}
    if mode == "detector":
        from resmpc.runtime.control.detector import detector_params
        kw = {"detector": detector_params(ctx.cfg, ctx.model), "margin": float(ctx.cfg.detector.margin)}
    return ResilientController(ctx.sets, mode=mode, **kw)


def run_one(ctx: CampaignContext, c: int, j: int, trace_out: Path | None = None) -> dict:
    """Run (seed, cell c, j) alone with simulator.simulate (the loop engine); its record."""
    cell = ctx.spec.cells[c]
    ident = _ident(ctx.spec, c, j)
    x0 = None
    try:
        x0, plant, attack, rng = draw_run(ctx, cell.scenario, j, cell.fault)
        ctl = _controller(ctx, cell.mode)
        if cell.fault == "blind_detector":
            ctl = _Blind(ctl, *fault_periods(ctx))
        tr = simulate(ctx.cfg, ctx.model, plant, ctl, attack, x0, rng, oracle=(cell.mode == "oracle"))
        above = sum(1 for inf in getattr(ctl, "infos", []) if inf.get("omega_flag") == "omega_above_certified")
        n_t = np.where(tr.status == "fallback", 0, tr.n_t)
        if trace_out is not None:
            from resmpc.runtime.sim.simulator import save_trace_npz
            save_trace_npz(tr, trace_out)
        return record_from_loop(ctx.cfg, ident, tr.x, tr.y, tr.u_commanded, tr.omega, tr.omega_hat, n_t,
                                tr.infeasible_steps, above, ctx.cfg.model.tau)
    except Exception as e:  # noqa: BLE001 - a run that raises is a record, not a lost run
        return error_record(ident, e, x0)


def _run_batch(ctx: CampaignContext, c: int, js: range) -> list[dict]:
    from resmpc.runtime.sim.batch import CBatchController, noise_stream, simulate_batch
    spec, cell = ctx.spec, ctx.spec.cells[c]
    out: dict[int, dict] = {}
    good, x0s, plants, attacks, streams = [], [], [], [], []
    for j in js:
        x0 = None
        try:
            x0, plant, attack, rng = draw_run(ctx, cell.scenario, j, cell.fault)
            streams.append(noise_stream(rng, plant.n, plant.substeps, ctx.K))
        except Exception as e:  # noqa: BLE001
            out[j] = error_record(_ident(spec, c, j), e, x0)
            continue
        good.append(j), x0s.append(x0), plants.append(plant), attacks.append(attack)
    if good:
        try:
            ctl = CBatchController(ctx.lib, len(good))
            r = simulate_batch(ctl, plants, attacks, np.array(x0s), np.array(streams), oracle=(cell.mode == "oracle"),
                               blind=fault_periods(ctx) if cell.fault == "blind_detector" else None)
            for b, j in enumerate(good):
                nt = r.n_t[b]
                out[j] = record_from_loop(ctx.cfg, _ident(spec, c, j), r.x[b], r.y[b], r.u[b], r.omega[b],
                                          r.omega_hat[b], nt, int(np.sum(nt == 0)), int(np.sum(r.flags[b] & 1)),
                                          ctx.cfg.model.tau)
        except Exception:  # noqa: BLE001 - the batch failed as a whole: each run alone, so one cannot drop others
            for j in good:
                out[j] = run_one(ctx, c, j)
    return [out[j] for j in js]


def run_chunk(spec: CampaignSpec, c: int, j0: int, j1: int) -> list[dict]:
    """The Dask task: records of runs j0..j1-1 of cell c (never raises for a run's own failure)."""
    js = range(int(j0), int(j1))
    try:
        ctx = CampaignContext(spec)
    except Exception as e:  # noqa: BLE001 - e.g. a library missing on this worker: every run says so
        return [error_record(_ident(spec, c, j), e) for j in js]
    if spec.engine == "batch":
        return _run_batch(ctx, c, js)
    return [run_one(ctx, c, j) for j in js]


def _timed_chunk(spec: CampaignSpec, c: int, j0: int, j1: int) -> tuple[list[dict], float, float]:
    """run_chunk plus the task's CPU and wall seconds (throughput accounting, not part of the records)."""
    c0, w0 = time.process_time(), time.perf_counter()
    rows = run_chunk(spec, c, j0, j1)
    return rows, time.process_time() - c0, time.perf_counter() - w0


def replay_command(spec: CampaignSpec, c: int, j: int, out: str | Path) -> str:
    """The command that re-runs (seed, cell c, j) alone (loop engine) and writes its trace."""
    cell = spec.cells[c]
    a = ["resmpc", "campaign", "--config", spec.config, "--sets", spec.sets, "--seed", str(spec.seed),
         "--scenarios", cell.scenario, "--controller", spec.controller, "--backend", spec.backend]
    if spec.controller == "resilient":
        a += ["--modes", cell.mode]
    if cell.fault != "none":
        a += ["--faults", cell.fault]
    if spec.lib:
        a += ["--lib", spec.lib]
    if spec.t_final is not None:
        a += ["--t-final", repr(float(spec.t_final))]
    a += ["--ic-scale", repr(float(spec.ic_scale)), "--ic-max-tries", str(spec.ic_max_tries)]
    if not spec.ic_filter:
        a += ["--no-ic-filter"]
    a += ["--replay", str(j), "--out", str(Path(out) / f"replay_{cell.name.replace('/', '_')}_{j}")]
    return " ".join(shlex.quote(x) for x in a)


def _part_path(parts: Path, c: int, j0: int) -> Path:
    return parts / f"cell{c:03d}_j{j0:09d}.parquet"


def _valid_part(path: Path, n: int) -> bool:
    try:
        return path.is_file() and read_part(path).num_rows == n
    except Exception:  # noqa: BLE001 - unreadable: recompute it
        return False


def _prepare(spec: CampaignSpec, out: Path, resume: bool) -> None:
    """campaign.json: a fresh campaign refuses an occupied out; resume needs the same spec."""
    meta = out / "campaign.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        if not resume:
            raise CampaignError(f"campaign: {out} already holds a campaign (campaign.json); pass --resume to "
                                "finish it, or choose another --out")
        if old.get("spec") != spec.to_json():
            diff = sorted(k for k in set(old.get("spec", {})) | set(spec.to_json())
                          if old.get("spec", {}).get(k) != spec.to_json().get(k))
            raise CampaignError(f"campaign: --resume with a different spec than {meta} (differs in: "
                                f"{', '.join(diff)}); pass the same arguments")
    elif resume:
        raise CampaignError(f"campaign: --resume but {out} holds no campaign (no campaign.json)")
    out.mkdir(parents=True, exist_ok=True)
    (out / "parts").mkdir(exist_ok=True)
    _write_meta(out, spec, "running")


def _write_meta(out: Path, spec: CampaignSpec, status: str, **extra) -> None:
    write_atomic(out / "campaign.json", json.dumps({"spec": spec.to_json(), "status": status, **extra},
                                                   indent=1, sort_keys=True) + "\n")


class _Signals:
    """SIGTERM raises CampaignInterrupted in the main thread (SIGINT does via KeyboardInterrupt)."""

    def __enter__(self):
        self.old = None
        try:
            self.old = signal.signal(signal.SIGTERM, self._raise)
        except ValueError:          # not the main thread: leave signals alone
            pass
        return self

    @staticmethod
    def _raise(signum, frame):
        raise CampaignInterrupted(f"signal {signum}")

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old)
        return False


def run_campaign(spec: CampaignSpec, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
                 client=None, resume: bool = False, progress=sys.stderr, on_part=None) -> dict:
    """Run (or with resume=True finish) the campaign into out; returns the summary.

    Where: on `client` if given, else the Dask scheduler at `scheduler`, else an embedded
    LocalCluster of `workers` processes (default one per core). on_part(path) is called after
    each part file is written (tests use it to kill a worker mid-campaign). Raises
    CampaignInterrupted (a KeyboardInterrupt) on SIGINT / SIGTERM after marking the campaign
    interrupted; the parts written so far stay valid.
    """
    check_matches(load_config(spec.config), load_sets(spec.sets))   # before anything is written into out
    out = Path(out)
    _prepare(spec, out, resume)
    parts = out / "parts"
    todo = [(c, j0, j1) for c, j0, j1 in spec.chunks() if not _valid_part(_part_path(parts, c, j0), j1 - j0)]
    total = len(spec.cells) * spec.runs
    t0 = time.perf_counter()
    try:
        with _Signals():
            if todo:
                if client is not None:
                    n_workers, cpu, task_wall = _submit_all(client, spec, todo, parts, total, progress, on_part)
                else:
                    from resmpc.offline.cluster import dask_client
                    with dask_client(workers=workers, scheduler=scheduler) as cl:
                        n_workers, cpu, task_wall = _submit_all(cl, spec, todo, parts, total, progress, on_part)
            else:
                n_workers, cpu, task_wall = 0, 0.0, 0.0
    except KeyboardInterrupt:
        done = sum(1 for c, j0, j1 in spec.chunks() if _part_path(parts, c, j0).is_file())
        _write_meta(out, spec, "interrupted", chunks_done=done, chunks=len(spec.chunks()))
        if progress is not None:
            progress.write(f"\ncampaign interrupted: {done} of {len(spec.chunks())} chunks written to {parts}; "
                           "finish it with --resume\n")
        raise
    wall = time.perf_counter() - t0
    table = read_records([_part_path(parts, c, j0) for c, j0, _ in spec.chunks()])
    import pyarrow.parquet as pq
    tmp = out / "records.parquet.tmp"
    pq.write_table(table, tmp)
    tmp.replace(out / "records.parquet")
    summary = summarize(table, spec, lambda c, j: replay_command(spec, c, j, out))
    n_new = sum(j1 - j0 for _, j0, j1 in todo)
    summary.update({"wall_seconds": wall, "chunks_computed": len(todo), "runs_computed": n_new, "workers": n_workers,
                    "runs_computed_per_second": (n_new / wall) if todo and wall > 0 else None,
                    # per core: runs per CPU second of the tasks (robust to other load on the machine)
                    "task_cpu_seconds": cpu, "task_wall_seconds": task_wall,
                    "runs_per_cpu_second": (n_new / cpu) if cpu > 0 else None})
    write_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True, allow_nan=True) + "\n")
    text = summary_text(summary, wall)
    write_atomic(out / "summary.txt", text + "\n")
    _write_meta(out, spec, "complete", wall_seconds=wall, workers=n_workers)
    return summary


def _submit_all(client, spec, todo, parts, total, progress, on_part) -> tuple[int, float, float]:
    """One task per chunk; write each part as it arrives; tqdm bar over runs.

    Returns (workers at the start, summed task CPU seconds, summed task wall seconds)."""
    from distributed import as_completed
    from resmpc.progress import progress_bar
    n_workers = len(client.scheduler_info().get("workers", {}))
    spec_f = client.scatter(spec, broadcast=True)
    tag = uuid4().hex[:8]
    futs = {client.submit(_timed_chunk, spec_f, c, j0, j1, key=f"campaign-{tag}-c{c}-j{j0}", pure=False): (c, j0, j1)
            for c, j0, j1 in todo}
    done0 = total - sum(j1 - j0 for _, j0, j1 in todo)
    cpu = task_wall = 0.0
    try:
        with progress_bar(total, "  runs", progress, unit="run", initial=done0) as bar:
            for fut in as_completed(futs):
                c, j0, j1 = futs[fut]
                path = _part_path(parts, c, j0)
                rows, c_s, w_s = fut.result()
                write_part(path, rows)
                cpu, task_wall = cpu + c_s, task_wall + w_s
                fut.release()
                bar.update(j1 - j0)
                if on_part is not None:
                    on_part(path)
    except BaseException:
        client.cancel(list(futs))
        raise
    return n_workers, cpu, task_wall
