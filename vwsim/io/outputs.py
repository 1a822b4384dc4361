"""The files a run writes into its folder: is a run there already, and clearing them for ``--overwrite``.

A folder "holds a run" when it has a ``summary.json`` or a ``checkpoint.h5``. ``vwsim run``
refuses such a folder unless ``--resume`` (continue it) or ``--overwrite`` (clear it first)
is given. Clearing removes only what a run writes, listed below; anything else a user put in
the folder stays.
"""
from __future__ import annotations

from pathlib import Path

RUN_FILES = ("observables.csv", "summary.json", "checkpoint.h5", "case.toml", "trajectory.pvd", "trajectory.xdmf",
             "trajectory.h5")
"""The fixed-name files of a run folder (vwsim.run, vwsim.io.observables, vwsim.io.checkpoint)."""

TEMP_PATTERNS = ("observables.csv.tmp", "summary.json.tmp", "trajectory.pvd.tmp", "trajectory.xdmf.tmp",
                 ".checkpoint.h5.*.tmp")
"""Half-written files a killed run may leave behind (each writer's atomic-replace temporary)."""

FRAME_PATTERNS = ("vesicle_*.vtu", "particle_*.vtu")
"""The frame files vwsim.io.frames.FrameWriter writes into ``<folder>/frames``."""


def holds_run(outdir: str | Path) -> bool:
    """True if ``outdir`` has a summary.json or a checkpoint.h5 (a run finished, stopped or is under way)."""
    outdir = Path(outdir)
    return (outdir / "summary.json").exists() or (outdir / "checkpoint.h5").exists()


def run_outputs(outdir: str | Path, *, keep: tuple[Path, ...] = ()) -> list[Path]:
    """The files a run wrote into ``outdir`` (frames included), except those in ``keep``."""
    outdir = Path(outdir)
    kept = {Path(p).resolve() for p in keep}
    found = [outdir / name for name in RUN_FILES if (outdir / name).is_file()]
    for pattern in TEMP_PATTERNS:
        found += sorted(p for p in outdir.glob(pattern) if p.is_file())
    frames = outdir / "frames"
    if frames.is_dir():
        for pattern in FRAME_PATTERNS:
            found += sorted(p for p in frames.glob(pattern) if p.is_file())
    return [p for p in found if p.resolve() not in kept]


def clear_run_outputs(outdir: str | Path, *, keep: tuple[Path, ...] = ()) -> list[Path]:
    """Delete a run's outputs from ``outdir`` (see run_outputs); ``frames/`` goes too if it is then
    empty. ``keep``: files to leave (the case file of the new run, when it lies in the folder).
    Returns the paths removed."""
    removed = run_outputs(outdir, keep=keep)
    for p in removed:
        p.unlink(missing_ok=True)
    frames = Path(outdir) / "frames"
    if frames.is_dir() and not any(frames.iterdir()):
        frames.rmdir()
    return removed
