"""Time the whole step (Simulation.advance) of make bench's case, quickly, on idle or shared cores.

Usage:

    .venv/bin/python scripts/bench_step.py                       # 2 threads, 10,242 / 702 cube
    .venv/bin/python scripts/bench_step.py --threads 1 --busy    # with one CPU-bound process beside it
    OMP_WAIT_POLICY=PASSIVE .venv/bin/python scripts/bench_step.py
    .venv/bin/python scripts/bench_step.py --segments             # each call of the step timed in place

The case is scripts/bench.py's (spherical vesicle, superellipsoid cube face-down, every
default); after 300 steps it times advance() over one flip interval per call with make
bench's own timer (``perf.timing.time_calls`` on ``perf.timing.advance_fn``: ``--blocks`` blocks, the
median and range of the blocks' medians, ms per step). No output writers: make bench's
"advance alone" row. For the comparisons of wait policies and kernel variants that take too
long under make bench.

``--segments`` instead runs a copy of ``Simulation.advance``'s loop (kT = 0, the bench case) with
a timer around each call, and times the vertex update a second time right after the first
(``kick_open`` on hot caches, with zero step so the state does not move): what each part costs
inside the step, where it runs after the others, against the same call on caches it has just
filled (docs/performance_notes.md, "The step call by call").
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import vwsim._numba  # noqa: E402,F401  (sets the OpenMP wait defaults before numba starts its threads)
import numba  # noqa: E402

from perf.cases import bench_case  # noqa: E402
from perf.timing import advance_fn, time_calls  # noqa: E402
from vwsim.dynamics.simulation import Simulation  # noqa: E402
from vwsim.assemble import build_case_meshes  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--vertices", type=int, default=10242)
    parser.add_argument("--particle-vertices", type=int, default=702)
    parser.add_argument("--blocks", type=int, default=9)
    parser.add_argument("--busy", action="store_true", help="run one spinning process beside the run")
    parser.add_argument("--segments", action="store_true", help="time each call inside the step instead")
    parser.add_argument("--steps", type=int, default=4000, help="steps timed by --segments")
    args = parser.parse_args()

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    case = bench_case(args.vertices, args.particle_vertices)
    sim = Simulation.from_case(case, build_case_meshes(case))
    sim.advance(300)
    if args.segments:
        segments(sim, args.steps)
        return
    fn, per_call = advance_fn(sim)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy else None
    try:
        stat = time_calls(fn, blocks=args.blocks, per_call=per_call)
    finally:
        if busy is not None:
            busy.kill()
    waits = ", ".join(f"{k}={os.environ.get(k)}" for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME"))
    print(f"{args.vertices} / {args.particle_vertices}, {numba.get_num_threads()} thread(s), {waits}, "
          f"busy neighbour: {bool(busy)}: {stat.fmt()} ms/step (median [range] of block medians)")


def segments(sim, n_steps: int) -> None:
    """Simulation.advance's loop for kT = 0 (its calls in its order), each call timed."""
    import math
    import time

    import numpy as np

    from vwsim.dynamics.integrators import kick_open, particle_close, particle_open
    from vwsim.dynamics.simulation import NO_CSR, NO_NOISE

    if sim.kT > 0 or sim.adhesion is None:
        raise SystemExit("--segments mirrors the bench case only (kT = 0, with adhesion)")
    par = sim.case.particle
    h, inv_m, inv_mp = 0.5 * sim.dt, 1.0 / sim.m, 1.0 / sim.mp
    x, v, F, a = sim.x, sim.v, sim.forces, sim.adhesion
    work = np.empty(2)
    names = ("particle_open", "flips (amortised)", "membrane kernel", "adhesion pass", "adhesion results",
             "energy check", "particle_close", "kick_open", "(kick_open again, hot)")
    T = dict.fromkeys(names, 0.0)
    pc = time.perf_counter
    start = pc()
    for _ in range(n_steps):
        t0 = pc()
        particle_open(sim.c, sim.vc, sim.force_p, inv_mp, sim.q, sim.Lb, sim.torque_p, sim.inertia, h, sim.decay_p,
                      sim.sigma_p, NO_NOISE, sim.decay_r, sim.sigma_r, NO_NOISE[0], par.translates, par.rotates)
        sim.step_count += 1
        t1 = pc()
        if sim.step_count % sim.case.membrane.flip_every == 0:
            sim.flip_edges()
        t2 = pc()
        e_mem = sim.membrane.add_forces(x, sim.topology, F, overwrite=True)
        t3 = pc()
        t = sim.topology  # the arguments of Simulation.compute_forces
        nb = (t.vn_ptr, t.vn_idx) if a.quadrature == "edge_midpoints" else (NO_CSR, NO_CSR)
        res = a.energy_forces_unchecked(x, t.faces, NO_CSR, NO_CSR, *nb, sim.c[0], sim.q, F, sim.distance, sim.closest)
        t4 = pc()
        sim.force_p = np.asarray(res.force_on_particle, dtype=np.float64).reshape(1, 3)
        sim.torque_p = np.asarray(res.torque_on_particle, dtype=np.float64)
        t5 = pc()
        math.isfinite(e_mem.total + res.energy + res.energy_umbrella)
        t6 = pc()
        particle_close(sim.vc, sim.force_p, inv_mp, sim.q, sim.Lb, sim.torque_p, h, par.translates, par.rotates)
        t7 = pc()
        kick_open(x, v, F, inv_m, h, sim.decay_v, sim.sigma_v, v, work)
        t8 = pc()
        kick_open(x, v, F, 0.0, 0.0, 1.0, 0.0, v, work)  # zero step: x, v unchanged
        t9 = pc()
        for name, dt in zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t7 - t6, t8 - t7, t9 - t8)):
            T[name] += dt
    total = pc() - start - T["(kick_open again, hot)"]
    import numba
    print(f"{sim.n_vertices} / {sim.n_particle_vertices}, {numba.get_num_threads()} thread(s), {n_steps} steps, "
          "ms per step inside the step:")
    for name in names:
        print(f"  {name:24s} {1e3 * T[name] / n_steps:8.4f}")
    print(f"  {'step (without the extra call)':24s} {1e3 * total / n_steps:8.4f}")


if __name__ == "__main__":
    main()
