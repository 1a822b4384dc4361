"""Time one full adhesion pass (query + energy + exact forces) on a wrapped configuration.

    .venv/bin/python scripts/bench_adhesion.py [--repeat 500] [--schemes vertex_to_surface ...]
                                               [--areas reference voronoi barycentric] [--no-scan]
                                               [--threads 1]

The vesicle is a 10,242-vertex icosphere of radius 1. The particle (centre (0, 0, 1)) is a
642-vertex icosphere of radius 0.4 or a 728-vertex superellipsoid cube x^6 + y^6 + z^6 =
0.3^6 (a cube-sphere grid, 11 x 11 per face): sizes whose wrapped area holds the 1,507
vertices of the vesicle cap within 45 degrees of the north pole at their own density (the
paper's R_p = 0.3 sphere and 0.2 cube hold only about 900 and 700). The cap is laid onto the
particle: polar angle theta in [0, 45 deg] maps to the direction at 150 deg theta / 45 deg from
the particle's south pole, on the smooth surface plus a random gap in [0, 0.3 r_c).
r_c = default_cutoff(mean edge) = 0.057. Prints the median (and minimum) wall time of one
adhesion pass per scheme and vertex area (the closest-point query runs on two cores above
256 points; ``--threads 1`` for one): "run", the unchecked ``AdhesionModel._energy_forces``
exactly as Simulation.compute_forces calls it every step (issue 4's figure); "csr" and
"scan", the public ``energy_forces`` with its argument checks, given the Topology's
vertex-face CSR or scanning all faces; and the model build time. "reference" is the run's
default (fixed vertex areas, edge-midpoint quadrature).
The synthetic cap is not an equilibrium shape: its rim triangles are stretched across to the
unwrapped vesicle and the cube mapping is not area preserving, so chi can exceed 1 here.
"""
import argparse
import time

import numba
import numpy as np
import trimesh

from vwsim.geometry.topology import build_topology
from vwsim.physics.adhesion import AdhesionModel, default_cutoff
from vwsim.dynamics.simulation import NO_CSR

SPHERE_RADIUS, CUBE_RADIUS = 0.4, 0.3


def superellipsoid_cube(radius=0.3, n=11, power=6):
    """Cube-sphere grid (n x n quads per face, 6 n^2 + 2 vertices) on x^p + y^p + z^p = R^p."""
    verts, faces = [], []
    index = {}
    s = np.linspace(-1.0, 1.0, n + 1)
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u_ax, v_ax = (axis + 1) % 3, (axis + 2) % 3
            if sign < 0:
                u_ax, v_ax = v_ax, u_ax  # keep the faces counter-clockwise from outside
            ids = np.empty((n + 1, n + 1), dtype=np.int64)
            for a in range(n + 1):
                for b in range(n + 1):
                    p = np.zeros(3)
                    p[axis], p[u_ax], p[v_ax] = sign, s[a], s[b]
                    key = tuple(np.round(p, 12))
                    if key not in index:
                        index[key] = len(verts)
                        verts.append(p)
                    ids[a, b] = index[key]
            for a in range(n):
                for b in range(n):
                    faces.append([ids[a, b], ids[a + 1, b], ids[a + 1, b + 1]])
                    faces.append([ids[a, b], ids[a + 1, b + 1], ids[a, b + 1]])
    verts = np.array(verts)
    verts *= radius / (np.sum(np.abs(verts) ** power, axis=1) ** (1.0 / power))[:, None]
    return verts, np.array(faces, dtype=np.int64)


def surface_point(direction, shape):
    """Point of the smooth particle surface (body frame) along a unit direction."""
    if shape == "sphere":
        return SPHERE_RADIUS * direction
    return CUBE_RADIUS * direction / np.sum(np.abs(direction) ** 6, axis=-1, keepdims=True) ** (1.0 / 6.0)


def wrapped_vesicle(shape, cutoff, rng):
    ves = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    x = np.array(ves.vertices)
    faces = np.ascontiguousarray(ves.faces, dtype=np.int64)
    centre = np.array([0.0, 0.0, 1.0])
    theta = np.arccos(np.clip(x[:, 2], -1.0, 1.0))
    psi = np.arctan2(x[:, 1], x[:, 0])
    cap = theta < np.radians(45.0)
    phi = np.radians(150.0) * theta[cap] / np.radians(45.0)
    direction = np.stack([np.sin(phi) * np.cos(psi[cap]), np.sin(phi) * np.sin(psi[cap]), -np.cos(phi)], axis=1)
    gap = rng.uniform(0.0, 0.3 * cutoff, cap.sum())[:, None]
    x[cap] = centre + surface_point(direction, shape) + gap * direction
    return np.ascontiguousarray(x), faces, centre


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=500)
    parser.add_argument("--schemes", nargs="+", default=["vertex_to_surface", "vertex_to_vertex", "analytic_sphere"])
    parser.add_argument("--areas", nargs="+", default=["reference", "voronoi", "barycentric"],
                        help="reference: fixed vertex areas with the edge-midpoint quadrature (the default of a run)")
    parser.add_argument("--no-scan", action="store_true", help="time only the CSR call")
    parser.add_argument("--bond-sign", default="surface_wall", help="vertex_to_vertex's adhesion.bond_sign")
    parser.add_argument("--threads", type=int, default=None,
                        help="numba threads (default NUMBA_NUM_THREADS); the surface query uses 2 above 256 points")
    args = parser.parse_args()
    if args.threads:
        numba.set_num_threads(args.threads)
    print(f"numba threads: {numba.get_num_threads()}")
    rng = np.random.default_rng(0)
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=SPHERE_RADIUS)
    particles = {"sphere": (np.array(sphere.vertices), np.array(sphere.faces)),
                 "cube": superellipsoid_cube(CUBE_RADIUS)}
    icosphere_edge = float(np.mean(trimesh.creation.icosphere(subdivisions=5).edges_unique_length))
    cutoff = default_cutoff(icosphere_edge)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    print(f"r_c = {cutoff:.4f}")
    for shape, (pv, pf) in particles.items():
        x, faces, centre = wrapped_vesicle(shape, cutoff, rng)
        topology = build_topology(faces, len(x))
        csr = (topology.vf_ptr, topology.vf_idx)
        for scheme in args.schemes:
            if scheme == "analytic_sphere" and shape != "sphere":
                continue
            for area in args.areas:
                t0 = time.perf_counter()
                fixed = np.full(len(x), 4 * np.pi / len(x)) if area == "reference" else None
                model = AdhesionModel(scheme, U=1.0, rho=0.01, cutoff=cutoff, body_vertices=pv, faces=pf,
                                      radius=SPHERE_RADIUS, area=area, reference_areas=fixed,
                                      bond_sign=args.bond_sign)
                build = time.perf_counter() - t0
                forces = np.zeros_like(x)
                edges, vn = topology.edges, (topology.vn_ptr, topology.vn_idx)
                dist, closest = np.empty(len(x)), np.empty((len(x), 3))
                nb = vn if model.quadrature == "edge_midpoints" else (NO_CSR, NO_CSR)
                calls = {
                    # the edge-midpoint quadrature walks the contacts' one-ring: the Topology's CSR
                    "csr": lambda: model.energy_forces(x, faces, centre, q, forces, vertex_faces=csr, edges=edges,
                                                       vertex_neighbours=vn),
                    "scan": lambda: model.energy_forces(x, faces, centre, q, forces, vertex_faces=None, edges=edges,
                                                        vertex_neighbours=vn),
                    # exactly as Simulation.compute_forces calls it: the unchecked entry, own arrays
                    "run": lambda: model._energy_forces(x, topology.faces, NO_CSR, NO_CSR, *nb, centre, q, forces,
                                                        dist, closest),
                }
                for how, call in calls.items():
                    if how == "scan" and args.no_scan:
                        continue
                    result = call()  # warm up
                    times = []
                    for _ in range(args.repeat):
                        t0 = time.perf_counter()
                        call()
                        times.append(time.perf_counter() - t0)
                    print(f"{shape:6s} Np={len(pv):4d} {scheme:18s} {area:11s} {how:4s}: median "
                          f"{1e3 * np.median(times):.3f} ms (min {1e3 * np.min(times):.3f}), "
                          f"contacts={result.contact_vertices}, chi={result.wrapping_fraction:.3f}, "
                          f"build {build:.2f} s")


if __name__ == "__main__":
    main()
