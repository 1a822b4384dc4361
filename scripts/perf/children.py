"""Measurements in subprocesses: peak memory, the start's phases (cold and cached), mesh prebuild."""
from __future__ import annotations

import cProfile
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from perf import ROOT
from perf.cases import bench_case, bench_case_dict, clone_simulation
from perf.parts import output_fns


def _vm_hwm_mb() -> float:
    """Peak resident set of this process image (VmHWM; ru_maxrss would carry the parent's over exec)."""
    for ln in Path("/proc/self/status").read_text().splitlines():
        if ln.startswith("VmHWM:"):
            return int(ln.split()[1]) / 1024.0
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child_memory(nv: int, np_: int) -> dict:
    """Peak RSS of a short run_case with every writer active (nv = 0: imports only)."""
    import numba  # noqa: F401

    import vwsim.dynamics.simulation  # noqa: F401
    import vwsim.run  # noqa: F401

    if nv:
        from vwsim.run import run_case

        with tempfile.TemporaryDirectory(prefix="vwsim-bench-mem-") as tmp:
            run_case(bench_case_dict(nv, np_, steps=100, log_every=50, frame_every=50, checkpoint_every=50), tmp)
    return {"maxrss_mb": _vm_hwm_mb()}


def child_start(nv: int, np_: int) -> dict:
    """Phases of a start: import, meshes, first forces, first step, first flips, first output."""
    t = {"t0": time.perf_counter()}

    def mark(name):
        t[name] = time.perf_counter()
    import numba  # noqa: F401

    from vwsim.config import case_from_dict
    from vwsim.dynamics.simulation import Simulation
    from vwsim.assemble import build_case_meshes
    from vwsim.run import run_case  # noqa: F401
    mark("import")
    case = case_from_dict(bench_case_dict(nv, np_))
    meshes = build_case_meshes(case)
    mark("meshes")
    sim = Simulation.from_case(case, meshes)
    mark("simulation")
    sim.advance(1)
    mark("first_step")
    sim.advance(sim.case.membrane.flip_every - 1)
    mark("first_flips")
    with tempfile.TemporaryDirectory(prefix="vwsim-bench-start-") as tmp:
        fns, obs = output_fns(sim, Path(tmp))
        for fn in fns.values():
            fn()
        obs.close()
    mark("first_output")
    v2v = clone_simulation(sim, case_from_dict(bench_case_dict(nv, np_, "vertex_to_vertex")))
    v2v.advance(1)
    mark("v2v")
    from vwsim.geometry.closest_point import build_mesh_query

    build_mesh_query(sim.particle_body, sim.particle_faces, sim.cutoff)  # kernels loaded: the build alone
    mark("query_build")
    names = ["t0", "import", "meshes", "simulation", "first_step", "first_flips", "first_output", "v2v",
             "query_build"]
    return {n: t[n] - t[p] for p, n in zip(names, names[1:])}


def child_start_profile(nv: int, np_: int) -> dict:
    """child_start under cProfile: cumulative seconds of the functions that bound a cached start."""
    prof = cProfile.Profile()
    prof.enable()
    phases = child_start(nv, np_)
    prof.disable()
    st = pstats.Stats(prof)
    wanted = {("caching.py", "load_overload"): "numba: load cached kernels (load_overload)",
              ("compiler.py", "compile_extra"): "numba: compiled from scratch (should be 0 when cached)",
              ("closest_point.py", "build_mesh_query"): "build_mesh_query (run's cache misses + uncached rebuild)",
              ("query_cache.py", "cached_mesh_query"): "vertex_to_surface query structure via cached_mesh_query",
              ("placement.py", "place_particle"): "place_particle",
              ("cache.py", "cached_arrays"): "mesh cache reads (np.load)",
              ("frames.py", "write"): "first VTU frame", ("checkpoint.py", "write_checkpoint"): "first checkpoint"}
    out = {}
    for (fname, _line, func), (_cc, _nc, _tt, ct, _callers) in st.stats.items():
        for (wf, wfunc), label in wanted.items():
            if fname.endswith(wf) and func == wfunc:
                out[label] = out.get(label, 0.0) + ct
    return {"phases": phases, "cumulative": out}


def child_prebuild(n_nv: int, *nvs_nps: int) -> dict:
    """Build (or load) every case's meshes, so that the start measurement reads them from the mesh cache."""
    from vwsim.assemble import build_case_meshes

    half = n_nv  # nvs_nps: the n_nv vesicle sizes, then the particle sizes
    t0 = time.perf_counter()
    for nv in nvs_nps[:half]:
        for np_ in nvs_nps[half:]:
            build_case_meshes(bench_case(nv, np_))
    return {"seconds": time.perf_counter() - t0}


def run_child(args: list[str], env_extra: dict | None = None) -> tuple[dict, float]:
    env = dict(os.environ)
    env.update(env_extra or {})
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--child", *args], env=env,
                          capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"child {args} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1]), wall
