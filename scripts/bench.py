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
(numba prange over two fixed chunks: ``_membrane_kernel`` and ``cutoff_signed_distances``),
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
(empty NUMBA_CACHE_DIR) and the cached start are measured in subprocesses.

Needs numba to have at least 2 threads (NUMBA_NUM_THREADS unset on a machine of 2 or more
cores, or >= 2).
"""
from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import json
import math
import os
import platform
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CUBE_RP = 0.3
WARMUP_STEPS = 300
STEP_BLOCK_S = 0.4  # per block of whole steps: calls of advance(flip_every), the median call kept
MEM3DG_MS = {2562: 11.0, 10242: 74.0}  # Mem3DG 0.0.7 Euler step on this machine (issue 8)
TARGETS = {"step_ms": 1.0, "scaling": 4.5, "adhesion_share": 0.20, "output_share": 0.05, "start_s": 5.0,
           "memory_mb": 1024.0}


# ----------------------------------------------------------------------------- cases


def bench_case_dict(nv: int, np_: int, scheme: str = "vertex_to_surface", **run) -> dict:
    return {"run": {"name": f"bench-{nv}-{np_}", "steps": 100000, **run},
            "vesicle": {"shape": "sphere", "vertices": nv},
            "particle": {"shape": "cube", "vertices": np_, "R_p": CUBE_RP, "orientation": "face", "gap": 0.0},
            "adhesion": {"scheme": scheme}}


def bench_case(nv, np_, scheme="vertex_to_surface", **run):
    from vwsim.config import case_from_dict

    return case_from_dict(bench_case_dict(nv, np_, scheme, **run))


def clone_simulation(sim, case):
    """A Simulation of ``case`` (e.g. the other adhesion scheme) in the state of ``sim``."""
    from vwsim.dynamics.simulation import Simulation

    return Simulation(case, sim.x, sim.topology.faces, sim.particle_body, sim.particle_faces, sim.inertia, sim.mp,
                      sim.c[0], sim.q, v=sim.v, vc=sim.vc[0], Lb=sim.Lb, q_initial=sim.q_initial,
                      step=sim.step_count, tether_bounds=(sim.tether_min, sim.tether_max), cutoff=sim.cutoff,
                      reference_areas=sim.reference_areas, volume_target=sim.volume_target)


# ----------------------------------------------------------------------------- timing


@dataclasses.dataclass
class Stat:
    """Milliseconds: median over blocks of each block's median call, and the block range."""
    med: float
    lo: float
    hi: float

    def scaled(self, f: float) -> "Stat":
        return Stat(self.med * f, self.lo * f, self.hi * f)

    def fmt(self, digits: int = 3) -> str:
        return f"{self.med:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"

    def to_dict(self):
        return dataclasses.asdict(self)


PROBE_BUSY_RATIO = 0.85  # 2-thread / 1-thread noise probe above this: the second core was busy (idle: ~0.6)
THREADS = (1, 2)
"""The thread counts every parallel item is timed at (numba.set_num_threads)."""


def available_threads() -> int:
    """numba's thread pool size as it will be (NUMBA_NUM_THREADS, else the CPUs), without importing numba."""
    env = os.environ.get("NUMBA_NUM_THREADS")
    if env:
        return int(env)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def set_threads(n: int | None) -> int:
    """numba.set_num_threads(n) (None: leave as is); returns the previous count, to restore."""
    import numba

    prev = numba.get_num_threads()
    if n is not None and n != prev:
        numba.set_num_threads(n)
    return prev


class threads:
    """``with threads(n):`` run numba's parallel kernels on n threads, restore the count after."""

    def __init__(self, n: int | None):
        self.n = n

    def __enter__(self):
        self.prev = set_threads(self.n)
        return self

    def __exit__(self, *exc):
        set_threads(self.prev)
        return False


def _reps(fn, block_s: float) -> int:
    fn()  # warm-up (compile or cache load, first touch)
    t0 = time.perf_counter()
    fn()
    return max(1, int(block_s / max(time.perf_counter() - t0, 1e-7)))


_OVERHEAD = None


def _raw_block(fn, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def _overhead() -> float:
    """Wall seconds that timing an empty call reads (mostly the clock calls themselves)."""
    global _OVERHEAD
    if _OVERHEAD is None:
        _OVERHEAD = _raw_block(lambda: None, 20000)
    return _OVERHEAD


def _block(fn, reps: int) -> float:
    """Median wall seconds of ``reps`` calls, less the timer's own overhead."""
    return max(_raw_block(fn, reps) - _overhead(), 0.0)


def _stat(meds: list[float], per_call: int) -> Stat:
    s = 1e3 / per_call
    return Stat(statistics.median(meds) * s, min(meds) * s, max(meds) * s)


def time_calls(fn, *, block_s: float = 0.12, blocks: int = 7, per_call: int = 1, n_threads: int | None = None) -> Stat:
    """Wall time of ``fn()`` (``per_call`` units of work) in ``blocks`` blocks of ~block_s, on
    ``n_threads`` numba threads (None: as set)."""
    with threads(n_threads):
        reps = _reps(fn, block_s)
        return _stat([_block(fn, reps) for _ in range(blocks)], per_call)


@dataclasses.dataclass
class Item:
    """One thing ``time_group`` times: ``fn()`` does ``per_call`` units of work; ``reps`` calls per
    block (None: ~block_s of calls); ``n_threads`` numba threads (None: as set, for serial kernels)."""
    fn: object
    per_call: int = 1
    reps: int | None = None
    n_threads: int | None = None


def advance_fn(sim):
    """(fn, per_call): sim.advance(flip_every), one flip interval (so one flip sweep) per call."""
    every = sim.case.membrane.flip_every or 20
    return (lambda: sim.advance(every)), every


def time_group(items: dict, *, blocks: int = 7, block_s: float = 0.12) -> tuple[dict, dict]:
    """Time several things in interleaved rounds, so that each round sees the same machine load.

    items: name -> fn (one unit per call) or Item. Returns ({name: wall Stat}, {name: [wall ms
    per unit per round]}). The thread count is set before each item's block and restored at the
    end; each block is timed after the switch, so the switch itself is not in the figure.
    """
    plan = {}
    for name, it in items.items():
        it = it if isinstance(it, Item) else Item(it)
        with threads(it.n_threads):
            if it.reps is None:
                it = dataclasses.replace(it, reps=_reps(it.fn, block_s))
            else:
                it.fn()
        plan[name] = it
    raw = {name: [] for name in plan}
    for _ in range(blocks):
        for name, it in plan.items():
            with threads(it.n_threads):
                raw[name].append(_block(it.fn, it.reps))
    stats = {name: _stat(raw[name], plan[name].per_call) for name in plan}
    per_round = {name: [1e3 * v / plan[name].per_call for v in raw[name]] for name in plan}
    return stats, per_round


# ----------------------------------------------------------------------------- the parts


def integration_fns(sim) -> dict:
    """One inner step's integrator kernels as Simulation.advance calls them, on copies of the
    state: 'integration' all of them, and 'kick_open' (the closing B of a step fused with the
    next step's B A O A, with the runaway guard's max |v|^2, two cores) alone."""
    import numpy as np

    from vwsim.dynamics.integrators import kick_open, particle_close, particle_open
    from vwsim.dynamics.simulation import _NO_NOISE

    x, v, F = sim.x.copy(), sim.v.copy(), sim.forces.copy()
    c, vc, q, L = sim.c.copy(), sim.vc.copy(), sim.q.copy(), sim.Lb.copy()
    fp, tp, inertia = sim.force_p.copy(), sim.torque_p.copy(), sim.inertia
    h, inv_m, inv_mp = 0.5 * sim.dt, 1.0 / sim.m, 1.0 / sim.mp
    par = sim.case.particle
    tr, ro = par.translates, par.rotates
    # kT = 0 in the bench case: the noise arguments are not read (as in advance)
    noise, noise_p, noise_r = v, _NO_NOISE, _NO_NOISE[0]
    work2 = np.empty(2)  # kick_open's scratch for max |v|^2, as advance() keeps one

    def step():
        particle_open(c, vc, fp, inv_mp, q, L, tp, inertia, h, sim.decay_p, sim.sigma_p, noise_p, sim.decay_r,
                      sim.sigma_r, noise_r, tr, ro)
        math.isfinite(sim.e_potential)
        particle_close(vc, fp, inv_mp, q, L, tp, h, tr, ro)
        kick_open(x, v, F, inv_m, h, sim.decay_v, sim.sigma_v, noise, work2)
    return {"integration": step,
            "kick_open": lambda: kick_open(x, v, F, inv_m, h, sim.decay_v, sim.sigma_v, noise, work2)}


def surface_query_fn(sim):
    """The vertex_to_surface query alone: cull, lab -> body frame, cutoff closest points
    (None if adhesion.py's internals have changed shape)."""
    try:
        fn = _surface_query_fn(sim)
        fn()
        return fn
    except Exception as exc:  # noqa: BLE001 - a private API: report it missing, do not fail the bench
        print(f"  (surface query not timed separately: {type(exc).__name__}: {exc})")
        return None


def _surface_query_fn(sim):
    import numpy as np

    from vwsim.geometry.closest_point import cutoff_signed_distances
    from vwsim.geometry.rotation import quat_to_matrix
    from vwsim.physics.adhesion import _cull, _to_body, _to_lab

    model = sim.adhesion
    x, c, q = sim.x, sim.c[0], sim.q
    dist, closest = np.empty(len(x)), np.empty_like(x)
    args = model.surface.kernel_args()

    def query():
        R = quat_to_matrix(q)
        lab_centre = _to_lab(model.sphere_centre, c, R)
        near = np.empty(len(x), dtype=np.int64)
        n = _cull(x, lab_centre, model.sphere_radius + model.cutoff, dist, closest, near)
        body = _to_body(x, near, n, c, R)
        d, qb = np.empty(n), np.empty((n, 3))
        face, feat = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        cutoff_signed_distances(body, *args, model.cutoff, d, qb, face, feat)
    return query


def membrane_kernel_fn(sim, forces=None):
    """``_membrane_kernel`` with every term on the Simulation's own arrays, as add_forces calls it."""
    import numpy as np

    from vwsim.physics.membrane_kernel import _membrane_kernel

    M, t, x = sim.membrane, sim.topology, sim.x
    F = np.zeros_like(x) if forces is None else forces
    return lambda: _membrane_kernel(x, t.faces, t.edges, t.edge_faces, t.face_edges, M.kappa_b, M.H0, M.kappa_a,
                                    M.area_target, M.kappa_v, M.volume_target, M.k_local_area, M.reference_areas,
                                    M.k_tether, M.tether_min, M.tether_max, False, F, *M._scratch_args)


def membrane_pass_fns(sim) -> dict:
    """The fused kernel's passes 1-4 (vwsim.physics.membrane_kernel), each over its full range on
    one thread, on copies of the scratch as the kernel leaves it (the Simulation's state is not
    touched). Pass 5 (chunk 1's forces added in), the zeroing of the accumulators and the prange
    overhead are the kernel's time less these four. The vertex pass divides vertex_H by the area
    in place; it is given unit areas and a zero chunk 1 so that repeated calls see the same
    numbers (same operations, no drift to inf or denormals)."""
    import numpy as np

    from vwsim.physics.area import _area_penalty
    from vwsim.physics.membrane_kernel import MembraneScratch, _edge_pass, _face_pass, _force_pass, _vertex_pass
    from vwsim.physics.volume import _volume_penalty

    M, t, x = sim.membrane, sim.topology, sim.x
    nv, nf, ne = len(x), len(t.faces), len(t.edges)
    membrane_kernel_fn(sim, np.zeros_like(x))()  # fills M.scratch for this state ...
    s = MembraneScratch(*(a.copy() for a in M.scratch.arrays()))  # ... copied here
    _, g_a = _area_penalty(float(s.energies[3]), M.kappa_a, M.area_target)
    _, g_v = _volume_penalty(float(s.energies[4]), M.kappa_v, M.volume_target)
    bary, vor, curv, sums = np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(8)
    Fe, Ff = np.zeros_like(x), np.zeros_like(x)
    ones, zero_chunk, vh = np.ones(nv), np.zeros((3, nv)), s.vertex_H.copy()
    vvor, vwork = s.vertex_voronoi.copy(), s.vertex_work.copy()
    return {
        "mk_face": lambda: _face_pass(x, t.faces, 0, nf, s.face_normal, bary, vor, sums),
        "mk_edge": lambda: _edge_pass(x, t.edges, t.edge_faces, 0, ne, s.face_normal, s.edge_theta_over_l,
                                      s.edge_work, curv, M.k_tether, M.tether_min, M.tether_max, Fe, sums),
        "mk_vertex": lambda: _vertex_pass(0, nv, M.kappa_b, M.H0, M.k_local_area, M.reference_areas, ones, vh, vvor,
                                          zero_chunk, vwork, sums),
        "mk_force": lambda: _force_pass(x, t.faces, t.face_edges, 0, nf, s.face_normal, s.edge_theta_over_l,
                                        s.vertex_work, g_a, g_v, Ff),
    }


def adhesion_fn(sim):
    """The adhesion pass as Simulation.compute_forces calls it (the unchecked entry, its CSR arguments)."""
    import numpy as np

    from vwsim.physics.adhesion import _NO_CSR

    a, t = sim.adhesion, sim.topology
    F, d, cl = np.zeros_like(sim.x), np.empty(len(sim.x)), np.empty_like(sim.x)
    nb = (t.vn_ptr, t.vn_idx) if a.quadrature == "edge_midpoints" else (_NO_CSR, _NO_CSR)
    return lambda: a._energy_forces(sim.x, t.faces, _NO_CSR, _NO_CSR, *nb, sim.c[0], sim.q, F, d, cl)


def adhesion_cap_fn():
    """Issue 4's adhesion configuration (scripts/bench_adhesion.py): a 10,242-vertex icosphere whose
    1,507-vertex polar cap lies on the 728-vertex superellipsoid cube, the reference vertex area and
    the edge-midpoint quadrature (a run's defaults); the pass exactly as Simulation.compute_forces
    calls it. Returns (fn, contacts)."""
    import numpy as np
    import trimesh

    import bench_adhesion as ba
    from vwsim.dynamics.simulation import _NO_CSR
    from vwsim.geometry.topology import build_topology
    from vwsim.physics.adhesion import AdhesionModel, default_cutoff

    pv, pf = ba.superellipsoid_cube(ba.CUBE_RADIUS)
    cutoff = default_cutoff(float(np.mean(trimesh.creation.icosphere(subdivisions=5).edges_unique_length)))
    x, faces, centre = ba.wrapped_vesicle("cube", cutoff, np.random.default_rng(0))
    t = build_topology(faces, len(x))
    model = AdhesionModel("vertex_to_surface", U=1.0, rho=0.01, cutoff=cutoff, body_vertices=pv, faces=pf,
                          area="reference", reference_areas=np.full(len(x), 4 * np.pi / len(x)))
    q = np.array([1.0, 0.0, 0.0, 0.0])
    F, dist, closest = np.zeros_like(x), np.empty(len(x)), np.empty((len(x), 3))

    def call():
        return model._energy_forces(x, t.faces, _NO_CSR, _NO_CSR, t.vn_ptr, t.vn_idx, centre, q, F, dist, closest)
    return call, call().contact_vertices


def output_fns(sim, outdir: Path):
    from vwsim.io.checkpoint import write_checkpoint
    from vwsim.io.frames import FrameWriter
    from vwsim.io.observables import ObservablesWriter

    obs = ObservablesWriter(outdir / "observables.csv")
    frames = FrameWriter(outdir)

    def row():
        obs.write(sim.observables())

    def frame():
        frames.write(sim.step_count, sim.time, *sim.frame_data())

    def checkpoint():
        write_checkpoint(outdir / "checkpoint.h5", *sim.checkpoint_state())
    return {"observables": row, "frame": frame, "checkpoint": checkpoint}, obs


def raw_frame_fn(sim, outdir: Path):
    """The vesicle + particle VTU frame written by meshio without compression (for comparison)."""
    import meshio
    import numpy as np

    def frame():
        V, F, data, PV, PF = sim.frame_data()
        meshio.write(outdir / "raw_vesicle.vtu", meshio.Mesh(np.asarray(V), [("triangle", np.asarray(F))],
                                                              point_data=data), binary=True, compression=None)
        meshio.write(outdir / "raw_particle.vtu", meshio.Mesh(np.asarray(PV), [("triangle", np.asarray(PF))]),
                     binary=True, compression=None)
    return frame


def working_set_mb(sim) -> float:
    """Bytes the step streams through: state, forces, topology, the membrane kernel's scratch."""
    t = sim.topology
    arrays = [sim.x, sim.v, sim.forces, sim.distance, sim.closest, sim.reference_areas, t.faces, t.edges,
              t.edge_faces, t.face_edges, *sim.membrane._scratch_args]
    return sum(a.nbytes for a in arrays) / 2**20


def flip_fn(sim):
    from vwsim.geometry.flips import flip_topology

    return lambda: flip_topology(sim.x, sim.topology)


# ----------------------------------------------------------------------------- one size


def bench_size(nv: int, nps: list[int], log) -> dict:
    """Everything measured at one vesicle size: whole steps for each Np and scheme at 1 and 2
    threads, parts at Np = 702."""
    from vwsim.dynamics.simulation import Simulation
    from vwsim.assemble import build_case_meshes

    out = {"nv": nv, "by_np": {}, "parts": None}
    for np_ in nps:
        case = bench_case(nv, np_)
        meshes = build_case_meshes(case)
        sim = Simulation.from_case(case, meshes)
        c0 = sim.contacts
        sim.advance(WARMUP_STEPS)
        c1 = sim.contacts
        v2v = clone_simulation(sim, bench_case(nv, np_, "vertex_to_vertex"))
        row = {"np": np_, "contacts_start": c0, "contacts": c1, "chi": sim.chi, "bonds_v2v": v2v.contacts,
               "cutoff": sim.cutoff}
        with_parts = np_ == 702 or (702 not in nps and np_ == nps[0])
        step_v2s, n_v2s = advance_fn(sim)
        step_v2v, n_v2v = advance_fn(v2v)
        with threads(1):
            reps = _reps(step_v2s, STEP_BLOCK_S)
        items = {}
        for n in THREADS:
            items[f"step_v2s@{n}"] = Item(step_v2s, n_v2s, reps, n)
            items[f"step_v2v@{n}"] = Item(step_v2v, n_v2v, reps, n)
            items[f"adh_v2s@{n}"] = Item(adhesion_fn(sim), n_threads=n)
        items["adh_v2v"] = adhesion_fn(v2v)  # serial kernel
        query = surface_query_fn(sim)
        if query is not None:
            for n in THREADS:
                items[f"adh_query_v2s@{n}"] = Item(query, n_threads=n)
        if with_parts:
            items.update(part_fns(sim))
        stats, rounds = time_group(items)
        row.update({k: v for k, v in stats.items() if k.startswith(("step_", "adh_"))})
        for n in THREADS:
            row.setdefault(f"adh_query_v2s@{n}", None)
        row["contacts_after"] = sim.contacts
        row["bonds_v2v_after"] = v2v.contacts
        t1, t2 = THREADS
        log(f"  Nv={nv:>6} Np={np_:>5}: step v2s {row[f'step_v2s@{t1}'].fmt()} ms ({t1} thread), "
            f"{row[f'step_v2s@{t2}'].fmt()} ({t2}); v2v {row[f'step_v2v@{t1}'].fmt()} ({t1}), "
            f"{row[f'step_v2v@{t2}'].fmt()} ({t2}); adhesion v2s {row[f'adh_v2s@{t1}'].fmt()} ({t1}), "
            f"{row[f'adh_v2s@{t2}'].fmt()} ({t2}) with {c1} contacts, v2v {row['adh_v2v'].fmt()} "
            f"({row['bonds_v2v']} bonds)")
        if with_parts:
            out["parts"] = finish_parts(sim, stats, rounds, log)
        out["by_np"][np_] = row
    return out


def kernel_parts(n: int) -> tuple[str, ...]:
    """The step's kernels at n threads, as part_fns names them (the residual is the step less these)."""
    return (f"membrane@{n}", f"adh_v2s@{n}", "integration", "flips")


def part_fns(sim) -> dict:
    import numpy as np

    fl = flip_fn(sim)
    every = sim.case.membrane.flip_every
    items = {}
    F = np.zeros_like(sim.x)
    for n in THREADS:
        items[f"membrane@{n}"] = Item(membrane_kernel_fn(sim), n_threads=n)
        items[f"add_forces@{n}"] = Item(lambda: sim.membrane.add_forces(sim.x, sim.topology, F), n_threads=n)
        items[f"compute_forces@{n}"] = Item(sim.compute_forces, n_threads=n)
    items.update(membrane_pass_fns(sim))
    items.update(integration_fns(sim))
    with threads(1):
        flip_reps = max(1, _reps(fl, 0.12))
    items["flips"] = Item(fl, every, flip_reps)
    return items


def finish_parts(sim, stats, rounds, log) -> dict:
    cfg = sim.case.run
    flip_every = sim.case.membrane.flip_every
    p = {k: v for k, v in stats.items() if k.startswith(("membrane@", "add_forces@", "compute_forces@", "mk_"))}
    for k in ("integration", "kick_open", "flips"):
        p[k] = stats[k]
    passes = sum(p[k].med for k in ("mk_face", "mk_edge", "mk_vertex", "mk_force"))
    p["mk_passes"] = passes
    p["mk_rest"] = p[f"membrane@{THREADS[0]}"].med - passes
    p["flip_every"] = flip_every
    p["flip_call"] = p["flips"].scaled(flip_every)
    with tempfile.TemporaryDirectory(prefix="vwsim-bench-") as tmp:
        fns, obs = output_fns(sim, Path(tmp))
        p["observables_call"] = time_calls(fns["observables"], blocks=5)
        p["frame_call"] = time_calls(fns["frame"], blocks=3, block_s=0.3)
        p["frame_raw_call"] = time_calls(raw_frame_fn(sim, Path(tmp)), blocks=3, block_s=0.3)
        p["checkpoint_call"] = time_calls(fns["checkpoint"], blocks=3, block_s=0.3)
        obs.close()
        p["frame_kb"] = sum(f.stat().st_size for f in (Path(tmp) / "frames").glob("*.vtu")) / 1024
        p["frame_raw_kb"] = sum(f.stat().st_size for f in Path(tmp).glob("raw_*.vtu")) / 1024
    p["observables"] = p["observables_call"].scaled(1.0 / cfg.log_every)
    p["frame"] = p["frame_call"].scaled(1.0 / cfg.frame_every)
    p["checkpoint"] = p["checkpoint_call"].scaled(1.0 / cfg.checkpoint_every)
    out_med = p["observables"].med + p["frame"].med + p["checkpoint"].med
    p["output_ms"] = out_med
    for n in THREADS:
        step = stats[f"step_v2s@{n}"]
        p[f"step@{n}"] = step
        p[f"step_with_output@{n}"] = Stat(step.med + out_med, step.lo + out_med, step.hi + out_med)
        ks = kernel_parts(n)
        p[f"kernel_sum@{n}"] = sum(stats[k].med for k in ks)
        # residual per round (the parts and the step of one round ran under the same load)
        resid = [rounds[f"step_v2s@{n}"][b] - sum(rounds[k][b] for k in ks)
                 for b in range(len(rounds[f"step_v2s@{n}"]))]
        p[f"python_overhead@{n}"] = Stat(statistics.median(resid), min(resid), max(resid))
    p["working_set_mb"] = working_set_mb(sim)
    t1, t2 = THREADS
    log(f"  Nv={sim.n_vertices:>6} parts: membrane kernel {p[f'membrane@{t1}'].med:.3f} ({t1} thread) / "
        f"{p[f'membrane@{t2}'].med:.3f} ({t2}) [passes face {p['mk_face'].med:.3f}, edge {p['mk_edge'].med:.3f}, "
        f"vertex {p['mk_vertex'].med:.3f}, force {p['mk_force'].med:.3f}, rest {p['mk_rest']:.3f}], "
        f"integration {p['integration'].med:.3f}, flips/{flip_every} {p['flips'].med:.3f}, output {out_med:.3f}, "
        f"residual {p[f'python_overhead@{t1}'].fmt()} ({t1}) / {p[f'python_overhead@{t2}'].fmt()} ({t2}) ms")
    return p


# ----------------------------------------------------------------------------- run_case cross-check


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


# ----------------------------------------------------------------------------- subprocesses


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
              ("build.py", "cached_mesh_query"): "vertex_to_surface query structure via cached_mesh_query",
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
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", *args], env=env,
                          capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"child {args} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1]), wall


# ----------------------------------------------------------------------------- profile, threads, machine


PROFILED_KERNELS = ("_membrane_kernel", "_vertex_to_surface", "kick_open", "particle_open",
                    "particle_close", "_flip_sweeps")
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
    from vwsim.physics import adhesion, membrane_kernel

    kernels = {"_membrane_kernel": membrane_kernel._membrane_kernel,
               "cutoff_signed_distances": closest_point.cutoff_signed_distances,
               "_vertex_to_surface": adhesion._vertex_to_surface, "_vertex_to_vertex": adhesion._vertex_to_vertex,
               "vertex_open": ig.vertex_open, "kick_open": ig.kick_open, "closing_kick": ig.closing_kick,
               "particle_open": ig.particle_open,
               "particle_close": ig.particle_close, "_flip_sweeps": flips._flip_sweeps,
               "_mesh_quality": quality._mesh_quality}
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
    from vwsim.physics.membrane_kernel import MembraneScratch, _membrane_kernel

    mesh = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    x, faces, _ = locality_order(mesh.vertices, mesh.faces)
    topo = build_topology(faces, len(x))
    scratch = MembraneScratch.for_topology(topo).arrays()
    forces = np.zeros_like(x)
    ref = np.full(len(x), 4 * math.pi / len(x))
    h = float(np.mean(np.linalg.norm(x[topo.edges[:, 0]] - x[topo.edges[:, 1]], axis=1)))

    def call():
        _membrane_kernel(x, topo.faces, topo.edges, topo.edge_faces, topo.face_edges, 0.01, 0.0, 1.0, 4 * math.pi,
                         1.0, 4 * math.pi / 3, 50.0, ref, 1.0, 0.8 * h, 1.2 * h, False, forces, *scratch)
    return {n: time_calls(call, blocks=9, n_threads=n) for n in THREADS}


# ----------------------------------------------------------------------------- report


def verdict(value: float, target: float, unit: str, lower_is_better: bool = True) -> str:
    if value <= target:
        return f"**met** ({value:.3g} {unit} <= {target:g} {unit})".replace("  ", " ")
    return f"**missed** by {value / target:.2f}x ({value - target:+.3g} {unit})".replace("  ", " ")


def fmt_int(n: int) -> str:
    return f"{n:,}"


def scaling_plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(res["sizes"])
    nvs = [res["sizes"][n]["nv"] for n in sizes]
    parts = [res["sizes"][n]["parts"] for n in sizes]
    rows = [res["sizes"][n]["by_np"][702] for n in sizes]
    fig, ax = plt.subplots(figsize=(10.0, 5.4))
    t1, t2 = THREADS
    series = [(f"whole step, vertex_to_surface (+ output), {t2} threads",
               [p[f"step_with_output@{t2}"].med for p in parts], "o-", "k"),
              (f"whole step, vertex_to_surface (+ output), {t1} thread",
               [p[f"step_with_output@{t1}"].med for p in parts], "o:", "k"),
              (f"whole step, vertex_to_vertex, {t2} threads", [r[f"step_v2v@{t2}"].med for r in rows], "s--", "0.4"),
              (f"membrane kernel (all terms), {t2} threads", [p[f"membrane@{t2}"].med for p in parts], "^-", "C0"),
              (f"membrane kernel (all terms), {t1} thread", [p[f"membrane@{t1}"].med for p in parts], "^:", "C0"),
              (f"adhesion vertex_to_surface, {t2} threads", [r[f"adh_v2s@{t2}"].med for r in rows], "D-", "C3"),
              ("adhesion vertex_to_vertex", [r["adh_v2v"].med for r in rows], "d--", "C3"),
              ("integration", [p["integration"].med for p in parts], "x-", "C4"),
              ("edge flips (amortised)", [p["flips"].med for p in parts], "+-", "C5")]
    for label, ys, style, color in series:
        ax.plot(nvs, ys, style, color=color, label=label, ms=5)
    ref_i = nvs.index(10242) if 10242 in nvs else 0
    ref = parts[ref_i][f"step_with_output@{t2}"].med
    xs = [min(nvs) / 1.3, max(nvs) * 1.3]
    ax.plot(xs, [ref * x / nvs[ref_i] for x in xs], ":", color="k", lw=1,
            label=f"linear in Nv (through 10,242, {t2} threads)")
    ax.plot([10242], [TARGETS["step_ms"]], "*", color="C2", ms=12, label="target: 1.0 ms at 10,242")
    ax.plot(list(MEM3DG_MS), list(MEM3DG_MS.values()), "P", color="C6", ms=8, label="Mem3DG 0.0.7 Euler step")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("vesicle vertices Nv")
    ax.set_ylabel("ms per step (median wall time)")
    ax.set_title(f"vwsim step cost, cube Np = 702, {t1} and {t2} threads ({res['machine']['cores']}-core shared VM)")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_xticks(nvs)
    ax.set_xticklabels([fmt_int(n) for n in nvs])
    ax.minorticks_off()
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(res: dict, path: Path, plot_name: str) -> str:
    sizes = sorted(res["sizes"])
    S = res["sizes"]
    m = res["machine"]
    th = res["threads"]
    st = res["start"]
    t1, t2 = THREADS
    L = []
    add = L.append
    add("# Performance")
    add("")
    add("Generated by `make bench` (`.venv/bin/python scripts/bench.py`; `--quick` for Nv = 2,562 and 10,242 "
        "only). Every number below is this script's output from the run described here; rerun it to refresh. "
        "Timings are of one machine, shared: read the ranges.")
    add("")
    add(f"- Machine: {m['cpu']}, {m['cores']} cores ({m['caches']}), **shared with other jobs during the run**; "
        f"Python {m['python']}, numba {m['numba']}, numpy {m['numpy']}.")
    add(f"- Load average (1 min) {res['load_start'][0]:.2f} at the start, {res['load_end'][0]:.2f} at the end "
        f"(5 min: {res['load_start'][1]:.2f} / {res['load_end'][1]:.2f}; 2.0 means both cores busy); "
        f"the run took {res['wall_s'] / 60:.1f} min.")
    p0, p1 = res["probe_start"], res["probe_end"]
    busy = max(p0[t2].med / p0[t1].med, p1[t2].med / p1[t1].med)
    add(f"- Noise probe (the membrane kernel, all five terms, on a clean 10,242-vertex icosphere numbered for "
        f"locality, 9 blocks): {p0[t1].fmt()} ms on {t1} thread and {p0[t2].fmt()} ms on {t2} at the start, "
        f"{p1[t1].fmt()} / {p1[t2].fmt()} ms at the end. A {t2}-thread figure near the {t1}-thread one means the "
        "second core was busy with other work"
        + (f": **here {t2} threads ran at {busy:.2f}x the {t1}-thread time, so the {t2}-thread figures of this "
           "run are not to be trusted.**" if busy > PROBE_BUSY_RATIO else "."))
    par_k = th["parallel_kernels"]
    waits = ", ".join(f"{k} = {v}" for k, v in th.get("wait", {}).items() if v is not None) or "none set"
    add(f"- Threads: numba has {th['numba_num_threads']} threads (NUMBA_NUM_THREADS = {th['env'] or 'unset'}; "
        f"threading layer {th['threading_layer']}; OpenMP wait: {waits}). Of the run's {th['n_kernels']} kernels "
        f"({', '.join(f'`{k}`' for k in th['kernels'])}) "
        + (f"**{len(par_k)} are parallel**: {', '.join(f'`{k}`' for k in par_k)} (each a `prange` over 2 fixed "
           "chunks, so the results do not depend on the thread count); the others are serial. "
           if par_k else "**none is parallel**. ")
        + f"The whole step, the membrane kernel, the adhesion pass and all forces are timed on {t1} and on "
        f"{t2} threads (`numba.set_num_threads`, restored after each block); `run.threads` (default: the cores "
        "of the process) picks the count in a run.")
    add("- Format: `median [lo, hi]` in ms: the median over 7 blocks of each block's median call, and the "
        "range of the block medians (the noise). The whole step is `Simulation.advance(20)` (one flip "
        "interval, so one flip sweep per call, as in a run), ~0.4 s of calls per block; the parts are the "
        "same kernels called on the same state, ~0.12 s of calls per block. All items of one size run "
        "interleaved, block by block, so each round sees the same load.")
    add("- **Wall-clock time.** Every figure is wall time (`time.perf_counter`, the timer's own overhead "
        "subtracted). Earlier versions of this report used the calling thread's CPU time, which left out the "
        "neighbours' time slices on this shared machine; with two parallel kernels it would also leave out "
        "the second thread's share of the work (and count nothing of the wait for it), so it no longer "
        "measures the step. Wall time does include other jobs' interference: a load average above "
        f"{m['cores']}, a drift of the noise probe between start and end, or wide [lo, hi] ranges mean the "
        f"figures are high; the {t2}-thread columns suffer first, because they need both cores at once.")
    add("")
    add("## The case")
    add("")
    add(f"Spherical vesicle (Nv vertices, area 4 pi) and the paper's superellipsoid cube (n = 6), Np vertices, "
        f"R_p = {CUBE_RP} (the size of scripts/bench_adhesion.py; the paper's R_p = 0.2 puts only ~150 "
        "vertices of a 10,242-vertex vesicle in the cutoff), placed face-down on the north pole with gap 0, "
        f"then {WARMUP_STEPS} steps so the contact patch forms; everything else default (mobile particle, "
        "u_mod = 4, r_c = auto, flips every 20 steps, log / frame / checkpoint every 100 / 1,000 / 10,000 "
        "steps, kT = 0). The vesicle mesh is numbered for locality as every run builds it "
        "(`vwsim.geometry.ordering.locality_order`). vertex_to_vertex runs on a copy of the same state. "
        "'contacts': vesicle vertices with d < r_c (vertex_to_surface); 'bonds': mutual-nearest bonds within "
        "r_c (vertex_to_vertex).")
    add("")
    # ---- targets
    t10 = S.get(10242)
    cs = st["cached"]
    cs_total = cs["import"] + cs["meshes"] + cs["simulation"] + cs["first_step"]
    add(f"## Targets (issue 8, with those of issues 3-5; the whole step judged on {t2} threads, the membrane "
        f"on {t1})")
    add("")
    add("| target | measured | verdict |")
    add("|---|---|---|")
    if t10:
        p10 = t10["parts"]
        r10 = t10["by_np"][702]
        w = p10[f"step_with_output@{t2}"].med
        w1 = p10[f"step_with_output@{t1}"].med
        add(f"| whole step, Nv = 10,242, Np = 702, vertex_to_surface, output at the default cadence, <= 1.0 ms | "
            f"{w:.3f} ms on {t2} threads (advance alone {p10[f'step@{t2}'].fmt()}); {w1:.3f} ms on {t1} | "
            f"{verdict(w, TARGETS['step_ms'], 'ms')} |")
        if 40962 in S:
            p40 = S[40962]["parts"]
            w40 = p40[f"step_with_output@{t2}"].med
            ratio = w40 / w
            r1 = p40[f"step_with_output@{t1}"].med / w1
            s40, s10 = p40[f"step_with_output@{t2}"], p10[f"step_with_output@{t2}"]
            add(f"| linear in Nv: the 40,962 step at most 4.5x the 10,242 one | {w40:.3f} / {w:.3f} ms = "
                f"{ratio:.2f}x on {t2} threads (from the block ranges {s40.lo / s10.hi:.2f}x to "
                f"{s40.hi / s10.lo:.2f}x); {r1:.2f}x on {t1} | {verdict(ratio, TARGETS['scaling'], 'x')}"
                + (" - borderline: the range straddles 4.5x" if s40.lo / s10.hi <= TARGETS["scaling"] <= s40.hi / s10.lo
                   else "") + " |")
        else:
            add("| linear in Nv: the 40,962 step at most 4.5x the 10,242 one | not run (no 40,962 in this run) | - |")
        share = r10[f"adh_v2s@{t2}"].med / r10[f"step_v2s@{t2}"].med
        share_v = r10["adh_v2v"].med / r10[f"step_v2v@{t2}"].med
        add(f"| adhesion at most 20% of a step (10,242 / 702, {t2} threads) | vertex_to_surface "
            f"{r10[f'adh_v2s@{t2}'].med:.3f} ms = {100 * share:.1f}%; vertex_to_vertex {r10['adh_v2v'].med:.3f} "
            f"ms = {100 * share_v:.1f}% | v2s {verdict(100 * share, 100 * TARGETS['adhesion_share'], '%')}; "
            f"v2v {verdict(100 * share_v, 100 * TARGETS['adhesion_share'], '%')} |")
        osh = p10["output_ms"] / p10[f"step@{t2}"].med
        rc = res["run_case"].get(10242)
        rc_txt = (f"; `run_case` cross-check ({rc['threads']} threads) {100 * rc['share']:+.1f}% of the loop, "
                  f"{100 * rc['call_share']:+.1f}% of the call ({rc['steps']} steps)" if rc else "")
        add(f"| output at the default cadence under 5% of the run (10,242) | {p10['output_ms']:.4f} ms/step = "
            f"{100 * osh:.2f}% of the {t2}-thread step{rc_txt} | "
            f"{verdict(100 * osh, 100 * TARGETS['output_share'], '%')} |")
    add(f"| cached start under 5 s: import + meshes + first forces + first step (10,242 / 702) | "
        f"{cs_total:.2f} s (whole process, interpreter to exit with every first call: {st['cached_wall']:.2f} s) "
        f"| {verdict(cs_total, TARGETS['start_s'], 's')} |")
    mem40 = [v for k, v in res["memory"].items() if k.startswith("40962")]
    if mem40:
        add(f"| peak memory under 1 GB at 40,962 vertices | {max(mem40):.0f} MB (peak RSS of a `run_case` with "
            f"every writer) | {verdict(max(mem40), TARGETS['memory_mb'], 'MB')} |")
    else:
        add("| peak memory under 1 GB at 40,962 vertices | not run (no 40,962 in this run) | - |")
    if t10:
        add(f"| (issue 5) whole step, 10,242 / 702, <= 1.5 ms ({t2} threads, with output) | {w:.3f} ms "
            f"({w1:.3f} on {t1}) | {verdict(w, 1.5, 'ms')} |")
        af1 = p10[f"add_forces@{t1}"].med
        add(f"| (issue 3) membrane energy + all forces, 10,242, <= 1.5 ms single-threaded | "
            f"`MembraneModel.add_forces` {af1:.3f} ms on {t1} thread (the kernel alone "
            f"{p10[f'membrane@{t1}'].med:.3f}; on {t2} threads {p10[f'add_forces@{t2}'].med:.3f}) | "
            f"{verdict(af1, 1.5, 'ms')} |")
        a2, a1 = r10[f"adh_v2s@{t2}"].med, r10[f"adh_v2s@{t1}"].med
        cap = res.get("adhesion_cap")
        if cap:
            c2, c1 = cap[t2].med, cap[t1].med
            add(f"| (issue 4) adhesion pass, 10,242 vertices with ~1,500 in the cutoff, <= 0.3 ms ({t2} threads) | "
                f"{c2:.3f} ms with {cap['contacts']} contacts on the 728-vertex cube (scripts/bench_adhesion.py's "
                f"cap; {c1:.3f} on {t1}); in the step above, 10,242 / 702 with {r10['contacts']} contacts, "
                f"{a2:.3f} ms ({a1:.3f} on {t1}) | {verdict(c2, 0.3, 'ms')} |")
        else:
            add(f"| (issue 4) adhesion pass, 10,242 / 702, <= 0.3 ms ({t2} threads) | {a2:.3f} ms with "
                f"{r10['contacts']} contacts ({a1:.3f} on {t1}; the issue's figure is for ~1,500) | "
                f"{verdict(a2, 0.3, 'ms')} |")
    add("")
    if t10:
        s2562 = S[2562]["parts"] if 2562 in S and S[2562]["parts"] else None
        add(f"**Against Mem3DG 0.0.7** (74 ms per Euler step at 10,242 on this machine, 11 ms at 2,562; "
            f"issue 8): vwsim's whole step with output is **{74.0 / w:.0f}x faster at 10,242** on {t2} threads "
            f"({74.0 / w1:.0f}x on {t1})"
            + (f" and {11.0 / s2562[f'step_with_output@{t2}'].med:.0f}x at 2,562" if s2562 else "")
            + f" (the issue asks for above 70x, i.e. 1.0 ms). The exact-gradient cotangent prototype's bending "
              f"kernel took 1.9 ms single-threaded here; vwsim's membrane kernel, with all five terms (bending, "
              f"area, volume, local area, tethers), takes {p10[f'membrane@{t1}'].med:.2f} ms on {t1} thread and "
              f"{p10[f'membrane@{t2}'].med:.2f} ms on {t2}; the step also carries adhesion, flips and "
              f"integration.")
        add("")
    # ---- whole step table
    add("## Whole step and adhesion, by vesicle and particle size")
    add("")
    add("ms per step (wall). Adhesion: one pass as `Simulation.compute_forces` makes it "
        "(`AdhesionModel._energy_forces`: query + energy + exact forces); query: vertex_to_surface's cull, "
        "frame change and closest-point query (`cutoff_signed_distances`, parallel) called on their own (the "
        "rest of its pass is the energy and force assembly). vertex_to_vertex's kernel is serial: one column. "
        f"Shares: of the {t2}-thread step.")
    add("")
    add(f"| Nv | Np | contacts (v2v bonds) | whole step v2s, {t1} thread | {t2} threads | whole step v2v, {t1} "
        f"thread | {t2} threads | adhesion v2s, {t1} thread | {t2} threads | of which query, {t2} threads "
        "| adhesion v2v | adhesion share v2s / v2v |")
    add("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in sizes:
        for np_, r in sorted(S[n]["by_np"].items()):
            q = r[f"adh_query_v2s@{t2}"].fmt() if r[f"adh_query_v2s@{t2}"] else "n/a"
            add(f"| {fmt_int(n)} | {fmt_int(np_)} | {r['contacts']}-{r['contacts_after']} ({r['bonds_v2v']}) | "
                f"{r[f'step_v2s@{t1}'].fmt()} | {r[f'step_v2s@{t2}'].fmt()} | {r[f'step_v2v@{t1}'].fmt()} | "
                f"{r[f'step_v2v@{t2}'].fmt()} | {r[f'adh_v2s@{t1}'].fmt()} | {r[f'adh_v2s@{t2}'].fmt()} | {q} | "
                f"{r['adh_v2v'].fmt()} | {100 * r[f'adh_v2s@{t2}'].med / r[f'step_v2s@{t2}'].med:.0f}% / "
                f"{100 * r['adh_v2v'].med / r[f'step_v2v@{t2}'].med:.0f}% |")
    add("")
    add("Contacts: when timing started - after it (the state moves on while it is timed).")
    add("")
    # ---- parts table
    add("## The step by part (Np = 702, vertex_to_surface)")
    add("")
    add(f"Serial kernels have one row (the thread count does not matter to them). The membrane kernel's passes "
        f"(vwsim.physics.membrane_kernel) are called on their own over their full range, on one thread, on a "
        f"copy of the kernel's scratch; 'rest' is the {t1}-thread kernel less passes 1-4: pass 5 (chunk 1's "
        "forces added in), zeroing the accumulators, the energies and the `prange` scheduling.")
    add("")
    both = 10242 in S and 40962 in S
    add("| part | " + " | ".join(f"Nv = {fmt_int(n)}" for n in sizes) + (" | 40,962 / 10,242" if both else "")
        + " |")
    add("|---|" + "---:|" * (len(sizes) + (1 if both else 0)))

    def prow(label, key=None, getter=None, digits=3, ratio=True):
        vals = [getter(n) if getter else S[n]["parts"][key] for n in sizes]
        cells = [(v.fmt(digits) if isinstance(v, Stat) else "n/a" if v is None else v if isinstance(v, str)
                  else f"{v:.{digits}f}") for v in vals]
        line = f"| {label} | " + " | ".join(cells)
        if both:
            a, b = vals[sizes.index(10242)], vals[sizes.index(40962)]
            a = a.med if isinstance(a, Stat) else a
            b = b.med if isinstance(b, Stat) else b
            line += (f" | {b / a:.2f}x" if ratio and isinstance(a, float) and isinstance(b, float) and a > 0
                     else " | -")
        add(line + " |")
    every = S[sizes[0]]["parts"]["flip_every"]
    prow(f"**membrane kernel** (`_membrane_kernel`, all five terms), {t1} thread", f"membrane@{t1}")
    prow(f"(the same, {t2} threads)", f"membrane@{t2}")
    prow("... pass 1, faces: area vectors, A, V, barycentric and Voronoi vertex areas", "mk_face")
    prow("... pass 2, edges: dihedral angles, integrated curvature, tethers", "mk_edge")
    prow("... pass 3, vertices: H, E_bend, E_loc, force weights", "mk_vertex", digits=4)
    prow("... pass 4, faces: every force", "mk_force")
    prow(f"... rest ({t1}-thread kernel less passes 1-4)", "mk_rest", digits=4, ratio=False)
    prow(f"membrane total (`MembraneModel.add_forces`), {t1} thread", f"add_forces@{t1}")
    prow(f"(the same, {t2} threads)", f"add_forces@{t2}")
    prow(f"adhesion vertex_to_surface (pass), {t1} thread", getter=lambda n: S[n]["by_np"][702][f"adh_v2s@{t1}"])
    prow(f"(the same, {t2} threads)", getter=lambda n: S[n]["by_np"][702][f"adh_v2s@{t2}"])
    for nt in THREADS:
        prow(f"... of which query (cull + frame + closest point), {nt} thread{'s' if nt > 1 else ''}",
             getter=lambda n, nt=nt: S[n]["by_np"][702][f"adh_query_v2s@{nt}"])
    prow("adhesion vertex_to_vertex (pass; instead of v2s; serial)", getter=lambda n: S[n]["by_np"][702]["adh_v2v"])
    prow(f"all forces (`Simulation.compute_forces`), {t1} thread", f"compute_forces@{t1}")
    prow(f"(the same, {t2} threads)", f"compute_forces@{t2}")
    prow("integration (`particle_open`, energy check, `particle_close`, `kick_open`)",
         "integration", digits=4)
    prow("... `kick_open` (closing B + the next B A O A of the vertices, with the guard's max |v|^2, 2 threads)",
         "kick_open", digits=4)
    prow(f"edge flips, amortised (one sweep / {every})", "flips", digits=4)
    prow("(one flip sweep)", "flip_call")
    for nt in THREADS:
        prow(f"residual per round, {nt} thread{'s' if nt > 1 else ''}: the step - (membrane kernel + adhesion "
             "+ integration + flips): Python loop, wrappers, dispatch, the parts' slow-down in sequence",
             f"python_overhead@{nt}", ratio=False)
    prow(f"**whole step (`Simulation.advance`), {t1} thread**", f"step@{t1}")
    prow(f"**(the same, {t2} threads)**", f"step@{t2}")
    prow("observables row / 100", "observables", digits=4)
    prow("(one observables row + CSV line)", "observables_call")
    prow("VTU frame / 1,000", "frame", digits=4)
    prow("(one frame, vesicle + particle, meshio zlib)", "frame_call")
    prow("(the same frame, compression=None: not used by the run)", "frame_raw_call")
    prow("(frame size zlib / uncompressed, kB)", getter=lambda n: f"{S[n]['parts']['frame_kb']:.0f} / "
         f"{S[n]['parts']['frame_raw_kb']:.0f}", ratio=False)
    prow("checkpoint / 10,000", "checkpoint", digits=5)
    prow("(one checkpoint, h5py + fsync)", "checkpoint_call")
    prow(f"**whole step + output at the default cadence, {t1} thread**", f"step_with_output@{t1}")
    prow(f"**(the same, {t2} threads)**", f"step_with_output@{t2}")
    prow(f"output share of the {t2}-thread step, %",
         getter=lambda n: 100 * S[n]["parts"]["output_ms"] / S[n]["parts"][f"step@{t2}"].med, digits=2, ratio=False)
    prow("arrays one step streams through, MB", getter=lambda n: S[n]["parts"]["working_set_mb"], digits=1)
    add("")
    # ---- run_case
    if res["run_case"]:
        add("## Output through `run_case` (cross-check)")
        add("")
        add("Three `run_case` runs per mode, alternated, on the run's own thread count: default cadence against "
            "log_every = steps, frame_every = 0, checkpoint_every = 0. Loop: the loop's wall time in "
            "summary.json, fastest run of each mode. Call: the median wall time of the whole `run_case` call "
            "less that of a 1-step run (the setup). Both modes write the row at step 0, the last row and the "
            "final checkpoint; the default mode adds a row every 100 steps and a frame at step 0 and every "
            "1,000.")
        add("")
        add("| Nv | threads | steps | default cadence, ms/step loop (call) | no output, ms/step loop (call) | "
            "output, loop (call) | loop wall of the runs, s |")
        add("|---:|---:|---:|---:|---:|---:|---|")
        for n, rc in sorted(res["run_case"].items()):
            add(f"| {fmt_int(n)} | {rc['threads']} | {rc['steps']} | {rc['ms_default']:.3f} "
                f"({rc['call_ms_default']:.3f}) | {rc['ms_off']:.3f} ({rc['call_ms_off']:.3f}) | "
                f"{100 * rc['share']:+.1f}% ({100 * rc['call_share']:+.1f}%) | default "
                f"{', '.join(f'{x:.2f}' for x in rc['default_s'])}; off {', '.join(f'{x:.2f}' for x in rc['off_s'])} |")
        add("")
        add("Between whole runs on a shared machine a few percent is within the noise; the per-call figures "
            "above are the precise measure.")
        add("")
    # ---- memory and start
    add("## Peak memory")
    add("")
    add("VmHWM (peak resident set) of a fresh process running `run_case` for 100 steps with a row, a frame "
        "and a checkpoint every 50 steps.")
    add("")
    add("| process | peak RSS, MB |")
    add("|---|---:|")
    for k, v in res["memory"].items():
        label = ("imports only (python, numpy, numba, vwsim)" if k == "imports" else
                 f"Nv = {fmt_int(int(k.split('/')[0]))}, Np = {fmt_int(int(k.split('/')[1]))}")
        add(f"| {label} | {v:.0f} |")
    add("")
    add("## Start time")
    add("")
    add(f"Nv = {fmt_int(st['nv'])}, Np = {st['np']}, phases timed inside a fresh process, seconds. First run: an "
        "empty NUMBA_CACHE_DIR, so every kernel compiles; cached: a second process on the same cache.")
    add("")
    cold, warm = st["cold"], st["cached"]
    add("| phase | first run (compile) | cached |")
    add("|---|---:|---:|")
    labels = {"import": "import vwsim, numba", "meshes": "build_case_meshes (meshes from the mesh cache, placement)",
              "simulation": "Simulation.from_case (particle query structure, first forces)",
              "first_step": "first step", "first_flips": "steps 2-20 (first flip sweep)",
              "first_output": "first row, frame, checkpoint",
              "v2v": "first vertex_to_vertex step (not in the totals)",
              "query_build": "build_mesh_query again, uncached, kernels loaded (not in the totals)"}
    for k, lab in labels.items():
        add(f"| {lab} | {cold[k]:.2f} | {warm[k]:.2f} |" if cold else f"| {lab} | - | {warm[k]:.2f} |")
    ct = (cold["import"] + cold["meshes"] + cold["simulation"] + cold["first_step"]) if cold else None
    add(f"| **import + meshes + first forces + first step** | **{ct:.2f}** | **{cs_total:.2f}** |" if cold else
        f"| **import + meshes + first forces + first step** | - | **{cs_total:.2f}** |")
    add("| whole process (interpreter start to exit, all phases) | "
        + (f"{st['cold_wall']:.2f}" if cold else "-") + f" | {st['cached_wall']:.2f} |")
    add("")
    add("Where a cached start goes (cProfile of a third, cached process; cumulative seconds, under the "
        f"profiler; its phases: {', '.join(f'{k} {v:.2f}' for k, v in st['profile_phases'].items())}):")
    add("")
    add("| function | seconds |")
    add("|---|---:|")
    for k, v in sorted(st["profile"].items(), key=lambda kv: -kv[1]):
        add(f"| {k} | {v:.2f} |")
    add("")
    add(f"![scaling]({plot_name})")
    add("")
    add(f"`{plot_name}`: ms per step against Nv (log-log) for the whole step and its parts on {t1} and {t2} "
        f"threads, a line linear in Nv through the 10,242 whole step ({t2} threads), the 1.0 ms target and "
        "Mem3DG's Euler step.")
    add("")
    # ---- what bounds the misses
    add("## What bounds the misses")
    add("")
    if t10:
        mk1, mk2 = p10[f"membrane@{t1}"].med, p10[f"membrane@{t2}"].med
        s1, s2 = p10[f"step@{t1}"].med, p10[f"step@{t2}"].med
        a1, a2 = r10[f"adh_v2s@{t1}"].med, r10[f"adh_v2s@{t2}"].med
        po1, po2 = p10[f"python_overhead@{t1}"], p10[f"python_overhead@{t2}"]
        passes = [("face pass", p10["mk_face"].med), ("edge pass", p10["mk_edge"].med),
                  ("vertex pass", p10["mk_vertex"].med), ("force pass", p10["mk_force"].med),
                  ("rest", p10["mk_rest"])]
        serial = p10["integration"].med + p10["flips"].med
        add(f"**The whole step at 10,242 ({w:.2f} ms with output on {t2} threads, against 1.0 ms; "
            f"{w1:.2f} ms on {t1}).** On {t1} thread the membrane kernel takes {mk1:.2f} ms "
            f"({100 * mk1 / s1:.0f}% of the {s1:.2f} ms step): "
            + ", ".join(f"{k} {v:.3f}" for k, v in passes)
            + f" ms. On {t2} threads it takes {mk2:.2f} ms (a speed-up of {mk1 / mk2:.2f}x; 2.0x would be "
            "perfect), "
            f"the adhesion pass {a2:.3f} ms ({a1:.3f} on {t1}), and the rest of the step, integration "
            f"{p10['integration'].med:.3f} (two cores) and flips amortised {p10['flips'].med:.3f} (serial), "
            f"{serial:.3f} ms. These "
            f"kernels sum to {p10[f'kernel_sum@{t2}']:.2f} ms of the {s2:.2f} ms {t2}-thread step "
            f"({p10[f'kernel_sum@{t1}']:.2f} of {s1:.2f} on {t1}); the residual per interleaved round is "
            f"{po2.fmt()} ms on {t2} threads ({po1.fmt()} on {t1}). It holds the Python loop, the wrappers "
            f"(`add_forces`, `compute_forces`) and dispatch, but also the kernels' own slow-down in sequence: "
            f"each part above is timed alone, repeatedly, on caches it filled itself, while in the step each "
            f"runs after the others have streamed the mesh through the caches. `compute_forces` alone takes "
            f"{p10[f'compute_forces@{t2}'].med:.3f} ms on {t2} threads against "
            f"{mk2 + a2:.3f} for the membrane kernel and the adhesion pass timed apart.")
        pk = res.get("profile_kernels") or {}
        if pk:
            in_seq = sum(pk.values())
            add("")
            add(f"In the profile below (`advance(200)` on {res.get('profile_threads', t2)} threads, "
                f"{res['profile_ms']:.2f} ms/step under the profiler), the kernels' dispatcher entries (numba "
                f"code is opaque to cProfile) take, per step: "
                + ", ".join(f"`{k}` {v:.3f}" for k, v in pk.items())
                + f" ms, {in_seq:.2f} ms in all; the rest, {res['profile_ms'] - in_seq:.2f} ms, is Python "
                f"(and the profiler's own cost). Timed alone the membrane kernel takes {mk2:.3f} ms and the "
                f"adhesion pass {a2:.3f} ms on {t2} threads.")
            if "kick_open" in pk:
                ko = p10["kick_open"].med
                add("")
                add(f"The clearest case is the vertex update `kick_open`: {pk['kick_open']:.3f} ms a step inside "
                    f"the step against {ko:.3f} ms called alone on the same arrays ({pk['kick_open'] / ko:.1f}x). "
                    "It does the same arithmetic either way; in the step the adhesion pass before it (its cull "
                    "reads x and writes the distances of every vertex on the calling core) has pushed that "
                    "core's half of x, v and F out of its cache, so it waits on memory and the other core waits "
                    "for it (docs/performance_notes.md, \"The step call by call\"). Each part of the step is fast "
                    "on its own; what the step adds is moving the mesh's arrays between the parts and between "
                    "the cores.")
        add("")
        add(f"Dispatch: a call of a trivial numba kernel costs {res['dispatch_us']:.2f} us here and `advance` "
            f"makes {res['profile_calls']} Python-visible calls per step, so the Python layer is of the order of "
            f"{res['profile_calls'] * res['dispatch_us'] / 1e3:.3f} ms plus numpy and dataclass work. To reach "
            f"1.0 ms on {t2} threads the step must lose {max(w - TARGETS['step_ms'], 0.0):.2f} ms: the membrane "
            f"kernel on {t2} threads ({mk2:.2f} ms) is the largest part; the serial parts (flips, "
            f"adhesion assembly, output) do not shrink with the second core.")
        add("")
        add(f"cProfile of `advance(200)` at Nv = 10,242 / 702 on {res.get('profile_threads', t2)} threads, by own "
            f"time ({res['profile_ms']:.2f} ms/step under the profiler):")
        add("")
        add("```")
        add(res["profile"])
        add("```")
        add("")
        if 40962 in S:
            p40 = S[40962]["parts"]
            r40 = S[40962]["by_np"][702]
            cache = m["caches"].split(", ")[-1] if m["caches"] else "last-level"
            add(f"**Scaling 10,242 -> 40,962 ({w40 / w:.2f}x against 4.5x on {t2} threads).** By part (last "
                f"column of the parts table; linear is 4.0x): membrane kernel "
                f"{p40[f'membrane@{t1}'].med / mk1:.2f}x on {t1} thread and {p40[f'membrane@{t2}'].med / mk2:.2f}x "
                f"on {t2} (face pass {p40['mk_face'].med / p10['mk_face'].med:.2f}x, edge pass "
                f"{p40['mk_edge'].med / p10['mk_edge'].med:.2f}x, force pass "
                f"{p40['mk_force'].med / p10['mk_force'].med:.2f}x), adhesion "
                f"{r40[f'adh_v2s@{t2}'].med / a2:.2f}x (with {r40['contacts']} against {r10['contacts']} "
                f"contacts), integration {p40['integration'].med / p10['integration'].med:.2f}x, flips "
                f"{p40['flips'].med / p10['flips'].med:.2f}x. The work per vertex is constant; what changes is "
                f"where the data lives: one step streams through about {p10['working_set_mb']:.1f} MB of arrays "
                f"at 10,242 and {p40['working_set_mb']:.1f} MB at 40,962 (the {cache} cache), so more of the "
                f"indexed gathers and scatters (x[faces[f, k]], forces[...] +=) go to memory even with the "
                f"locality numbering; a ratio above 4.0x is that, plus noise.")
            add("")
        add(f"**Adhesion** is {100 * share:.0f}% of the {t2}-thread step (vertex_to_surface) at 10,242 / 702 "
            f"with {r10['contacts']} contacts; vertex_to_vertex costs "
            f"{r10['adh_v2v'].med / r10[f'adh_v2s@{t2}'].med:.1f}x as much (nearest-vertex searches both ways, "
            f"every step, serial).")
        add("")
    prof = st["profile"]
    qb = warm["query_build"]
    add(f"**Start.** A cached start spends, by phase, import {cs['import']:.2f} s, meshes {cs['meshes']:.2f} s, "
        f"first forces {cs['simulation']:.2f} s, first step {cs['first_step']:.2f} s. In the profile: loading "
        f"the cached kernels (numba `load_overload`) "
        f"{prof.get('numba: load cached kernels (load_overload)', float('nan')):.2f} s; kernels compiled "
        f"from scratch {prof.get('numba: compiled from scratch (should be 0 when cached)', 0.0):.2f} s (non-zero "
        f"means a kernel was not cached, or a source file changed between the runs); the vertex_to_surface "
        f"query structure is read from its disk cache (`cached_mesh_query`) in a run, and takes {qb:.2f} s to "
        f"build uncached with its kernels loaded; `place_particle` "
        f"{prof.get('place_particle', float('nan')):.2f} s (it bisects the particle's offset with a "
        f"triangle-pair distance search at every start; the meshes are cached, the pose is not). The first-run "
        f"figure is numba compiling the step's kernels (LLVM) once per machine and source version.")
    add("")
    add("## Reproduce")
    add("")
    add("    make bench                                   # writes docs/performance.md and docs/scaling.png")
    add("    .venv/bin/python scripts/bench.py --quick    # 2,562 and 10,242 only; prints")
    add("")
    add("Single-term benchmarks with more repeats: scripts/bench_membrane.py (the membrane kernel on "
        "icospheres, 1 and 2 threads), scripts/bench_adhesion.py (adhesion on a synthetic ~1,500-vertex "
        "wrapped cap) and scripts/bench_local_area.py (the standalone local-area reference kernels, with an "
        "exactness check).")
    add("")
    add("Hand-written notes on why the step is built as it is (kernel design, caches), each with its own "
        "measurements: docs/performance_notes.md (this file is regenerated by make bench).")
    add("")
    text = "\n".join(L)
    path.write_text(text)
    return text


# ----------------------------------------------------------------------------- main


def main(argv=None):
    ap = argparse.ArgumentParser(description="vwsim benchmark (make bench)")
    ap.add_argument("--quick", action="store_true", help="Nv = 2,562 and 10,242 only; writes nothing unless --write")
    ap.add_argument("--write", action="store_true", help="with --quick: write the docs anyway")
    ap.add_argument("--sizes", default=None, help="comma-separated vesicle sizes instead of the default ones "
                                                  "(a quick check of this script; writes nothing unless --write)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "performance.md"))
    ap.add_argument("--plot", default=str(ROOT / "docs" / "scaling.png"))
    ap.add_argument("--json", default=None, help="also dump the raw results here")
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
