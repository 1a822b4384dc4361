"""Time energy + forces of the membrane terms (bending, area, volume) on icospheres.

Usage (single thread, as reported in docs/membrane.md):

    NUMBA_NUM_THREADS=1 .venv/bin/python scripts/bench_membrane.py

Calls ``_membrane_kernel`` as the run loop does (preallocated scratch, forces added into a
preallocated array) on 10,242- and 40,962-vertex icospheres with slightly jittered
vertices. After a warm-up it times ``--blocks`` blocks of ``--repeats`` calls and prints
the median wall time per call in ms, as the median over blocks and the best block (the
machine may be shared: the best block is the least disturbed), for bending alone (area
and volume moduli zero) and for all three terms together.
"""
import argparse
import dataclasses
import time

import numba
import numpy as np
import trimesh

from vwsim.geometry.topology import build_topology
from vwsim.physics.bending import MembraneScratch, _membrane_kernel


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


def bench(subdivisions, blocks, repeats):
    mesh = trimesh.creation.icosphere(subdivisions, radius=1.0)
    rng = np.random.default_rng(1)
    x = np.ascontiguousarray(mesh.vertices + rng.normal(scale=1e-3, size=mesh.vertices.shape))
    topo = build_topology(mesh.faces, len(x))
    s = MembraneScratch.for_topology(topo)
    scratch = [getattr(s, field.name) for field in dataclasses.fields(s)]
    forces = np.zeros((len(x), 3))
    area_t = 4.0 * np.pi
    volume_t = 0.9 * 4.0 * np.pi / 3.0

    def run(kappa_a, kappa_v):
        forces[:] = 0.0
        return _membrane_kernel(x, topo.faces, topo.edges, topo.edge_faces, topo.face_edges,
                                0.01, 0.3, kappa_a, area_t, kappa_v, volume_t, forces,
                                *scratch)

    def bending():
        return run(0.0, 0.0)

    def all_terms():
        return run(1.0, 2.0)

    for fn in (bending, all_terms):
        for _ in range(20):
            fn()
    return (len(x), *block_medians_ms(bending, blocks, repeats),
            *block_medians_ms(all_terms, blocks, repeats))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    print(f"numba threads: {numba.config.NUMBA_NUM_THREADS}; "
          "ms per call, median over blocks (best block)")
    print(f"{'vertices':>9} {'bending':>17} {'bending+area+volume':>21}")
    for subdivisions in (5, 6):
        nv, bend_med, bend_best, all_med, all_best = bench(subdivisions, args.blocks, args.repeats)
        print(f"{nv:>9} {bend_med:>8.3f} ({bend_best:.3f}) {all_med:>12.3f} ({all_best:.3f})")


if __name__ == "__main__":
    main()
