"""Thermal runs beside their deterministic twins: chi(t) and the mesh statistics against time.

    python scripts/thermal_plot.py THERMAL_RUN[::DETERMINISTIC_RUN] [...] -o docs/images/x.png

Each argument is a run folder (or a sweep's job folder) at kT > 0, optionally followed by
``::`` and the folder of the same case at kT = 0 (sweep job folders contain "="). Plots four
panels against time: the wrapping fraction chi (thermal solid, deterministic dashed), the
smallest corner angle, the largest local area change |A_i/a_i - 1| (with the rms over the
vertices and its equipartition value) and the number of inverted faces; prints a markdown
table of each thermal run's outcome and its worst mesh values after ``--burn-in``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vwsim.config import load_case
from vwsim.io.observables import read_observables


def equipartition_rms(run: Path) -> float:
    """sqrt(kT / (2 k_loc a)), a = A_t / N_v: the rms of A_i / a_i - 1 that equipartition gives the
    local area term E_loc = k_loc (A - a)^2 / a (docs/mesh_upkeep.md, "Thermal upkeep")."""
    case = load_case(run / "case.toml")
    k, kT = case.membrane.k_local_area, case.thermal.kT
    if k <= 0 or kT <= 0 or case.vesicle.is_file:
        return float("nan")
    return float(np.sqrt(kT / (2 * k * case.vesicle.area / case.vesicle.vertices)))


def how_it_ended(summary: dict) -> str:
    stopped = summary.get("stopped") or ""
    for word in ("engulfed", "settled"):
        if word in stopped:
            return word
    status = summary.get("status", "running")
    return "t_max" if status == "completed" else status


def _label(run: Path) -> str:
    return run.name if run.name not in ("", ".") else str(run)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="THERMAL_RUN or THERMAL_RUN::DETERMINISTIC_RUN")
    ap.add_argument("-o", "--output", type=Path, required=True)
    ap.add_argument("--burn-in", type=float, default=5.0,
                    help="time skipped before taking the worst values (the starting mesh relaxes)")
    ap.add_argument("--names", nargs="*", help="legend names, one per run")
    args = ap.parse_args()
    pairs = []
    for spec in args.runs:
        hot, _, cold = spec.partition("::")
        pairs.append((Path(hot), Path(cold) if cold else None))
    for hot, cold in pairs:
        for p in (hot, cold):
            if p is not None and not (p / "observables.csv").is_file():
                raise SystemExit(f"error: {p / 'observables.csv'}: no such file")
    names = args.names or [_label(h) for h, _ in pairs]
    if len(names) != len(pairs):
        raise SystemExit("error: --names needs one name per run")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    (a_chi, a_ang), (a_area, a_inv) = axes
    print("| run | t_end | chi (thermal) | chi (kT = 0, same t) | coverage | smallest angle (deg) "
          "| largest local area change | local-area rms: mean (equipartition) | inverted faces (max) | how it ended |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (hot, cold), name in zip(pairs, names):
        obs = read_observables(hot / "observables.csv")
        t = obs["time"]
        line, = a_chi.plot(t, obs["wrapping_fraction"], label=name)
        colour = line.get_color()
        chi_cold = "-"
        if cold is not None:
            ref = read_observables(cold / "observables.csv")
            a_chi.plot(ref["time"], ref["wrapping_fraction"], "--", color=colour, lw=1)
            chi_cold = f"{np.interp(t[-1], ref['time'], ref['wrapping_fraction']):.3f}"
            if ref["time"][-1] < t[-1]:
                chi_cold += f" (ends at t = {ref['time'][-1]:g})"
        a_ang.plot(t, obs["min_angle_deg"], color=colour, lw=0.8)
        a_area.plot(t, obs["max_local_area_change"], color=colour, lw=0.8)
        a_area.plot(t, obs["local_area_rms"], ":", color=colour, lw=1)
        a_area.axhline(equipartition_rms(hot), color=colour, lw=0.6, alpha=0.6)
        a_inv.plot(t, obs["inverted_faces"], color=colour, lw=0.8)
        late = t > args.burn_in
        summary = json.loads((hot / "summary.json").read_text()) if (hot / "summary.json").is_file() else {}
        rms = f"{np.mean(obs['local_area_rms'][late]):.4f} ({equipartition_rms(hot):.4f})"
        print(f"| {name} | {t[-1]:g} | {obs['wrapping_fraction'][-1]:.3f} | {chi_cold} | "
              f"{obs['coverage'][-1]:.3f} | {np.min(obs['min_angle_deg'][late]):.1f} | "
              f"{np.max(obs['max_local_area_change'][late]):.3f} | {rms} | {int(np.max(obs['inverted_faces']))} | "
              f"{how_it_ended(summary)} |")
    a_chi.set_ylabel("wrapping fraction chi (dashed: kT = 0)")
    a_ang.set_ylabel("smallest corner angle (deg)")
    a_area.set_ylabel("|A_i / a_i - 1|: largest; rms dotted; equipartition line")
    a_inv.set_ylabel("inverted faces")
    for ax in (a_area, a_inv):
        ax.set_xlabel("time (tau)")
    a_chi.legend(fontsize=8)
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)


if __name__ == "__main__":
    main()
