"""A sweep as a Slurm job array: the batch script and its submission."""
from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
from pathlib import Path


from vwsim.errors import VwsimError
from vwsim.sweep.jobs import JobRun
from vwsim.sweep.sweep_file import Sweep


# Seconds before the time limit at which Slurm sends SIGTERM to the batch script.
SLURM_SIGNAL_LEAD_S = 120


class SubmitError(VwsimError):
    """``sbatch`` is missing or refused the job-array script (exit 2)."""

    exit_code = 2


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
