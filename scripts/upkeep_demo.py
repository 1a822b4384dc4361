"""Mesh upkeep under a tangential load: what edge flips, tethers and the local area
constraint each buy. The numbers quoted in docs/mesh_upkeep.md come from this script.

A 2,562-vertex icosphere (unit radius) runs damped velocity Verlet (m = 1, gamma = 1,
dt = 0.001) with every vertex held on the unit sphere (positions projected back, radial
velocity removed). The sphere stands in for bending and volume: it leaves exactly the
in-plane freedom that collapses a mesh (DESIGN.md, Pitfalls). Two loads:

* shear: a differential rotation, force s z_i (e_z x x_i) with s = 0.5 by default
  (non-conservative; free-draining, the hemispheres turn against each other by 2.5
  radians at z = +-0.5 over t = 10);
* patch: the part of adhesion that let a prototype reach chi > 1. At contact the Morse
  energy is -U A_i per vertex, and its exact gradient (the dA_i/dx term) rewards
  stretching the contact patch. Here E = -U sum_i w_i A_i with U = 2 and fixed weights
  w_i, a smoothstep of each vertex's initial z from 0.75 to 0.85 (a cap of about 9 % of
  the area, the size of a particle with R_eff = 0.3). The vertices are labelled once, so
  the load can only stretch the patch, not draw vertices into it. A_i is the Voronoi area
  (``--patch-area barycentric`` for the barycentric one).

Configurations: none; flips only (every 20 steps); tethers + local area without flips;
all three (Voronoi vertex area, uniform reference A_t / N_v: the defaults); the same with
the barycentric vertex area; the same with each vertex's initial area as reference.
Logged every t = 1: smallest angle, max and rms of A_i / A_i0 - 1 (the configuration's
area and reference; Voronoi and uniform where there is no local area term), inverted
faces, edge-length spread, flips, and how many flips re-created an edge that an earlier
flip had removed (flip-backs). For the shear also the flow fraction: the angular velocity
of the band 0.3 < |z| < 0.9 over its free-draining value s z / gamma, about 1 for a mesh
that flows like a fluid and 0 for one that holds the shear elastically. For the patch its
strain sum w_i A_i / sum w_i A_i0 - 1 (the local area constraint predicts at most
U / (2 k_loc) = 0.02). A run stops when a face inverts or the smallest angle drops below
1 degree. The stiffest modes of the local area and tether terms are printed first.

Run:  .venv/bin/python scripts/upkeep_demo.py [--steps 10000] [--shear-rate 0.5]
          [--load shear|patch|both] [--patch-area voronoi|barycentric] [--verbose]
"""
import argparse
import time

import numpy as np
import trimesh

from vwsim._numba import jit
from vwsim.geometry.flips import flip_topology
from vwsim.geometry.quality import mesh_quality
from vwsim.geometry.topology import build_topology
from vwsim.physics.local_area import (DEFAULT_K_LOC, add_weighted_area_forces,
                                      local_area_kernel, vertex_area_kernel,
                                      uniform_reference_areas, vertex_areas)
from vwsim.physics.tethers import DEFAULT_K_TETHER, tether_kernel, tether_bounds

DT = 0.001
GAMMA = 1.0
U_ADH = 2.0
CAP_Z0, CAP_Z1 = 0.75, 0.85
FLIP_EVERY = 20
LOG_EVERY = 1000


@jit
def _shear_forces(x, rate, forces):
    """Differential rotation about z: F_i = rate z_i (e_z x x_i)."""
    for i in range(x.shape[0]):
        forces[i, 0] += -rate * x[i, 2] * x[i, 1]
        forces[i, 1] += rate * x[i, 2] * x[i, 0]


def cap_weights(x):
    """Fixed per-vertex weights: smoothstep of the initial z from CAP_Z0 (0) to CAP_Z1 (1)."""
    t = np.clip((x[:, 2] - CAP_Z0) / (CAP_Z1 - CAP_Z0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def patch_strain(x, faces, weight, ref):
    """sum w_i A_i / sum w_i A_i0 - 1 over the fixed patch (Voronoi A_i)."""
    return float(np.sum(weight * vertex_areas(x, faces)) / np.sum(weight * ref) - 1.0)


def flow_fraction(x, v, rate):
    """Mean over 0.3 < |z| < 0.9 of the angular velocity about z over the free-draining value
    s z / gamma: 1 for a mesh that flows like a fluid, 0 for one that holds the shear."""
    if rate == 0.0:
        return float("nan")
    band = (np.abs(x[:, 2]) > 0.3) & (np.abs(x[:, 2]) < 0.9)
    x, v = x[band], v[band]
    omega = (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / (x[:, 0] ** 2 + x[:, 1] ** 2)
    return float(np.mean(omega / (rate * x[:, 2] / GAMMA)))


def stiffest_modes(subdivisions):
    """Largest Hessian eigenvalues of E_loc (at the icosphere, default k_loc) and of the
    tethers (mesh scaled by 1.6 so every edge is past l_max: the worst case), by Lanczos
    on finite-difference Hessian-vector products; omega = sqrt(lambda / m)."""
    from scipy.sparse.linalg import LinearOperator, eigsh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    x0 = sphere.vertices.copy()
    topo = build_topology(sphere.faces, len(x0))
    ref = uniform_reference_areas(4 * np.pi, len(x0))
    l_min, l_max = tether_bounds(x0, topo.edges)

    def local(x):
        f = np.zeros_like(x)
        local_area_kernel(x, topo.faces, DEFAULT_K_LOC, ref, True, f)
        return f

    def tether(x):
        f = np.zeros_like(x)
        tether_kernel(x, topo.edges, DEFAULT_K_TETHER, l_min, l_max, f)
        return f

    out = {}
    for name, force, x in (("local area", local, x0), ("tethers", tether, 1.6 * x0)):
        def hess_vec(d, force=force, x=x):
            h = 1e-6 / max(np.linalg.norm(d), 1e-300)
            step = h * d.reshape(x.shape)
            return -(force(x + step) - force(x - step)).ravel() / (2 * h)

        op = LinearOperator((x.size, x.size), matvec=hess_vec, dtype=np.float64)
        out[name] = float(eigsh(op, k=1, which="LA", tol=1e-6)[0][0])
    return out


def run(load, flips, regularise, area, reference, steps, subdivisions, shear_rate, patch_area):
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    x = sphere.vertices.copy()
    x /= np.linalg.norm(x, axis=1)[:, None]
    v = np.zeros_like(x)
    topo = build_topology(sphere.faces, len(x))
    uniform = uniform_reference_areas(4 * np.pi, len(x))
    voronoi = area == "voronoi"
    ref = uniform if reference == "uniform" else vertex_areas(x, topo.faces, area)
    l_min, l_max = tether_bounds(x, topo.edges)
    weight = cap_weights(x)
    patch_load = -U_ADH * weight
    patch_voronoi = patch_area == "voronoi"
    scratch_areas = np.empty(len(x))
    scratch_frames = np.empty((len(topo.faces), 7))

    def forces_of(x, topo):
        f = np.zeros_like(x)
        if load == "shear":
            _shear_forces(x, shear_rate, f)
        else:
            vertex_area_kernel(x, topo.faces, patch_voronoi, scratch_areas, scratch_frames)
            add_weighted_area_forces(x, topo.faces, scratch_frames, patch_load, patch_voronoi, f)
        if regularise:
            local_area_kernel(x, topo.faces, DEFAULT_K_LOC, ref, voronoi, f)
            tether_kernel(x, topo.edges, DEFAULT_K_TETHER, l_min, l_max, f)
        return f

    log = []
    n_flips = 0
    n_back = 0
    removed = np.empty(0, dtype=np.int64)  # keys i * N + j of edges flipped away so far
    failed_at = None
    force = forces_of(x, topo)
    for step in range(steps + 1):
        if step % LOG_EVERY == 0 or step == steps:
            q = mesh_quality(x, topo.faces, ref, area)
            strain = vertex_areas(x, topo.faces, area) / ref - 1.0
            row = dict(t=step * DT, min_angle=q.min_angle_deg, max_area_change=q.max_area_change,
                       rms_area_change=float(np.sqrt(np.mean(strain**2))),
                       spread=q.edge_length_spread, inverted=q.n_inverted, flips=n_flips,
                       flip_backs=n_back)
            if load == "shear":
                row["flow"] = flow_fraction(x, v, shear_rate) if step > 0 else 0.0
            else:
                row["patch_strain"] = patch_strain(x, topo.faces, weight, ref)
            log.append(row)
            if q.n_inverted > 0 or q.min_angle_deg < 1.0:
                failed_at = step * DT
                break
        if step == steps:
            break
        if flips and step % FLIP_EVERY == 0 and step > 0:
            old_keys = topo.edges[:, 0] * len(x) + topo.edges[:, 1]
            topo, stats = flip_topology(x, topo)
            if stats.n_flipped:
                n_flips += stats.n_flipped
                new_keys = topo.edges[:, 0] * len(x) + topo.edges[:, 1]
                n_back += len(np.intersect1d(np.setdiff1d(new_keys, old_keys), removed))
                removed = np.union1d(removed, np.setdiff1d(old_keys, new_keys))
                force = forces_of(x, topo)
        # velocity Verlet with drag, drag implicit in the second half kick
        v += 0.5 * DT * (force - GAMMA * v)
        x += DT * v
        x /= np.linalg.norm(x, axis=1)[:, None]
        v -= np.sum(v * x, axis=1)[:, None] * x
        force = forces_of(x, topo)
        v = (v + 0.5 * DT * force) / (1.0 + 0.5 * DT * GAMMA)
        v -= np.sum(v * x, axis=1)[:, None] * x
    return log, failed_at


CONFIGS = [
    ("none", False, False, "voronoi", "uniform"),
    ("flips only", True, False, "voronoi", "uniform"),
    ("tethers + local area", False, True, "voronoi", "uniform"),
    ("flips + tethers + local area", True, True, "voronoi", "uniform"),
    ("same, barycentric area", True, True, "barycentric", "uniform"),
    ("same, initial-area reference", True, True, "voronoi", "initial"),
]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10000)
    parser.add_argument("--subdivisions", type=int, default=4)
    parser.add_argument("--shear-rate", type=float, default=0.5, help="s of the shear load")
    parser.add_argument("--load", choices=["shear", "patch", "both"], default="both")
    parser.add_argument("--patch-area", choices=["voronoi", "barycentric"], default="voronoi",
                        help="the vertex area the patch load (the adhesion stand-in) weights")
    parser.add_argument("--verbose", action="store_true", help="print the log every t = 1")
    args = parser.parse_args()
    for name, lam in stiffest_modes(args.subdivisions).items():
        omega = np.sqrt(lam)
        print(f"stiffest {name} mode: lambda {lam:.1f}, omega {omega:.1f}, "
              f"omega dt {omega * DT:.4f}")
    for load in ("shear", "patch") if args.load == "both" else (args.load,):
        print(f"\n## load: {load}, {args.steps} steps\n")
        for name, flips, regularise, area, reference in CONFIGS:
            t0 = time.perf_counter()
            log, failed_at = run(load, flips, regularise, area, reference, args.steps,
                                 args.subdivisions, args.shear_rate, args.patch_area)
            worst = min(r["min_angle"] for r in log)
            end = log[-1]
            status = f"FAILED at t = {failed_at:g}" if failed_at is not None else "ok"
            print(f"{name:30s} {status:17s} worst min angle {worst:4.1f} deg; at end "
                  f"max|A/A0-1| {end['max_area_change']:.3f} rms {end['rms_area_change']:.3f} "
                  f"spread {end['spread']:.3f} flips {end['flips']} (back {end['flip_backs']}) "
                  f"{_load_column(end)}  [{time.perf_counter() - t0:.1f} s]")
            if args.verbose:
                for r in log:
                    print(f"    t={r['t']:5.1f} min angle {r['min_angle']:5.1f} max|A/A0-1| "
                          f"{r['max_area_change']:.3f} rms {r['rms_area_change']:.3f} spread "
                          f"{r['spread']:.3f} inverted {r['inverted']} flips {r['flips']} "
                          f"(back {r['flip_backs']}) {_load_column(r)}")


def _load_column(row):
    if "flow" in row:
        return f"flow {row['flow']:.2f}"
    return f"patch strain {row['patch_strain']:+.4f}"


if __name__ == "__main__":
    main()
