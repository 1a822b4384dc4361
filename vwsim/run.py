"""``vwsim run``: integrate a case and write everything the user contract lists.

The run loop, in order, for each step s -> s + 1 (see vwsim.dynamics.simulation for the
step itself):

    step the state (BAOAB; forces at the new positions; edge flips on schedule)
    guard: non-finite values, runaway displacement, inverted triangles, a face folded onto
           its neighbour (checked at each log row) -> exit 3
    every log_every steps:        a row of observables.csv
    every frame_every steps:      a VTU frame of vesicle and particle, trajectory.pvd updated
    every checkpoint_every steps: checkpoint.h5 (atomic)
    SIGINT/SIGTERM:               checkpoint + summary "interrupted", then stop

``--resume`` restores the checkpoint (state, topology, random-generator state), drops
observable rows and frames written after it, and continues: the numbers are identical
bit for bit to a run that never stopped.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import time
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from vwsim.cache import write_text_atomic
from vwsim.config import Case, load_case
from vwsim.errors import CheckpointError, ConfigError, UnstableSimulationError

FOLD_LIMIT_DEG = 170.0
"""Largest dihedral angle a run accepts (max_dihedral_deg): beyond it a face lies nearly flat
on its neighbour, the signed angle is about to wrap through +-pi and the bending energy to jump."""


@dataclass
class RunResult:
    """What a run produced: its folder, final status, and the observables as arrays."""

    outdir: Path
    status: str
    steps: int
    summary: dict

    @property
    def observables(self) -> dict[str, np.ndarray]:
        from vwsim.io.observables import read_observables

        return read_observables(self.outdir / "observables.csv")

    @property
    def wrapping_fraction(self) -> float:
        return float(self.summary["final"]["wrapping_fraction"])


class StopRequest:
    """Turns SIGINT/SIGTERM into a flag the loop checks between steps (a run's, a sweep's):
    ``signum`` the signal that came, None before one did."""

    def __init__(self):
        self.signum: int | None = None
        self._previous = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self._handler)
            except ValueError:  # not the main thread (e.g. a notebook worker): no handler
                pass
        return self

    def _handler(self, signum, frame):
        self.signum = signum

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def _configure_threads(threads: int) -> int:
    import numba

    if threads > 0:
        n = threads
    elif "NUMBA_NUM_THREADS" in os.environ:
        n = int(os.environ["NUMBA_NUM_THREADS"])
    else:  # the cores this process may run on (a Slurm or taskset allocation), not the machine's
        n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else numba.config.NUMBA_NUM_THREADS
    n = max(1, min(n, numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n


def _write_json_atomic(path: Path, data: dict) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def run_case(source: str | Path | Mapping | Case, outdir: str | Path | None = None, *, resume: bool = False,
             steps: int | None = None, progress: Callable[[int, int, float, float], None] | None = None,
             log: Callable[[str], None] | None = None) -> RunResult:
    """Run a case (file path, nested dict or Case) into ``outdir`` (default runs/<name>).

    ``steps`` overrides run.steps (the total, also with ``resume``). ``progress(step, total,
    wrapping_fraction, steps_per_second)`` is called at every log row. Raises
    UnstableSimulationError after saving state if the run diverges. ``run.threads`` (0: the
    cores this process may use) sets numba's thread count for the run and is restored after.
    """
    case = source if isinstance(source, Case) else load_case(source)
    if steps is not None:
        case = replace(case, run=replace(case.run, steps=int(steps)))
    outdir = Path(outdir) if outdir is not None else Path("runs") / case.run.name
    outdir.mkdir(parents=True, exist_ok=True)
    import numba

    threads_before = numba.get_num_threads()  # run.threads applies to this run only
    try:
        with run_lock(outdir):
            return _run(case, outdir, resume=resume, progress=progress, log=log or (lambda msg: None))
    finally:
        numba.set_num_threads(threads_before)


RUN_LOCK = ".run.lock"


def stopped_under(summary: dict, stop_rule: dict | None) -> bool:
    """Did this run end at an early stop (run.stop_at_chi, stop_when_engulfed, settle_window)
    under ``stop_rule`` (RunConfig.stop_rule; None: any rule)? A case whose stop keys changed
    goes on from the checkpoint (vwsim run --resume, vwsim sweep)."""
    if not summary.get("stopped"):
        return False
    if stop_rule is None:
        return True
    if "stop_rule" in summary:
        return summary["stop_rule"] == stop_rule
    final = summary.get("final") or {}  # a summary from before stop_rule was recorded
    at = stop_rule.get("stop_at_chi", 0.0)
    return at > 0.0 and float(final.get("wrapping_fraction", -math.inf)) >= at


class SettleWatch:
    """run.settle_window: chi is settled once the run has lasted the window and every logged
    chi within the last window lies within settle_tol of each other (max - min < tol)."""

    def __init__(self, window: float, tol: float):
        self.window, self.tol = window, tol
        self.t0: float | None = None
        self.rows: deque[tuple[float, float]] = deque()

    def push(self, t: float, chi: float) -> bool:
        """Record a logged row; True when chi has settled."""
        if self.window <= 0:
            return False
        if self.t0 is None:
            self.t0 = t
        self.rows.append((t, chi))
        while self.rows and self.rows[0][0] < t - self.window:
            self.rows.popleft()
        if t - self.t0 < self.window or not all(math.isfinite(c) for _, c in self.rows):
            return False
        chis = [c for _, c in self.rows]
        return max(chis) - min(chis) < self.tol


@contextlib.contextmanager
def run_lock(outdir: Path):
    """Hold an exclusive lock on ``outdir/.run.lock`` (with this process's pid in it) while a
    run writes into the folder: a second run of the same folder, from a rerun sweep whose
    jobs outlived it or a resubmitted Slurm task, is refused instead of writing beside it."""
    import fcntl

    fh = open(outdir / RUN_LOCK, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            raise ConfigError(str(outdir), f"another vwsim run (pid {holder}) is writing to this folder") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        fh.close()


def folder_is_running(outdir: Path) -> bool:
    """True if a vwsim run holds ``outdir``'s run lock now (vwsim.sweep leaves such a job alone)."""
    import fcntl

    try:
        fh = open(outdir / RUN_LOCK)
    except OSError:
        return False
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        return False


def _early_stop(cfg, row: dict, settle: SettleWatch) -> str | None:
    """Why this logged row ends the run before run.steps, or None (settle sees every row)."""
    settled = settle.push(row["time"], row["wrapping_fraction"])
    if 0.0 < cfg.stop_at_chi <= row["wrapping_fraction"]:
        return f"the wrapping fraction reached {row['wrapping_fraction']:.4f} >= run.stop_at_chi = {cfg.stop_at_chi:g}"
    if cfg.stop_when_engulfed and row["engulfed"]:
        return f"engulfed (coverage {row['coverage']:.4f}; run.stop_when_engulfed)"
    if settled:
        return (f"settled: chi stayed within {cfg.settle_tol:g} over the last run.settle_window = "
                f"{cfg.settle_window:g} (chi {row['wrapping_fraction']:.4f})")
    return None


def _run(case: Case, outdir: Path, *, resume: bool, progress, log) -> RunResult:
    """run_case's body, under the folder's run lock."""
    from vwsim.dynamics.simulation import Simulation
    from vwsim.io.checkpoint import read_checkpoint
    from vwsim.io.frames import frame_writer
    from vwsim.io.observables import ObservablesWriter

    cfg = case.run
    threads = _configure_threads(cfg.threads)
    ckpt_path = outdir / "checkpoint.h5"
    summary_path = outdir / "summary.json"

    from vwsim.provenance import now, provenance

    sim = None
    segments: list[dict] = []  # the run segments before this one (from the checkpoint)
    segment = {"start": now()}
    if resume and ckpt_path.exists():
        try:
            arrays, attrs = read_checkpoint(ckpt_path)
        except CheckpointError as exc:  # a copy cut short, a full disk: say how to go on, delete nothing
            raise CheckpointError(f"{exc}; to start the run afresh use --overwrite (a sweep job: delete its "
                                  "folder and run the sweep again)") from None
        segments = list((attrs.get("provenance") or {}).get("segments", []))
        sim = Simulation.from_checkpoint(case, arrays, attrs)
        log(f"resuming {outdir} from step {sim.step_count}")
        if summary_path.exists():
            summary = json.loads(summary_path.read_text())
            if summary.get("status") == "completed" and (
                    sim.step_count >= cfg.steps or stopped_under(summary, cfg.stop_rule)):
                return RunResult(outdir, "completed", sim.step_count, summary)
    if sim is None:
        from vwsim.assemble import build_case_meshes

        sim = Simulation.from_case(case, build_case_meshes(case, progress=log))
    start_step = sim.step_count
    segment["start_step"] = start_step
    facts = provenance()

    def provenance_now() -> dict:
        return {**facts, "segments": segments + [{**segment, "end": now(), "end_step": sim.step_count}]}
    (outdir / "case.toml").write_text(case.to_toml())
    # from here on the folder's summary is this run's: an older one ("interrupted" at an
    # earlier step) would misreport a run that is then killed without writing its own
    summary_path.unlink(missing_ok=True)

    resumed = start_step > 0
    obs = ObservablesWriter(outdir / "observables.csv", resume_from_step=start_step if resumed else None)
    frames = (frame_writer(cfg.trajectory, outdir, resume_from_step=start_step if resumed else None)
              if cfg.frame_every else None)
    settle = SettleWatch(cfg.settle_window, cfg.settle_tol)
    if resumed and cfg.settle_window > 0:  # the window reaches back before the checkpoint
        from vwsim.io.observables import read_observables

        kept = read_observables(outdir / "observables.csv")
        for t, chi in zip(kept.get("time", ()), kept.get("wrapping_fraction", ())):
            settle.push(float(t), float(chi))
    if not resumed:
        obs.write(sim.observables())
        settle.push(sim.time, obs.last_row["wrapping_fraction"])
        if frames:
            frames.write(sim.step_count, sim.time, *sim.frame_data())

    def save_checkpoint():
        arrays, attrs = sim.checkpoint_state()
        from vwsim.io.checkpoint import write_checkpoint

        obs.flush()
        write_checkpoint(ckpt_path, arrays, {**attrs, "provenance": provenance_now()})

    def summary(status: str, wall: float, extra: dict | None = None) -> dict:
        done = sim.step_count - start_step
        s = {"status": status, "steps": sim.step_count, "wall_seconds": wall,
             "steps_per_second": done / wall if wall > 0 else 0.0,
             "n_vesicle_vertices": sim.n_vertices, "n_particle_vertices": sim.n_particle_vertices,
             "threads": threads, "adhesion_cutoff": sim.cutoff, "particle_area": sim.particle_area,
             "coverage_distance": sim.coverage_distance, "final": obs.last_row or sim.observables(),
             "provenance": provenance_now()}
        if extra:
            s.update(extra)
        _write_json_atomic(summary_path, s)
        return s

    t0 = time.perf_counter()
    status = "completed"
    stopped = None  # why the run ended before run.steps (run.stop_at_chi)
    with StopRequest() as stop:
        try:
            while sim.step_count < cfg.steps:
                s = sim.step_count
                nxt = min(cfg.steps, (s // cfg.log_every + 1) * cfg.log_every)
                if cfg.frame_every:
                    nxt = min(nxt, (s // cfg.frame_every + 1) * cfg.frame_every)
                if cfg.checkpoint_every:
                    nxt = min(nxt, (s // cfg.checkpoint_every + 1) * cfg.checkpoint_every)
                sim.advance(nxt - s)
                s = sim.step_count
                if s % cfg.log_every == 0 or s == cfg.steps:
                    row = sim.observables()
                    obs.write(row)
                    if row["inverted_faces"] > 0:
                        raise UnstableSimulationError(s, f"{row['inverted_faces']} membrane triangles inverted")
                    if row["max_dihedral_deg"] > FOLD_LIMIT_DEG:
                        raise UnstableSimulationError(
                            s, f"membrane folded: a dihedral angle reached {row['max_dihedral_deg']:.1f} degrees "
                               f"(limit {FOLD_LIMIT_DEG:g}; a face lies almost flat on its neighbour)")
                    if progress:
                        wall = time.perf_counter() - t0
                        progress(s, cfg.steps, row["wrapping_fraction"], (s - start_step) / max(wall, 1e-9))
                    stopped = _early_stop(cfg, row, settle)
                    if stopped:
                        stopped += f" at step {s}"
                        break
                if cfg.frame_every and s % cfg.frame_every == 0:
                    frames.write(s, sim.time, *sim.frame_data())
                if cfg.checkpoint_every and s % cfg.checkpoint_every == 0:
                    save_checkpoint()
                if stop.signum is not None and sim.step_count < cfg.steps:
                    status = "interrupted"
                    break
        except UnstableSimulationError as exc:
            if obs.last_row is None or int(obs.last_row["step"]) != sim.step_count:
                obs.write(sim.observables(finite_only=True))
            if frames:
                frames.write(sim.step_count, sim.time, *sim.frame_data())
            save_checkpoint()
            summary("unstable", time.perf_counter() - t0, {"error": str(exc)})
            obs.close()
            raise
    if status == "completed" and obs.last_row is not None and int(obs.last_row["step"]) != sim.step_count:
        obs.write(sim.observables())
    if status == "completed" and frames and sim.step_count % cfg.frame_every:
        frames.write(sim.step_count, sim.time, *sim.frame_data())  # the final state, for snapshots
    save_checkpoint()
    result = summary(status, time.perf_counter() - t0,
                     {"stopped": stopped, "stop_rule": cfg.stop_rule} if stopped else None)
    obs.close()
    if stopped:
        log(f"stopped early: {stopped}")
    if status == "interrupted":
        log(f"interrupted at step {sim.step_count}: checkpoint written; rerun with --resume to continue")
    return RunResult(outdir, status, sim.step_count, result)
