"""Forces at the contact line of a finished run: why the wrapping stalls.

    python scripts/contact_line.py RUN_DIR [--band 1.5]

Loads RUN_DIR/checkpoint.h5, recomputes every force and prints, for the vertices bound to
the particle (d < band * rho) and for the next ring (their unbound neighbours): the distance
of the next ring from the particle surface, and the median normal component (towards the
particle) of the membrane force and of the adhesion force on it. docs/adhesion.md uses it.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vwsim.config import load_case
from vwsim.dynamics.simulation import Simulation
from vwsim.io.checkpoint import read_checkpoint


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--band", type=float, default=1.5, help="bound: d < band * rho (default 1.5)")
    args = ap.parse_args()
    case = load_case(args.run / "case.toml")
    sim = Simulation.from_checkpoint(case, *read_checkpoint(args.run / "checkpoint.h5"))
    sim.compute_forces()
    x, d, closest = sim.x, sim.distance.copy(), sim.closest.copy()
    membrane = np.zeros_like(x)
    sim.membrane.add_forces(x, sim.topology, membrane)
    adhesion = sim.forces - membrane
    edges = sim.topology.edges
    bound = d < args.band * case.adhesion.rho
    touches = np.zeros(len(x), dtype=bool)
    for a, b in edges:
        if bound[a] != bound[b]:
            touches[a if not bound[a] else b] = True
    ring = np.flatnonzero(touches)
    if len(ring) == 0:
        raise SystemExit("no contact line: nothing bound, or everything")
    # the unit normal towards the particle: from the vertex to its closest particle point
    # (the next ring is inside the cutoff; a vertex beyond it has no closest point)
    ring = ring[np.isfinite(d[ring])]
    towards = closest[ring] - x[ring]
    towards /= np.linalg.norm(towards, axis=1, keepdims=True)
    lengths = np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1)
    print(f"{args.run}: step {sim.step_count}, chi = {sim.chi:.4f}, {int(bound.sum())} bound vertices "
          f"(d < {args.band:g} rho), {len(ring)} in the next ring, mean edge {lengths.mean():.4f}")
    print(f"next ring distance from the particle: min {d[ring].min():.4f}, median {np.median(d[ring]):.4f}, "
          f"max {d[ring].max():.4f}")
    print(f"median force towards the particle on the next ring: membrane {np.median((membrane[ring] * towards).sum(1)):+.2e}, "  # noqa: E501 (one report line)
          f"adhesion {np.median((adhesion[ring] * towards).sum(1)):+.2e}")


if __name__ == "__main__":
    main()
