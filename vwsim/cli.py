"""The ``vwsim`` command line: a thin layer over the Python API.

Every :class:`~vwsim.errors.VwsimError` becomes one line on stderr and its exit status
(2 bad input, 3 unstable simulation), Ctrl-C exit status 130; nothing a user can cause
prints a traceback. ``python -m vwsim`` runs the same CLI (vwsim/__main__.py).
"""
from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from vwsim.errors import VwsimError


def _reports_errors(fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except VwsimError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:  # before or after a run's loop (inside it, vwsim.run checkpoints first)
            click.echo("interrupted", err=True)
            sys.exit(130)
    return wrapper


EXIT_CODES = """\b
Exit status:
  0    success
  1    vwsim sweep: some jobs did not complete
  2    bad input: unknown key, wrong type, value out of range, unreadable
       mesh or case file, a run folder that needs --resume or --overwrite
       (one line naming the key or file and what was expected)
  3    the simulation became unstable (last checkpoint and frame written)
  130  interrupted: Ctrl-C, or SIGTERM while a run steps; a run stopped
       in its steps writes a checkpoint first (vwsim run --resume goes on)

\b
Shell completion, for ~/.bashrc (zsh: zsh_source, fish: fish_source):
  eval "$(_VWSIM_COMPLETE=bash_source vwsim)"
"""


def _print_version(ctx, param, value):
    if not value or ctx.resilient_parsing:
        return
    from vwsim.provenance import version_line

    click.echo(version_line())
    ctx.exit()


@click.group(context_settings={"help_option_names": ["-h", "--help"]}, epilog=EXIT_CODES)
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_print_version,
              help="Show the version, the code digest and the git commit, and exit.")
def main():
    """vwsim: deformable vesicles wrapping rigid particles of any shape.

    Also runs as `python -m vwsim`.
    """


_SET_OPTION = click.option(
    "--set", "overrides", metavar="SECTION.KEY=VALUE", multiple=True,
    help="Override one case key (value read as TOML, else a bare string); repeatable.")


@main.command()
@click.argument("case_file", type=click.Path(dir_okay=False, path_type=Path))
@_SET_OPTION
@_reports_errors
def validate(case_file: Path, overrides: tuple[str, ...]):
    """Check CASE_FILE and print the resolved case (every default filled) as TOML.

    An empty CASE_FILE (no keys) prints the defaults, with a warning on stderr: `vwsim run`
    refuses it.
    """
    from vwsim.config import is_empty_case, load_case, parse_override

    if is_empty_case(case_file):
        click.echo(f"warning: {case_file}: case file is empty; these are the defaults "
                   "(vwsim run refuses an empty case file)", err=True)
    case = load_case(case_file, overrides=[parse_override(o) for o in overrides], allow_empty=True)
    click.echo(case.to_toml(), nl=False)


@main.command()
@click.argument("case_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--outdir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for vesicle.ply and particle.ply (default: runs/<name>/meshes).")
@_reports_errors
def mesh(case_file: Path, outdir: Path | None):
    """Build (and relax) the meshes of CASE_FILE, write them, and print their properties."""
    from vwsim.config import load_case
    from vwsim.assemble import build_case_meshes, mesh_report
    from vwsim.resources import check_memory

    case = load_case(case_file)
    check_memory(case)
    meshes = build_case_meshes(case, progress=lambda msg: click.echo(msg, err=True))
    outdir = outdir or Path("runs") / case.run.name / "meshes"
    paths = meshes.write(outdir)
    click.echo(mesh_report(case, meshes))
    for p in paths:
        click.echo(f"wrote {p}")


@main.command()
@click.argument("case_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--outdir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: runs/<run.name>).")
@click.option("--resume", is_flag=True, help="Continue from OUTDIR/checkpoint.h5 (bit-identical).")
@click.option("--overwrite", is_flag=True,
              help="Clear the outputs of an earlier run in OUTDIR (frames included) and start afresh.")
@_SET_OPTION
@click.option("--steps", type=click.IntRange(min=1), default=None, help="Total step count (overrides run.steps).")
@click.option("--quiet", is_flag=True, help="No progress output.")
@_reports_errors
def run(case_file: Path, outdir: Path | None, resume: bool, overwrite: bool, overrides: tuple[str, ...],
        steps: int | None, quiet: bool):
    """Simulate CASE_FILE; write case.toml, observables.csv, trajectory, checkpoint.h5, summary.json.

    A folder that already holds a run (summary.json or checkpoint.h5) is refused unless
    --resume or --overwrite says what to do with it. --set overrides are applied before
    the case is checked and are recorded in OUTDIR/case.toml.
    """
    from vwsim.config import load_case, parse_override
    from vwsim.errors import ConfigError
    from vwsim.io.outputs import clear_run_outputs, holds_run
    from vwsim.resources import check_memory
    from vwsim.run import run_case, run_lock

    if resume and overwrite:
        raise click.UsageError("--resume and --overwrite exclude each other")
    case = load_case(case_file, overrides=[parse_override(o) for o in overrides])
    check_memory(case)
    outdir = outdir if outdir is not None else Path("runs") / case.run.name
    if holds_run(outdir) and not (resume or overwrite):
        raise ConfigError(str(outdir), "already holds a run (summary.json or checkpoint.h5): "
                                       "--resume continues it, --overwrite replaces it")
    if overwrite and outdir.is_dir():
        with run_lock(outdir):  # not while another run writes there
            clear_run_outputs(outdir, keep=(case_file,))
    progress, log = _progress_reporters(quiet)
    result = run_case(case, outdir, resume=resume, steps=steps, progress=progress, log=log)
    if not quiet:
        click.echo("", err=True)
    chi = result.summary["final"]["wrapping_fraction"]
    click.echo(f"{result.status}: {result.steps} steps in {result.summary['wall_seconds']:.1f} s "
               f"({result.summary['steps_per_second']:.0f} steps/s); output in {result.outdir}")
    click.echo(f"final wrapping fraction: {chi:.4f}")
    if result.status == "interrupted":
        sys.exit(130)


def hms(seconds: float) -> str:
    """h:mm:ss of a duration ("-:--:--" when unknown)."""
    if not seconds < float("inf") or seconds < 0:
        return "-:--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _progress_reporters(quiet: bool):
    """A progress line on a terminal (steps, ETA, steps/s, chi); periodic plain lines otherwise (Slurm logs)."""
    if quiet:
        return None, None
    import time

    tty = sys.stderr.isatty()
    state = {"last": 0.0, "start": time.monotonic()}

    def progress(step, total, chi, rate):
        now = time.monotonic()
        if not tty and now - state["last"] < 30 and step < total:
            return
        state["last"] = now
        eta = (total - step) / rate if rate > 0 else float("inf")
        width = 30
        filled = int(width * step / total)
        line = (f"[{'#' * filled}{'.' * (width - filled)}] {step}/{total} steps  {rate:.0f} steps/s  "
                f"elapsed {hms(now - state['start'])}  ETA {hms(eta)}  chi {chi:.3f}")
        if not tty:  # a log file (Slurm, a sweep job's run.log): when each line was written
            line = time.strftime("%Y-%m-%d %H:%M:%S ") + line
        click.echo(("\r" + line) if tty else line, err=True, nl=not tty)

    def log(msg):
        click.echo(msg, err=True)

    return progress, log


@main.command()
@click.argument("grid_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--outdir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Sweep folder (default: runs/<grid file stem>).")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Run the jobs here on N processes (default: the cores; a file with a [slurm] table "
                   "needs --jobs or --slurm). Each job gets the cores left to it.")
@click.option("--slurm", is_flag=True, help="Write DIR/sweep.sbatch, a Slurm job array of the jobs still to run.")
@click.option("--submit", is_flag=True, help="With --slurm: submit it with sbatch and record the task ids.")
@click.option("--dry-run", is_flag=True, help="List the jobs and what would happen to each; write nothing.")
@_reports_errors
def sweep(grid_file: Path, outdir: Path | None, jobs: int | None, slurm: bool, submit: bool, dry_run: bool):
    """Expand GRID_FILE into one job folder per point and run them, locally or as a Slurm job array.

    Completed jobs are skipped and interrupted ones resumed, so the same command can be run
    again at any time. Exit status: 0 all jobs completed (or the script was written), 1 some
    did not, 2 bad sweep file, 130 interrupted.
    """
    from vwsim.sweep import sweep_main

    if submit and not slurm:
        raise click.UsageError("--submit needs --slurm")
    if slurm and jobs is not None:
        raise click.UsageError("--jobs runs the jobs here; with --slurm, Slurm runs them")
    sys.exit(sweep_main(grid_file, outdir, workers=jobs, slurm=slurm, do_submit=submit, dry_run=dry_run,
                        echo=click.echo))


@main.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json", "markdown"]), default="table",
              show_default=True, help="Output format (csv and json keep full precision and each run's path).")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write the PNG figures (chi, membrane, orientation, energy vs chi, snapshots) into DIR.")
@click.option("--units", type=click.Choice(["sim", "physical"]), default="sim", show_default=True,
              help="Simulation units, or physical ones through each run's [units] table (s, um, kBT).")
@click.option("--sort", "sort_key", metavar="KEY", default=None,
              help="Order rows by a column (e.g. chi_final, t_chi50, adhesion.u_mod).")
@click.option("--descending", is_flag=True, help="With --sort: largest first.")
@click.option("--where", "where", metavar="EXPR", multiple=True,
              help="Keep rows where KEY<op>VALUE holds (op: = != < <= > >=), e.g. 'adhesion.u_mod>=6'; repeatable.")
@click.option("--phase", nargs=2, metavar="ROW COL", default=None,
              help="Print the wrapping-phase table instead: final state with ROW down and COL across.")
@click.option("--snapshot-times", metavar="T1,T2,...", default=None,
              help="With --plot: snapshot times in report units (default: first, middle and last frame).")
@_reports_errors
def analyze(paths: tuple[Path, ...], fmt: str, plot_dir: Path | None, units: str, sort_key: str | None,
            descending: bool, where: tuple[str, ...], phase: tuple[str, str] | None,
            snapshot_times: str | None):
    """Tabulate (and plot) run folders and sweep folders: one row per run or job.

    Unfinished jobs are listed with their status (pending, running, interrupted,
    unstable, failed). See docs/analyze.md for the columns and thresholds.
    """
    from vwsim.analysis.tables import (filter_rows, format_table, load_runs, parse_times, phase_table,
                                       referenced_params, sort_rows, summarize)

    times = parse_times(snapshot_times)
    runs = load_runs(paths)
    rows = summarize(runs, units, params=referenced_params(where, sort_key, *(phase or ())))
    rows = filter_rows(rows, where)
    if sort_key:
        rows = sort_rows(rows, sort_key, descending)
    click.echo(format_table(phase_table(rows, *phase) if phase else rows, fmt))
    if plot_dir is not None:
        from vwsim.analysis import make_plots

        chosen = {row["path"] for row in rows}
        files = make_plots([r for r in runs if str(r.path) in chosen], plot_dir, units=units,
                           snapshot_times=times)
        click.echo(f"wrote {len(files)} plots to {plot_dir}", err=True)


if __name__ == "__main__":  # pragma: no cover
    main()
