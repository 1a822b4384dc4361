"""A thermal run's mesh statistics every t = 5, for comparing upkeep settings; or their cost.

    python scripts/thermal_probe.py CASE.toml T_END [section.key=VALUE ...]
    python scripts/thermal_probe.py CASE.toml --cost [section.key=VALUE ...]

The first form runs CASE (with the overrides, values in JSON/TOML scalar syntax) to T_END in
memory, no run folder, and prints chi, coverage, the smallest angle, the largest and rms
local area change, inverted faces and accepted flips every t = 5, then the worst values
after t = 5 and the accepted flips per time unit (docs/mesh_upkeep.md, "Thermal upkeep").
``--cost`` instead times, in thread CPU time (best of 10, after 5,000 steps), one Metropolis
pass over every edge and over a fifth of them, the adhesion terms the pass needs, one force
evaluation and one noise draw.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np

from vwsim.assemble import build_case_meshes
from vwsim.config import load_case
from vwsim.dynamics.mc_flips import adhesion_flip_terms, mc_flip_topology
from vwsim.dynamics.simulation import Simulation


def _overrides(args):
    out = []
    for kv in args:
        key, _, value = kv.partition("=")
        out.append((key, json.loads(value)))
    return out


def probe(sim: Simulation, t_end: float) -> None:
    worst = [90.0, 0.0, 0]
    flips = 0
    every = int(round(5.0 / sim.dt))
    t0 = time.time()
    while sim.time < t_end - 1e-9:
        sim.advance(every)
        o = sim.observables()
        flips += o["edge_flips"]
        if sim.time > 5:
            worst = [min(worst[0], o["min_angle_deg"]), max(worst[1], o["max_local_area_change"]),
                     max(worst[2], o["inverted_faces"])]
        print(f"t {sim.time:.0f} chi {o['wrapping_fraction']:.3f} cov {o['coverage']:.3f} "
              f"angle {o['min_angle_deg']:.1f} dA {o['max_local_area_change']:.3f} rms {o['local_area_rms']:.4f} "
              f"inverted {o['inverted_faces']} flips {o['edge_flips']}", flush=True)
    print(f"worst after t = 5: angle {worst[0]:.1f} deg, dA {worst[1]:.3f}, inverted {worst[2]}; "
          f"flips per tau {flips / sim.time:.0f}; wall {time.time() - t0:.0f} s")


def cost(sim: Simulation) -> None:
    sim.advance(5000)

    def best(f, n=10):
        ts = []
        for _ in range(n):
            t = time.thread_time()
            f()
            ts.append(time.thread_time() - t)
        return 1e3 * min(ts)

    rng = np.random.default_rng(0)
    adh = adhesion_flip_terms(sim.adhesion, sim.x, sim.topology, sim.c[0], sim.q)
    for name, f in (
            ("MC pass, every edge", lambda: mc_flip_topology(sim.x, sim.topology, sim.membrane, sim.kT, rng,
                                                             fraction=1.0, **adh)),
            ("MC pass, a fifth", lambda: mc_flip_topology(sim.x, sim.topology, sim.membrane, sim.kT, rng,
                                                          fraction=0.2, **adh)),
            ("adhesion flip terms", lambda: adhesion_flip_terms(sim.adhesion, sim.x, sim.topology, sim.c[0], sim.q)),
            ("forces", sim.compute_forces),
            ("noise draw", lambda: sim.rng.standard_normal(sim.x.shape))):
        print(f"{name:22s} {best(f):7.2f} ms")


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2:
        print(__doc__)
        return 2
    do_cost = args[1] == "--cost"
    case = load_case(args[0], overrides=_overrides(args[2:]))
    if case.thermal.kT <= 0:
        print("error: thermal.kT: expected > 0 for a thermal probe", file=sys.stderr)
        return 2
    sim = Simulation.from_case(case, build_case_meshes(case))
    if do_cost:
        cost(sim)
    else:
        probe(sim, float(args[1]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
