"""Time one full adhesion pass (query + energy + exact forces) on a wrapped configuration.

    .venv/bin/python scripts/bench_adhesion.py [--repeat 500] [--schemes vertex_to_surface ...]
                                               [--areas reference voronoi barycentric] [--no-scan]

The vesicle is a 10,242-vertex icosphere of radius 1. The particle (centre (0, 0, 1)) is a
642-vertex icosphere of radius 0.4 or a 728-vertex superellipsoid cube x^6 + y^6 + z^6 =
0.3^6 (a cube-sphere grid, 11 x 11 per face): sizes whose wrapped area holds the 1,507
vertices of the vesicle cap within 45 degrees of the north pole at their own density (the
paper's R_p = 0.3 sphere and 0.2 cube hold only about 900 and 700). The cap is laid onto the
particle: polar angle theta in [0, 45 deg] maps to the direction at 150 deg theta / 45 deg from
the particle's south pole, on the smooth surface plus a random gap in [0, 0.3 r_c).
r_c = default_cutoff(mean edge) = 0.057. Prints the median (and minimum) wall time of
AdhesionModel.energy_forces per scheme and vertex area (the closest-point query runs on two
cores above 256 points; NUMBA_NUM_THREADS=1 for one), called as the Simulation calls it (with the Topology's vertex-face CSR, "csr") and with the full face scan
("scan"), and the model build time.
The synthetic cap is not an equilibrium shape: its rim triangles are stretched across to the
unwrapped vesicle and the cube mapping is not area preserving, so chi can exceed 1 here.
"""
import argparse
import time

import numpy as np
import trimesh

from vwsim.geometry.topology import build_topology
from vwsim.physics.adhesion import AdhesionModel, default_cutoff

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
    args = parser.parse_args()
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
                                      radius=SPHERE_RADIUS, area=area, reference_areas=fixed)
                build = time.perf_counter() - t0
                forces = np.zeros_like(x)
                for how, vf in (("csr", csr), ("scan", None))[:1 if args.no_scan else 2]:
                    # the edge-midpoint quadrature walks the contacts' one-ring: the Topology's CSR,
                    # as the Simulation passes it
                    edges, vn = topology.edges, (topology.vn_ptr, topology.vn_idx)
                    result = model.energy_forces(x, faces, centre, q, forces, vertex_faces=vf, edges=edges,
                                                 vertex_neighbours=vn)  # warm up
                    times = []
                    for _ in range(args.repeat):
                        t0 = time.perf_counter()
                        model.energy_forces(x, faces, centre, q, forces, vertex_faces=vf, edges=edges,
                                            vertex_neighbours=vn)
                        times.append(time.perf_counter() - t0)
                    print(f"{shape:6s} Np={len(pv):4d} {scheme:18s} {area:11s} {how:4s}: median "
                          f"{1e3 * np.median(times):.3f} ms (min {1e3 * np.min(times):.3f}), "
                          f"contacts={result.contact_vertices}, chi={result.wrapping_fraction:.3f}, "
                          f"build {build:.2f} s")

if __name__ == "__main__":
    main()
