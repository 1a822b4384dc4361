"""The output cadence cross-checked: two run_case runs, with and without output."""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from perf.cases import bench_case_dict
from perf.timing import threads


def run_case_check(nv: int, steps: int, log) -> dict:
    """run_case with the default output cadence and with output off, alternated, three each: the loop's
    wall time (summary.json) and the wall time of the whole call less that of a 1-step run (the setup).
    run_case sets its own thread count (run.threads: the cores of the process); restored afterwards."""
    from vwsim.run import run_case

    walls = {"default": [], "off": []}
    calls = {"default": [], "off": [], "setup": []}
    off = {"log_every": steps, "frame_every": 0, "checkpoint_every": 0}
    with tempfile.TemporaryDirectory(prefix="vwsim-bench-run-") as tmp, threads(None):
        for rep in range(3):
            for mode in ("default", "off", "setup"):
                run = ({"steps": steps} if mode == "default" else {"steps": steps, **off} if mode == "off" else
                       {"steps": 1, **off})
                t0 = time.perf_counter()
                res = run_case(bench_case_dict(nv, 702, **run), Path(tmp) / f"{mode}{rep}")
                calls[mode].append(time.perf_counter() - t0)
                if mode != "setup":
                    walls[mode].append(res.summary["wall_seconds"])
                n_threads = res.summary["threads"]
    d, o = min(walls["default"]), min(walls["off"])
    cd, co, cs = (statistics.median(calls[k]) for k in ("default", "off", "setup"))
    out = {"nv": nv, "steps": steps, "default_s": walls["default"], "off_s": walls["off"], "threads": n_threads,
           "ms_default": 1e3 * d / steps, "ms_off": 1e3 * o / steps, "share": (d - o) / o,
           "call_ms_default": 1e3 * (cd - cs) / steps, "call_ms_off": 1e3 * (co - cs) / steps,
           "call_share": (cd - co) / (co - cs), "setup_s": cs}
    log(f"  run_case Nv={nv} ({n_threads} threads): {steps} steps, default cadence {out['ms_default']:.3f} ms/step "
        f"(loop), {out['call_ms_default']:.3f} (call less setup); no output {out['ms_off']:.3f} (loop), "
        f"{out['call_ms_off']:.3f} (call) (output {100 * out['share']:+.1f}% loop, "
        f"{100 * out['call_share']:+.1f}% call)")
    return out
