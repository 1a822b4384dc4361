"""Time energy + forces of the membrane terms (the fused membrane kernel) on icospheres, 1 and 2 threads.

Usage:

    .venv/bin/python scripts/bench_membrane.py
    .venv/bin/python scripts/bench_membrane.py --threads 1     # one thread count only

Calls ``vwsim.physics.membrane_kernel.membrane_kernel`` as the run loop does
(``MembraneModel.add_forces``: preallocated scratch, forces added into a preallocated array)
on 10,242- and 40,962-vertex icospheres with slightly jittered vertices, renumbered for locality
as every run's vesicle is (vwsim.geometry.ordering.locality_order), for bending alone
(every other modulus zero) and for all five terms (bending, global area, volume, local area
with the Voronoi vertex area, tethers). The kernel is parallel (a ``prange`` over 2 fixed
chunks; the result does not depend on the thread count): it is timed at each thread count of
``--threads`` (numba.set_num_threads; at most NUMBA_NUM_THREADS). After a warm-up it times
``--blocks`` blocks of ``--repeats`` calls and prints the median wall time per call in ms, as
the median over blocks and the best block (the machine may be shared: the best block is the
least disturbed; with the other core busy, the 2-thread figure suffers most).
"""
import argparse
import os
import time

import numba
import numpy as np
import trimesh

from vwsim.geometry.ordering import locality_order
from vwsim.geometry.topology import build_topology
from vwsim.physics.membrane_kernel import MembraneScratch, membrane_kernel


def block_medians_ms(fn, blocks, repeats):
    medians = []
    for _ in range(blocks):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        medians.append(1e3 * float(np.median(times)))
    return float(np.median(medians)), min(medians)


def bench(subdivisions, blocks, repeats, thread_counts, as_built=False):
    mesh = trimesh.creation.icosphere(subdivisions, radius=1.0)
    rng = np.random.default_rng(1)
    x = np.ascontiguousarray(mesh.vertices + rng.normal(scale=1e-3, size=mesh.vertices.shape))
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    if not as_built:
        x, faces, _ = locality_order(x, faces)
    topo = build_topology(faces, len(x))
    scratch = MembraneScratch.for_topology(topo).arrays()
    forces = np.zeros((len(x), 3))
    area_t = 4.0 * np.pi
    volume_t = 0.9 * 4.0 * np.pi / 3.0
    reference_areas = np.full(len(x), area_t / len(x))
    h = float(np.mean(np.linalg.norm(x[topo.edges[:, 0]] - x[topo.edges[:, 1]], axis=1)))

    def run(kappa_a, kappa_v, k_loc, k_tether):
        forces[:] = 0.0
        return membrane_kernel(x, topo.faces, topo.edges, topo.edge_faces, topo.face_edges,
                                0.01, 0.3, kappa_a, area_t, kappa_v, volume_t, k_loc, reference_areas,
                                k_tether, 0.8 * h, 1.2 * h, False, forces, *scratch)

    def bending():
        return run(0.0, 0.0, 0.0, 0.0)

    def all_terms():
        return run(1.0, 2.0, 50.0, 1.0)

    rows = []
    previous = numba.get_num_threads()
    try:
        for n in thread_counts:
            numba.set_num_threads(n)
            for fn in (bending, all_terms):
                for _ in range(20):
                    fn()
            rows.append((n, *block_medians_ms(bending, blocks, repeats), *block_medians_ms(all_terms, blocks, repeats)))
    finally:
        numba.set_num_threads(previous)
    return len(x), rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--threads", default="1,2", help="comma-separated thread counts (default 1,2)")
    parser.add_argument("--subdivisions", default="5,6", help="icosphere subdivisions (5: 10,242 vertices, 6: 40,962)")
    parser.add_argument("--as-built", action="store_true",
                        help="keep trimesh's vertex numbering (no locality_order): what the renumbering gains")
    args = parser.parse_args()
    wanted = [int(t) for t in args.threads.split(",")]
    thread_counts = [t for t in wanted if 1 <= t <= numba.config.NUMBA_NUM_THREADS]
    skipped = sorted(set(wanted) - set(thread_counts))
    print(f"numba {numba.__version__}: NUMBA_NUM_THREADS {numba.config.NUMBA_NUM_THREADS}"
          + (f" (skipped thread counts {skipped})" if skipped else "")
          + f"; load average {os.getloadavg()[0]:.2f}; ms per call (wall), median over blocks (best block)")
    print(f"{'vertices':>9} {'threads':>7} {'bending':>17} {'all five terms':>21}")
    for subdivisions in (int(s) for s in args.subdivisions.split(",")):
        nv, rows = bench(subdivisions, args.blocks, args.repeats, thread_counts, args.as_built)
        for n, bend_med, bend_best, all_med, all_best in rows:
            print(f"{nv:>9} {n:>7} {bend_med:>8.3f} ({bend_best:.3f}) {all_med:>12.3f} ({all_best:.3f})")
    threading = numba.threading_layer() if thread_counts else "-"
    print(f"threading layer {threading}; load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
