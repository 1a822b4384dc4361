"""The profile of the step, the dispatch cost, the thread and machine description, the noise probe."""
from __future__ import annotations

import cProfile
import io
import math
import os
import platform
import pstats
import time
from pathlib import Path

from perf.timing import THREADS, time_calls


PROFILED_KERNELS = ("membrane_kernel", "vertex_to_surface_pass", "kick_open", "particle_open",
                    "particle_close", "flip_sweeps")
"""The step's kernels whose dispatcher entries profile_advance reads (their own time is the kernel's)."""


def profile_advance(sim, steps: int = 200, top: int = 18) -> tuple[str, float, int, dict]:
    """cProfile of sim.advance(steps): the top entries by own time, ms/step under the profiler,
    the Python-visible calls per step, and {kernel: own ms per step} for PROFILED_KERNELS (what
    each kernel takes inside the step, on the caches the other parts leave)."""
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.runcall(sim.advance, steps)
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)
    calls = sum(v[1] for v in st.stats.values())
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).strip_dirs().sort_stats("tottime").print_stats(top)
    lines = [ln.rstrip() for ln in buf.getvalue().splitlines()]
    start = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls")), 0)
    kernels = {k: 0.0 for k in PROFILED_KERNELS}
    for (_file, _line, func), (_cc, _nc, tt, _ct, _callers) in st.stats.items():
        if func in kernels:
            kernels[func] += 1e3 * tt / steps
    return "\n".join(lines[start:]).rstrip(), 1e3 * wall / steps, calls // steps, kernels


def dispatch_cost_us() -> float:
    """Time of one call of a trivial numba kernel (vwsim's drift on a 1-vertex array), in us."""
    import numpy as np

    from vwsim.dynamics.integrators import drift

    x, v = np.zeros((1, 3)), np.zeros((1, 3))
    return 1e3 * time_calls(lambda: drift(x, v, 0.0), block_s=0.05).med


def thread_info() -> dict:
    """numba's thread settings and the step's kernels, with which of them are parallel (prange)."""
    import numba

    from vwsim.dynamics import integrators as ig
    from vwsim.geometry import closest_point, flips, quality
    from vwsim.physics import adhesion_schemes, membrane_kernel

    kernels = {"membrane_kernel": membrane_kernel.membrane_kernel,
               "cutoff_signed_distances": closest_point.cutoff_signed_distances,
               "vertex_to_surface_pass": adhesion_schemes.vertex_to_surface_pass,
               "vertex_to_vertex_pass": adhesion_schemes.vertex_to_vertex_pass,
               "vertex_open": ig.vertex_open, "kick_open": ig.kick_open, "closing_kick": ig.closing_kick,
               "particle_open": ig.particle_open,
               "particle_close": ig.particle_close, "flip_sweeps": flips.flip_sweeps,
               "mesh_quality_kernel": quality.mesh_quality_kernel}
    parallel = [n for n, k in kernels.items() if k.targetoptions.get("parallel")]
    try:
        layer = numba.threading_layer()  # known once a parallel kernel has run
    except ValueError:
        layer = f"not yet chosen (config: {numba.config.THREADING_LAYER})"
    return {"numba_num_threads": numba.config.NUMBA_NUM_THREADS, "get_num_threads": numba.get_num_threads(),
            "env": os.environ.get("NUMBA_NUM_THREADS"), "kernels": list(kernels), "parallel_kernels": parallel,
            "n_kernels": len(kernels), "threading_layer": layer, "timed_at": list(THREADS),
            # as vwsim._numba left them (it sets a short spin unless one of these is set)
            "wait": {k: os.environ.get(k) for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME")}}


def machine_info() -> dict:
    cpu = "unknown"
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    caches = []
    for idx in sorted(Path("/sys/devices/system/cpu/cpu0/cache").glob("index*")):
        try:
            lvl, typ, size = ((idx / n).read_text().strip() for n in ("level", "type", "size"))
            if typ != "Instruction":
                caches.append(f"L{lvl} {size}")
        except OSError:
            pass
    import numba
    import numpy

    return {"cpu": cpu, "cores": os.cpu_count(), "caches": ", ".join(caches), "python": platform.python_version(),
            "numba": numba.__version__, "numpy": numpy.__version__, "platform": platform.platform()}


def reference_probe() -> dict:
    """The membrane kernel (every term) on a 10,242-vertex icosphere, numbered for locality as a run's
    vesicle is, at 1 and 2 threads: timed at the start and the end as a noise probe ({threads: Stat})."""
    import numpy as np

    import trimesh

    from vwsim.geometry.ordering import locality_order
    from vwsim.geometry.topology import build_topology
    from vwsim.physics.membrane_kernel import MembraneScratch, membrane_kernel

    mesh = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    x, faces, _ = locality_order(mesh.vertices, mesh.faces)
    topo = build_topology(faces, len(x))
    scratch = MembraneScratch.for_topology(topo).arrays()
    forces = np.zeros_like(x)
    ref = np.full(len(x), 4 * math.pi / len(x))
    h = float(np.mean(np.linalg.norm(x[topo.edges[:, 0]] - x[topo.edges[:, 1]], axis=1)))

    def call():
        membrane_kernel(x, topo.faces, topo.edges, topo.edge_faces, topo.face_edges, 0.01, 0.0, 1.0, 4 * math.pi,
                         1.0, 4 * math.pi / 3, 50.0, ref, 1.0, 0.8 * h, 1.2 * h, False, forces, *scratch)
    return {n: time_calls(call, blocks=9, n_threads=n) for n in THREADS}
