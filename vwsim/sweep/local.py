"""Running a sweep's jobs locally: one `vwsim run` process per job, the cores shared among the
jobs that run together, stopped cleanly on SIGINT / SIGTERM."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import deque
from pathlib import Path
from typing import Callable

from vwsim.run import StopRequest
from vwsim.sweep.jobs import JobRun, read_summary


# The exit status of `vwsim run` for an unstable simulation and for an interrupted run.
EXIT_UNSTABLE = 3
EXIT_INTERRUPTED = 130


def run_command(job_dir: Path) -> list[str]:
    """The command that runs (or resumes) one job: ``vwsim run case.toml -o DIR --resume``; its
    progress lines (time-stamped, every 30 s) go to the job's run.log."""
    return [sys.executable, "-m", "vwsim.cli", "run", str(job_dir / "case.toml"), "-o", str(job_dir), "--resume"]


def job_environment(threads: int = 1) -> dict[str, str]:
    """The environment of a local job: ``threads`` numba threads (and one BLAS thread)."""
    env = dict(os.environ)
    env.update(NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return env


def available_cores() -> int:
    """The cores this process may run on (a Slurm or taskset allocation), not the machine's."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def job_threads(cores: int, workers: int, running: int, queued: int) -> int:
    """Threads for a job starting now: the cores shared among the jobs that will run beside it
    (those running, this one and those still queued, at most ``workers``), at least one. The
    kernels split their work into fixed chunks, so the thread count never changes a result."""
    return max(1, cores // max(1, min(workers, running + 1 + queued)))


def _last_line(path: Path) -> str:
    try:
        lines = [line.strip() for line in path.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return ""
    return lines[-1] if lines else ""


def _finish(run: JobRun, returncode: int, stopping: bool) -> None:
    """Record how a job process ended: its exit status decides, summary.json gives the step count."""
    summary = read_summary(run.path) or {}
    run.steps = summary.get("steps", run.steps)
    if returncode == 0:
        run.status = "completed"
        chi = summary.get("final", {}).get("wrapping_fraction")
        run.message = f"wrapping fraction {chi:.4f}" if isinstance(chi, (int, float)) else ""
    elif returncode == EXIT_UNSTABLE:
        run.status = "unstable"
    elif returncode == EXIT_INTERRUPTED or (stopping and returncode < 0):
        run.status = "interrupted"
    else:
        run.status = "failed"
    if returncode not in (0, EXIT_INTERRUPTED):
        run.message = f"exit {returncode}: {_last_line(run.path / 'run.log')} (see {run.path / 'run.log'})"


def _die_with_parent() -> None:
    """In a job process (before exec): SIGTERM it when the sweep dies, however it dies (Linux
    prctl PR_SET_PDEATHSIG), so the job checkpoints and stops instead of outliving the sweep.
    Elsewhere a no-op; the folder's run lock still keeps a rerun from starting a second copy."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def run_local(runs: list[JobRun], workers: int, *, on_finish: Callable[[JobRun, int, int], None],
              on_change: Callable[[], None], command: Callable[[Path], list[str]] = run_command) -> bool:
    """Run the jobs that are new or to resume on ``workers`` processes, each job in its own.

    A job's output goes to ``<job>/run.log``. ``on_finish(run, done, total)`` is called as
    each ends and ``on_change()`` whenever a status changes (to rewrite the manifest).
    SIGINT/SIGTERM stop the sweep: no new jobs start, the running ones get SIGTERM (they
    checkpoint and exit) and are marked interrupted. Returns False if it was stopped.
    """
    queue = deque(r for r in runs if r.action in ("new", "resume"))
    total, done = len(queue), 0
    cores = available_cores()
    running: dict[subprocess.Popen, JobRun] = {}
    forwarded = False
    with StopRequest() as stop:  # running jobs can checkpoint
        while running or (queue and not stop.requested):
            while queue and len(running) < workers and not stop.requested:
                run = queue.popleft()
                run.threads = job_threads(cores, workers, len(running), len(queue))
                with open(run.path / "run.log", "ab") as log:
                    proc = subprocess.Popen(command(run.path), stdout=log, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL, env=job_environment(run.threads),
                                            start_new_session=True, preexec_fn=_die_with_parent)
                running[proc] = run
                run.status = "running"
                on_change()
            if stop.requested and not forwarded:
                for proc in running:
                    proc.send_signal(signal.SIGTERM)
                forwarded = True
            time.sleep(0.05)
            for proc in [p for p in running if p.poll() is not None]:
                run = running.pop(proc)
                _finish(run, proc.returncode, stop.requested)
                done += 1
                on_finish(run, done, total)
                on_change()
        return not stop.requested
