#!/usr/bin/env python3
"""chi(t) of runs against a reference run, for the time-step study of docs/validation.md.

    python scripts/dt_compare.py REF RUN [RUN ...] [--grid 1.0] [--t-max T]

For each RUN: the largest and the rms difference of the wrapping fraction from REF's on a
common time grid (--grid, or the coarser run's row spacing where that is wider; both
interpolated linearly between logged rows, up to the shorter run's end or --t-max), the
largest difference of the total and of the bending energy on that grid, and each run's
smallest angle, last rotation angle and reduced volume.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vwsim.io.observables import read_observables


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ref", type=Path)
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--grid", type=float, default=1.0, help="time spacing of the comparison grid")
    ap.add_argument("--t-max", type=float, default=None)
    args = ap.parse_args(argv)
    ref = read_observables(args.ref / "observables.csv")
    print("| run | t compared | max abs. d chi | rms d chi | max abs. d E_total | max abs. d E_bend | smallest angle "
          "| rotation at end | v at end |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in args.runs:
        run = read_observables(path / "observables.csv")
        t_end = min(ref["time"][-1], run["time"][-1], args.t_max or np.inf)
        # no finer than either run's rows: between two rows of the coarser run (a larger dt logs
        # less often at the same log_every) interpolation would compare a chord with the curve
        spacing = max(args.grid, float(np.median(np.diff(run["time"]))), float(np.median(np.diff(ref["time"]))))
        grid = np.arange(spacing, t_end + 1e-9, spacing)
        d = np.interp(grid, run["time"], run["wrapping_fraction"]) - np.interp(grid, ref["time"],
                                                                               ref["wrapping_fraction"])
        de = {k: np.abs(np.interp(grid, run["time"], run[k]) - np.interp(grid, ref["time"], ref[k])).max()
              for k in ("energy_total", "energy_bending")}
        upto = run["time"] <= t_end + 1e-9
        print(f"| {path.name} | {t_end:g} | {np.abs(d).max():.4f} | {np.sqrt(np.mean(d * d)):.4f} | "
              f"{de['energy_total']:.4f} | {de['energy_bending']:.4f} | "
              f"{np.nanmin(run['min_angle_deg'][upto]):.1f} | "
              f"{np.interp(t_end, run['time'], run['rotation_angle']):.3f} | "
              f"{np.interp(t_end, run['time'], run['reduced_volume']):.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
