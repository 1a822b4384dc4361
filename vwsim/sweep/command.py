"""``vwsim sweep``: plan, prepare and run or submit a sweep, under the sweep folder's lock."""
from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Callable


from vwsim.errors import ConfigError
from vwsim.sweep.jobs import JobRun, count_labels, job_table, plan, plural, prepare, write_manifest
from vwsim.sweep.local import EXIT_INTERRUPTED, available_cores, run_local
from vwsim.sweep.slurm import slurm_script, submit
from vwsim.sweep.sweep_file import Sweep, load_sweep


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
    echo(f"sweep {sweep.name}: {plural(len(runs), 'job')} in {outdir} ({count_labels([r.kind for r in runs])})")
    if dry_run:
        echo(job_table(runs))
        if slurm and todo:
            echo(f"would write {outdir / 'sweep.sbatch'}: a job array of {plural(len(todo), 'task')}")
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
        echo(f"interrupted ({count_labels([r.status for r in runs])}); run the same command again to resume; "
             f"manifest: {manifest}")
        return EXIT_INTERRUPTED
    return _report(runs, manifest, echo)


def _report(runs: list[JobRun], manifest: Path, echo: Callable[[str], None]) -> int:
    """The closing line; 0 if every job completed, else 1."""
    unfinished = [r for r in runs if r.status != "completed"]
    if unfinished:
        echo(f"{len(unfinished)} of {plural(len(runs), 'job')} did not complete "
             f"({count_labels([r.kind if r.action == 'queued' else r.status for r in unfinished])}); "
             f"manifest: {manifest}")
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
    echo(f"wrote {script}: a job array of {plural(len(todo), 'task')}, logs in {outdir / 'logs'}")
    if not do_submit:
        echo(f"submit it with: sbatch {script}")
        return 0
    array_id = submit(script)
    for task, r in enumerate(todo):
        r.slurm_job = f"{array_id}_{task}"
    write_manifest(sweep, outdir, runs)
    echo(f"submitted Slurm job array {array_id} ({plural(len(todo), 'task')}); task ids in {manifest}")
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
