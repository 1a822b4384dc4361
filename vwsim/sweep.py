"""``vwsim sweep``: a parameter grid expanded into independent jobs, run locally or on Slurm.

A sweep file (TOML) has four top-level keys:

    base = "case.toml"         # a case file relative to the sweep file, or an inline [base] table
    [grid]                     # cartesian product over dotted case keys
    "adhesion.u_mod" = [2.0, 4.0]
    [zip]                      # lists advanced together (all the same length)
    [slurm]                    # sbatch settings (see SlurmSettings)

Every point is validated as a full case before anything is written. Each point becomes a
job folder ``<slug>-<hash>`` in the sweep folder: the slug names the varied values, the
hash (the first six hex digits of the job id) is an md5 of the resolved case without
``run.name`` and ``run.steps``, so equal parameters always land in the same folder and
raising ``run.steps`` extends the existing jobs instead of starting new ones. Unless the
sweep varies ``run.seed``, each job's seed is derived from the base seed and its job id.

What happens to a job is read from its folder (summary.json, checkpoint.h5): a new job
runs from the start, an interrupted or shorter one resumes, a completed or unstable one
is skipped. ``manifest.csv`` in the sweep folder lists every job of the current grid.
"""
from __future__ import annotations

import contextlib
import copy
import csv
import difflib
import getpass
import hashlib
import itertools
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import tomli_w

from vwsim.config import MESH_SUFFIXES, RUN_LENGTH_KEYS, case_from_dict, read_toml, set_dotted
from vwsim.errors import ConfigError, VwsimError
from vwsim.run import folder_is_running, stopped_under

SWEEP_KEYS = ("base", "grid", "zip", "slurm")
SLURM_KEYS = ("partition", "time", "cpus_per_task", "mem", "account", "qos", "max_parallel", "extra", "setup")
HASH_CHARS = 6
SLUG_CHARS = 80
# Seconds before the time limit at which Slurm sends SIGTERM to the batch script.
SLURM_SIGNAL_LEAD_S = 120
# The exit status of `vwsim run` for an unstable simulation and for an interrupted run.
EXIT_UNSTABLE = 3
EXIT_INTERRUPTED = 130


class SubmitError(VwsimError):
    """``sbatch`` is missing or refused the job-array script (exit 2)."""

    exit_code = 2


# ---------------------------------------------------------------------------
# the sweep file


@dataclass(frozen=True)
class SlurmSettings:
    """``[slurm]``: the #SBATCH settings of the job-array script.

    ``extra`` are further sbatch options, one per entry, written as ``#SBATCH <option>``
    (e.g. ``"--constraint=skylake"``); ``setup`` are shell lines run before each task
    (e.g. ``"module load python"``). ``time`` is any Slurm time ("2:00:00", "1-00:00:00")
    or minutes; ``mem`` is a Slurm size ("4G") or megabytes.
    """

    partition: str | None = None
    time: str | None = None
    cpus_per_task: int = 1
    mem: str | None = None
    account: str | None = None
    qos: str | None = None
    max_parallel: int | None = None
    extra: tuple[str, ...] = ()
    setup: tuple[str, ...] = ()


@dataclass(frozen=True)
class Job:
    """One point of the grid: its varied values and its resolved case.

    ``case`` is the resolved case as nested data with ``run.name`` set to the folder
    name, the job's seed, and mesh files as absolute paths.
    """

    index: int
    params: dict[str, Any]
    job_id: str
    folder: str
    seed: int
    case: dict

    @property
    def steps(self) -> int:
        return self.case["run"]["steps"]

    @property
    def stop_rule(self) -> dict:
        """The job's early-stop keys (vwsim.config.RunConfig.stop_rule)."""
        return {k: self.case["run"][k] for k in RUN_LENGTH_KEYS if k != "steps"}

    def case_toml(self, job_dir: Path) -> str:
        """The job's case.toml, with mesh paths relative to ``job_dir`` so the tree can move."""
        case = copy.deepcopy(self.case)
        case["run"]["name"] = job_dir.name
        for section in ("vesicle", "particle"):
            if Path(case[section]["shape"]).is_absolute():
                case[section]["shape"] = os.path.relpath(case[section]["shape"], job_dir.resolve())
        return tomli_w.dumps(case)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: its jobs in grid order and its Slurm settings."""

    path: Path
    varied: tuple[str, ...]
    jobs: tuple[Job, ...]
    slurm: SlurmSettings = field(default_factory=SlurmSettings)
    has_slurm_table: bool = False  # the file has a [slurm] table: it is meant for a cluster

    @property
    def name(self) -> str:
        return self.path.stem


def _unknown(key: str, name: str, allowed: Sequence[str]) -> ConfigError:
    close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'?" if close else f"valid keys: {', '.join(allowed)}"
    return ConfigError(key, f"unknown key; {hint}")


def _base(raw: dict, path: Path) -> tuple[dict, Path, str]:
    """The base case as nested data, the folder its mesh paths are relative to, and its default name."""
    base = raw.get("base")
    if isinstance(base, str):
        base_path = path.parent / base
        return read_toml(base_path), base_path.resolve().parent, base_path.stem
    if isinstance(base, dict):
        return base, path.resolve().parent, path.stem
    raise ConfigError("base", "expected a case file path (base = \"case.toml\") or an inline [base] table"
                      + ("" if base is None else f", got {base!r}"))


def _axes(raw: dict, name: str) -> dict[str, list]:
    """``[grid]`` or ``[zip]`` as {dotted key: values}; TOML sub-tables are flattened."""
    table = raw.get(name, {})
    if not isinstance(table, dict):
        raise ConfigError(name, f"expected a table [{name}] of dotted case keys, got {table!r}")
    axes: dict[str, list] = {}

    def walk(t: dict, prefix: str) -> None:
        for k, v in t.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(v, key)
                continue
            if not isinstance(v, list) or not v:
                raise ConfigError(f"{name}.{key}", f"expected a non-empty array of values, got {v!r}")
            try:
                set_dotted({}, key, None)
            except ConfigError as exc:
                raise ConfigError(f"{name}.{key}", exc.message) from None
            if key == "run.name":
                raise ConfigError(f"{name}.{key}", "cannot be varied: each job's run.name is its folder name")
            axes[key] = v

    walk(table, "")
    return axes


def _points(grid: dict[str, list], zipped: dict[str, list]) -> list[dict[str, Any]]:
    """The grid points in order: the grid's product (last key fastest), each with every zip row."""
    lengths = {k: len(v) for k, v in zipped.items()}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{k} has {n}" for k, n in lengths.items())
        raise ConfigError("zip", f"lists must all have the same length; {listed}")
    rows = [dict(zip(zipped, values)) for values in zip(*zipped.values())] if zipped else [{}]
    return [dict(zip(grid, values)) | row for values in itertools.product(*grid.values()) for row in rows]


def _string_or_int(key: str, v, pattern: str, what: str) -> str:
    if isinstance(v, int) and not isinstance(v, bool) and v > 0:
        return str(v)
    if isinstance(v, str) and re.fullmatch(pattern, v):
        return v
    raise ConfigError(key, f"expected {what}, got {v!r}")


def _plain(key: str, v) -> str:
    if not isinstance(v, str) or not v or "\n" in v:
        raise ConfigError(key, f"expected a one-line string, got {v!r}")
    return v


def _lines(key: str, v, *, option: bool) -> tuple[str, ...]:
    if not isinstance(v, list):
        raise ConfigError(key, f"expected an array of strings, got {v!r}")
    lines = tuple(_plain(f"{key}[{i}]", x) for i, x in enumerate(v))
    for i, line in enumerate(lines):
        if option and not line.startswith("-"):
            raise ConfigError(f"{key}[{i}]", f"expected an sbatch option such as '--constraint=x', got {line!r}")
    return lines


def _positive(key: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(key, f"expected an integer >= 1, got {v!r}")
    return v


def parse_slurm(table) -> SlurmSettings:
    """Validate ``[slurm]``; every problem is a ConfigError naming ``slurm.<key>``."""
    if not isinstance(table, dict):
        raise ConfigError("slurm", f"expected a table [slurm], got {table!r}")
    for k in table:
        if k not in SLURM_KEYS:
            raise _unknown(f"slurm.{k}", k, SLURM_KEYS)
    s = {}
    for k in ("partition", "account", "qos"):
        if k in table:
            s[k] = _plain(f"slurm.{k}", table[k])
    if "time" in table:
        s["time"] = _string_or_int("slurm.time", table["time"], r"(\d+-)?\d+(:\d+){0,2}",
                                   "a Slurm time such as '2:00:00' or '1-00:00:00', or minutes")
    if "mem" in table:
        s["mem"] = _string_or_int("slurm.mem", table["mem"], r"\d+[KMGT]?", "a Slurm size such as '4G', or megabytes")
    for k in ("cpus_per_task", "max_parallel"):
        if k in table:
            s[k] = _positive(f"slurm.{k}", table[k])
    if "extra" in table:
        s["extra"] = _lines("slurm.extra", table["extra"], option=True)
    if "setup" in table:
        s["setup"] = _lines("slurm.setup", table["setup"], option=False)
    return SlurmSettings(**s)


def _describe(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={_value_text(v)}" for k, v in params.items())


def _value_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ",".join(_value_text(x) for x in v) + "]"
    return str(v)


def _slug(params: dict[str, Any], fallback: str) -> str:
    """``u_mod=6_orientation=side``: the varied values by their last key component (full key if ambiguous)."""
    last = [k.split(".")[-1] for k in params]
    parts = []
    for key, short in zip(params, last):
        v = params[key]
        if isinstance(v, str) and Path(v).suffix.lower() in MESH_SUFFIXES:
            v = Path(v).stem
        text = _value_text(v).strip("[]")
        parts.append(f"{short if last.count(short) == 1 else key}={text}")
    slug = re.sub(r"[^A-Za-z0-9.,+=_-]", "_", "_".join(parts))[:SLUG_CHARS]
    return slug or fallback


def _identity(case: dict, root: Path) -> dict:
    """The part of a resolved case that names a job: all of it but run.name and the keys of
    its length (RUN_LENGTH_KEYS: run.steps and the early stops), so that a longer run or a
    changed stop resumes the same job.

    Mesh paths are taken relative to ``root`` (the sweep file's folder), so moving the
    project tree keeps every job id.
    """
    ident = copy.deepcopy(case)
    del ident["run"]["name"]
    for key in RUN_LENGTH_KEYS:
        del ident["run"][key]
    for section in ("vesicle", "particle"):
        if Path(ident[section]["shape"]).is_absolute():
            ident[section]["shape"] = os.path.relpath(ident[section]["shape"], root)
    return ident


def derive_seed(base_seed: int, job_id: str) -> int:
    """A job's seed: 31 bits of sha256(base seed, job id), distinct per job and stable."""
    digest = hashlib.sha256(f"{base_seed}/{job_id}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def _make_job(index: int, params: dict, base: dict, base_dir: Path, base_name: str, root: Path) -> Job:
    raw = copy.deepcopy(base)
    for key, value in params.items():
        set_dotted(raw, key, copy.deepcopy(value))
    try:
        case = case_from_dict(raw, default_name=base_name, base_dir=base_dir)
    except ConfigError as exc:
        raise ConfigError(f"grid point {index} ({_describe(params)})", str(exc)) from None
    resolved = case.to_dict()
    for section in ("vesicle", "particle"):
        if getattr(case, section).is_file:
            resolved[section]["shape"] = str(case.resolve_path(resolved[section]["shape"]).resolve())
    ident = _identity(resolved, root)
    job_id = hashlib.md5(json.dumps(ident, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    seed = case.run.seed if "run.seed" in params else derive_seed(case.run.seed, job_id)
    folder = f"{_slug(params, case.run.name)}-{job_id[:HASH_CHARS]}"
    resolved["run"]["seed"] = seed
    resolved["run"]["name"] = folder
    return Job(index, dict(params), job_id, folder, seed, resolved)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every point is checked as a full case."""
    path = Path(path)
    raw = read_toml(path)
    for k in raw:
        if k not in SWEEP_KEYS:
            raise _unknown(k, k, SWEEP_KEYS)
    base, base_dir, base_name = _base(raw, path)
    grid, zipped = _axes(raw, "grid"), _axes(raw, "zip")
    for key in grid.keys() & zipped.keys():
        raise ConfigError(f"zip.{key}", "is also in [grid]; a key may be varied in one of them only")
    slurm = parse_slurm(raw.get("slurm", {}))
    root = path.resolve().parent
    jobs: list[Job] = []
    seen: dict[str, Job] = {}
    for i, params in enumerate(_points(grid, zipped)):
        job = _make_job(i, params, base, base_dir, base_name, root)
        if job.job_id in seen:
            first = seen[job.job_id]
            raise ConfigError(f"grid point {i} ({_describe(params)})",
                              f"the same job as grid point {first.index} ({_describe(first.params)}); "
                              "points must differ in more than run.steps")
        seen[job.job_id] = job
        jobs.append(job)
    return Sweep(path, tuple(grid) + tuple(zipped), tuple(jobs), slurm, has_slurm_table="slurm" in raw)


# ---------------------------------------------------------------------------
# job folders and what to do with each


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


def _read_summary(job_dir: Path) -> dict | None:
    try:
        summary = json.loads((job_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


def job_state(job_dir: Path, target_steps: int, stop_rule: dict | None = None) -> tuple[str, int | None, str]:
    """(status, steps done, action) of a job folder, from its summary.json and checkpoint.h5.

    A run that ended at an early stop is done while ``stop_rule`` (the job's stop keys) is the
    one it stopped under, or always when ``stop_rule`` is None."""
    summary = _read_summary(job_dir)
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
            summary = (_read_summary(r.path) or {}) if r.status not in ("pending", "running") else {}
            threads = r.threads if r.threads is not None else summary.get("threads", "")
            wall = summary.get("wall_seconds", "")
            writer.writerow([r.job.index, r.job.job_id, r.path.name, *values, r.job.seed, r.status,
                             "" if r.steps is None else r.steps, r.slurm_job, threads,
                             f"{wall:.1f}" if isinstance(wall, (int, float)) else ""])
    os.replace(tmp, path)
    return path


def _counts(labels: Sequence[str]) -> str:
    """``2 new, 1 resume``: how often each label occurs, in order of first appearance."""
    counts: dict[str, int] = {}
    for label in labels:
        counts[label] = counts.get(label, 0) + 1
    return ", ".join(f"{n} {label}" for label, n in counts.items())


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def job_table(runs: list[JobRun]) -> str:
    """The jobs as a plain table: index, folder, what would happen."""
    width = max([len("folder")] + [len(r.path.name) for r in runs])
    lines = [f"{'#':>4}  {'folder':<{width}}  action"]
    lines += [f"{r.job.index:>4}  {r.path.name:<{width}}  {r.describe_action()}" for r in runs]
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# running locally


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


class _StopSignals:
    """SIGINT/SIGTERM set a flag instead of killing the sweep, so running jobs can checkpoint."""

    def __init__(self):
        self.requested = False
        self._previous = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum, frame):
        self.requested = True

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def _last_line(path: Path) -> str:
    try:
        lines = [line.strip() for line in path.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return ""
    return lines[-1] if lines else ""


def _finish(run: JobRun, returncode: int, stopping: bool) -> None:
    """Record how a job process ended: its exit status decides, summary.json gives the step count."""
    summary = _read_summary(run.path) or {}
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
    with _StopSignals() as stop:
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


# ---------------------------------------------------------------------------
# Slurm


def _slurm_path(path: Path) -> str:
    """A path for an #SBATCH filename option, where % starts a pattern."""
    return str(path).replace("%", "%%")


def slurm_script(sweep: Sweep, outdir: Path, runs: list[JobRun]) -> str:
    """A job-array script with one task per job in ``runs``.

    The folder list is part of the script (Slurm keeps a copy of it), so a rerun of the
    sweep that rewrites sweep.sbatch cannot change what a queued or requeued task runs.
    Each task runs ``vwsim run <job>/case.toml -o <job> --resume`` in the background and
    forwards SIGTERM to it: Slurm's ``--signal=B:TERM@120`` before the time limit, and a
    preemption or scancel, make vwsim write a checkpoint; ``--requeue`` and any
    resubmission resume from it.
    """
    s = sweep.slurm
    outdir = outdir.resolve()
    array = f"0-{len(runs) - 1}" + (f"%{s.max_parallel}" if s.max_parallel else "")
    sbatch = [f"--job-name={sweep.name}", f"--array={array}",
              f"--output={_slurm_path(outdir / 'logs')}/%A_%a.log",
              "--open-mode=append", f"--cpus-per-task={s.cpus_per_task}"]
    for key in ("partition", "time", "mem", "account", "qos"):
        if getattr(s, key) is not None:
            sbatch.append(f"--{key}={getattr(s, key)}")
    sbatch += [f"--signal=B:TERM@{SLURM_SIGNAL_LEAD_S}", "--requeue", *s.extra]
    folders = "\n".join(f"  {shlex.quote(r.path.name)}" for r in runs)
    header = "\n".join(f"#SBATCH {opt}" for opt in sbatch)
    setup = "".join(f"{line}\n" for line in s.setup)
    return f"""#!/bin/bash
# vwsim sweep {sweep.path}: {len(runs)} jobs as a Slurm job array.
# Submit with `vwsim sweep {sweep.path} --slurm --submit` (or `sbatch {outdir / 'sweep.sbatch'}`);
# after a time limit or preemption, the same command resubmits the unfinished jobs, which resume.
{header}

{setup}set -u
SWEEP_DIR={shlex.quote(str(outdir))}
JOBS=(
{folders}
)
job="$SWEEP_DIR/${{JOBS[$SLURM_ARRAY_TASK_ID]}}"
export NUMBA_NUM_THREADS="${{SLURM_CPUS_PER_TASK:-1}}"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

echo "vwsim sweep task ${{SLURM_ARRAY_TASK_ID}} (restart ${{SLURM_RESTART_COUNT:-0}}) on $(hostname): $job"
pid=""
trap '[ -n "$pid" ] && kill -TERM "$pid" 2>/dev/null' TERM INT
{shlex.join([sys.executable, "-m", "vwsim.cli", "run"])} "$job/case.toml" -o "$job" --resume &
pid=$!
# `wait` returns early when the trap runs; wait again until vwsim has checkpointed and exited.
while :; do
  wait "$pid"
  rc=$?
  kill -0 "$pid" 2>/dev/null || break
done
exit "$rc"
"""


def submit(script: Path) -> str:
    """``sbatch --parsable SCRIPT``; returns the job-array id."""
    sbatch = shutil.which("sbatch")
    if sbatch is None:
        raise SubmitError(f"sbatch not found on PATH; the script is written: submit it on a Slurm login node "
                          f"with `sbatch {script}`")
    proc = subprocess.run([sbatch, "--parsable", str(script)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SubmitError(f"sbatch refused {script} (exit {proc.returncode}): {proc.stderr.strip()}")
    job_id = proc.stdout.strip().split(";")[0]
    if not job_id:
        raise SubmitError(f"sbatch printed no job id for {script}")
    return job_id


# ---------------------------------------------------------------------------
# the command


def sweep_main(grid_file: Path, outdir: Path | None, *, workers: int | None = 1, slurm: bool = False,
               do_submit: bool = False, dry_run: bool = False,
               echo: Callable[[str], None] = print) -> int:
    """``vwsim sweep``: returns the exit status (0 all completed, 1 some did not, 130 interrupted).

    ``workers`` None (no --jobs given): the cores this process may use; a sweep file with a
    [slurm] table then needs --slurm or an explicit --jobs (on a cluster, the machine that
    runs it is a login node), else ConfigError (exit 2)."""
    sweep = load_sweep(grid_file)
    if workers is None:
        if sweep.has_slurm_table and not slurm and not dry_run:
            raise ConfigError(str(grid_file), "has a [slurm] table: give --slurm [--submit] to run it as a Slurm "
                                              "job array, or --jobs N to run it on this machine")
        workers = available_cores()
    outdir = outdir if outdir is not None else Path("runs") / sweep.name
    runs = plan(sweep, outdir)
    todo = [r for r in runs if r.action in ("new", "resume")]
    echo(f"sweep {sweep.name}: {_plural(len(runs), 'job')} in {outdir} ({_counts([r.kind for r in runs])})")
    if dry_run:
        echo(job_table(runs))
        if slurm and todo:
            echo(f"would write {outdir / 'sweep.sbatch'}: a job array of {_plural(len(todo), 'task')}")
        echo("dry run: nothing written")
        return 0
    outdir.mkdir(parents=True, exist_ok=True)
    with _locked(outdir):
        prepare(runs)
        manifest = write_manifest(sweep, outdir, runs)
        if slurm:
            return _slurm_main(sweep, outdir, runs, todo, do_submit, echo)
        finished = run_local(
            runs, workers,
            on_finish=lambda r, done, total: echo(
                f"[{done}/{total}] {r.path.name}: {r.status}" + (f" ({r.message})" if r.message else "")),
            on_change=lambda: write_manifest(sweep, outdir, runs))
    if not finished:
        echo(f"interrupted ({_counts([r.status for r in runs])}); run the same command again to resume; "
             f"manifest: {manifest}")
        return EXIT_INTERRUPTED
    return _report(runs, manifest, echo)


def _report(runs: list[JobRun], manifest: Path, echo: Callable[[str], None]) -> int:
    """The closing line; 0 if every job completed, else 1."""
    unfinished = [r for r in runs if r.status != "completed"]
    if unfinished:
        echo(f"{len(unfinished)} of {_plural(len(runs), 'job')} did not complete "
             f"({_counts([r.kind if r.action == 'queued' else r.status for r in unfinished])}); manifest: {manifest}")
        return 1
    echo(f"all {len(runs)} jobs completed; manifest: {manifest}")
    return 0


def _slurm_main(sweep: Sweep, outdir: Path, runs: list[JobRun], todo: list[JobRun], do_submit: bool,
                echo: Callable[[str], None]) -> int:
    """Write sweep.sbatch for the jobs still to run and, with ``do_submit``, submit it."""
    manifest = outdir / "manifest.csv"
    if not todo:
        echo("nothing to submit")
        return _report(runs, manifest, echo)
    (outdir / "logs").mkdir(exist_ok=True)
    script = outdir / "sweep.sbatch"
    script.write_text(slurm_script(sweep, outdir, todo))
    echo(f"wrote {script}: a job array of {_plural(len(todo), 'task')}, logs in {outdir / 'logs'}")
    if not do_submit:
        echo(f"submit it with: sbatch {script}")
        return 0
    array_id = submit(script)
    for task, r in enumerate(todo):
        r.slurm_job = f"{array_id}_{task}"
    write_manifest(sweep, outdir, runs)
    echo(f"submitted Slurm job array {array_id} ({_plural(len(todo), 'task')}); task ids in {manifest}")
    return 0


@contextlib.contextmanager
def _locked(outdir: Path):
    """An exclusive lock on the sweep folder, so two sweeps never prepare or run the same jobs at once."""
    import fcntl

    with open(outdir / ".sweep.lock", "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(str(outdir), "another vwsim sweep is working in this folder") from None
        yield
