#!/usr/bin/env python3
"""One markdown row per run folder: chi and coverage at chosen times, mesh extremes, final v.

    python scripts/diagnostics_table.py runs/diagnostics/stall/* [--times 25,50,100,150]

For the stall diagnostics of docs/validation.md ("What holds the wrapping back"): each
folder is a `vwsim run` of one case file of configs/diagnostics/.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vwsim.io.observables import read_observables


def row(folder: Path, times: list[float]) -> str:
    o = read_observables(folder / "observables.csv")
    t, chi, cov = o["time"], o["wrapping_fraction"], o["coverage"]
    cells = []
    for T in times:
        if T > t[-1] + 1e-9:
            cells.append("-")
            continue
        i = int(np.argmin(np.abs(t - T)))
        cells.append(f"{chi[i]:.3f} / {cov[i]:.2f}")
    try:
        status = json.loads((folder / "summary.json").read_text()).get("status", "?")
    except OSError:
        status = "running"
    return (f"| {folder.name} | " + " | ".join(cells) + f" | {np.nanmin(o['min_angle_deg']):.1f} | "
            f"{np.nanmax(o['max_local_area_change']):.2f} | {o['reduced_volume'][-1]:.3f} | {t[-1]:g} {status} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--times", default="25,50,100,150")
    args = ap.parse_args(argv)
    times = [float(x) for x in args.times.split(",")]
    print("| run | " + " | ".join(f"chi / cov, t = {T:g}" for T in times)
          + " | min angle | max dA/A0 | v final | t end |")
    print("|---|" + "---|" * (len(times) + 4))
    for f in args.folders:
        if (f / "observables.csv").is_file():
            print(row(f, times))
    return 0


if __name__ == "__main__":
    sys.exit(main())
