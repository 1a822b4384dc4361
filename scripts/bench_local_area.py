"""Time and check the standalone local area kernels (vwsim.physics.local_area) against the
kernels they replaced.

Usage:

    .venv/bin/python scripts/bench_local_area.py                 # 2,562, 10,242, 40,962
    .venv/bin/python scripts/bench_local_area.py --sizes 10242 --blocks 21

The reference is a verbatim copy of the previous kernels (below, ``ref_*``, compiled here
with cache=False), so the comparison does not depend on the module under test. On jittered
icospheres (trimesh icosphere, vertices moved by a normal jitter of 0.1 mean edge lengths,
seeded; reference areas 4 pi / N) it checks, for both vertex areas, energy and forces of
``local_area_kernel``, the vertex areas of ``vertex_area_kernel``, the forces of
``add_weighted_area_forces`` (random weights) against the reference: |dE| / |E| and
max_i |dF_i| / max_i |F_i| (|.| the Euclidean norm of a vertex's force) must be below 1e-13.
It exits with status 1 if any is not. For information (not checked against that tolerance:
it is a different formula, summed in two chunks) it also prints the local-area term of the
fused membrane kernel (vwsim.physics.membrane_kernel, every other modulus zero) against the
same reference.

The run does not call these kernels any more: ``MembraneModel.add_forces`` evaluates the
local-area term inside the fused membrane kernel (timed by scripts/bench_membrane.py and
make bench). They stay as the reference implementation of vwsim.physics.local_area.

Timing: the calling thread's CPU time (time.thread_time; the kernels are single-threaded),
because the machine is shared: under a load above the core count wall time measures the
neighbours. Every item of one size runs interleaved, block by block, in alternating order, so
each round sees the same load; per block the median over ``repeats`` calls, reported as the
median over blocks and [lowest, highest] block median (the noise).
"""
import argparse
import os
import time

import numba
import numpy as np
import trimesh

from vwsim.geometry.topology import build_topology
from vwsim.physics.local_area import (add_weighted_area_forces, local_area_kernel, vertex_area_kernel,
                                      uniform_reference_areas)
from vwsim.physics.membrane_kernel import run_membrane_kernel

TOLERANCE = 1e-13
SUBDIVISIONS = {642: 3, 2562: 4, 10242: 5, 40962: 6}

# ------------------------------------------------------------- reference: the previous kernels
ref_jit = numba.njit(cache=False, fastmath=False, nogil=True)


@ref_jit
def _edge(vertices, i, j):
    """x_i - x_j as a tuple."""
    return (vertices[i, 0] - vertices[j, 0], vertices[i, 1] - vertices[j, 1],
            vertices[i, 2] - vertices[j, 2])


@ref_jit
def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@ref_jit
def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


@ref_jit
def ref_vertex_areas(vertices, faces, voronoi, areas, frames):
    """Vertex areas into ``areas`` (N,) (Voronoi if ``voronoi`` else barycentric) and,
    per face, frames[f] = (N_x, N_y, N_z, 1 / |N|, c_0, c_1, c_2) into ``frames`` (F, 7)
    for the force pass (N = e_1 x e_2, c_m the corner cotangents; zeros if degenerate)."""
    areas[:] = 0.0
    for f in range(faces.shape[0]):
        p0, p1, p2 = faces[f, 0], faces[f, 1], faces[f, 2]
        e0 = _edge(vertices, p2, p1)
        e1 = _edge(vertices, p0, p2)
        e2 = _edge(vertices, p1, p0)
        n = _cross(e1, e2)
        n2a = np.sqrt(_dot(n, n))
        frames[f, 0], frames[f, 1], frames[f, 2] = n
        if n2a == 0.0:
            frames[f, 3:] = 0.0
            continue
        inv = 1.0 / n2a
        c0 = -_dot(e1, e2) * inv
        c1 = -_dot(e2, e0) * inv
        c2 = -_dot(e0, e1) * inv
        frames[f, 3], frames[f, 4], frames[f, 5], frames[f, 6] = inv, c0, c1, c2
        if voronoi:
            a0 = 0.125 * _dot(e0, e0) * c0
            a1 = 0.125 * _dot(e1, e1) * c1
            a2 = 0.125 * _dot(e2, e2) * c2
            areas[p0] += a1 + a2
            areas[p1] += a2 + a0
            areas[p2] += a0 + a1
        else:
            areas[p0] += n2a / 6.0
            areas[p1] += n2a / 6.0
            areas[p2] += n2a / 6.0


@ref_jit
def _add_force(forces, p, g):
    """forces[p] -= g."""
    forces[p, 0] -= g[0]
    forces[p, 1] -= g[1]
    forces[p, 2] -= g[2]


@ref_jit
def _voronoi_corner_gradient(ek, ek1, ek2, wk, wk1, wk2, lk, lk1, lk2, ck1, ck2, n, inv, phi):
    """dPhi/dp_k of one face for the Voronoi area (formula in the module docstring);
    n = N unnormalised, inv = 1 / |N|."""
    nxe = _cross(n, ek)
    a = 0.25 * wk1 * ck1
    b = 0.25 * wk2 * ck2
    u = 0.125 * wk * lk * inv
    v = 0.125 * (wk1 * lk1 - wk2 * lk2) * inv
    t = phi * inv * inv  # Phi / |N| n_hat = Phi / |N|^2 N
    return (a * ek1[0] - b * ek2[0] + u * (ek1[0] - ek2[0]) + v * ek[0] - t * nxe[0],
            a * ek1[1] - b * ek2[1] + u * (ek1[1] - ek2[1]) + v * ek[1] - t * nxe[1],
            a * ek1[2] - b * ek2[2] + u * (ek1[2] - ek2[2]) + v * ek[2] - t * nxe[2])


@ref_jit
def ref_add_weighted_area_forces(vertices, faces, frames, weights, voronoi, forces):
    """forces -= grad (sum_i weights_i A_i), weights fixed; Voronoi A_i if ``voronoi``."""
    for f in range(faces.shape[0]):
        inv = frames[f, 3]
        if inv == 0.0:
            continue
        p0, p1, p2 = faces[f, 0], faces[f, 1], faces[f, 2]
        e0 = _edge(vertices, p2, p1)
        e1 = _edge(vertices, p0, p2)
        e2 = _edge(vertices, p1, p0)
        n = (frames[f, 0], frames[f, 1], frames[f, 2])
        s0, s1, s2 = weights[p0], weights[p1], weights[p2]
        if not voronoi:
            # dPhi/dp_k = (s_0 + s_1 + s_2) / 6 n_hat x e_k
            scale = (s0 + s1 + s2) / 6.0 * inv
            m = (scale * n[0], scale * n[1], scale * n[2])
            _add_force(forces, p0, _cross(m, e0))
            _add_force(forces, p1, _cross(m, e1))
            _add_force(forces, p2, _cross(m, e2))
            continue
        c0, c1, c2 = frames[f, 4], frames[f, 5], frames[f, 6]
        l0, l1, l2 = _dot(e0, e0), _dot(e1, e1), _dot(e2, e2)
        w0 = s1 + s2
        w1 = s2 + s0
        w2 = s0 + s1
        phi = 0.125 * (w0 * l0 * c0 + w1 * l1 * c1 + w2 * l2 * c2)
        _add_force(forces, p0, _voronoi_corner_gradient(e0, e1, e2, w0, w1, w2, l0, l1, l2,
                                                        c1, c2, n, inv, phi))
        _add_force(forces, p1, _voronoi_corner_gradient(e1, e2, e0, w1, w2, w0, l1, l2, l0,
                                                        c2, c0, n, inv, phi))
        _add_force(forces, p2, _voronoi_corner_gradient(e2, e0, e1, w2, w0, w1, l2, l0, l1,
                                                        c0, c1, n, inv, phi))


@ref_jit
def ref_local_area_energy_forces(vertices, faces, k_loc, reference_areas, voronoi, forces):
    """Add -grad E_loc into ``forces`` (N, 3) and return E_loc (the previous kernel)."""
    s = np.empty(vertices.shape[0])
    frames = np.empty((faces.shape[0], 7))
    ref_vertex_areas(vertices, faces, voronoi, s, frames)
    energy = 0.0
    for i in range(s.shape[0]):
        d = s[i] - reference_areas[i]
        energy += d * d / reference_areas[i]
        s[i] = 2.0 * k_loc * d / reference_areas[i]
    ref_add_weighted_area_forces(vertices, faces, frames, s, voronoi, forces)
    return k_loc * energy


# ------------------------------------------------------------------------------ the cases

def jittered_icosphere(n_vertices, jitter=0.1, seed=1):
    mesh = trimesh.creation.icosphere(SUBDIVISIONS[n_vertices], radius=1.0)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    x = np.array(mesh.vertices)
    h = np.mean(np.linalg.norm(x[faces[:, 1]] - x[faces[:, 0]], axis=1))
    x = np.ascontiguousarray(x + np.random.default_rng(seed).normal(scale=jitter * h, size=x.shape))
    return x, build_topology(faces, len(x)), h


def force_rel(a, b):
    """max_i |a_i - b_i| / max_i |b_i| over the vertices' force vectors."""
    return float(np.max(np.linalg.norm(a - b, axis=1)) / np.max(np.linalg.norm(b, axis=1)))


def exactness(n_vertices):
    """Rows (what, voronoi/barycentric, dE rel, dF rel) of the new kernels against the reference."""
    x, topo, h = jittered_icosphere(n_vertices)
    f = topo.faces
    nv, nf = len(x), len(f)
    ref = uniform_reference_areas(4.0 * np.pi, nv)
    rows = []
    weights = np.random.default_rng(2).normal(size=nv)
    for voronoi in (True, False):
        mode = "voronoi" if voronoi else "barycentric"
        f0 = np.zeros_like(x)
        e0 = ref_local_area_energy_forces(x, f, 50.0, ref, voronoi, f0)
        f1 = np.zeros_like(x)
        e1 = local_area_kernel(x, f, 50.0, ref, voronoi, f1)
        rows.append(("local_area_kernel", mode, abs(e1 - e0) / abs(e0), force_rel(f1, f0)))
        a0, fr0 = np.empty(nv), np.empty((nf, 7))
        a1, fr1 = np.empty(nv), np.empty((nf, 7))
        ref_vertex_areas(x, f, voronoi, a0, fr0)
        vertex_area_kernel(x, f, voronoi, a1, fr1)
        rows.append(("vertex_area_kernel (max_i dA_i / A_i)", mode, float(np.max(np.abs(a1 - a0) / a0)), float("nan")))
        g0, g1 = np.zeros_like(x), np.zeros_like(x)
        ref_add_weighted_area_forces(x, f, fr0, weights, voronoi, g0)
        add_weighted_area_forces(x, f, fr1, weights, voronoi, g1)
        rows.append(("add_weighted_area_forces (random weights)", mode, float("nan"), force_rel(g1, g0)))
    # for information: the fused membrane kernel's local-area term (the one the run uses)
    f0 = np.zeros_like(x)
    e0 = ref_local_area_energy_forces(x, f, 50.0, ref, True, f0)
    energies, f1 = run_membrane_kernel(x, topo, np.zeros_like(x), k_loc=50.0, reference_areas=ref)
    fused = (abs(float(energies[5]) - e0) / abs(e0), force_rel(f1, f0))
    if n_vertices == 2562:
        # zero-area faces (two vertices made to coincide): the previous kernels skip them,
        # the new ones store zeros and add exactly nothing
        xd = x.copy()
        xd[f[0, 1]] = xd[f[0, 0]]
        fd0 = np.zeros_like(x)
        ed0 = ref_local_area_energy_forces(xd, f, 50.0, ref, True, fd0)
        fd1 = np.zeros_like(x)
        ed1 = local_area_kernel(xd, f, 50.0, ref, True, fd1)
        rows.append(("local_area_kernel, two zero-area faces", "voronoi", abs(ed1 - ed0) / abs(ed0),
                     force_rel(fd1, fd0)))
    return rows, {"E_loc": e0, "fused": fused}


# ------------------------------------------------------------------------------ timing

def block_median(fn, repeats):
    times = np.empty(repeats)
    for r in range(repeats):
        t0 = time.thread_time()
        fn()
        times[r] = time.thread_time() - t0
    return float(np.median(times))


def timer_overhead():
    return block_median(lambda: None, 2001)


def time_items(items, blocks, repeats, overhead):
    for fn in items.values():  # compile / warm up
        for _ in range(3):
            fn()
    res = {k: [] for k in items}
    keys = list(items)
    for b in range(blocks):
        for k in (keys if b % 2 == 0 else keys[::-1]):
            res[k].append(1e3 * (block_median(items[k], repeats) - overhead))
    return {k: (float(np.median(v)), float(np.min(v)), float(np.max(v))) for k, v in res.items()}


def timing(n_vertices, blocks):
    x, topo, h = jittered_icosphere(n_vertices)
    f = topo.faces
    nv, nf = len(x), len(f)
    ref = uniform_reference_areas(4.0 * np.pi, nv)
    forces = np.zeros_like(x)
    areas, frames = np.empty(nv), np.empty((nf, 7))
    vertex_area_kernel(x, f, True, areas, frames)
    old_areas, old_frames = np.empty(nv), np.empty((nf, 7))
    ref_vertex_areas(x, f, True, old_areas, old_frames)
    weights = 2.0 * 50.0 * (areas - ref) / ref
    items = {
        "before: local area (previous kernel)": lambda: ref_local_area_energy_forces(x, f, 50.0, ref, True, forces),
        "after: local_area_kernel": lambda: local_area_kernel(x, f, 50.0, ref, True, forces),
        "before: vertex-area pass": lambda: ref_vertex_areas(x, f, True, old_areas, old_frames),
        "after: vertex-area pass (vertex_area_kernel)": lambda: vertex_area_kernel(x, f, True, areas, frames),
        "before: force pass": lambda: ref_add_weighted_area_forces(x, f, old_frames, weights, True, forces),
        "after: force pass (add_weighted_area_forces)":
            lambda: add_weighted_area_forces(x, f, frames, weights, True, forces),
    }
    repeats = max(5, int(round(60 * 10242 / nv)))
    return time_items(items, blocks, repeats, timer_overhead()), repeats


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="2562,10242,40962", help="vertex counts (642, 2562, 10242, 40962)")
    parser.add_argument("--blocks", type=int, default=11)
    parser.add_argument("--no-timing", action="store_true", help="only the exactness check")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"numba {numba.__version__}, numpy {np.__version__}; NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')}"  # noqa: E501 (one report line)
          f" (these kernels are serial); load average at start: {os.getloadavg()[0]:.2f}")
    ok = True
    print(f"\nExactness against the previous kernels (tolerance {TOLERANCE:g}):\n")
    print("| Nv | kernel | area | dE / E | max dF / max F |\n|---:|---|---|---:|---:|")
    for nv in sorted(set(sizes) | {2562, 10242}):
        rows, extra = exactness(nv)
        for name, mode, de, dfr in rows:
            bad = (de == de and de > TOLERANCE) or (dfr == dfr and dfr > TOLERANCE)
            ok &= not bad
            cell = lambda v: "-" if v != v else f"{v:.1e}"  # noqa: E731 (nan: not applicable)
            print(f"| {nv:,} | {name} | {mode} | {cell(de)} | {cell(dfr)} |{' **FAIL**' if bad else ''}")
        de, dfr = extra["fused"]
        print(f"| {nv:,} | (for information, not checked) the fused membrane kernel's local-area term | voronoi | "
              f"{de:.1e} | {dfr:.1e} |")
        print(f"| {nv:,} | (E_loc = {extra['E_loc']:.6f}) | | | |")
    if args.no_timing:
        raise SystemExit(0 if ok else 1)
    print(f"\nms of thread CPU time per call: median over {args.blocks} interleaved blocks [lowest, highest block]\n")
    results = {}
    for nv in sizes:
        results[nv], repeats = timing(nv, args.blocks)
        print(f"Nv = {nv:,} ({repeats} calls per block; load average now {os.getloadavg()[0]:.2f})")
        for name, (med, lo, hi) in results[nv].items():
            print(f"  {name:56s} {med:7.3f} [{lo:.3f}, {hi:.3f}]")
        r = results[nv]
        print(f"  speed-up: local area {r['before: local area (previous kernel)'][0] / r['after: local_area_kernel'][0]:.2f}x")  # noqa: E501 (one report line)
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")
    raise SystemExit(0 if ok else 1)


if __name__ == "__main__":
    main()
