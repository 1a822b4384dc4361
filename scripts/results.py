#!/usr/bin/env python3
"""Compact full-size results in docs/results/, and the paper's claims judged from them.

    python scripts/results.py collect [--runs ~/vwsim-runs/paper] [--only fig6,fig5_s2]
    python scripts/results.py verdicts      # docs/results/verdicts.md and docs/validation.md's table
    python scripts/results.py rates         # simulated time per wall second of each collected job
    python scripts/results.py s1            # Fig. S1: E_bend / (8 pi kappa_b) against chi, figS1/ebend_vs_chi.png

``collect`` copies each finished job of <runs>/<figure>/ (a sweep folder of `vwsim sweep
configs/paper/<figure>.toml`) into docs/results/<figure>/<job>/: its resolved case.toml,
summary.json, observables.csv thinned to one row per THIN_EVERY time units (plus the last
row; the rows kept are exact) and snapshot.png of its last frame. A job still running or
interrupted is left out; an unstable one is collected (its summary says so).

``verdicts`` reads only docs/results/ and writes the verdict of every claim of issue 17 with
our numbers beside the paper's claim, by the criteria in CLAIMS below. A claim with no
collected job reads "not run".
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
VALIDATION = ROOT / "docs" / "validation.md"
BEGIN = "<!-- results.py verdicts: begin (generated from docs/results/; do not edit) -->"
END = "<!-- results.py verdicts: end -->"
THIN_EVERY = 5.0
FINISHED = ("completed", "unstable")

# Criteria (stated in docs/validation.md with the table):
DEEP_COVERAGE = 0.9       # "deep-wrapped, neck open": below the engulfed threshold, above this
REORIENTED_RAD = 0.5      # Fig. 5: "reoriented" = rotation angle from the start above this
KEPT_POSE_RAD = 0.3       # Fig. 5: "keeps its corner pose" = rotation angle below this
CHI_NEAR = 0.1            # Fig. 5: "reaches chi ~ X" = within this of X
SUNK_CHI = 0.5            # Fig. 8a: "sinks into the dimple" = chi above this, the centre lower than at t = 0
NP_CONVERGED = 0.02       # Fig. S3a: chi(t) within this of the N_p = 702 run's at every shared time from t = 50


# ---------------------------------------------------------------------------------------------
# collect


def thin_rows(rows: list[list[str]], every: float) -> list[list[str]]:
    """The header, every row whose time is a multiple of ``every`` (to 1e-9), and the last row."""
    header, body = rows[0], [r for r in rows[1:] if r]
    ti = header.index("time")
    keep = [r for r in body if abs(float(r[ti]) / every - round(float(r[ti]) / every)) < 1e-9]
    if body and (not keep or keep[-1] is not body[-1]):
        keep.append(body[-1])
    return [header] + keep


def collect_job(job: Path, dest: Path) -> bool:
    """Copy one finished job's compact results to ``dest``; False if it is not finished."""
    from vwsim.analysis.plots import plot_snapshots
    from vwsim.analysis.tables import read_run

    try:
        summary = json.loads((job / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    if summary.get("status") not in FINISHED:
        return False
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("case.toml", "summary.json"):
        shutil.copyfile(job / name, dest / name)
    with open(job / "observables.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    with open(dest / "observables.csv", "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(thin_rows(rows, THIN_EVERY))
    run = read_run(job)
    t_last = float(summary["final"]["time"])
    plot_snapshots(run, "sim", dest / "snapshot.png", times=[t_last])
    return True


def collect(runs: Path, only: list[str], suffix: str = "") -> int:
    """Collect every finished job of the sweep folders under ``runs`` into
    docs/results/<figure><suffix>/ (a suffix keeps a side set, such as another dt, out of the
    verdicts, which read the figure names)."""
    n = 0
    for fig in sorted(p for p in runs.iterdir() if p.is_dir()):
        if only and fig.name not in only:
            continue
        for job in sorted(p for p in fig.iterdir() if (p / "case.toml").is_file()):
            if collect_job(job, RESULTS / f"{fig.name}{suffix}" / job.name):
                n += 1
                print(f"collected {fig.name}{suffix}/{job.name}")
    return n


# ---------------------------------------------------------------------------------------------
# verdicts


@dataclass
class Job:
    figure: str
    name: str
    case: dict
    summary: dict

    def get(self, dotted: str, default=None):
        sec, key = dotted.split(".")
        return self.case.get(sec, {}).get(key, default)

    @property
    def final(self) -> dict:
        return self.summary.get("final", {})

    @property
    def engulfed(self) -> bool:
        return bool(self.final.get("engulfed", 0))

    @property
    def deep(self) -> bool:
        """Deep-wrapped with the neck still open: DEEP_COVERAGE <= coverage, not engulfed."""
        return not self.engulfed and self.final.get("coverage", 0.0) >= DEEP_COVERAGE

    def describe(self) -> str:
        f = self.final
        how = self.summary.get("stopped", "")
        end = ("engulfed" if how.startswith("engulfed") else "settled" if how.startswith("settled")
               else self.summary.get("status", "?") if self.summary.get("status") != "completed" else "t_max")
        return (f"chi {f.get('wrapping_fraction', math.nan):.2f}, cov {f.get('coverage', math.nan):.2f}, "
                f"rot {f.get('rotation_angle', math.nan):.2f} rad, t {f.get('time', math.nan):.0f} ({end})")


def load_jobs() -> list[Job]:
    import tomllib

    jobs = []
    for s in sorted(RESULTS.glob("*/*/summary.json")):
        case = tomllib.loads((s.parent / "case.toml").read_text())
        jobs.append(Job(s.parent.parent.name, s.parent.name, case, json.loads(s.read_text())))
    return jobs


def select(jobs, figure: str, **where) -> list[Job]:
    out = []
    for j in jobs:
        if j.figure != figure:
            continue
        if all(j.get(k.replace("__", "."), None) == v for k, v in where.items()):
            out.append(j)
    return out


@dataclass
class Claim:
    label: str
    paper: str
    pick: Callable[[list[Job]], list[tuple[Job, bool | str]]]  # (job, True / "near" / False)
    expected: int  # jobs the claim needs


def _each(figure, want: Callable[[Job], bool], **where):
    return lambda jobs: [(j, want(j)) for j in select(jobs, figure, **where)]


def _union(*picks):
    return lambda jobs: [x for p in picks for x in p(jobs)]


def _u(figure, u_values, want, **where):
    return _union(*[_each(figure, want, adhesion__u_mod=float(u), **where) for u in u_values])


def _engulfed(j):
    """True if engulfed; "near" if deep-wrapped with the neck open (counts as partly)."""
    return True if j.engulfed else ("near" if j.deep else False)


def _not_engulfed(j):
    return not j.engulfed



def _sinks(j):
    """The particle's centre ends below where it started (z; the dimple is at the north pole)
    and chi > SUNK_CHI."""
    with open(RESULTS / j.figure / j.name / "observables.csv", newline="") as fh:
        z0 = float(next(csv.DictReader(fh))["particle_z"])
    return j.final.get("particle_z", math.inf) < z0 and j.final.get("wrapping_fraction", 0.0) > SUNK_CHI


def _chi_by_time(j) -> dict[float, float]:
    with open(RESULTS / j.figure / j.name / "observables.csv", newline="") as fh:
        return {float(r["time"]): float(r["wrapping_fraction"]) for r in csv.DictReader(fh)}


def _s3_np(jobs):
    """Fig. S3a: each N_p job of figS3_np against the N_p = 702 run of the same case (Fig. 5's
    1e-4 Newtonian job): converged if |chi - chi_702| <= NP_CONVERGED at every shared logged
    time from t = 50 (the start's transient excluded)."""
    ref = select(jobs, "fig5_s2", particle__mass_ratio=1e-4, particle__rotation="newton")
    if not ref:
        return []
    chi_ref = _chi_by_time(ref[0])
    out = []
    for j in select(jobs, "figS3_np"):
        chi = _chi_by_time(j)
        shared = [t for t in chi if t >= 50.0 and t in chi_ref]
        out.append((j, bool(shared) and max(abs(chi[t] - chi_ref[t]) for t in shared) <= NP_CONVERGED))
    return out


def _fig5(mass, reorients, chi, rotation):
    def want(j):
        rot, c = j.final.get("rotation_angle", math.nan), j.final.get("wrapping_fraction", math.nan)
        pose = rot > REORIENTED_RAD if reorients else rot < KEPT_POSE_RAD
        return pose and abs(c - chi) <= CHI_NEAR
    return _each("fig5_s2", want, particle__mass_ratio=mass, particle__rotation=rotation)


CLAIMS = [
    Claim("Fig. 6: side-wise rod fully wrapped at u_mod 6, 8, 10", "engulfed",
          _u("fig6", (6, 8, 10), _engulfed, particle__shape="rod", particle__orientation="side"), 3),
    Claim("Fig. 6: tip-wise rod fully wrapped at u_mod 8, 10", "engulfed",
          _u("fig6", (8, 10), _engulfed, particle__shape="rod", particle__orientation="tip"), 2),
    Claim("Fig. 6: corner cube fully wrapped at u_mod 8, 10", "engulfed",
          _u("fig6", (8, 10), _engulfed, particle__shape="cube"), 2),
    Claim("Fig. 6: tip-wise rod not fully wrapped at u_mod 6", "partial",
          _u("fig6", (6,), _not_engulfed, particle__shape="rod", particle__orientation="tip"), 1),
    Claim("Fig. 6: every particle partial at u_mod 2", "partial",
          _u("fig6", (2,), _not_engulfed), 3),
    Claim("Fig. 7: cube at the waist fully wrapped at u_mod 6, 8, 10", "engulfed",
          _u("fig7_s6", (6, 8, 10), _engulfed, particle__site="waist"), 3),
    Claim("Fig. 7: cube at the pole partial at u_mod 6, 8", "partial",
          _u("fig7_s6", (6, 8), _not_engulfed, particle__site="north_pole"), 2),
    Claim("Fig. 7: cube at the pole fully wrapped at u_mod 10", "engulfed",
          _u("fig7_s6", (10,), _engulfed, particle__site="north_pole"), 1),
] + [
    Claim(f"Fig. 5 ({rot}): m_p/m_v {m:g} {'reorients' if re else 'keeps its corner pose'}, chi ~ {chi:g}",
          f"{'reoriented' if re else 'corner pose'}, chi ~ {chi:g} at t ~ 1000",
          _fig5(m, re, chi, rot), 1)
    for rot in ("newton", "paper_eq12") for m, re, chi in ((1e-4, True, 0.8), (5e-4, True, 0.8), (1e-3, False, 0.55))
] + [
    Claim("Fig. S3a: chi(t) converges in N_p (252, 2802 against 702) at N_v 10,242", "converges",
          _s3_np, 2),
    Claim("Fig. 8a: the rim-first bowl sinks into the dimple", "sinks in",
          _each("fig8", _sinks, particle__shape="bowl", particle__orientation="rim"), 1),
    Claim("Fig. 8c: tetrahedron engulfed at u_mod 10", "engulfed",
          _each("fig8", _engulfed, particle__shape="tetrahedron"), 1),
    Claim("Fig. 8b: the bowl's rim stays unwrapped (concave face on the waist)", "partial",
          _each("fig8", _not_engulfed, particle__shape="bowl", particle__orientation="concave"), 1),
    Claim("Fig. 6, paper model: side-wise rod fully wrapped at u_mod 6, 10", "engulfed",
          _u("fig6_paper_model", (6, 10), _engulfed, particle__orientation="side"), 2),
    Claim("Fig. 6, paper model: tip-wise rod engulfed at u_mod 10, not at 6", "engulfed at 10 only",
          _union(_u("fig6_paper_model", (10,), _engulfed, particle__orientation="tip"),
                 _u("fig6_paper_model", (6,), _not_engulfed, particle__orientation="tip")), 2),
    Claim("Fig. 6, paper model: rods partial at u_mod 2", "partial",
          _u("fig6_paper_model", (2,), _not_engulfed), 2),
    # the same model with Langevin noise at the paper's temperature (configs/diagnostics/thermal/fig6_thermal.toml)
    Claim("Fig. 6 with noise (kT = kappa_b / 20): side-wise rod fully wrapped at u_mod 6", "engulfed",
          _u("fig6_thermal", (6,), _engulfed, particle__shape="rod", particle__orientation="side"), 1),
    Claim("Fig. 6 with noise: tip-wise rod and corner cube fully wrapped at u_mod 8", "engulfed",
          _union(_u("fig6_thermal", (8,), _engulfed, particle__shape="rod", particle__orientation="tip"),
                 _u("fig6_thermal", (8,), _engulfed, particle__shape="cube")), 2),
    Claim("Fig. 6 with noise: tip-wise rod not fully wrapped at u_mod 6", "partial",
          _u("fig6_thermal", (6,), _not_engulfed, particle__shape="rod", particle__orientation="tip"), 1),
]


def verdict(results: list[tuple[Job, bool | str]], expected: int) -> str:
    """reproduced: every job shows the claim; partly: some do, or come near (deep-wrapped
    with the neck open where the claim is full wrapping); not reproduced: none does."""
    if not results:
        return "not run"
    ok = sum(r is True for _, r in results)
    near = sum(r == "near" for _, r in results)
    missing = expected - len(results)
    ran = f"; {len(results)} of {expected} run" if missing > 0 else ""
    if ok == len(results) and missing <= 0:
        return "reproduced"
    if ok == 0 and near == 0:
        return "not reproduced" + (f" ({len(results)} of {expected} run)" if missing > 0 else "")
    return f"partly ({ok} of {expected}" + (f", {near} deep-wrapped with the neck open" if near else "") + ran + ")"


def verdict_table(jobs: list[Job]) -> str:
    lines = ["| claim | paper | verdict | our runs (final row) |", "|---|---|---|---|"]
    for c in CLAIMS:
        res = c.pick(jobs)
        mark = {True: "yes", "near": "near", False: "no"}
        ours = "<br>".join(f"{mark[ok]}: `{j.figure}/{j.name}` {j.describe()}" for j, ok in res) or "-"
        lines.append(f"| {c.label} | {c.paper} | **{verdict(res, c.expected)}** | {ours} |")
    return "\n".join(lines) + "\n"


def write_verdicts() -> str:
    table = verdict_table(load_jobs())
    (RESULTS / "verdicts.md").write_text(
        "# Verdicts of the paper's claims from the full-size results\n\n"
        "Generated by `python scripts/results.py verdicts` from docs/results/; criteria in "
        "docs/validation.md, \"Full-size results\".\n\n" + table)
    text = VALIDATION.read_text()
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        VALIDATION.write_text(head + BEGIN + "\n" + table + END + tail)
    return table


def rates_table(jobs: list[Job]) -> str:
    """Each job's simulated time per wall second (summary.json: steps per second x dt) and
    threads, and per figure the wall time of its jobs added up (one core each)."""
    lines = ["| job | threads | steps/s | tau per wall s | t end | wall [min] |", "|---|---|---|---|---|---|"]
    totals: dict[str, float] = {}
    for j in jobs:
        sps, dt = j.summary.get("steps_per_second", math.nan), j.get("run.dt", math.nan)
        wall = j.summary.get("wall_seconds", math.nan)
        totals[j.figure] = totals.get(j.figure, 0.0) + wall
        lines.append(f"| `{j.figure}/{j.name}` | {j.summary.get('threads', '?')} | {sps:.0f} | {sps * dt:.2f} | "
                     f"{j.final.get('time', math.nan):.0f} | {wall / 60:.1f} |")
    lines += ["", "| figure | jobs collected | core-hours |", "|---|---|---|"]
    for fig, wall in totals.items():
        lines.append(f"| {fig} | {sum(j.figure == fig for j in jobs)} | {wall / 3600:.2f} |")
    return "\n".join(lines) + "\n"


def plot_s1() -> Path | None:
    """E_bend / (8 pi kappa_b) against chi along each collected Fig. S1 trajectory."""
    import tomllib

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vwsim.io.observables import read_observables

    folders = sorted(p.parent for p in (RESULTS / "figS1").glob("*/summary.json"))
    if not folders:
        return None
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for f in folders:
        o = read_observables(f / "observables.csv")
        kappa = tomllib.loads((f / "case.toml").read_text())["vesicle"]["kappa_b"]
        ax.plot(o["wrapping_fraction"], o["energy_bending"] / (8 * math.pi * kappa), ".-", ms=3, label=f.name)
    ax.set_xlabel("wrapping fraction chi")
    ax.set_ylabel("E_bend / (8 pi kappa_b)")
    ax.set_title("Fig. S1 at 10,242 / 702 (every t = 5)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    out = RESULTS / "figS1" / "ebend_vs_chi.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect", help="copy finished jobs' compact results into docs/results/")
    c.add_argument("--runs", type=Path, default=Path("~/vwsim-runs/paper").expanduser())
    c.add_argument("--only", default="", help="comma-separated figures (sweep folder names)")
    c.add_argument("--suffix", default="", help="appended to each figure's folder name in docs/results")
    sub.add_parser("verdicts", help="write docs/results/verdicts.md and docs/validation.md's table")
    sub.add_parser("rates", help="simulated time per wall second of each collected job")
    sub.add_parser("s1", help="Fig. S1: E_bend / (8 pi kappa_b) against chi (figS1/ebend_vs_chi.png)")
    args = ap.parse_args(argv)
    if args.cmd == "collect":
        only = [s for s in args.only.split(",") if s]
        print(f"{collect(args.runs, only, args.suffix)} jobs collected into {RESULTS}")
    elif args.cmd == "rates":
        print(rates_table(load_jobs()), end="")
    elif args.cmd == "s1":
        print(plot_s1() or "no figS1 jobs collected")
    else:
        print(write_verdicts(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
