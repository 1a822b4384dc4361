"""Simulated time per wall second: the rate a user waits on, as a sweep and as a lone run.

A sweep runs one job per core, each on one numba thread (vwsim.sweep.local.job_threads);
a lone `vwsim run` uses every core. Both are measured here as they run: whole `run_case`
calls in child processes (the benchmark case at its default dt and output cadence), two
1-thread children at once for the sweep, one 2-thread child alone. The rate is
``run.dt * steps_per_second`` of each child's summary.json (the step loop with its output,
not the start). The Figure 6 projection applies the sweep's ms per step to the grid of
configs/paper/fig6.toml (its jobs and its dt) run to t = 1,000, the time at which the paper's
10,242-vertex runs are judged (most of them end sooner: engulfed or settled).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from perf import ROOT
from perf.cases import bench_case_dict

FIG6 = ROOT / "configs" / "paper" / "fig6.toml"
FIG6_T = 1000.0


def child_science(nv: int, np_: int, steps: int, threads: int, outdir: str) -> dict:
    """One run_case of the benchmark case (every default but the length and thread count)."""
    from vwsim.config import case_from_dict
    from vwsim.run import run_case

    case = case_from_dict(bench_case_dict(nv, np_, steps=steps, threads=threads))
    summary = run_case(case, outdir).summary
    return {"steps": summary["steps"], "steps_per_second": summary["steps_per_second"],
            "threads": summary["threads"], "dt": case.run.dt, "status": summary["status"]}


def _start(args: list[str], threads: int) -> subprocess.Popen:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, str(ROOT / "scripts" / "bench.py"), "--child", "science", *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def _finish(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"science child failed:\n{err[-3000:]}")
    return json.loads(out.strip().splitlines()[-1])


def _rate(child: dict) -> dict:
    ms = 1000.0 / child["steps_per_second"]
    return {**child, "ms_per_step": ms, "tau_per_s": child["dt"] * child["steps_per_second"]}


def fig6_grid() -> dict:
    """Jobs and dt of configs/paper/fig6.toml, as `vwsim sweep` expands it."""
    from vwsim.sweep import load_sweep

    jobs = load_sweep(FIG6).jobs
    dts = {float(job.case["run"]["dt"]) for job in jobs}
    if len(dts) != 1:
        raise ValueError(f"{FIG6} varies run.dt ({sorted(dts)}); the projection assumes one dt")
    return {"jobs": len(jobs), "dt": dts.pop()}


def science_rates(nv: int, np_: int, steps: int, log) -> dict:
    """Two 1-thread runs at once (a sweep on 2 cores), then one 2-thread run alone."""
    with tempfile.TemporaryDirectory(prefix="vwsim-bench-science-") as tmp:
        t0 = time.perf_counter()
        pair = [_start([str(nv), str(np_), str(steps), "1", str(Path(tmp) / f"job{k}")], 1) for k in range(2)]
        sweep = [_rate(_finish(p)) for p in pair]
        pair_wall = time.perf_counter() - t0
        lone = _rate(_finish(_start([str(nv), str(np_), str(steps), "2", str(Path(tmp) / "lone")], 2)))
    per_core = sum(j["tau_per_s"] for j in sweep) / len(sweep)
    ms_sweep = sum(j["ms_per_step"] for j in sweep) / len(sweep)
    grid, cores = fig6_grid(), 2

    def grid_hours(dt):  # every job to FIG6_T at ms_sweep a step, `cores` jobs at once
        return grid["jobs"] * FIG6_T / dt * ms_sweep / 1000.0 / cores / 3600.0
    grid_h = grid_hours(grid["dt"])
    out = {"nv": nv, "np": np_, "steps": steps, "sweep": sweep, "pair_wall_s": pair_wall, "lone": lone,
           "tau_per_s_per_core_sweep": per_core, "tau_per_s_per_core_lone": lone["tau_per_s"] / cores,
           "fig6": {**grid, "t_end": FIG6_T, "hours": grid_h, "hours_at_default_dt": grid_hours(sweep[0]["dt"])}}
    log(f"  time to science, {nv} / {np_}, dt {sweep[0]['dt']:g}: two 1-thread runs at once "
        + ", ".join(f"{j['ms_per_step']:.3f} ms/step" for j in sweep)
        + f" = {per_core:.2f} tau/s per core; alone on 2 threads {lone['ms_per_step']:.3f} ms/step = "
        f"{lone['tau_per_s']:.2f} tau/s; Fig. 6 grid ({grid['jobs']} jobs to t = {FIG6_T:g} at dt {grid['dt']:g}) "
        f"{grid_h:.2f} h")
    return out
