"""Rigid particle meshes: the paper's five shapes (Sec. 2.2) plus a sphere, or a user file.

Every built-in shape is the image of the unit sphere under a map (see
``vwsim.geometry.vesicle``): star-shaped solids by their radial function about the
origin, the bowl by displacing an oblate spheroid. A mesh of exactly ``vertices``
points is a Fibonacci sphere pushed through the map and made uniform on the surface
by ``mesh_surface`` (equal-area warp, Delaunay flips, compressive springs); the sphere
at an icosphere count is the subdivided icosahedron itself, as in the paper.
A polyhedron with every vertex on a convex surface is inscribed and its volume is low by
O(h^2) (2-3.5 % at 252 vertices). ``secant_offset`` then moves each vertex along its
normal by the local mean gap between the flat triangles and the surface, estimated from
the mesh alone (exact for a quadratic surface), which cancels that leading term: the
volume error becomes O(h^4)-small (< 0.4 % at 252 vertices, < 0.06 % at 702).

Body frame as built (the frame the orientation names of ``placement`` refer to):
  sphere, cube, rod, rounded_cube, tetrahedron: centred at the origin (= centre of mass);
  rod: long axis z; cube and rounded cube: faces normal to x, y, z;
  tetrahedron: corners along (1,1,1), (1,-1,-1), (-1,1,-1), (-1,-1,1);
  bowl: the spheroid's centre at the origin, axis z, concave face toward -z
        (its centre of mass is at z > 0; ``mass_properties`` gives it).
Lengths in units of the vesicle radius.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from vwsim._numba import jit
from vwsim.config import PARTICLE_DEFAULTS, PARTICLE_SHAPES  # noqa: F401 (the vocabulary, re-exported)
from vwsim.geometry.checks import check_mesh, load_mesh, point_triangle_offset
from vwsim.geometry.pseudonormals import face_normals_areas
from vwsim.geometry.vesicle import (SurfaceMap, fibonacci_sphere, icosphere, is_icosphere_count, mesh_surface,
                                    radial_map)


DEFAULT_VERTICES = {"sphere": 642, "cube": 702, "rod": 702, "rounded_cube": 702, "bowl": 702, "tetrahedron": 702}
"""Sphere: three icosahedron subdivisions (paper, Sec. 2.2); others: the paper's N_p = 702."""

TETRA_DIHEDRAL = math.acos(1.0 / 3.0)
"""Interior dihedral angle of the regular tetrahedron, arccos(1/3) = 70.53 degrees."""


# ---------------------------------------------------------------------------
# surface maps


def sphere_map(radius: float) -> SurfaceMap:
    """u -> R u."""
    return radial_map(lambda U: np.full(len(U), radius))


def superellipsoid_map(R_p: float, n: float) -> SurfaceMap:
    """|x|^n + |y|^n + |z|^n = R_p^n (the paper's cube-like particle for n = 6):
    u -> R_p u / (|u_x|^n + |u_y|^n + |u_z|^n)^(1/n)."""
    return radial_map(lambda U: R_p / np.sum(np.abs(U) ** n, axis=1) ** (1.0 / n))


def rod_map(a: float, b: float, n: float) -> SurfaceMap:
    """[(x^2 + y^2)/a^2]^(n/2) + |z/b|^n = 1 (radius a, half-length b along z):
    u -> u / ([(u_x^2 + u_y^2)/a^2]^(n/2) + |u_z/b|^n)^(1/n)."""
    return radial_map(lambda U: (((U[:, 0] ** 2 + U[:, 1] ** 2) / a**2) ** (n / 2)
                                 + np.abs(U[:, 2] / b) ** n) ** (-1.0 / n))


@jit
def _minkowski_radius(U, tris, r, t_start):
    """Radial function of K + B_r (K: convex polytope given by its boundary triangles,
    containing the origin): the root t of dist(t u, K) = r for each direction u, by
    Newton's method from t_start outside (dist(t u, K) is convex in t, so the iterates
    decrease monotonically to the root)."""
    out = np.empty(U.shape[0])
    for i in range(U.shape[0]):
        ux, uy, uz = U[i, 0], U[i, 1], U[i, 2]
        t = t_start
        for _ in range(100):
            best = np.inf
            slope = 0.0
            for k in range(tris.shape[0]):
                dx, dy, dz = point_triangle_offset(t * ux, t * uy, t * uz, tris[k])
                dist = math.sqrt(dx * dx + dy * dy + dz * dz)
                if dist < best:
                    best = dist
                    slope = (dx * ux + dy * uy + dz * uz) / dist
            step = (best - r) / slope
            if step <= 1e-14 * t:  # converged (rounding may make the last step <= 0)
                break
            t -= step
        out[i] = t
    return out


def minkowski_map(corners: np.ndarray, faces: np.ndarray, radius: float) -> SurfaceMap:
    """Surface of the Minkowski sum of the convex polytope (corners, triangulated faces),
    which must contain the origin, and a ball of ``radius``, by its radial function."""
    tris = np.ascontiguousarray(corners[faces], dtype=np.float64)
    t_start = float(np.linalg.norm(corners, axis=1).max()) + radius
    return radial_map(lambda U: _minkowski_radius(np.ascontiguousarray(U), tris, radius, t_start))


def bowl_map(a: float, c: float, D_max: float, R_bowl: float) -> SurfaceMap:
    """Oblate spheroid (semi-axes a, a, c) whose lower half (z <= 0) is raised by
    D(r) = D_max cos(pi r / (2 R_bowl)) for r = sqrt(x^2 + y^2) < R_bowl (0 beyond):
    the paper's z_new = z + D_max cos(pi r / 2 R_bowl). D vanishes at r = R_bowl, so for
    R_bowl <= a the surface stays continuous where the two halves meet."""
    scale = np.array([a, a, c])

    def surface(U):
        X = U * scale
        r = np.hypot(X[:, 0], X[:, 1])
        lower = (U[:, 2] <= 0.0) & (r < R_bowl)
        X[:, 2] += np.where(lower, D_max * np.cos(0.5 * math.pi * np.minimum(r, R_bowl) / R_bowl), 0.0)
        return X
    return surface


# ---------------------------------------------------------------------------
# inner polytopes of the rounded shapes


def cube_polytope(edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Cube of the given edge centred at the origin: 8 corners, 12 outward triangles."""
    h = edge / 2
    corners = h * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    faces = ConvexHull(corners).simplices
    return corners, _outward(corners, faces)


def tetrahedron_polytope(edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Regular tetrahedron of the given edge centred at the origin, corners along
    (1,1,1), (1,-1,-1), (-1,1,-1), (-1,-1,1) at distance edge * sqrt(3/8)."""
    corners = edge / (2 * math.sqrt(2)) * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
    faces = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
    return corners, _outward(corners, faces)


def _outward(corners: np.ndarray, faces: np.ndarray) -> np.ndarray:
    faces = np.array(faces, dtype=np.int64)
    a, b, c = corners[faces[:, 0]], corners[faces[:, 1]], corners[faces[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) < 0
    faces[inward] = faces[inward][:, ::-1]
    return faces


def inner_edge(shape: str, edge: float, radius: float, edge_is: str) -> float:
    """Edge of the sharp polytope that is rounded by ``radius``.

    ``edge_is = "overall"``: ``edge`` is that of the sharp polytope whose faces are flush
    with the rounded particle's flat faces (the solid before rounding): inner edge
    edge - 2 r for the cube (edge = face-to-face width), edge - 2 sqrt(6) r for the
    tetrahedron (the faces move in by r, the inradius edge / (2 sqrt 6) shrinks by r).
    ``edge_is = "inner"``: ``edge`` is the inner polytope's edge itself.
    """
    if edge_is == "inner":
        return edge
    if edge_is != "overall":
        raise ValueError(f"{shape}: edge_is must be 'overall' or 'inner', got '{edge_is}'")
    return edge - (2.0 if shape == "rounded_cube" else 2.0 * math.sqrt(6.0)) * radius


# ---------------------------------------------------------------------------
# building


def _params(shape: str, given: dict) -> dict:
    expected = PARTICLE_DEFAULTS[shape]
    unknown = sorted(set(given) - set(expected))
    if unknown:
        raise ValueError(f"{shape}: unknown parameter(s) {', '.join(unknown)} "
                         f"(expected {', '.join(expected)})")
    p = {**expected, **given}
    for k, v in p.items():
        if isinstance(expected[k], str):
            if not isinstance(v, str):
                raise ValueError(f"{shape}: {k} must be a string, got {v!r}")
        elif not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"{shape}: {k} must be a positive number, got {v!r}")
    return p


def particle_map(shape: str, **params) -> SurfaceMap:
    """The surface map of a built-in shape with the given (or default) parameters.
    Raises ValueError for unknown shapes, parameters or impossible values."""
    if shape not in PARTICLE_DEFAULTS:
        raise ValueError(f"unknown particle shape '{shape}' (expected one of {', '.join(PARTICLE_SHAPES)} or 'file')")
    p = _params(shape, params)
    if shape == "sphere":
        return sphere_map(p["radius"])
    if shape in ("cube", "rod"):
        if p["n"] < 2:
            raise ValueError(f"{shape}: exponent n must be >= 2 (a convex solid), got {p['n']}")
        return superellipsoid_map(p["R_p"], p["n"]) if shape == "cube" else rod_map(p["a"], p["b"], p["n"])
    if shape in ("rounded_cube", "tetrahedron"):
        s = inner_edge(shape, p["edge"], p["radius"], p["edge_is"])
        if s <= 0:
            raise ValueError(f"{shape}: the rounding radius {p['radius']} leaves no inner "
                             f"{'cube' if shape == 'rounded_cube' else 'tetrahedron'} "
                             f"(inner edge {s:.4g}) for the overall edge {p['edge']}")
        corners, faces = cube_polytope(s) if shape == "rounded_cube" else tetrahedron_polytope(s)
        return minkowski_map(corners, faces, p["radius"])
    a, c, D, R = p["a"], p["c"], p["D_max"], p["R_bowl"]
    if R > a:
        raise ValueError(f"bowl: R_bowl = {R} must not exceed the spheroid's semi-axis a = {a} "
                         "(the dimple would end in a step at the rim)")
    r = np.linspace(0.0, a, 2001)[:-1]
    top = c * np.sqrt(1.0 - (r / a) ** 2)
    dimple = np.where(r < R, D * np.cos(0.5 * math.pi * np.minimum(r, R) / R), 0.0)
    if np.any(-top + dimple >= top):
        raise ValueError(f"bowl: the dimple D_max = {D} cuts through the top of the spheroid (c = {c})")
    return bowl_map(a, c, D, R)


def build_particle(shape: str, vertices: int | None = None, **params) -> tuple[np.ndarray, np.ndarray]:
    """Particle mesh ``(V, F)`` in its body frame as built (see the module docstring).

    shape and parameters (defaults ``PARTICLE_DEFAULTS``):
      ``sphere``       radius;
      ``cube``         |x|^n + |y|^n + |z|^n = R_p^n;
      ``rod``          [(x^2 + y^2)/a^2]^(n/2) + |z/b|^n = 1;
      ``rounded_cube`` cube + ball of ``radius``; ``edge`` overall (default) or inner;
      ``bowl``         spheroid (a, a, c), lower half raised by D_max cos(pi r / 2 R_bowl);
      ``tetrahedron``  regular tetrahedron + ball of ``radius``; ``edge`` overall or inner;
      ``file``         ``path=`` any mesh file (``load_mesh`` + ``check_mesh``), as stored.
    ``vertices`` (default ``DEFAULT_VERTICES``) is met exactly. The vertices of a
    built-in shape are generated on the smooth surface and then moved along their normals
    by ``secant_offset`` (so the mesh approximates the solid, not an inscribed polyhedron;
    no rescaling to a known volume). The result passes ``check_mesh``. Raises ValueError for bad
    shapes, parameters or counts.
    """
    if shape == "file":
        if set(params) != {"path"}:
            raise ValueError("particle shape 'file' takes exactly one parameter, path")
        V, F = load_mesh(params["path"])
        check_mesh(V, F, str(params["path"]))
        if vertices is not None and vertices != len(V):
            raise ValueError(f"{params['path']} has {len(V)} vertices, not the {vertices} requested")
        return V, F
    surface = particle_map(shape, **params)
    n = DEFAULT_VERTICES[shape] if vertices is None else vertices
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 12:
        raise ValueError(f"{shape}: vertices must be an integer >= 12, got {vertices!r}")
    if shape == "sphere" and is_icosphere_count(n):
        U, F = icosphere(n)
        V = surface(U)
    else:
        V, F = mesh_surface(surface, *fibonacci_sphere(int(n)), revolution=shape in ("sphere", "rod", "bowl"))
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    N = angle_weighted_normals(V, F)
    V = V + secant_offset(V, F, N)[:, None] * N
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    check_mesh(V, F, f"built {shape} particle")
    return V, F


# ---------------------------------------------------------------------------
# secant correction


def angle_weighted_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit vertex normals: face normals weighted by the corner angle at the vertex."""
    N = np.zeros_like(V)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    fn /= np.linalg.norm(fn, axis=1)[:, None]
    for k in range(3):
        u = V[F[:, (k + 1) % 3]] - V[F[:, k]]
        w = V[F[:, (k + 2) % 3]] - V[F[:, k]]
        cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
        np.add.at(N, F[:, k], fn * np.arccos(np.clip(cos, -1.0, 1.0))[:, None])
    return N / np.linalg.norm(N, axis=1)[:, None]


def secant_offset(V: np.ndarray, F: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """Per-vertex outward offset (along ``normals``, default angle-weighted) that cancels
    the volume a mesh with its vertices ON a smooth surface misses between its flat
    triangles and the surface.

    For a surface that is locally the quadratic graph z = 1/2 x^T S x over a triangle, the
    gap between the surface and the flat triangle through its corners is
    1/2 sum_{edges} lambda_i lambda_j e^T S e (lambda: barycentrics, e: edge vectors), whose
    mean over the triangle is (1/24) sum_{edges} kappa_e |e|^2, kappa_e = e^T S e / |e|^2
    the normal curvature along the edge. kappa_e |e|^2 is estimated from the mesh alone as
    (n_i - n_j) . (x_i - x_j) (exact on a sphere with exact normals; zero on flat parts;
    negative where the surface is concave). The face's missing volume D_f = A_f * gap_f is
    shared by its corners; moving vertex i by d_i along n_i adds ~ d_i A_i, so
    d_i = sum_{f ni i} D_f / sum_{f ni i} A_f. (Sphere, equilateral triangles of side a:
    d = a^2 / (8 R), 3/4 of the sagitta a^2 / (6 R) at the circumcentre.) This leaves a
    volume error of higher order in h; it does not use any known volume.
    """
    N = angle_weighted_normals(V, F) if normals is None else normals
    A = face_normals_areas(V, F)[1]
    bend = np.zeros(len(F))
    for k in range(3):
        i, j = F[:, k], F[:, (k + 1) % 3]
        bend += np.einsum("ij,ij->i", N[i] - N[j], V[i] - V[j])
    missing = A * bend / 24.0
    return (np.bincount(F.ravel(), np.repeat(missing, 3), len(V))
            / np.bincount(F.ravel(), np.repeat(A, 3), len(V)))


# ---------------------------------------------------------------------------
# analytic references


def reference_volume(shape: str, **params) -> float:
    """Volume of the smooth solid (what the mesh volume converges to):
      sphere        4/3 pi R^3
      cube          8 R_p^3 Gamma(1 + 1/n)^3 / Gamma(1 + 3/n)
      rod           2 pi a^2 b Gamma(1 + 1/n) Gamma(1 + 2/n) / Gamma(1 + 3/n)
      rounded_cube  s^3 + 6 s^2 r + 3 pi s r^2 + 4/3 pi r^3            (s: inner edge)
      tetrahedron   s^3 / (6 sqrt 2) + sqrt(3) s^2 r + 3 s (pi - theta) r^2 + 4/3 pi r^3,
                    theta = arccos(1/3)                  (Steiner's formula for K + B_r)
      bowl          4/3 pi a^2 c - 2 pi D_max (2 R_bowl / pi)^2 (pi/2 - 1)
    """
    p = _params(shape, params)
    g = math.gamma
    if shape == "sphere":
        return 4 / 3 * math.pi * p["radius"] ** 3
    if shape == "cube":
        n = p["n"]
        return 8 * p["R_p"] ** 3 * g(1 + 1 / n) ** 3 / g(1 + 3 / n)
    if shape == "rod":
        n = p["n"]
        return 2 * math.pi * p["a"] ** 2 * p["b"] * g(1 + 1 / n) * g(1 + 2 / n) / g(1 + 3 / n)
    if shape in ("rounded_cube", "tetrahedron"):
        r = p["radius"]
        s = inner_edge(shape, p["edge"], r, p["edge_is"])
        if shape == "rounded_cube":
            return s**3 + 6 * s**2 * r + 3 * math.pi * s * r**2 + 4 / 3 * math.pi * r**3
        return (s**3 / (6 * math.sqrt(2)) + math.sqrt(3) * s**2 * r
                + 3 * s * (math.pi - TETRA_DIHEDRAL) * r**2 + 4 / 3 * math.pi * r**3)
    R = p["R_bowl"]
    dimple = 2 * math.pi * p["D_max"] * (2 * R / math.pi) ** 2 * (math.pi / 2 - 1)  # integral of D(r) 2 pi r dr
    return 4 / 3 * math.pi * p["a"] ** 2 * p["c"] - dimple


def reference_area(shape: str, **params) -> float | None:
    """Surface area of the smooth solid where it has a closed form, else None:
      sphere 4 pi R^2; rounded_cube 6 s^2 + 6 pi s r + 4 pi r^2;
      tetrahedron sqrt(3) s^2 + 6 s (pi - arccos(1/3)) r + 4 pi r^2 (d/dr of the volume)."""
    p = _params(shape, params)
    if shape == "sphere":
        return 4 * math.pi * p["radius"] ** 2
    if shape in ("rounded_cube", "tetrahedron"):
        r = p["radius"]
        s = inner_edge(shape, p["edge"], r, p["edge_is"])
        if shape == "rounded_cube":
            return 6 * s**2 + 6 * math.pi * s * r + 4 * math.pi * r**2
        return math.sqrt(3) * s**2 + 6 * s * (math.pi - TETRA_DIHEDRAL) * r + 4 * math.pi * r**2
    return None
