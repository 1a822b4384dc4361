"""Vesicle meshes, and the meshing of sphere-parameterised surfaces they share with the
particles (``vwsim.geometry.particle``).

Every analytic shape here is the image of the unit sphere under a smooth map
``surface_map(U) -> X`` (U: (N, 3) unit vectors, X: (N, 3) points of the surface).
A mesh of the shape is a triangulated point set on the sphere pushed through the map,
made near-uniform on the *surface* by

1. equal-area polar warps: each point's polar angle about an axis is moved so that the
   surface area within it is the same fraction of the total as the sphere area within
   it was (exact density for a surface of revolution about that axis; repeated about
   several axes, it evens out cubes and tetrahedra too);
2. rounds of Delaunay edge flips (judged by the angles on the surface) alternating with
   steps of a compressive-spring relaxation (as in Persson & Strang's DistMesh): each
   edge of length L pushes its ends apart with force max(L0 - L, 0), L0 = 1.2 x the RMS
   edge length; the net force is projected on the tangent plane and pulled back to the
   sphere (radial re-projection for star-shaped maps, the map's Jacobian otherwise), so
   the points never leave the surface.
The vertex count is never changed, only positions and (with flips) connectivity.

Lengths are in the paper's units (vesicle radius R = 1 for area 4 pi).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from vwsim._numba import jit
from vwsim.geometry.checks import check_mesh, load_mesh, signed_volume, volume_centroid
from vwsim.geometry.flips import are_joined, corner_dot_cross, triangle_normal
from vwsim.geometry.pseudonormals import accumulate_rows, area_weighted_vertex_normals, face_normals_areas
from vwsim.geometry.topology import build_topology

SurfaceMap = Callable[[np.ndarray], np.ndarray]

VESICLE_SHAPES = ("sphere", "prolate", "oblate", "biconcave", "file")

PROLATE_ASPECT = 3.89
"""Default c/a of the prolate spheroid: reduced volume 0.700 (the paper's cigar, Sec. 3.4)."""
OBLATE_ASPECT = 0.29
"""Default c/a of the oblate spheroid: reduced volume 0.650."""
EVANS_FUNG = (0.207, 2.003, -1.123)
"""Evans & Fung (1972) red-cell coefficients c0, c1, c2 (reduced volume 0.644)."""


# ---------------------------------------------------------------------------
# point sets and triangulations of the unit sphere


def icosphere_counts(max_level: int = 7) -> tuple[int, ...]:
    """Vertex counts of the subdivided icosahedron, 10 * 4**k + 2 for k = 0..max_level:
    12, 42, 162, 642, 2562, 10242, 40962, 163842."""
    return tuple(10 * 4**k + 2 for k in range(max_level + 1))


def is_icosphere_count(n: int) -> bool:
    """True if n = 10 * 4**k + 2 for some k >= 0."""
    k = 0
    while 10 * 4**k + 2 < n:
        k += 1
    return 10 * 4**k + 2 == n


def icosphere(vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere by k-fold midpoint subdivision of the icosahedron (N = 10 * 4**k + 2),
    with a vertex at each pole (0, 0, +-1). Raises ValueError for other counts."""
    if not is_icosphere_count(vertices):
        raise ValueError(f"expected an icosphere vertex count 10*4^k+2 "
                         f"({', '.join(map(str, icosphere_counts(6)[1:]))}), got {vertices}")
    level = int(round(math.log((vertices - 2) / 10, 4)))
    # icosahedron with poles on z: two pole vertices and two rings of five at
    # z = +-1/sqrt(5), the lower ring turned by 36 degrees
    z = 1 / math.sqrt(5)
    r = 2 / math.sqrt(5)
    ring = [(r * math.cos(2 * math.pi * i / 5), r * math.sin(2 * math.pi * i / 5), z) for i in range(5)]
    low = [(r * math.cos(2 * math.pi * (i + 0.5) / 5), r * math.sin(2 * math.pi * (i + 0.5) / 5), -z)
           for i in range(5)]
    V = np.array([(0.0, 0.0, 1.0), *ring, *low, (0.0, 0.0, -1.0)])
    F = []
    for i in range(5):
        j = (i + 1) % 5
        F += [(0, 1 + i, 1 + j), (1 + i, 6 + i, 1 + j), (1 + j, 6 + i, 6 + j), (6 + i, 11, 6 + j)]
    F = np.array(F, dtype=np.int64)
    for _ in range(level):
        V, F = _subdivide(V, F)
    return np.ascontiguousarray(V), np.ascontiguousarray(F)


def _subdivide(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into four at its edge midpoints, projected on the unit sphere."""
    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    mid = V[uniq[:, 0]] + V[uniq[:, 1]]
    mid /= np.linalg.norm(mid, axis=1)[:, None]
    m = len(V) + inverse.reshape(3, -1)  # midpoint index of edges 01, 12, 20 of each face
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    F2 = np.concatenate([np.stack([a, m[0], m[2]], 1), np.stack([b, m[1], m[0]], 1),
                         np.stack([c, m[2], m[1]], 1), np.stack([m[0], m[1], m[2]], 1)])
    return np.concatenate([V, mid]), F2.astype(np.int64)


def fibonacci_sphere(vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Exactly ``vertices`` points of the Fibonacci spiral on the unit sphere,
    z_i = 1 - (2 i + 1) / N, azimuth_i = i * pi * (1 + sqrt 5), triangulated by their
    convex hull (all points are hull vertices; 2N - 4 faces, oriented outward)."""
    from scipy.spatial import ConvexHull

    if vertices < 12:
        raise ValueError(f"need at least 12 vertices, got {vertices}")
    i = np.arange(vertices) + 0.5
    z = 1.0 - 2.0 * i / vertices
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    U = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    F = ConvexHull(U).simplices.astype(np.int64)
    a, b, c = U[F[:, 0]], U[F[:, 1]], U[F[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) < 0
    F[inward] = F[inward][:, ::-1]
    return U, np.ascontiguousarray(F)


# ---------------------------------------------------------------------------
# making a mesh uniform on the surface


def _normalize(X: np.ndarray) -> np.ndarray:
    return X / np.linalg.norm(X, axis=1)[:, None]


DENSITY_AXES = ((0, 0, 1), (1, 0, 0), (0, 1, 0), (1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1))
"""Axes of the polar warps in ``equalize_density`` for shapes without rotational symmetry
(coordinate axes, then body diagonals), swept twice."""
Z_AXIS = ((0, 0, 1),)
"""One warp about z: exact for a surface of revolution about z (all vesicles, the sphere,
rod and bowl particles)."""


def _polar_warp(surface_map: SurfaceMap, axis, rings: int = 256, sectors: int = 64) -> Callable:
    """The sphere-to-sphere map W that moves the polar angle theta about ``axis`` to theta'
    with S(theta') = (1 - cos theta) / 2, S being the fraction of the mapped surface's area
    within polar angle theta' of the axis (measured on a rings x sectors grid). Azimuths
    about the axis are kept; for a surface of revolution about the axis, surface_map o W
    has uniform area density."""
    a = np.asarray(axis, dtype=np.float64)
    a /= np.linalg.norm(a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    R = np.stack([e1, np.cross(a, e1), a])  # rows: the local x, y, z axes
    th = np.linspace(0.0, math.pi, rings + 1)
    ph = np.linspace(0.0, 2 * math.pi, sectors, endpoint=False)
    T, P = np.meshgrid(th, ph, indexing="ij")
    local = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1).reshape(-1, 3)
    X = surface_map(local @ R).reshape(rings + 1, sectors, 3)
    circumference = np.linalg.norm(np.roll(X, -1, axis=1) - X, axis=2).sum(axis=1)
    meridian = np.linalg.norm(X[1:] - X[:-1], axis=2).mean(axis=1)
    S = np.concatenate([[0.0], np.cumsum(0.5 * (circumference[1:] + circumference[:-1]) * meridian)])
    S /= S[-1]

    def warp(U):
        L = U @ R.T
        theta = np.arccos(np.clip(L[:, 2], -1.0, 1.0))
        theta_new = np.interp(0.5 * (1.0 - np.cos(theta)), S, th)
        rho = np.hypot(L[:, 0], L[:, 1])
        scale = np.divide(np.sin(theta_new), rho, out=np.zeros_like(rho), where=rho > 0)
        return np.stack([L[:, 0] * scale, L[:, 1] * scale, np.cos(theta_new)], axis=1) @ R
    return warp


def equalize_density(surface_map: SurfaceMap, U: np.ndarray, axes=DENSITY_AXES, sweeps: int = 2) -> np.ndarray:
    """Move sphere points so their images are spread evenly over the surface: polar warps
    about each axis in turn (``sweeps`` times), each computed for the map composed with
    the warps before it. One warp about z is exact for a surface of revolution about z;
    the sweep over several axes evens out the corners of cubes and tetrahedra (a sliced,
    one-axis-at-a-time equalisation of the area density)."""
    warps = []

    def through(V):  # W_1(W_2(...W_k(V))): the composite of the warps found so far
        for W in reversed(warps):
            V = W(V)
        return V
    for axis in tuple(axes) * sweeps:
        warps.append(_polar_warp(lambda V: surface_map(through(V)), axis))
    return through(U)


@jit
def _angle(X, o, a, b):
    """Angle at vertex o of the triangle (o, a, b), atan2(|u x w|, u . w) of the corner terms
    of :func:`vwsim.geometry.flips.corner_dot_cross`."""
    dot, cross = corner_dot_cross(X, o, a, b)
    return math.atan2(cross, dot)


@jit
def _same_side(X, a, b, c, n):
    m = triangle_normal(X, a, b, c)
    return m[0] * n[0] + m[1] * n[1] + m[2] * n[2] > 0.0


def flip_to_delaunay(X, F, max_passes):
    """Flip edges of the closed oriented mesh (X, F) in place until every edge is
    Delaunay on the surface: the two angles opposite an edge sum to at most pi.

    A flip is skipped if the new edge already exists, if an end of the old edge has
    only three neighbours, or if a new face would face against the old pair.
    Returns the number of flips.

    The condition is that of the run's flips (:mod:`vwsim.geometry.flips`), from the same
    corner terms (``corner_dot_cross``), but tested as the angle sum alpha + beta > pi + 1e-10
    where the run tests cot(alpha) + cot(beta) < -1e-9; the guard rules differ too (the run
    keeps degree >= 4 and refuses creases). The two thresholds decide near-cocircular quads
    differently, which the prolate spheroid has many of (its 2562-vertex mesh moves by up to
    0.065 with the run's test), so the building keeps its own and built meshes stay as they were.
    The adjacency is that of :func:`~vwsim.geometry.topology.build_topology` (face_edges, and
    edge_faces with its two slots in no particular order), kept up to date through the flips,
    and "already exists" is the run's :func:`~vwsim.geometry.flips.are_joined`; the faces are
    rewritten in the building's own layout (not ``flip_edge_arrays``'), which the order of its
    sweep depends on.
    numba's on-disk cache of the kernel is not invalidated when flips.py changes: delete
    the *.nbi / *.nbc files under vwsim/ after editing corner_dot_cross, triangle_normal,
    corner_of or are_joined.
    """
    topo = build_topology(F, X.shape[0], source="mesh being built")
    return _flip_to_delaunay(X, F, topo.face_edges, topo.edge_faces, np.diff(topo.vf_ptr), max_passes)


@jit
def _flip_to_delaunay(X, F, face_edges, edge_faces, degree, max_passes):
    """The sweeps of :func:`flip_to_delaunay`, updating F, face_edges, edge_faces and degree
    (faces around each vertex = its neighbours on a closed surface) in place."""
    nf = F.shape[0]
    flips = 0
    for _ in range(max_passes):
        done = 0
        for f in range(nf):
            for k in range(3):
                a = F[f, k]
                b = F[f, (k + 1) % 3]
                if a > b:  # each edge once per pass, from the face where it runs low -> high
                    continue
                o0 = F[f, (k + 2) % 3]
                e = face_edges[f, (k + 2) % 3]  # a -> b, opposite o0
                g = edge_faces[e, 1] if edge_faces[e, 0] == f else edge_faces[e, 0]
                j = 0
                while F[g, j] != b:
                    j += 1
                o1 = F[g, (j + 2) % 3]  # g = (b, a, o1) from index j
                if degree[a] <= 3 or degree[b] <= 3:
                    continue
                if _angle(X, o0, a, b) + _angle(X, o1, a, b) <= math.pi + 1e-10:
                    continue
                n0 = triangle_normal(X, a, b, o0)
                n1 = triangle_normal(X, b, a, o1)
                n_old = (n0[0] + n1[0], n0[1] + n1[1], n0[2] + n1[2])
                if not (_same_side(X, o1, b, o0, n_old) and _same_side(X, o0, a, o1, n_old)):
                    continue
                if are_joined(F, face_edges, edge_faces, o0, f, o1):
                    continue
                e_b0 = face_edges[f, k]  # b -> o0
                e_0a = face_edges[f, (k + 1) % 3]  # o0 -> a
                e_a1 = face_edges[g, j]  # a -> o1
                e_1b = face_edges[g, (j + 1) % 3]  # o1 -> b
                # faces (a, b, o0) and (b, a, o1) become (o1, b, o0) and (o0, a, o1)
                F[f, 0] = o1
                F[f, 1] = b
                F[f, 2] = o0
                face_edges[f, 0] = e_b0
                face_edges[f, 1] = e
                face_edges[f, 2] = e_1b
                F[g, 0] = o0
                F[g, 1] = a
                F[g, 2] = o1
                face_edges[g, 0] = e_a1
                face_edges[g, 1] = e
                face_edges[g, 2] = e_0a
                edge_faces[e_1b, 0 if edge_faces[e_1b, 0] == g else 1] = f
                edge_faces[e_0a, 0 if edge_faces[e_0a, 0] == f else 1] = g
                degree[a] -= 1
                degree[b] -= 1
                degree[o0] += 1
                degree[o1] += 1
                done += 1
                break
        flips += done
        if done == 0:
            break
    return flips


def radial_map(radius: Callable[[np.ndarray], np.ndarray]) -> SurfaceMap:
    """The star-shaped surface u -> r(u) u of a radial function r (about the origin).
    Marked ``radial`` so points are moved on it by radial re-projection."""
    def surface(U):
        return radius(U)[:, None] * U
    surface.radial = True
    return surface


def _pull_back(surface_map: SurfaceMap, U: np.ndarray, X: np.ndarray, D: np.ndarray,
               h: float = 1e-6) -> np.ndarray:
    """Sphere points whose images are (to first order) X + D, for tangential moves D.

    Radial maps: the direction of X + D (re-projection along the ray). Others:
    U + J^+ D with J the map's 3x2 Jacobian on the sphere's tangent plane (central
    differences of step h), then back onto the unit sphere."""
    if getattr(surface_map, "radial", False):
        return _normalize(X + D)
    helper = np.where(np.abs(U[:, [0]]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    t1 = _normalize(np.cross(U, helper))
    t2 = np.cross(U, t1)
    J1 = (surface_map(_normalize(U + h * t1)) - surface_map(_normalize(U - h * t1))) / (2 * h)
    J2 = (surface_map(_normalize(U + h * t2)) - surface_map(_normalize(U - h * t2))) / (2 * h)
    g11 = np.einsum("ij,ij->i", J1, J1)
    g12 = np.einsum("ij,ij->i", J1, J2)
    g22 = np.einsum("ij,ij->i", J2, J2)
    b1 = np.einsum("ij,ij->i", J1, D)
    b2 = np.einsum("ij,ij->i", J2, D)
    det = g11 * g22 - g12 * g12
    a1 = (g22 * b1 - g12 * b2) / det
    a2 = (g11 * b2 - g12 * b1) / det
    return _normalize(U + a1[:, None] * t1 + a2[:, None] * t2)


def _spring_steps(surface_map: SurfaceMap, U: np.ndarray, F: np.ndarray, steps: int,
                  dt: float = 0.2, stretch: float = 1.2, max_move: float = 0.1) -> np.ndarray:
    """DistMesh-style relaxation: compressive edge springs, tangential motion only, each
    step's move capped at ``max_move`` x the spring rest length (keeps faces from folding
    while the mesh is still far from uniform)."""
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    E = E[E[:, 0] < E[:, 1]]  # each edge of a closed oriented mesh once
    for _ in range(steps):
        X = surface_map(U)
        d = X[E[:, 0]] - X[E[:, 1]]
        L = np.linalg.norm(d, axis=1)
        L0 = stretch * math.sqrt(float(np.mean(L * L)))
        push = (np.maximum(L0 - L, 0.0) / L)[:, None] * d
        force = accumulate_rows(np.concatenate([E[:, 0], E[:, 1]]), np.concatenate([push, -push]), len(X))
        n = area_weighted_vertex_normals(X, F)
        force -= np.einsum("ij,ij->i", force, n)[:, None] * n
        move = dt * force
        length = np.linalg.norm(move, axis=1)
        move *= np.minimum(1.0, max_move * L0 / np.maximum(length, 1e-300))[:, None]
        U = _pull_back(surface_map, U, X, move)
    return U


def mesh_surface(surface_map: SurfaceMap, U: np.ndarray, F: np.ndarray, revolution: bool,
                 rounds: int = 20, steps: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Near-uniform mesh of the image of the sphere under ``surface_map``, starting from the
    sphere triangulation (U, F): ``equalize_density`` (one warp about z if the surface is
    one of ``revolution`` about z, else two sweeps over ``DENSITY_AXES``), then ``rounds``
    x (Delaunay flips + ``steps`` spring steps), then a last flip pass. Same vertex count."""
    U = equalize_density(surface_map, U, Z_AXIS, 1) if revolution else equalize_density(surface_map, U)
    F = np.array(F, dtype=np.int64, order="C")
    for _ in range(rounds):
        flip_to_delaunay(np.ascontiguousarray(surface_map(U), dtype=np.float64), F, 100)
        U = _spring_steps(surface_map, U, F, steps)
    X = np.ascontiguousarray(surface_map(U), dtype=np.float64)
    flip_to_delaunay(X, F, 100)
    return X, F


# ---------------------------------------------------------------------------
# vesicle shapes


def ellipsoid_map(a: float, b: float, c: float) -> SurfaceMap:
    """(x, y, z) -> (a x, b y, c z): the ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1."""
    s = np.array([a, b, c], dtype=np.float64)
    return lambda U: U * s


def biconcave_map(c0: float = EVANS_FUNG[0], c1: float = EVANS_FUNG[1], c2: float = EVANS_FUNG[2]) -> SurfaceMap:
    """Evans-Fung discocyte of unit equatorial radius,
    z(r) = +-(1/2) sqrt(1 - r^2) (c0 + c1 r^2 + c2 r^4),
    as the map (x, y, z) -> (x, y, z (c0 + c1 r^2 + c2 r^4) / 2), r^2 = x^2 + y^2, which
    is smooth on the whole sphere because z = +-sqrt(1 - r^2) there."""
    def surface(U):
        r2 = U[:, 0] ** 2 + U[:, 1] ** 2
        return np.stack([U[:, 0], U[:, 1], 0.5 * U[:, 2] * (c0 + c1 * r2 + c2 * r2 * r2)], axis=1)
    return surface


def surface_area(V: np.ndarray, F: np.ndarray) -> float:
    """Sum of face areas."""
    return float(face_normals_areas(V, F)[1].sum())


def reduced_volume(V: np.ndarray, F: np.ndarray) -> float:
    """v = V / (4 pi R_A^3 / 3) with R_A = sqrt(A / 4 pi), i.e. 6 sqrt(pi) V / A^(3/2)."""
    return 6.0 * math.sqrt(math.pi) * signed_volume(V, F) / surface_area(V, F) ** 1.5


def build_vesicle(shape: str, vertices: int | None, area: float | None, path=None,
                  aspect: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vesicle mesh ``(V, F)``, centred at the origin, scaled so its mesh area is ``area``.

    shape:
      ``sphere``     icosphere (``vertices`` = 10 * 4**k + 2), no relaxation;
      ``prolate``    spheroid with semi-axes (1, 1, aspect), aspect > 1 (default 3.89,
                     reduced volume 0.700), long axis z;
      ``oblate``     spheroid (1, 1, aspect), aspect < 1 (default 0.29, v = 0.650);
      ``biconcave``  Evans-Fung discocyte (c0, c1, c2) = (0.207, 2.003, -1.123), axis z,
                     v = 0.644 for the smooth surface;
      ``file``       the mesh in ``path`` (``load_mesh``, ``check_mesh``); ``vertices``
                     must be None or its vertex count; scaled about its centroid to
                     ``area`` unless ``area`` is None.
    The non-spherical shapes start from the icosphere of the same count, mapped on the
    surface and made uniform by ``mesh_surface`` (same N; connectivity changed by flips).
    Raises ValueError for an unknown shape, a non-icosphere count or a bad aspect.
    """
    if shape == "file":
        if path is None:
            raise ValueError("vesicle shape 'file' needs a path")
        V, F = load_mesh(path)
        check_mesh(V, F, str(path))
        if vertices is not None and vertices != len(V):
            raise ValueError(f"{path} has {len(V)} vertices, not the {vertices} requested")
        if area is not None:
            centroid = volume_centroid(V, F)
            V = centroid + (V - centroid) * math.sqrt(area / surface_area(V, F))
        return np.ascontiguousarray(V), np.ascontiguousarray(F)
    if shape not in VESICLE_SHAPES:
        raise ValueError(f"unknown vesicle shape '{shape}' (expected one of {', '.join(VESICLE_SHAPES)})")
    if area is None or not area > 0:
        raise ValueError(f"vesicle area must be positive, got {area}")
    U, F = icosphere(vertices)
    if shape == "sphere":
        if aspect is not None:
            raise ValueError("a sphere has no aspect ratio")
        V = U
    elif shape == "biconcave":
        if aspect is not None:
            raise ValueError("the biconcave shape has no aspect parameter")
        V, F = mesh_surface(biconcave_map(), U, F, revolution=True)
    else:
        c = aspect if aspect is not None else (PROLATE_ASPECT if shape == "prolate" else OBLATE_ASPECT)
        if shape == "prolate" and not c > 1 or shape == "oblate" and not 0 < c < 1:
            raise ValueError(f"{shape} aspect c/a must be {'> 1' if shape == 'prolate' else 'in (0, 1)'}, got {c}")
        V, F = mesh_surface(ellipsoid_map(1.0, 1.0, c), U, F, revolution=True)
    V = np.ascontiguousarray(V * math.sqrt(area / surface_area(V, F)), dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    check_mesh(V, F, f"built {shape} vesicle")
    return V, F
