"""Job folders and what to do with each: a job's state read from its folder, the plan, the
prepared folders and manifest.csv. See :mod:`vwsim.sweep`."""
from __future__ import annotations

import copy
import csv
import getpass
import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence


from vwsim.config import MESH_SUFFIXES, RUN_LENGTH_KEYS, read_toml
from vwsim.errors import ConfigError
from vwsim.run import folder_is_running, stopped_under
from vwsim.sweep.sweep_file import HASH_CHARS, Job, Sweep


@dataclass
class JobRun:
    """A job placed in the sweep folder: where it lives, its state there, and what to do next.

    ``status``: pending (never run) | completed | unstable | interrupted | incomplete
    (checkpoint but no summary: killed hard) | failed (set by a local run).
    ``action``: new | resume | skip | queued (its Slurm task is still pending or running) |
    busy (a vwsim run holds the folder's run lock: a job of an earlier sweep still running).
    """

    job: Job
    path: Path
    status: str
    steps: int | None
    action: str
    slurm_job: str = ""
    threads: int | None = None  # numba threads of the local process that ran it last
    message: str = ""

    @property
    def kind(self) -> str:
        """new | resume | skip (completed) | skip (unstable) | queued on Slurm."""
        if self.action == "skip":
            return f"skip ({self.status})"
        if self.action == "busy":
            return "running elsewhere"
        return "queued on Slurm" if self.action == "queued" else self.action

    def describe_action(self) -> str:
        if self.action == "resume" and self.steps is not None:
            return f"resume from step {self.steps} of {self.job.steps}"
        if self.action == "queued":
            return f"queued on Slurm ({self.slurm_job})"
        return self.kind


def read_summary(job_dir: Path) -> dict | None:
    try:
        summary = json.loads((job_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


def job_state(job_dir: Path, target_steps: int, stop_rule: dict | None = None) -> tuple[str, int | None, str]:
    """(status, steps done, action) of a job folder, from its summary.json and checkpoint.h5.

    A run that ended at an early stop is done while ``stop_rule`` (the job's stop keys) is the
    one it stopped under, or always when ``stop_rule`` is None."""
    summary = read_summary(job_dir)
    has_checkpoint = (job_dir / "checkpoint.h5").is_file()
    if summary is None:
        return ("incomplete", None, "resume") if has_checkpoint else ("pending", None, "new")
    status, steps = str(summary.get("status")), summary.get("steps")
    steps = steps if isinstance(steps, int) else None
    if status == "unstable" or (status == "completed" and (
            (steps is not None and steps >= target_steps) or stopped_under(summary, stop_rule))):
        return status, steps, "skip"
    return status, steps, "resume" if has_checkpoint else "new"


def _same_job(job_dir: Path, job: Job) -> bool:
    """True if ``job_dir/case.toml`` is this job's case (ignoring run.name and run.steps)."""
    try:
        case = read_toml(job_dir / "case.toml")
        for section in ("vesicle", "particle"):
            shape = case[section]["shape"]
            if Path(shape).suffix.lower() in MESH_SUFFIXES:
                case[section]["shape"] = str((job_dir / shape).resolve())
        mine = copy.deepcopy(job.case)
        for c in (case, mine):
            del c["run"]["name"]
            for key in RUN_LENGTH_KEYS:
                c["run"].pop(key, None)
    except (ConfigError, KeyError, TypeError):
        return False
    return case == mine


def _locate(job: Job, outdir: Path) -> Path:
    """The job's folder: the one named for it, else an existing folder with its hash (the grid's keys changed)."""
    default = outdir / job.folder
    if default.is_dir() or not outdir.is_dir():
        return default
    for candidate in sorted(outdir.glob(f"*-{job.job_id[:HASH_CHARS]}")):
        if candidate.is_dir() and _same_job(candidate, job):
            return candidate
    return default


def _previous_slurm_jobs(outdir: Path) -> dict[str, str]:
    try:
        with open(outdir / "manifest.csv", newline="") as fh:
            return {row["job_id"]: row.get("slurm_job", "") for row in csv.DictReader(fh)}
    except (OSError, KeyError, csv.Error):
        return {}


def _active_slurm_tasks() -> set[str]:
    """The user's Slurm job-array tasks still pending or running (``12345_7``); empty without squeue."""
    squeue = shutil.which("squeue")
    if squeue is None:
        return set()
    proc = subprocess.run([squeue, "--noheader", "--array", "--format=%i", f"--user={getpass.getuser()}"],
                          capture_output=True, text=True)
    return set(proc.stdout.split()) if proc.returncode == 0 else set()


def plan(sweep: Sweep, outdir: Path) -> list[JobRun]:
    """Place every job of the sweep in ``outdir`` and decide what to do with it (reads only).

    A job whose recorded Slurm task is still queued or running is left to it (``queued``).
    """
    previous = _previous_slurm_jobs(outdir)
    active = _active_slurm_tasks() if any(previous.values()) else set()
    runs = []
    for job in sweep.jobs:
        path = _locate(job, outdir)
        status, steps, action = job_state(path, job.steps, job.stop_rule)
        slurm_job = previous.get(job.job_id, "")
        if action != "skip" and slurm_job in active:
            action = "queued"
        elif action != "skip" and folder_is_running(path):
            action = "busy"  # left alone: starting it again would write beside the running copy
        runs.append(JobRun(job, path, status, steps, action, slurm_job))
    return runs


def prepare(runs: list[JobRun]) -> None:
    """Write each new or resumed job's case.toml (a resumed one only changes if run.steps changed)."""
    for run in runs:
        if run.action not in ("new", "resume"):
            continue
        run.path.mkdir(parents=True, exist_ok=True)
        text = run.job.case_toml(run.path)
        case_path = run.path / "case.toml"
        if not case_path.is_file() or case_path.read_text() != text:
            case_path.write_text(text)


def write_manifest(sweep: Sweep, outdir: Path, runs: list[JobRun]) -> Path:
    """``manifest.csv``: index, job_id, folder, the varied keys, seed, status, steps, slurm_job (atomic)."""
    path = outdir / "manifest.csv"
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["index", "job_id", "folder", *sweep.varied, "seed", "status", "steps", "slurm_job",
                         "threads", "wall_seconds"])
        for r in runs:
            values = [v if isinstance(v, str) else json.dumps(v) for v in (r.job.params[k] for k in sweep.varied)]
            summary = (read_summary(r.path) or {}) if r.status not in ("pending", "running") else {}
            threads = r.threads if r.threads is not None else summary.get("threads", "")
            wall = summary.get("wall_seconds", "")
            writer.writerow([r.job.index, r.job.job_id, r.path.name, *values, r.job.seed, r.status,
                             "" if r.steps is None else r.steps, r.slurm_job, threads,
                             f"{wall:.1f}" if isinstance(wall, (int, float)) else ""])
    os.replace(tmp, path)
    return path


def count_labels(labels: Sequence[str]) -> str:
    """``2 new, 1 resume``: how often each label occurs, in order of first appearance."""
    counts: dict[str, int] = {}
    for label in labels:
        counts[label] = counts.get(label, 0) + 1
    return ", ".join(f"{n} {label}" for label, n in counts.items())


def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def job_table(runs: list[JobRun]) -> str:
    """The jobs as a plain table: index, folder, what would happen."""
    width = max([len("folder")] + [len(r.path.name) for r in runs])
    lines = [f"{'#':>4}  {'folder':<{width}}  action"]
    lines += [f"{r.job.index:>4}  {r.path.name:<{width}}  {r.describe_action()}" for r in runs]
    return "\n".join(lines)
