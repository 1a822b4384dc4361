"""Mesh quality through wrapping runs: smallest angle and largest local area change vs time.

    python scripts/mesh_quality_plot.py RUNS_DIR [RUNS_DIR ...] -o docs/images/mesh_quality.png

Reads every observables.csv under the given folders (the job folders of sweeps, e.g.
runs/paper), plots min_angle_deg and max_local_area_change against time, one line per run,
with the 15 degree and 5 % bounds of the mechanics issue, and prints a table of each run's
worst values and final wrapping fraction (markdown).
"""
from __future__ import annotations

import argparse
from pathlib import Path


from vwsim.io.observables import read_observables


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    ap.add_argument("-o", "--output", type=Path, required=True)
    ap.add_argument("--burn-in", type=float, default=1.0,
                    help="time skipped before taking the worst values (the starting mesh relaxes)")
    args = ap.parse_args()
    runs = sorted({p.parent for d in args.dirs for p in d.rglob("observables.csv")})
    if not runs:
        raise SystemExit("no observables.csv under " + ", ".join(map(str, args.dirs)))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    print("| run | t_end | chi_final | min angle (deg, t > burn-in) | max local area change (t > burn-in) | inverted |")
    print("|---|---|---|---|---|---|")
    for run in runs:
        obs = read_observables(run / "observables.csv")
        t = obs["time"]
        late = t > args.burn_in
        if not late.any():
            continue
        name = f"{run.parent.name}/{run.name}"
        ax1.plot(t, obs["min_angle_deg"], lw=0.8)
        ax2.plot(t, 100 * obs["max_local_area_change"], lw=0.8)
        print(f"| {name} | {t[-1]:.0f} | {obs['wrapping_fraction'][-1]:.3f} | {obs['min_angle_deg'][late].min():.1f} "
              f"| {100 * obs['max_local_area_change'][late].max():.1f} % | {int(obs['inverted_faces'].max())} |")
    ax1.axhline(15.0, color="k", ls="--", lw=1, label="15 deg")
    ax2.axhline(5.0, color="k", ls="--", lw=1, label="5 %")
    ax1.set(xlabel="time", ylabel="smallest angle (deg)", title=f"{len(runs)} runs")
    ax2.set(xlabel="time", ylabel="largest |A_i / a_i - 1| (%)", yscale="log")
    ax1.legend()
    ax2.legend()
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    print(f"\nwrote {args.output}")


if __name__ == "__main__":
    main()
