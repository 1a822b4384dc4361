"""The fused membrane kernel on 1 or 2 threads, on idle or shared cores.

Usage:

    .venv/bin/python scripts/bench_threads.py                 # 1 and 2 threads, idle
    .venv/bin/python scripts/bench_threads.py --busy          # with one CPU-bound process beside it
    OMP_WAIT_POLICY=PASSIVE .venv/bin/python scripts/bench_threads.py --busy

Calls the kernel (all terms on, 10,242-vertex icosphere renumbered as a run's mesh) for
``--seconds`` per thread count and prints the median, mean and 90th percentile wall time
per call. ``--busy`` starts a spinning Python process for the duration, the situation of a
run on a shared workstation; docs/performance_notes.md has the numbers and why vwsim sets
GOMP_SPINCOUNT=1000 by default.
"""
import argparse
import os
import subprocess
import sys
import time

import numpy as np

import vwsim._numba  # noqa: F401  (sets the OpenMP wait policy before numba starts its threads)
import numba
from vwsim.geometry.ordering import locality_order
from vwsim.geometry.topology import build_topology
from vwsim.geometry.vesicle import icosphere
from vwsim.physics.membrane_kernel import MembraneScratch, membrane_kernel


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=10242)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--busy", action="store_true", help="run one spinning process beside the kernel")
    args = parser.parse_args()

    x, f = icosphere(args.vertices)
    x = x + np.random.default_rng(1).normal(scale=1e-4, size=x.shape)
    x, f, _ = locality_order(x, f)
    topo = build_topology(f, len(x))
    scratch = MembraneScratch.for_topology(topo).arrays()
    ref = np.full(len(x), 4 * np.pi / len(x))
    forces = np.zeros_like(x)
    edge = float(np.linalg.norm(x[topo.edges[:, 0]] - x[topo.edges[:, 1]], axis=1).mean())

    def call():
        membrane_kernel(x, topo.faces, topo.edges, topo.edge_faces, topo.face_edges, 0.01, 0.0, 1.0, 4 * np.pi,
                         2.0, 4.0, 50.0, ref, 50.0, 0.6 * edge, 1.4 * edge, False, forces, *scratch)

    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy else None
    try:
        waits = ", ".join(f"{k}={os.environ.get(k)}" for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME"))
        print(f"{waits}, busy neighbour: {bool(busy)}")
        for n in (1, 2):
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            for _ in range(50):
                call()
            times = []
            end = time.perf_counter() + args.seconds
            while time.perf_counter() < end:
                t0 = time.perf_counter()
                call()
                times.append(time.perf_counter() - t0)
            ms = 1e3 * np.array(times)
            print(f"{numba.get_num_threads()} thread(s): median {np.median(ms):.3f} ms, mean {ms.mean():.3f}, "
                  f"p90 {np.quantile(ms, 0.9):.3f} ({len(ms)} calls)")
        print(f"threading layer: {numba.threading_layer()}")
    finally:
        if busy:
            busy.kill()


if __name__ == "__main__":
    main()
