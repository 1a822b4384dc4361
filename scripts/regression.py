"""Fixed-seed regression: the same case on another commit and on this tree, observables compared.

Usage:

    .venv/bin/python scripts/regression.py --base 562b637            # the default small case
    .venv/bin/python scripts/regression.py --base HEAD~3 --case configs/quickstart.toml --steps 3000

Checks out ``--base`` into a temporary git worktree, runs the case there and here (each with
an empty mesh cache of its own, so neither reads meshes the other built) and prints, for
every numeric column of observables.csv, the largest difference over the rows. Exit status
1 if a value differs by more than ``--tol`` relative (default 1e-12, issue 8's bound for a
speed-up that must not change results) and ``--atol`` absolute (1e-13, for columns that are
zero up to round-off, such as a centred particle's x). Run it before committing a change that is meant to be exact.
"""
import argparse
import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

DEFAULT_CASE = """
[run]
name = "regression"
steps = {steps}
dt = 0.002
log_every = 250
frame_every = 0
checkpoint_every = 0
[vesicle]
shape = "sphere"
vertices = 642
[particle]
shape = "cube"
vertices = 252
mass_ratio = 1e-3
site = "north_pole"
gap = 0.005
[adhesion]
u_mod = 6.0
rho = 0.05
"""

RUN = "import sys; from vwsim.run import run_case; run_case(sys.argv[1], sys.argv[2], steps=int(sys.argv[3]))"


def run(tree: Path, case: Path, out: Path, cache: Path, steps: int) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(tree), "VWSIM_CACHE": str(cache)}
    subprocess.run([sys.executable, "-c", RUN, str(case), str(out), str(steps)], cwd=tree, env=env, check=True)
    with open(out / "observables.csv") as fh:
        return list(csv.DictReader(fh))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the commit to compare with")
    parser.add_argument("--case", type=Path, help="a case file (default: a 642-vertex vesicle and a cube)")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--tol", type=float, default=1e-12, help="relative tolerance")
    parser.add_argument("--atol", type=float, default=1e-13, help="absolute tolerance, for columns near zero")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="vwsim-regression-") as tmp:
        tmp = Path(tmp)
        case = args.case.resolve() if args.case else tmp / "case.toml"
        if not args.case:
            case.write_text(DEFAULT_CASE.format(steps=args.steps))
        base = tmp / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.base], cwd=ROOT, check=True)
        try:
            old = run(base, case, tmp / "out_base", tmp / "cache_base", args.steps)
            new = run(ROOT, case, tmp / "out_here", tmp / "cache_here", args.steps)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False)
    if len(old) != len(new):
        print(f"different row counts: {len(old)} (base) and {len(new)} (here)")
        return 1
    worst = {}  # column -> (relative, absolute) of the row with the largest excess
    for a, b in zip(old, new):
        for key in a.keys() & b.keys():
            try:
                x, y = float(a[key]), float(b[key])
            except ValueError:
                continue
            diff = 0.0 if (x == y or (x != x and y != y)) else abs(x - y)
            rel = diff / max(abs(x), abs(y)) if diff else 0.0
            # a column that is zero up to round-off (a centred particle's x) has no relative scale
            excess = min(rel / args.tol, diff / args.atol)
            if key not in worst or excess > worst[key][2]:
                worst[key] = (rel, diff, excess)
    for key in sorted(worst, key=lambda k: worst[k][2], reverse=True):
        rel, diff, _ = worst[key]
        print(f"{key:32s} relative {rel:.2e}  absolute {diff:.2e}")
    bad = [k for k, w in worst.items() if w[2] > 1.0]
    print(f"{len(old)} rows, {len(worst)} columns: "
          + (f"{len(bad)} differ by more than {args.tol:g} relative and {args.atol:g} absolute: {', '.join(bad)}"
             if bad else f"all within {args.tol:g} relative or {args.atol:g} absolute"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
