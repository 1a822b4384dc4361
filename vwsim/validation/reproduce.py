"""Reproduce the paper's simulations (Figures 4-8, S1-S6) through `vwsim sweep` and `vwsim analyze`.

    python scripts/reproduce.py                    # full set, here (weeks on 2 cores: use --slurm)
    python scripts/reproduce.py --quick --jobs 2   # reduced set, about 1-2 h on 2 cores
    python scripts/reproduce.py --only fig6,fig7_s6 --quick
    python scripts/reproduce.py --slurm [--submit] # full set as Slurm job arrays
    python scripts/reproduce.py --analyze-only     # tables, plots and summary of what has run
    python scripts/reproduce.py --quick --estimate # time a 2,562-vertex step, print the cost
    python scripts/reproduce.py --list             # the figures and their jobs

Every figure's sweep file lives in configs/paper/ (see docs/reproduce.md). Its output goes to
<out>/<figure>/ (default runs/paper/<figure>/): the sweep's job folders and manifest.csv,
table.csv and table.md (`vwsim analyze --format csv|markdown`), phase.md where the figure is a
phase diagram (`--phase`), and plots/ (`--plot`). `--quick` never edits configs/paper: it
writes a derived sweep file, <out>/<figure>/<figure>.quick.toml, with coarser meshes, shorter
runs and fewer grid points, and sweeps that. <out>/summary.md collects the headline numbers
per figure (for docs/validation.md).
"""

from __future__ import annotations

import argparse
import copy
import csv
import io
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import tomllib

import tomli_w

from vwsim.config import RunConfig

ROOT = Path(__file__).resolve().parents[2]  # the repository (configs/, runs/)
CONFIGS = ROOT / "configs" / "paper"

# Quick set: applied to every figure's base (coarse meshes, sparse output) ...
# rho is scaled with the edge length to keep the paper's rho/edge (0.01 at 10,242 vertices,
# edge 0.038): at 2,562 vertices the paper's 0.01 pins the contact line (docs/adhesion.md).
QUICK_BASE = {
    "run.dt": 0.001,                 # the quick set's verdicts (make validate) were measured at Table 1's step
    "run.settle_window": 0.0,        # and run to a fixed length
    "run.stop_when_engulfed": False,
    "vesicle.vertices": 2562,
    "particle.vertices": 252,
    "adhesion.rho": 0.02,
    "run.log_every": 200,
    "run.frame_every": 10000,
    "run.checkpoint_every": 10000,
}

# ... and per figure: claim, analysis and quick overrides (base keys, grid/zip replacements).
FIGURES: dict[str, dict] = {
    "fig5_s2": {
        "title": "Figure 5 / S2: rounded cube on a biconcave vesicle, mass ratios",
        "claim": "m_p/m_v = 1e-4 and 5e-4 reorient and reach chi ~ 0.8; 1e-3 keeps its "
                 "corner-attack pose and plateaus near chi ~ 0.55.",
        "columns": ["particle.mass_ratio", "chi_final", "chi_max", "rotation_angle", "axis_polar"],
        "quick": {"base": {"run.steps": 100000},
                  "grid": {"particle.mass_ratio": [1e-4, 5e-4, 1e-3], "particle.rotation": ["newton"]}},
    },
    "fig6": {
        "title": "Figure 6: cube (corner) and rod (side, tip) on a spherical vesicle, kappa_v = 0",
        "claim": "side-wise rod fully wrapped from u_mod = 6; tip-wise rod and corner cube from "
                 "u_mod = 8.",
        "phase": ("adhesion.u_mod", "particle.orientation"),
        "quick": {"base": {"run.steps": 100000},
                  "grid": {"adhesion.u_mod": [2.0, 6.0, 8.0]}},
    },
    "fig6_paper_model": {
        "title": "Figure 6's rods with the paper's membrane as printed (membrane.model = \"paper\")",
        "claim": "as Figure 6: side-wise rods fully wrapped from u_mod 6, tip-wise from u_mod 8; "
                 "partial at u_mod 2.",
        "phase": ("adhesion.u_mod", "particle.orientation"),
        "quick": {"base": {"run.steps": 100000},
                  "grid": {"adhesion.u_mod": [6.0], "particle.orientation": ["side", "tip"]}},
    },
    "figS4_S5": {
        "title": "Figures S4 / S5: rod side-wise and tip-wise (the rod jobs of Figure 6)",
        "claim": "side-wise rods engulfed at u_mod >= 6 with E_bend and chi rising and v "
                 "dropping; tip-wise rods at u_mod >= 8 after tilting.",
        "phase": ("adhesion.u_mod", "particle.orientation"),
        # identical jobs (same job ids) to fig6's rods: analyse fig6's folder, run nothing
        "reuse": ("fig6", ["particle.shape=rod"]),
    },
    "fig7_s6": {
        "title": "Figure 7 / S6: cube (corner) on a cigar vesicle v = 0.7, waist and pole",
        "claim": "waist: full wrapping from u_mod = 6; pole: only at u_mod = 10.",
        "phase": ("adhesion.u_mod", "particle.site"),
        "quick": {"base": {"run.steps": 100000},
                  "grid": {"particle.site": ["waist", "north_pole"],
                           "adhesion.u_mod": [2.0, 6.0, 10.0]}},
    },
    "fig8": {
        "title": "Figure 8: bowl and tetrahedron on a biconcave vesicle",
        "claim": "(a) the rim-first bowl (u_mod 6) sinks into the dimple; (b) the concave face on "
                 "the waist (u_mod 10) is covered but the rim is not wrapped; (c) the tetrahedron "
                 "(u_mod 10) is fully engulfed.",
        "columns": ["particle.shape", "particle.orientation", "adhesion.u_mod", "chi_final",
                    "chi_max", "state", "E_bend_norm", "reduced_volume"],
        "quick": {"base": {"run.steps": 100000}},
    },
    "figS1": {
        "title": "Figure S1: cube on a biconcave vesicle, u_mod 2, H0 = 0.032/R_p, stationary and mobile",
        "claim": "E_bend/8 pi kappa_b against chi agrees with Yu et al. at low and high chi, lower "
                 "at chi ~ 0.3-0.7 (trajectory in observables.csv).",
        "columns": ["particle.mobile", "chi_final", "chi_max", "E_bend_norm", "reduced_volume"],
        "quick": {"base": {"run.steps": 40000}},
    },
    "figS3": {
        "title": "Figure S3: mesh density (Figure 5 system, m_p/m_v = 1e-4)",
        "claim": "kinetics converge for N_p >= 702; the pathway and final state do not depend on "
                 "N_v, the kinetics do.",
        "columns": ["vesicle.vertices", "particle.vertices", "chi_final", "t_chi50", "chi_max"],
        "quick": {"base": {"run.steps": 100000},
                  "zip": {"vesicle.vertices": [642, 2562, 2562],
                          "particle.vertices": [252, 252, 702],
                          "adhesion.rho": [0.04, 0.02, 0.02]}},
    },
}
# Mesh relaxation before step 0 at 2,562 vertices (docs/validation.md: `vwsim mesh`, 2 cores)
RELAX_S = {"biconcave": 64.0, "prolate": 105.0, "oblate": 64.0}
DEFAULT_COLUMNS = ["chi_final", "chi_max", "t_chi90", "state"]


# ---------------------------------------------------------------------------------------------


def vwsim(*args: str, capture: bool = False, check: bool = True) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "vwsim.cli", *args]
    print("+ vwsim " + " ".join(args), file=sys.stderr, flush=True)
    res = subprocess.run(cmd, cwd=ROOT, text=True, capture_output=capture)
    if check and res.returncode not in (0, 1):   # sweep exits 1 when some job did not complete
        if capture:
            sys.stderr.write(res.stderr)
        raise SystemExit(f"vwsim {' '.join(args)} exited {res.returncode}")
    return res


OWN_DRIVERS = {"fig4": "scripts/figure4.py"}
"""Figures with a driver of their own (Figure 4: umbrella windows started from prepared wrapped
meshes, whose relative paths a derived quick sweep would break): run those scripts directly."""


def figure_entries() -> dict[str, dict]:
    """The known figures plus any other sweep/case file in configs/paper (e.g. configs/paper/fig4/)."""
    entries = {}
    for name, spec in FIGURES.items():
        e = dict(spec)
        if "reuse" not in spec:
            e["files"] = [CONFIGS / f"{name}.toml"]
        entries[name] = e
    for path in sorted(CONFIGS.rglob("*.toml")):
        rel = path.relative_to(CONFIGS)
        name = rel.parts[0] if len(rel.parts) > 1 else path.stem
        if name in FIGURES or name in OWN_DRIVERS:
            continue
        e = entries.setdefault(name, {"title": f"{name} (configs/paper/{rel.parts[0]})",
                                      "claim": "see docs/reproduce.md", "files": []})
        e["files"].append(path)
    return entries


def is_sweep(raw: dict) -> bool:
    return "base" in raw or "grid" in raw or "zip" in raw


def set_dotted(table: dict, dotted: str, value) -> None:
    section, key = dotted.split(".", 1)
    table.setdefault(section, {})[key] = value


def quick_sweep(path: Path, spec: dict, dest: Path, steps: int | None = None) -> Path:
    """Write the quick variant of a sweep (or case) file into dest and return its path."""
    raw = tomllib.loads(path.read_text())
    if not is_sweep(raw):
        raw = {"base": raw}
    raw = copy.deepcopy(raw)
    base = raw.get("base")
    if isinstance(base, str):                      # a base case file: inline it
        base = tomllib.loads((path.parent / base).read_text())
    base.setdefault("run", {}).pop("name", None)
    q = spec.get("quick", {})
    overrides = dict(QUICK_BASE)
    overrides.update(q.get("base", {"run.steps": 50000}))
    if steps is not None:
        overrides["run.steps"] = steps
    if "t_end" in base.get("run", {}) and "run.steps" in overrides:
        base["run"].pop("t_end")
    for k, v in overrides.items():
        set_dotted(base, k, v)
    raw["base"] = base
    for table in ("grid", "zip"):
        if table in q:
            raw[table] = q[table]
            other = "zip" if table == "grid" else "grid"   # a key may not be in both
            for k in q[table]:
                raw.get(other, {}).pop(k, None)
    for table in ("grid", "zip"):
        for k in list(raw.get(table, {})):                  # the quick base fixes these
            if k in overrides and k not in q.get(table, {}):
                raw[table].pop(k)
        if table in raw and not raw[table]:
            raw.pop(table)
    dest.mkdir(parents=True, exist_ok=True)
    out = dest / f"{path.stem}.quick.toml"
    header = (f"# Derived by scripts/reproduce.py --quick from {path.relative_to(ROOT)}; do not edit.\n"
              f"# Quick overrides: {json.dumps(overrides)}"
              + (f"; grid/zip: {json.dumps({t: q[t] for t in ('grid', 'zip') if t in q})}" if
                 any(t in q for t in ("grid", "zip")) else "") + "\n")
    out.write_text(header + tomli_w.dumps(raw))
    return out


def sweep_target(path: Path, entry: dict, out: Path, name: str, quick: bool,
                 steps: int | None = None) -> tuple[Path, Path]:
    """(sweep file to run, its sweep folder)."""
    folder = out / name if len(entry["files"]) == 1 else out / name / path.stem
    if quick:
        return quick_sweep(path, entry, folder, steps), folder
    raw = tomllib.loads(path.read_text())
    if is_sweep(raw):
        return path, folder
    folder.mkdir(parents=True, exist_ok=True)      # a case file: wrap it as a one-point sweep
    wrapped = folder / f"{path.stem}.sweep.toml"
    wrapped.write_text(f'# Derived by scripts/reproduce.py from {path.relative_to(ROOT)}\n'
                       f'base = "{os.path.relpath(path, folder)}"\n')
    return wrapped, folder


def analyze(name: str, entry: dict, folders: list[Path], dest: Path) -> list[dict]:
    where: list[str] = []
    if "reuse" in entry:
        where = [f"--where={w}" for w in entry["reuse"][1]]
    existing = [str(f) for f in folders if (f / "manifest.csv").exists()]
    if not existing:
        return []
    dest.mkdir(parents=True, exist_ok=True)
    res = vwsim("analyze", *existing, *where, "--format", "csv", capture=True, check=False)
    if res.returncode != 0:
        sys.stderr.write(res.stderr)
        return []
    (dest / "table.csv").write_text(res.stdout)
    md = vwsim("analyze", *existing, *where, "--format", "markdown", capture=True, check=False)
    (dest / "table.md").write_text(md.stdout)
    if "phase" in entry:
        ph = vwsim("analyze", *existing, *where, "--phase", *entry["phase"], "--format", "markdown",
                   capture=True, check=False)
        (dest / "phase.md").write_text(ph.stdout)
    vwsim("analyze", *existing, *where, "--plot", str(dest / "plots"), capture=True, check=False)
    return list(csv.DictReader(io.StringIO(res.stdout)))


def pick(row: dict, col: str) -> str:
    for k, v in row.items():
        if k == col or k.split(" [")[0] == col:
            return v
    return ""


def fmt(v: str) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return v or ""
    return f"{x:.4g}" if math.isfinite(x) else v


def summary_section(name: str, entry: dict, rows: list[dict], dest: Path, out: Path) -> str:
    lines = [f"## {name}: {entry['title']}", "", f"Paper: {entry['claim']}", ""]
    if not rows:
        lines += ["Not run (no sweep output yet).", ""]
        return "\n".join(lines)
    cols = entry.get("columns")
    if cols is None:
        varied = [k for k in rows[0] if "." in k and " " not in k and k != "path"]
        cols = varied + DEFAULT_COLUMNS
    cols = ["run", "status", "steps"] + [c for c in cols if c not in ("run", "status", "steps")]
    cols += ["t_end", "steps/s"]
    lines.append("| " + " | ".join(cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for r in rows:
        lines.append("| " + " | ".join(fmt(pick(r, c)) for c in cols) + " |")
    lines.append("")
    phase = dest / "phase.md"
    if phase.exists() and phase.read_text().strip():
        lines += ["Final states:", "", phase.read_text().strip(), ""]
    rel = os.path.relpath(dest, out)
    lines += [f"Tables: `{rel}/table.csv`, plots: `{rel}/plots/`.", ""]
    return "\n".join(lines)


def points(sweep_file: Path) -> list[dict]:
    """Every point of a sweep as a flat {dotted key: value} of base + varied values."""
    raw = tomllib.loads(sweep_file.read_text())
    base = raw.get("base", {})
    if isinstance(base, str):
        base = tomllib.loads((sweep_file.parent / base).read_text())
    flat = {f"{s}.{k}": v for s, t in base.items() if isinstance(t, dict) for k, v in t.items()}
    grid = [[]]
    for k, vals in raw.get("grid", {}).items():
        grid = [g + [(k, v)] for g in grid for v in vals]
    z = raw.get("zip", {})
    zrows = [list(zip(z.keys(), vals)) for vals in zip(*z.values())] if z else [[]]
    pts = []
    for g in grid:
        for zr in zrows:
            p = dict(flat)
            p.update(dict(g))
            p.update(dict(zr))
            pts.append(p)
    return pts


def measure_rate(steps: int = 300) -> float:
    """steps/s of a 2,562-vertex sphere + 252-vertex rod (u_mod 8, side) on one thread, compile excluded."""
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix="vwsim_rate_"))
    case = tmp / "rate.toml"
    case.write_text(f"""[run]
steps = {steps}
log_every = 100
frame_every = 0
checkpoint_every = 0
threads = 1
[vesicle]
shape = "sphere"
vertices = 2562
[particle]
shape = "rod"
vertices = 252
orientation = "side"
[adhesion]
u_mod = 8.0
""")
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    # warm-up (numba compile), then the timed run; steps_per_second excludes set-up
    for n in (5, steps):
        subprocess.run([sys.executable, "-m", "vwsim.cli", "run", str(case), "-o", str(tmp / f"r{n}"),
                        "--steps", str(n), "--quiet"], cwd=ROOT, env=env, check=True)
    return float(json.loads((tmp / f"r{steps}" / "summary.json").read_text())["steps_per_second"])


def estimate(entries: dict, names: list[str], out: Path, quick: bool, rate: float, cores: int) -> str:
    """Core-hours and wall time, scaling the measured rate by N_v (cost ~ vesicle vertices)."""
    lines = [f"measured {rate:.0f} steps/s (2,562 + 252 vertices, one thread); cost taken "
             f"proportional to N_v, plus mesh relaxation (64 s biconcave, 105 s prolate at 2,562); "
             f"{cores} cores", "",
             "| figure | jobs | steps (sum) | core-hours |", "|---|---|---|---|"]
    total_s = 0.0
    for name in names:
        e = entries[name]
        if "reuse" in e:
            lines.append(f"| {name} | (from {e['reuse'][0]}) | 0 | 0 |")
            continue
        secs, nst, nj = 0.0, 0, 0
        for f in e["files"]:
            sf = quick_sweep(f, e, Path("/tmp") / f"vwsim_est_{os.getpid()}" / name) if quick else f
            for p in points(sf):
                steps = int(p.get("run.steps", round(p.get("run.t_end", 100.0) / p.get("run.dt", RunConfig.dt))))
                nv = int(p.get("vesicle.vertices", 2562))
                secs += steps * (nv / 2562.0) / rate
                secs += RELAX_S.get(p.get("vesicle.shape", "sphere"), 0.0) * nv / 2562.0
                nst += steps
                nj += 1
        total_s += secs
        lines.append(f"| {name} | {nj} | {nst:,} | {secs / 3600:.2f} |")
    lines.append(f"| **total** | | | **{total_s / 3600:.2f}** |")
    lines += ["", f"wall time on {cores} cores (perfect packing): {total_s / cores / 3600:.2f} h"]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="reduced set (coarse meshes, short runs)")
    ap.add_argument("--only", default="", help="comma-separated figures (default: all); see --list")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="local worker processes")
    ap.add_argument("--slurm", action="store_true", help="write Slurm job arrays instead of running here")
    ap.add_argument("--submit", action="store_true", help="with --slurm: submit them with sbatch")
    ap.add_argument("-o", "--out", default="runs/paper", help="output root (default runs/paper)")
    ap.add_argument("--analyze-only", action="store_true", help="only tables, plots and summary")
    ap.add_argument("--dry-run", action="store_true", help="show the jobs (vwsim sweep --dry-run)")
    ap.add_argument("--estimate", action="store_true", help="time 300 steps at 2,562 vertices, print the cost")
    ap.add_argument("--rate", type=float, default=None, help="with --estimate: steps/s instead of measuring")
    ap.add_argument("--list", action="store_true", help="list the figures and exit")
    ap.add_argument("--steps", type=int, default=None,
                    help="with --quick: every job's run.steps (a smoke test of the plumbing)")
    args = ap.parse_args(argv)

    os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    entries = figure_entries()
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(entries)
    unknown = [n for n in names if n not in entries]
    if unknown:
        print(f"error: --only: unknown figure(s) {', '.join(unknown)}; known: {', '.join(entries)}",
              file=sys.stderr)
        return 2
    out = (ROOT / args.out) if not Path(args.out).is_absolute() else Path(args.out)

    if args.list:
        for n in names:
            e = entries[n]
            src = f"reuses {e['reuse'][0]}" if "reuse" in e else \
                ", ".join(str(f.relative_to(ROOT)) for f in e["files"])
            print(f"{n:10s} {e['title']}  [{src}]")
        return 0
    if args.steps is not None and not args.quick:
        print("error: --steps only applies with --quick", file=sys.stderr)
        return 2
    if args.estimate:
        rate = args.rate or measure_rate()
        print(estimate(entries, names, out, args.quick, rate, max(1, args.jobs)))
        return 0

    folders: dict[str, list[Path]] = {}
    status = 0
    for n in names:
        e = entries[n]
        if "reuse" in e:
            continue
        folders[n] = []
        for f in e["files"]:
            sweep_file, folder = sweep_target(f, e, out, n, args.quick, args.steps)
            folders[n].append(folder)
            if args.analyze_only:
                continue
            cmd = ["sweep", str(sweep_file), "-o", str(folder)]
            if args.dry_run:
                cmd.append("--dry-run")
            elif args.slurm:
                cmd += ["--slurm"] + (["--submit"] if args.submit else [])
            else:
                cmd += ["--jobs", str(args.jobs)]
            t0 = time.time()
            rc = vwsim(*cmd, check=False).returncode
            if rc not in (0, 1):
                print(f"error: sweep {sweep_file} exited {rc}", file=sys.stderr)
                return rc
            status = status or rc
            if not args.dry_run and not args.slurm:
                print(f"{n}: sweep {folder} done in {time.time() - t0:.0f} s (exit {rc})", file=sys.stderr)
    if args.dry_run or (args.slurm and not args.analyze_only):
        return 0

    sections = []
    for n in names:
        e = entries[n]
        if "reuse" in e:
            src = e["reuse"][0]
            fl = folders.get(src) or [out / src]
            dest = out / n
        else:
            fl = folders.get(n, [out / n])
            dest = out / n
        rows = analyze(n, e, fl, dest)
        sections.append(summary_section(n, e, rows, dest, out))
    mode = "quick set, --quick" if args.quick else "full set"
    text = (f"# Reproduction of the paper: headline numbers ({mode})\n\n"
            f"Written by `scripts/reproduce.py {' '.join(argv if argv is not None else sys.argv[1:])}` on "
            f"{time.strftime('%Y-%m-%d %H:%M')}. Units: simulation units (tau, vesicle radius). "
            f"chi = wrapping fraction; state: unwrapped < 0.1 <= partial < 0.9 <= full.\n\n"
            + "\n".join(sections))
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.md").write_text(text)
    print(f"wrote {out / 'summary.md'}", file=sys.stderr)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
