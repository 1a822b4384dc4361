"""Figure 4 of the paper, reproduced: energies against the wrapping fraction for three schemes.

    .venv/bin/python scripts/figure4.py --quick [--jobs 2]     # reduced set, ~1.5 min on 2 cores
    .venv/bin/python scripts/figure4.py [--jobs N]             # the full set, t = 100 (~20 min on 2)
    .venv/bin/python scripts/figure4.py --quick --analyze-only # tables and plot from what has run
    .venv/bin/python scripts/figure4.py --make-meshes          # (re)write configs/paper/fig4/meshes
    .venv/bin/python scripts/figure4.py --schemes vertex_to_vertex -o DIR  # one scheme's windows only

A spherical vesicle (2,562 vertices) and a stationary spherical particle (R_p = 0.3, 642
vertices), u = 2, rho = 0.01, kappa_v = 0, particle outside and inside the vesicle, umbrella
windows 0.5 k (chi - chi0)^2 across chi for the schemes vertex_to_surface, vertex_to_vertex
and analytic_sphere (the ideal sphere). The cases are the sweep files
configs/paper/fig4/{outside,inside}.toml, run through `vwsim sweep` (the two sweeps side by
side, each on --jobs/2 workers, so that both cores stay busy to the end). --quick writes
derived sweep files into the output folder (fewer windows, shorter runs; the meshes and the
physics are the full set's) and never edits configs/paper.

**Starting shapes.** Pulled from the unwrapped sphere by the umbrella, the contact line does
not advance on this mesh (chi stays below ~0.16 for t = 60 at every chi0 we tried; see
docs/figure4.md), so each window starts from a vesicle already wrapped to its chi0:
:func:`prewrapped_vesicle` maps the 2,562-vertex icosphere, area-preservingly, onto a cap
of the particle sphere (radius R_p + 0.001, the cap fraction chi0) joined at its rim to a
spherical body of the remaining area (a sphere with a polar hole, whose rim is the contact
circle). The meshes are configs/paper/fig4/meshes/{side}_chi{chi0}.ply; the dynamics
smooths the kink at the rim and the umbrella holds chi. The neck windows (NECK_WINDOWS:
outside 0.8, 0.9, inside 0.9), where that kink inverts triangles, start instead from the frame
of a free engulfment whose chi under the window's physics is nearest chi0
(:func:`engulfment_mesh`, configs/paper/fig4/engulf_{side}.toml).

Each window is summarised over the last quarter of its run (the steady-state estimate):
the means of chi, E_bend and E_total = E_bend + E_adh + E_area + E_volume + E_local_area +
E_tether (every potential term except the umbrella bias; no kinetic energy), their standard
deviations, and the drift of each between the third and the last quarter. A window
"settled" if |<chi> - chi0| <= 0.05, and is "steady" if chi drifted by less than 0.01 and
E_bend by less than 1 % between those quarters.

Writes into the output folder (default runs/paper/fig4, or runs/paper/fig4-quick):
results.csv (one row per window), table.md (the same as a markdown table) and figure4.png
(E_bend and E_total against <chi>); --png PATH copies the figure (e.g. docs/figure4.png).
"""
from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from vwsim.config import SCHEMES

ROOT = Path(__file__).resolve().parents[2]  # the repository (configs/, runs/)
CONFIGS = ROOT / "configs" / "paper" / "fig4"
SIDES = ("outside", "inside")
MESHES = CONFIGS / "meshes"
CHI0 = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]   # the full set's windows (the configs' [zip])
CENTRES = {"outside": (0.0, 0.0, 1.3), "inside": (0.0, 0.0, 0.695)}
QUICK = {"chi0": [0.2, 0.4, 0.6, 0.8], "steps": 15000, "log_every": 100, "frame_every": 5000,
         "checkpoint_every": 5000}
SETTLE_TOL = 0.05
R_P, WRAP_GAP = 0.3, 0.001


# --- starting shapes --------------------------------------------------------------------------


def prewrapped_vesicle(V, chi, centre, side, R_p=R_P, gap=WRAP_GAP):
    """The vesicle mesh V (a sphere about the origin, faces unchanged) mapped onto a closed
    surface that wraps the fraction ``chi`` of the particle sphere (centre, R_p).

    Vertex directions u = V/|V| with polar angle psi from +z: the cap psi <= psi_c, whose area
    fraction equals the wrapped area A_w = 2 pi (R_p + gap)^2 (1 - cos theta_c) with
    cos theta_c = 1 - 2 chi, goes area-preservingly ((1 - cos psi) proportional to
    (1 - cos theta)) onto the particle cap of polar angle theta_c about the particle pole
    that faces the vesicle's north pole from the vesicle side (the bottom pole for a particle
    outside, the top pole for one inside), at R_p + gap; the rest goes area-preservingly onto
    a sphere of radius R' with a polar hole of angular radius alpha, R' sin alpha = the
    contact-circle radius and 2 pi R'^2 (1 + cos alpha) = the remaining area, placed so that
    the hole's rim is the contact circle. Azimuths are kept, so the orientation is too.
    Returns (X, info).
    """
    r = np.linalg.norm(V, axis=1)
    u = V / r[:, None]
    a_total = 4.0 * math.pi * float(np.mean(r)) ** 2
    cos_tc = 1.0 - 2.0 * chi
    rw = R_p + gap
    a_wrap = 2.0 * math.pi * rw ** 2 * (1.0 - cos_tc)
    cos_pc = 1.0 - 2.0 * a_wrap / a_total
    rim = rw * math.sqrt(max(0.0, 1.0 - cos_tc ** 2))
    s_rest = (a_total - a_wrap) / (2.0 * math.pi)          # R'^2 (1 + cos alpha)
    cos_al = 1.0 - rim * rim / s_rest
    sin_al = math.sqrt(max(0.0, 1.0 - cos_al ** 2))
    r_free = rim / sin_al if sin_al > 0.0 else math.sqrt(s_rest / 2.0)
    pole = -1.0 if side == "outside" else 1.0
    z_rim = centre[2] + pole * rw * cos_tc
    z_free = z_rim - r_free * cos_al
    cos_psi = np.clip(u[:, 2], -1.0, 1.0)
    phi = np.arctan2(u[:, 1], u[:, 0])
    X = np.empty_like(V)
    cap = cos_psi >= cos_pc
    cos_t = 1.0 - (1.0 - cos_psi[cap]) / (1.0 - cos_pc) * (1.0 - cos_tc)
    sin_t = np.sqrt(np.clip(1.0 - cos_t ** 2, 0.0, 1.0))
    X[cap] = np.stack([centre[0] + rw * sin_t * np.cos(phi[cap]), centre[1] + rw * sin_t * np.sin(phi[cap]),
                       centre[2] + pole * rw * cos_t], axis=1)
    rest = ~cap
    cos_b = cos_al - (cos_pc - cos_psi[rest]) / (1.0 + cos_pc) * (1.0 + cos_al)
    sin_b = np.sqrt(np.clip(1.0 - cos_b ** 2, 0.0, 1.0))
    X[rest] = np.stack([r_free * sin_b * np.cos(phi[rest]), r_free * sin_b * np.sin(phi[rest]),
                        z_free + r_free * cos_b], axis=1)
    return X, {"n_wrapped": int(cap.sum()), "free_radius": r_free, "theta_c_deg": math.degrees(math.acos(cos_tc))}


def mesh_path(side: str, chi0: float, folder: Path = MESHES) -> Path:
    return folder / f"{side}_chi{chi0:.2f}.ply"


def make_meshes(chi0s, folder: Path = MESHES, overwrite: bool = False, engulf_dir: Path | None = None) -> None:
    """Write the starting meshes of the windows (2,562-vertex sphere of area 4 pi): prewrapped
    by construction, or for the windows in NECK_WINDOWS a frame of an engulfment
    (:func:`engulfment_mesh`; ``engulf_dir`` holds those runs, made if missing)."""
    import meshio

    from vwsim.geometry.vesicle import build_vesicle

    V, F = build_vesicle("sphere", 2562, 4.0 * math.pi)
    folder.mkdir(parents=True, exist_ok=True)
    for side in SIDES:
        for chi0 in chi0s:
            path = mesh_path(side, chi0, folder)
            if path.exists() and not overwrite:
                continue
            if any(math.isclose(chi0, c) for c in NECK_WINDOWS[side]):
                X, faces, info = engulfment_mesh(side, chi0, engulf_dir or ROOT / "runs" / "paper" / "fig4")
                what = (f"frame {info['step']} of {info['run']}: chi = {info['chi']:.4f} under the window's "
                        f"physics, smallest angle {info['min_angle_deg']:.1f} deg")
            else:
                (X, info), faces = prewrapped_vesicle(V, chi0, CENTRES[side], side), F
                what = f"{info['n_wrapped']} vertices on the particle"
            faces = np.asarray(faces, dtype=np.int32)
            name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
            if path.exists():  # meshio stamps the time into the header: keep a file whose mesh is the same
                old = meshio.read(path)
                if np.array_equal(old.points, X) and np.array_equal(old.cells_dict["triangle"], faces):
                    print(f"unchanged {name}: {what}", flush=True)
                    continue
            meshio.write(path, meshio.Mesh(X, [("triangle", faces)]), binary=True)
            print(f"wrote {name}: {what}", flush=True)


# The windows whose constructed start fails (its rim is a kink: at chi0 = 0.8-0.9 the cap meets the
# body at 125-145 degrees and a triangle there inverts within 200-400 steps, docs/figure4.md):
# they start from a frame of a free engulfment instead, whose neck the dynamics made.
NECK_WINDOWS = {"outside": (0.8, 0.9), "inside": (0.9,)}
ENGULF_SCAN = (-0.02, 0.08)  # frames whose own chi (rho = 0.025) lies in chi0 + this are evaluated


def window_case(side: str, mesh: Path, scheme: str = "vertex_to_surface", chi0: float = 0.5):
    """The Figure 4 window's case (configs/paper/fig4/{side}.toml's base) on the vesicle ``mesh``."""
    from vwsim.config import case_from_dict

    base = copy.deepcopy(read_toml(CONFIGS / f"{side}.toml")["base"])
    base["vesicle"]["shape"] = str(mesh)
    base["adhesion"]["scheme"] = scheme
    base["umbrella"]["chi0"] = chi0
    return case_from_dict(base)


def engulfment_mesh(side: str, chi0: float, runs: Path):
    """The vesicle of the engulfment frame (configs/paper/fig4/engulf_{side}.toml, run into
    runs/engulf_{side} if it is not there) whose wrapping fraction under the window's own
    physics (vertex_to_surface, rho = 0.01, the fixed cutoff) is nearest chi0; moved rigidly so
    that the particle centre is the window's and the vesicle's centroid lies straight below it.
    Returns (X, faces, info)."""
    import tempfile

    import meshio

    from vwsim.dynamics.simulation import Simulation
    from vwsim.assemble import build_case_meshes
    from vwsim.geometry.rotation import quat_to_matrix, rotation_between
    from vwsim.io.observables import read_observables

    job = runs / f"engulf_{side}"
    if not (job / "summary.json").exists():
        cmd = [sys.executable, "-m", "vwsim.cli", "run", str(CONFIGS / f"engulf_{side}.toml"), "-o", str(job)]
        print("$", " ".join(cmd), flush=True)
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    obs = read_observables(job / "observables.csv")
    row = {int(s): i for i, s in enumerate(obs["step"])}
    best = None
    with tempfile.TemporaryDirectory() as tmp:
        for frame in sorted((job / "frames").glob("vesicle_*.vtu")):
            step = int(frame.stem.split("_")[1])
            i = row[step]
            if not chi0 + ENGULF_SCAN[0] <= obs["wrapping_fraction"][i] <= chi0 + ENGULF_SCAN[1]:
                continue
            mesh = meshio.read(frame)
            X, faces = np.asarray(mesh.points, dtype=float), mesh.cells_dict["triangle"]
            c = np.array([obs["particle_x"][i], obs["particle_y"][i], obs["particle_z"][i]])
            R = quat_to_matrix(rotation_between(c - X.mean(axis=0), [0.0, 0.0, 1.0]))
            X = (X - c) @ R.T + np.asarray(CENTRES[side])
            path = Path(tmp) / f"{step}.ply"
            meshio.write(path, meshio.Mesh(X, [("triangle", faces.astype(np.int32))]), binary=True)
            case = window_case(side, path)
            sim = Simulation.from_case(case, build_case_meshes(case))
            if best is None or abs(sim.chi - chi0) < abs(best[3]["chi"] - chi0):
                best = (X, faces, step, {"chi": float(sim.chi), "min_angle_deg": sim.observables()["min_angle_deg"]})
    if best is None:
        raise SystemExit(f"error: no frame of {job} has a wrapping fraction near {chi0}")
    X, faces, step, info = best
    return X, faces, {**info, "step": step, "run": str(job.relative_to(ROOT) if job.is_relative_to(ROOT) else job)}


def read_toml(path: Path) -> dict:
    import tomllib

    return tomllib.loads(path.read_text())


def derived_sweep(side: str, outdir: Path, chi0: list[float] | None, steps: int | None, quick: bool,
                  overrides: list[str] = (), schemes: list[str] | None = None) -> Path:
    """The sweep file to run: the config itself, or a derived copy in the output folder
    (mesh paths made absolute; meshes for windows not in configs/paper/fig4/meshes are
    written into the output folder). ``overrides``: "section.key=TOML value" for the base;
    ``schemes``: the distance schemes to run (default: the config's three)."""
    src = CONFIGS / f"{side}.toml"
    if not quick and chi0 is None and steps is None and not overrides and schemes is None:
        return src
    import tomli_w

    sweep = read_toml(src)
    base = copy.deepcopy(sweep["base"])
    import tomllib

    for item in overrides:
        key, sep, text = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not (sep and dot and section and name):
            raise SystemExit(f"error: --set {item!r}: expected section.key=value, e.g. adhesion.rho=0.02")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()  # a bare word: a string
        base.setdefault(section, {})[name] = value
    windows = list(sweep["zip"]["umbrella.chi0"])
    if quick:
        for key in ("log_every", "frame_every", "checkpoint_every"):
            base["run"][key] = QUICK[key]
        base["run"]["steps"] = QUICK["steps"]
        windows = QUICK["chi0"]
    if steps is not None:
        base["run"]["steps"] = int(steps)
    if chi0 is not None:
        windows = chi0
    paths = []
    for c in windows:
        path = mesh_path(side, c)
        if not path.exists():
            make_meshes([c], outdir / "meshes")
            path = mesh_path(side, c, outdir / "meshes")
        paths.append(str(path))
    sweep["base"] = base
    sweep["zip"] = {"umbrella.chi0": windows, "vesicle.shape": paths}
    if schemes is not None:
        sweep["grid"]["adhesion.scheme"] = list(schemes)
    outdir.mkdir(parents=True, exist_ok=True)
    path = outdir / f"{side}.{'quick' if quick else 'derived'}.toml"
    path.write_text(f"# derived from {src.relative_to(ROOT)} by scripts/figure4.py; do not edit\n"
                    + tomli_w.dumps(sweep))
    return path


def run_sweeps(files: dict[str, Path], outdir: Path, jobs: int) -> None:
    """Both sides' sweeps at once, each on jobs/2 workers (at least 1)."""
    per = max(1, jobs // 2)
    procs = {}
    for side, path in files.items():
        cmd = [sys.executable, "-m", "vwsim.cli", "sweep", str(path), "-o", str(outdir / side), "--jobs", str(per)]
        print("$", " ".join(cmd), flush=True)
        log = open(outdir / f"sweep_{side}.log", "a")
        procs[side] = (subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT), log)
    try:
        for side, (proc, log) in procs.items():
            proc.wait()
            log.close()
            print(f"sweep {side}: exit {proc.returncode} (log: {outdir / f'sweep_{side}.log'})", flush=True)
    except KeyboardInterrupt:  # the sweeps checkpoint and stop on SIGINT; rerun to resume
        for proc, _ in procs.values():
            proc.wait()
        raise


# --- analysis ---------------------------------------------------------------------------------


def window_summary(job: Path) -> dict | None:
    """Steady-state summary of one job folder (None if it has not logged anything yet)."""
    from vwsim.io.observables import read_observables

    obs_path = job / "observables.csv"
    if not (job / "case.toml").exists() or not obs_path.exists():
        return None
    case = read_toml(job / "case.toml")
    obs = read_observables(obs_path)
    n = len(obs["step"])
    summary = json.loads((job / "summary.json").read_text()) if (job / "summary.json").exists() else {}
    if n < 8:
        if summary.get("status") != "unstable":
            return None
        nan = float("nan")  # a window that failed early: listed, not plotted
        return {"side": "inside" if case["particle"]["center"][2] < 1.0 else "outside",
                "scheme": case["adhesion"]["scheme"], "chi0": float(case["umbrella"]["chi0"]),
                "k": float(case["umbrella"]["k"]), "status": f"unstable: {summary.get('error', '')}",
                "steps": int(obs["step"][-1]), "t": float(obs["time"][-1]),
                "n_vesicle": int(summary.get("n_vesicle_vertices", 0)),
                "n_particle": int(summary.get("n_particle_vertices", 0)), "cutoff": summary.get("adhesion_cutoff", nan),
                **{key: nan for key in ("chi", "chi_std", "chi_drift", "E_bend", "E_bend_std", "E_bend_drift",
                                        "E_total", "E_total_std", "E_total_drift", "E_adh", "E_umb",
                                        "E_loc_tether", "reduced_volume")},
                "min_angle_deg": float(np.nanmin(obs["min_angle_deg"])), "contacts": nan, "folder": str(job),
                "settled": False, "steady": False}
    total = (obs["energy_bending"] + obs["energy_adhesion"] + obs["energy_area"] + obs["energy_volume"]
             + obs["energy_local_area"] + obs["energy_tether"])
    q3, q4 = slice(n // 2, 3 * n // 4), slice(3 * n // 4, n)
    chi, bend = obs["wrapping_fraction"], obs["energy_bending"]
    chi0 = float(case["umbrella"]["chi0"])
    row = {
        "side": "inside" if case["particle"]["center"][2] < 1.0 else "outside",
        "scheme": case["adhesion"]["scheme"], "chi0": chi0, "k": float(case["umbrella"]["k"]),
        "status": summary.get("status", "running"), "steps": int(obs["step"][-1]), "t": float(obs["time"][-1]),
        "n_vesicle": int(summary.get("n_vesicle_vertices", case["vesicle"].get("vertices", 0))),
        "n_particle": int(summary.get("n_particle_vertices", case["particle"]["vertices"])),
        "cutoff": summary.get("adhesion_cutoff", float("nan")),
        "chi": float(chi[q4].mean()), "chi_std": float(chi[q4].std()), "chi_drift": float(chi[q4].mean() - chi[q3].mean()),  # noqa: E501 (one report line)
        "E_bend": float(bend[q4].mean()), "E_bend_std": float(bend[q4].std()),
        "E_bend_drift": float(bend[q4].mean() - bend[q3].mean()),
        "E_total": float(total[q4].mean()), "E_total_std": float(total[q4].std()),
        "E_total_drift": float(total[q4].mean() - total[q3].mean()),
        "E_adh": float(obs["energy_adhesion"][q4].mean()), "E_umb": float(obs["energy_umbrella"][q4].mean()),
        "E_loc_tether": float((obs["energy_local_area"] + obs["energy_tether"])[q4].mean()),
        "reduced_volume": float(obs["reduced_volume"][q4].mean()),
        "min_angle_deg": float(obs["min_angle_deg"].min()), "contacts": float(obs["contact_vertices"][q4].mean()),
        "folder": str(job),
    }
    row["settled"] = abs(row["chi"] - chi0) <= SETTLE_TOL
    row["steady"] = abs(row["chi_drift"]) < 0.01 and abs(row["E_bend_drift"]) < 0.01 * abs(row["E_bend"])
    return row


def umbrella_label(rows: list[dict]) -> str:
    """The umbrella stiffness of the windows: "24" or, per scheme where they differ, "24 (vertex_to_vertex 48)"."""
    ks = {}
    for r in rows:
        ks.setdefault(r["scheme"], set()).add(r["k"])
    common = max({k for v in ks.values() for k in v}, key=lambda k: sum(k in v for v in ks.values()))
    other = [f"{s} {'/'.join(f'{k:g}' for k in sorted(v))}" for s, v in ks.items() if v != {common}]
    return f"{common:g}" + (f" ({', '.join(other)})" if other else "")


def collect(outdir: Path) -> list[dict]:
    rows = []
    for side in SIDES:
        folder = outdir / side
        if not folder.is_dir():
            continue
        for job in sorted(p for p in folder.iterdir() if p.is_dir()):
            row = window_summary(job)
            if row is not None:
                rows.append(row)
    return sort_rows(rows)


def sort_rows(rows: list[dict]) -> list[dict]:
    """By side, then scheme (SCHEMES' order), then chi0."""
    order = {s: i for i, s in enumerate(SCHEMES)}
    return sorted(rows, key=lambda r: (SIDES.index(r["side"]), order.get(r["scheme"], 9), r["chi0"]))


def write_results(rows: list[dict], outdir: Path) -> None:
    if not rows:
        return
    with open(outdir / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| side | scheme | chi0 | <chi> (sd) | settled | steady (chi drift) | E_bend | E_total | E_adh | "
             "E_loc+E_teth | v | min angle | t | status |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"].startswith("unstable") and math.isnan(r["chi"]):
            lines.append(f"| {r['side']} | {r['scheme']} | {r['chi0']:.2f} | -- | **no** | -- | -- | -- | -- | -- | -- | "  # noqa: E501 (one report line)
                         f"{r['min_angle_deg']:.1f} | {r['t']:.2f} | {r['status']} |")
            continue
        lines.append(
            f"| {r['side']} | {r['scheme']} | {r['chi0']:.2f} | {r['chi']:.3f} ({r['chi_std']:.3f}) | "
            f"{'yes' if r['settled'] else '**no**'} | {'yes' if r['steady'] else 'no'} ({r['chi_drift']:+.3f}) | "
            f"{r['E_bend']:.4f} | {r['E_total']:.4f} | {r['E_adh']:.4f} | {r['E_loc_tether']:.4f} | "
            f"{r['reduced_volume']:.3f} | {r['min_angle_deg']:.1f} | {r['t']:.0f} | {r['status']} |")
    lines += ["", *ideal_comparison(rows)]
    (outdir / "table.md").write_text("\n".join(lines) + "\n")


def ideal_comparison(rows: list[dict]) -> list[str]:
    """Each mesh scheme's E_bend and E_total against the ideal sphere's at the same <chi> (the
    analytic_sphere windows of that side, interpolated linearly in <chi>; none outside their
    range), as a markdown table."""
    lines = ["| side | scheme | chi0 | <chi> | E_bend | ideal E_bend | ratio | E_total | ideal E_total | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for side in SIDES:
        ideal = sorted((r for r in rows if r["side"] == side and r["scheme"] == "analytic_sphere"
                        and not math.isnan(r["chi"])), key=lambda r: r["chi"])
        if len(ideal) < 2:
            continue
        x = np.array([r["chi"] for r in ideal])
        for r in rows:
            if r["side"] != side or r["scheme"] == "analytic_sphere" or math.isnan(r["chi"]):
                continue
            if not x[0] <= r["chi"] <= x[-1]:
                continue
            bend = float(np.interp(r["chi"], x, [q["E_bend"] for q in ideal]))
            total = float(np.interp(r["chi"], x, [q["E_total"] for q in ideal]))
            lines.append(f"| {side} | {r['scheme']} | {r['chi0']:.2f} | {r['chi']:.3f} | {r['E_bend']:.4f} | "
                         f"{bend:.4f} | {r['E_bend'] / bend:.3f} | {r['E_total']:.4f} | {total:.4f} | "
                         f"{r['E_total'] / total:.3f} |")
    return lines


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style = {"vertex_to_surface": dict(marker="o", color="tab:blue", label="vertex-to-surface"),
             "vertex_to_vertex": dict(marker="s", color="tab:red", label="vertex-to-vertex"),
             "analytic_sphere": dict(marker="", color="k", ls="--", label="ideal sphere (analytic)")}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, key, name in zip(axes, ("E_bend", "E_total"), ("bending energy", "total energy (no bias)")):
        for side, fill in (("outside", True), ("inside", False)):
            for scheme in SCHEMES:
                sel = sorted((r for r in rows if r["side"] == side and r["scheme"] == scheme
                              and not math.isnan(r["chi"]) and not r["status"].startswith("unstable")),
                             key=lambda r: r["chi"])
                if not sel:
                    continue
                st = dict(style[scheme])
                label = f"{st.pop('label')}, {side}"
                x = [r["chi"] for r in sel]
                y = [r[key] for r in sel]
                if scheme == "analytic_sphere":
                    ax.plot(x, y, ls="--" if side == "outside" else ":", color="k", marker="x", label=label)
                else:
                    ax.plot(x, y, ls="none", marker=st["marker"], color=st["color"], ms=7,
                            mfc=st["color"] if fill else "none", label=label)
                for r in sel:  # a thin line from chi0 to where the window settled
                    if not r["settled"]:
                        ax.plot([r["chi0"], r["chi"]], [r[key], r[key]], color=st.get("color", "k"), lw=0.6, alpha=0.5)
        ax.axhline(8 * math.pi * 0.01, color="0.6", lw=0.8)
        ax.set_xlabel(r"wrapping fraction $\chi$ (mean of the last quarter)")
        ax.set_ylabel(name)
        ax.set_xlim(left=0)
    axes[0].annotate(r"$8\pi\kappa_b$ (sphere)", (0.0, 8 * math.pi * 0.01), xytext=(3, 3), textcoords="offset points",
                     fontsize=8, color="0.4")
    missing = [style[s]["label"] for s in SCHEMES if not any(r["scheme"] == s and not math.isnan(r["chi"])
                                                              for r in rows)]
    if missing:
        axes[0].text(0.98, 0.03, "no steady window (all unstable, see table.md): " + ", ".join(missing),
                     transform=axes[0].transAxes, fontsize=7, ha="right", va="bottom", color="tab:red")
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"windows {QUICK['chi0']}, {QUICK['steps']} steps each")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes in all (default 2)")
    parser.add_argument("-o", "--outdir", type=Path, default=None)
    parser.add_argument("--chi0", type=float, nargs="+", default=None, help="override the windows")
    parser.add_argument("--steps", type=int, default=None, help="override the steps per window")
    parser.add_argument("--schemes", nargs="+", choices=SCHEMES, default=None,
                        help="run only these distance schemes (default: all three)")
    parser.add_argument("--analyze-only", action="store_true")
    parser.add_argument("--png", type=Path, default=None, help="also copy the figure here (e.g. docs/figure4.png)")
    parser.add_argument("--make-meshes", action="store_true", help="rewrite configs/paper/fig4/meshes and stop")
    parser.add_argument("--windows-from", action="append", default=[], type=Path, metavar="DIR",
                        help="take the windows of the schemes run in DIR (another run of this script, e.g. "
                             "vertex_to_vertex at another umbrella k) in place of this run's")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override a base key of both sweeps, e.g. --set adhesion.vertex_area=reference")
    args = parser.parse_args(argv)
    if args.make_meshes:
        make_meshes(CHI0, overwrite=True, engulf_dir=args.outdir)
        return 0
    outdir = (args.outdir or ROOT / "runs" / "paper" / ("fig4-quick" if args.quick else "fig4")).resolve()
    outdir.mkdir(parents=True, exist_ok=True)
    if args.quick:
        print(f"QUICK set: windows chi0 = {args.chi0 or QUICK['chi0']}, {args.steps or QUICK['steps']} steps "
              f"(t = {(args.steps or QUICK['steps']) * 0.001:g}) per window, 2,562-vertex vesicle, 642-vertex "
              "particle, the same physics; the full set has 9 windows of 100,000 steps", flush=True)
    t0 = time.time()
    if not args.analyze_only:
        make_meshes(CHI0)  # a fresh clone has them; this only fills in missing ones
        files = {side: derived_sweep(side, outdir, args.chi0, args.steps, args.quick, args.set, args.schemes)
                 for side in SIDES}
        run_sweeps(files, outdir, args.jobs)
    rows = collect(outdir)
    for other in args.windows_from:
        theirs = collect(other.expanduser().resolve())
        schemes = {r["scheme"] for r in theirs}
        rows = [r for r in rows if r["scheme"] not in schemes] + theirs
        print(f"{', '.join(sorted(schemes))}: windows from {other}", flush=True)
    rows = sort_rows(rows)
    write_results(rows, outdir)
    if rows:
        mode = "quick set" if args.quick else "full set"
        title = (f"Fig. 4 ({mode}): sphere vesicle {rows[0]['n_vesicle']} vertices, particle R = 0.3 with "
                 f"{rows[0]['n_particle']} vertices (stationary), u = 2, rho = 0.01, kappa_v = 0\n"
                 f"umbrella k = {umbrella_label(rows)}, t = {max(r['t'] for r in rows):g} per window (mean of the last "
                 "quarter)\nfilled: particle outside, open: inside; thin line: from chi0 to where the window sat")
        plot(rows, outdir / "figure4.png", title)
        if args.png:
            shutil.copyfile(outdir / "figure4.png", args.png)
        print((outdir / "table.md").read_text())
        n_settled = sum(r["settled"] for r in rows)
        n_unstable = sum(r["status"].startswith("unstable") for r in rows)
        print(f"{n_unstable} windows went unstable (listed, not plotted)")
        print(f"{len(rows)} windows, {n_settled} settled within {SETTLE_TOL} of chi0; "
              f"results in {outdir} ({time.time() - t0:.0f} s)")
    else:
        print("no results yet")
    return 0


if __name__ == "__main__":
    sys.exit(main())
