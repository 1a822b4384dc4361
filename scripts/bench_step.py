"""Time the whole step (Simulation.advance) of make bench's case, quickly, on idle or shared cores.

Usage:

    .venv/bin/python scripts/bench_step.py                       # 2 threads, 10,242 / 702 cube
    .venv/bin/python scripts/bench_step.py --threads 1 --busy    # with one CPU-bound process beside it
    OMP_WAIT_POLICY=PASSIVE .venv/bin/python scripts/bench_step.py

The case is scripts/bench.py's (spherical vesicle, superellipsoid cube face-down, every
default); after 300 steps it times advance() over one flip interval per call with make
bench's own timer (``bench.time_calls`` on ``bench.advance_fn``: ``--blocks`` blocks, the
median and range of the blocks' medians, ms per step). No output writers: make bench's
"advance alone" row. For the comparisons of wait policies and kernel variants that take too
long under make bench.
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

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
    parser.add_argument("--busy", action="store_true", help="run one spinning process beside the run")
    args = parser.parse_args()

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    case = bench.bench_case(args.vertices, args.particle_vertices)
    sim = Simulation.from_case(case, build_case_meshes(case))
    sim.advance(300)
    fn, per_call = bench.advance_fn(sim)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy else None
    try:
        stat = bench.time_calls(fn, blocks=args.blocks, per_call=per_call)
    finally:
        if busy is not None:
            busy.kill()
    waits = ", ".join(f"{k}={os.environ.get(k)}" for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME"))
    print(f"{args.vertices} / {args.particle_vertices}, {numba.get_num_threads()} thread(s), {waits}, "
          f"busy neighbour: {bool(busy)}: {stat.fmt()} ms/step (median [range] of block medians)")


if __name__ == "__main__":
    main()
