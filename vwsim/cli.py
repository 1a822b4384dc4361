"""The ``vwsim`` command line: a thin layer over the Python API.

Every :class:`~vwsim.errors.VwsimError` becomes one line on stderr and its exit status
(2 bad input, 3 unstable simulation); nothing a user can cause prints a traceback.
"""
from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from vwsim import __version__
from vwsim.errors import VwsimError


def _reports_errors(fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except VwsimError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
    return wrapper


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="vwsim")
def main():
    """vwsim: deformable vesicles wrapping rigid particles of any shape."""


@main.command()
@click.argument("case_file", type=click.Path(dir_okay=False, path_type=Path))
@_reports_errors
def validate(case_file: Path):
    """Check CASE_FILE and print the resolved case (every default filled) as TOML."""
    from vwsim.config import load_case

    case = load_case(case_file)
    click.echo(case.to_toml(), nl=False)


@main.command()
@click.argument("case_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--outdir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for vesicle.ply and particle.ply (default: runs/<name>/meshes).")
@_reports_errors
def mesh(case_file: Path, outdir: Path | None):
    """Build (and relax) the meshes of CASE_FILE, write them, and print their properties."""
    from vwsim.config import load_case
    from vwsim.geometry.build import build_case_meshes, mesh_report

    case = load_case(case_file)
    meshes = build_case_meshes(case, progress=lambda msg: click.echo(msg, err=True))
    outdir = outdir or Path("runs") / case.run.name / "meshes"
    paths = meshes.write(outdir)
    click.echo(mesh_report(case, meshes))
    for p in paths:
        click.echo(f"wrote {p}")


if __name__ == "__main__":  # pragma: no cover
    main()
