"""`make bench`: vwsim's speed per step, whole and by part, written to docs/performance.md.

    .venv/bin/python scripts/bench.py            # full: Nv = 2,562, 10,242, 40,962 (~5-10 min)
    .venv/bin/python scripts/bench.py --quick    # Nv = 2,562 and 10,242 only; prints, writes nothing
    .venv/bin/python scripts/bench.py --quick --write   # ... and writes the docs too
    .venv/bin/python scripts/bench.py --quick --sizes 2562   # other sizes (a check of this script)

The case: a spherical vesicle of Nv vertices (Nv = 2,562, 10,242, 40,962) and the paper's
superellipsoid cube (n = 6) of Np = 252, 702 or 2,802 vertices with R_p = 0.3 (the size
scripts/bench_adhesion.py uses; the paper's R_p = 0.2 puts only ~150 vertices of a
10,242-vertex vesicle in the cutoff), placed face-down on the north pole with gap 0,
every other setting the default (mobile particle, u_mod = 4, flips every 20 steps,
log/frame/checkpoint every 100/1,000/10,000 steps, kT = 0). Each system is advanced
300 steps first so that the contact patch forms (~55, ~225 and ~900 vertices within r_c).

Every figure is wall-clock time (time.perf_counter): two kernels of the step are parallel
(numba prange over two fixed chunks: ``membrane_kernel`` and ``cutoff_signed_distances``),
and the calling thread's CPU time would leave out the second thread's work. The whole step,
the membrane kernel, the adhesion pass and all forces are timed at 1 thread and at 2
threads (numba.set_num_threads, restored afterwards); the other parts are serial kernels.
Every figure is the median over blocks of the median call in each block, after warm-up;
"[lo, hi]" is the range of the block medians, the measure of the machine's noise, with the
load average and a noise probe (the membrane kernel on a fixed icosphere, at the start and
the end) to judge contention. The whole step is ``Simulation.advance(n)`` (n the flip
interval, so the edge flips are amortised as in a run). The parts are the same kernels
called one by one on the same state. Output (observables row, VTU frame, checkpoint) is
timed per call and divided by its default interval, and cross-checked with two
``run_case`` runs, with and without output. Peak memory, the first-run numba compile time
(empty NUMBA_CACHE_DIR) and the cached start are measured in subprocesses, and so is the
simulated time per wall second: whole runs, two 1-thread ones at once as a sweep runs them
and one 2-thread one alone (scripts/perf/science.py).

Needs numba to have at least 2 threads (NUMBA_NUM_THREADS unset on a machine of 2 or more
cores, or >= 2).
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from perf import ROOT, WARMUP_STEPS
from perf.cases import bench_case
from perf.children import child_memory, child_prebuild, child_start, child_start_profile, run_child
from perf.machine import dispatch_cost_us, machine_info, profile_advance, reference_probe, thread_info
from perf.parts import adhesion_cap_fn
from perf.report import scaling_plot, write_report
from perf.run_case_check import run_case_check
from perf.science import child_science, science_rates
from perf.sizes import bench_size
from perf.timing import Stat, THREADS, available_threads, threads, time_calls


def main(argv=None):
    ap = argparse.ArgumentParser(description="vwsim benchmark (make bench)")
    ap.add_argument("--quick", action="store_true", help="Nv = 2,562 and 10,242 only; writes nothing unless --write")
    ap.add_argument("--write", action="store_true", help="with --quick: write the docs anyway")
    ap.add_argument("--sizes", default=None, help="comma-separated vesicle sizes instead of the default ones "
                                                  "(a quick check of this script; writes nothing unless --write)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "performance.md"))
    ap.add_argument("--plot", default=str(ROOT / "docs" / "scaling.png"))
    ap.add_argument("--json", default=None, help="also dump the raw results here")
    ap.add_argument("--science-steps", type=int, default=10000, help="steps of each time-to-science run")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    ap.add_argument("--render", metavar="PICKLE", help="only rewrite the docs from a --json run's .pkl results")
    args = ap.parse_args(argv)
    if args.render:
        import pickle

        res = pickle.loads(Path(args.render).read_bytes())
        scaling_plot(res, Path(args.plot))
        write_report(res, Path(args.out), os.path.relpath(Path(args.plot), Path(args.out).parent))
        print(f"wrote {args.out} and {args.plot} from {args.render}")
        return
    if args.child:
        kind, *rest = args.child
        if kind == "science":  # nv np steps threads outdir
            print(json.dumps(child_science(*map(int, rest[:4]), rest[4])))
            return
        fn = {"memory": child_memory, "start": child_start, "start-profile": child_start_profile,
              "prebuild": child_prebuild}[kind]
        print(json.dumps(fn(*map(int, rest))))
        return

    def log(msg):
        print(msg, flush=True)

    t_start = time.perf_counter()
    if available_threads() < max(THREADS):
        raise SystemExit(f"bench.py times the step on {' and '.join(map(str, THREADS))} threads: numba needs at "
                         f"least {max(THREADS)} (NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')}, "
                         f"{available_threads()} available)")
    nvs = [2562, 10242] if args.quick else [2562, 10242, 40962]
    if args.sizes:
        nvs = sorted(int(n) for n in args.sizes.split(","))
    nps = [252, 702, 2802]
    res = {"load_start": os.getloadavg(), "sizes": {}, "run_case": {}, "memory": {}, "quick": args.quick}
    log(f"vwsim benchmark ({'quick' if args.quick else 'full'}, Nv = {', '.join(map(str, nvs))}), "
        f"load {res['load_start'][0]:.2f}")
    # Start times first, before this process imports numba. The full run compiles every kernel into a
    # fresh NUMBA_CACHE_DIR (the first-run figure) and then uses that cache itself, so no stale cache
    # entry (numba does not invalidate a kernel when a jitted function of another module changes) can
    # enter the timings.
    nbc = None
    start_nv, start_np = 10242, 702
    with tempfile.TemporaryDirectory(prefix="vwsim-bench-nbc-pre-") as pre:
        pre_nvs = sorted(set(nvs) | {start_nv})
        out, _ = run_child(["prebuild", str(len(pre_nvs)), *map(str, pre_nvs), *map(str, nps)],
                           {"NUMBA_CACHE_DIR": pre})
    log(f"  meshes built or loaded from the mesh cache in {out['seconds']:.1f} s")
    if args.quick:
        run_child(["start", str(start_nv), str(start_np)])  # fills the usual cache if it is empty
        cold, cold_wall = None, None
        warm, warm_wall = run_child(["start", str(start_nv), str(start_np)])
        prof, _ = run_child(["start-profile", str(start_nv), str(start_np)])
    else:
        nbc = tempfile.mkdtemp(prefix="vwsim-bench-nbc-")
        env = {"NUMBA_CACHE_DIR": nbc}
        cold, cold_wall = run_child(["start", str(start_nv), str(start_np)], env)
        log(f"  start, empty numba cache: {json.dumps({k: round(v, 2) for k, v in cold.items()})}, "
            f"wall {cold_wall:.1f} s")
        warm, warm_wall = run_child(["start", str(start_nv), str(start_np)], env)
        prof, _ = run_child(["start-profile", str(start_nv), str(start_np)], env)
        os.environ["NUMBA_CACHE_DIR"] = nbc
    log(f"  start, cached:            {json.dumps({k: round(v, 2) for k, v in warm.items()})}, wall {warm_wall:.1f} s")
    res["start"] = {"cold": cold, "cached": warm, "cold_wall": cold_wall, "cached_wall": warm_wall,
                    "profile": prof["cumulative"], "profile_phases": prof["phases"], "nv": start_nv, "np": start_np}
    res["machine"], res["threads"] = machine_info(), thread_info()
    log(f"  {res['machine']['cpu']}, {res['machine']['cores']} cores; threads {res['threads']}")
    res["probe_start"] = reference_probe()
    res["threads"] = thread_info()  # again: the threading layer is known once a parallel kernel has run
    log("noise probe (membrane kernel, 10,242 icosphere): "
        + ", ".join(f"{v.fmt()} ms on {n}" for n, v in res["probe_start"].items()))
    for nv in nvs:
        res["sizes"][nv] = bench_size(nv, nps, log)
    cap, cap_contacts = adhesion_cap_fn()
    res["adhesion_cap"] = {"contacts": cap_contacts, **{n: time_calls(cap, n_threads=n) for n in THREADS}}
    log(f"adhesion pass, {cap_contacts} contacts on the cube (bench_adhesion's cap): "
        + ", ".join(f"{res['adhesion_cap'][n].fmt()} ms on {n}" for n in THREADS))
    # profile and dispatch at the target size
    if 10242 in nvs:
        from vwsim.dynamics.simulation import Simulation
        from vwsim.assemble import build_case_meshes

        case = bench_case(10242, 702)
        sim = Simulation.from_case(case, build_case_meshes(case))
        sim.advance(WARMUP_STEPS)
        with threads(THREADS[-1]):
            res["profile"], res["profile_ms"], res["profile_calls"], res["profile_kernels"] = profile_advance(sim)
        res["profile_threads"] = THREADS[-1]
        res["dispatch_us"] = dispatch_cost_us()
        del sim
    # run_case cross-check of the output cadence
    for nv, steps in ((2562, 2000), (10242, 1000)):
        if nv in nvs:
            res["run_case"][nv] = run_case_check(nv, steps, log)
    # peak memory, one process each
    mem_jobs = [("imports", 0, 0)] + [(f"{nv}/702", nv, 702) for nv in nvs]
    if 40962 in nvs:
        mem_jobs.append(("40962/2802", 40962, 2802))
    for key, nv, np_ in mem_jobs:
        out, _ = run_child(["memory", str(nv), str(np_)])
        res["memory"][key] = out["maxrss_mb"]
        log(f"  peak RSS {key}: {out['maxrss_mb']:.0f} MB")
    # simulated time per wall second, as a sweep (two 1-thread jobs at once) and as a lone run
    if 10242 in nvs:
        res["science"] = science_rates(10242, 702, args.science_steps, log)
    res["probe_end"] = reference_probe()
    res["load_end"] = os.getloadavg()
    res["wall_s"] = time.perf_counter() - t_start
    log("noise probe at the end: " + ", ".join(f"{v.fmt()} ms on {n}" for n, v in res["probe_end"].items())
        + f"; load {res['load_end'][0]:.2f}; "
        f"total {res['wall_s'] / 60:.1f} min")
    if args.json:
        import pickle

        Path(args.json + ".pkl").write_bytes(pickle.dumps(res))
        Path(args.json).write_text(json.dumps(res, default=lambda o: o.to_dict() if isinstance(o, Stat) else str(o),
                                              indent=1))
    write = (not args.quick and not args.sizes) or args.write
    out_path = Path(args.out) if write else Path(tempfile.gettempdir()) / "vwsim-performance.md"
    plot_path = Path(args.plot) if write else Path(tempfile.gettempdir()) / "vwsim-scaling.png"
    scaling_plot(res, plot_path)
    text = write_report(res, out_path, os.path.relpath(plot_path, out_path.parent))
    print()
    print(text)
    print(f"\nwrote {out_path} and {plot_path}")
    if nbc:
        import shutil

        shutil.rmtree(nbc, ignore_errors=True)


if __name__ == "__main__":
    main()
