"""Time the whole step (Simulation.advance) of make bench's case, quickly, on idle or shared cores.

Usage:

    .venv/bin/python scripts/bench_step.py                       # 2 threads, 10,242 / 702 cube
    .venv/bin/python scripts/bench_step.py --threads 1 --busy    # with one CPU-bound process beside it
    OMP_WAIT_POLICY=PASSIVE .venv/bin/python scripts/bench_step.py

The case is scripts/bench.py's (spherical vesicle, superellipsoid cube face-down, every
default); after 300 steps it times ``--blocks`` calls of advance(``--steps``) and prints the
median and best ms per step. No output writers: make bench's "advance alone" row. For the
comparisons of wait policies and kernel variants that take too long under make bench.
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import vwsim._numba  # noqa: E402,F401  (sets the OpenMP wait defaults before numba starts its threads)
import numba  # noqa: E402

import bench  # noqa: E402
from vwsim.dynamics.simulation import Simulation  # noqa: E402
from vwsim.geometry.build import build_case_meshes  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--vertices", type=int, default=10242)
    parser.add_argument("--particle-vertices", type=int, default=702)
    parser.add_argument("--blocks", type=int, default=9)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--busy", action="store_true", help="run one spinning process beside the run")
    args = parser.parse_args()

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    case = bench.bench_case(args.vertices, args.particle_vertices)
    sim = Simulation.from_case(case, build_case_meshes(case))
    sim.advance(300)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy else None
    try:
        times = []
        for _ in range(args.blocks):
            t0 = time.perf_counter()
            sim.advance(args.steps)
            times.append((time.perf_counter() - t0) / args.steps * 1e3)
    finally:
        if busy is not None:
            busy.kill()
    waits = ", ".join(f"{k}={os.environ.get(k)}" for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME"))
    print(f"{args.vertices} / {args.particle_vertices}, {numba.get_num_threads()} thread(s), {waits}, "
          f"busy neighbour: {bool(busy)}: median {np.median(times):.3f} ms/step, best {min(times):.3f}")


if __name__ == "__main__":
    main()
