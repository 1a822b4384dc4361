"""Local area constraint: lipid bilayers are locally incompressible.

Energy (units: energy; k_loc in energy / length^2, i.e. a tension)::

    E_loc = k_loc * sum_i (A_i - A_i0)^2 / A_i0

over the vertices i, with A_i the vertex area and A_i0 its reference. For small strain
eps_i = A_i / A_i0 - 1 this is k_loc * sum_i A_i0 eps_i^2, an area-stretch modulus
K_A = 2 k_loc, so a patch pulled by a tension sigma (adhesion at contact: sigma = U)
stretches by eps = sigma / (2 k_loc): 2 % at U = 2 with the default k_loc = 50.

Vertex area
-----------
``area="voronoi"`` (default): the circumcentric dual area, the part of each incident face
nearer to i than to its other corners (signed, so it stays smooth for obtuse faces)::

    A_i = 1/8 sum_{j ~ i} (cot alpha_ij + cot beta_ij) |x_i - x_j|^2

``area="barycentric"``: A_i = 1/3 of the incident face areas.

Both sum to the total area. The Voronoi area is the default because it is continuous
through an edge flip: at the flip threshold (alpha + beta = pi, a cocircular quad) both
diagonals give the same circumcentres, hence the same cells. A flip moves a third of a
face between barycentric areas instead (about 20 % of each of the four vertex areas), the
stiff constraint pushes the vertices back, and the quad flips back: in
scripts/upkeep_demo.py (slow shear) 1,512 flips of which 1,224 re-created an edge flipped
away before, against 88 and 0 with the Voronoi area. The adhesion energy should weight
the same area (DESIGN.md names the Voronoi one): a constraint on one area and a pull on
the other fight each other (see docs/mesh_upkeep.md).

Gradient (exact). With s_i = dE/dA_i = 2 k_loc (A_i - A_i0) / A_i0 the force is
F = -sum_f grad Phi_f, Phi_f = sum over the corners k of face f of s_k a_{f,k}, where
a_{f,k} is corner k's part of face f's area. For a face with corners p_0, p_1, p_2 (CCW),
edges e_m = p_{m+2} - p_{m+1} (opposite corner m; indices mod 3), N = e_1 x e_2,
n = N / |N|, L_m = |e_m|^2, c_m = cot(angle m) = -e_{m+1}.e_{m+2} / |N|,
w_m = s_{m+1} + s_{m+2} (the two endpoints of edge m):

* barycentric: Phi = (s_0 + s_1 + s_2) |N| / 6 and d|N|/dp_k = n x e_k;
* Voronoi: Phi = 1/8 sum_m w_m L_m c_m and, with k1 = k + 1, k2 = k + 2,

      dPhi/dp_k = 1/4 (w_k1 c_k1 e_k1 - w_k2 c_k2 e_k2)
                + [w_k L_k (e_k1 - e_k2) + (w_k1 L_k1 - w_k2 L_k2) e_k] / (8 |N|)
                - Phi / |N| n x e_k.

E_loc depends on the vertices only through the face geometry, so it is invariant under
rigid motions: net force and net torque vanish.

Reference areas
---------------
The default (:func:`uniform_reference_areas`) is A_t / N_v for every vertex, with A_t the
target area of the global area term, so the two terms agree. It depends on no
connectivity, so edge flips leave it valid, and it drives any input mesh towards uniform
vertex areas, a tangential relaxation that does not change the shape. On a trimesh
icosphere the Voronoi areas start -11 % to +19 % off it (rms 8 %): the damped mesh
(gamma = m = 1, k_loc = 50) relaxes to within 3 % by t = 3 and 1.5 % by t = 4, and
releases E_loc(0) = 3.7 (2,562 vertices) or 4.2 (10,242) energy units on the way, so
equilibrate the vesicle before a particle arrives. Each vertex's initial area is the
alternative (zero energy at the start, and with the Voronoi area it too survives flips);
docs/mesh_upkeep.md compares the two.
"""
import numpy as np

from vwsim._numba import jit

DEFAULT_K_LOC = 50.0
"""Default local area modulus (energy / length^2): eps = U / (2 k_loc) = 2 % at U = 2."""

AREAS = ("voronoi", "barycentric")
"""The vertex-area definitions, see the module docstring."""


@jit
def _edge(vertices, i, j):
    """x_i - x_j as a tuple."""
    return (vertices[i, 0] - vertices[j, 0], vertices[i, 1] - vertices[j, 1],
            vertices[i, 2] - vertices[j, 2])


@jit
def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@jit
def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


@jit
def _vertex_areas(vertices, faces, voronoi, areas, frames):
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


@jit
def _add_force(forces, p, g):
    """forces[p] -= g."""
    forces[p, 0] -= g[0]
    forces[p, 1] -= g[1]
    forces[p, 2] -= g[2]


@jit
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


@jit
def _add_weighted_area_forces(vertices, faces, frames, weights, voronoi, forces):
    """forces -= grad (sum_i weights_i A_i), weights fixed; Voronoi A_i if ``voronoi``.

    ``frames`` from :func:`_vertex_areas` at the same vertices. The building block of
    every energy of the form sum_i s_i A_i: E_loc (s_i = dE/dA_i) and the area part of
    adhesion, sum_i V(d_i) A_i. Zero-area faces add nothing.
    """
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


@jit
def _local_area_energy_forces(vertices, faces, k_loc, reference_areas, voronoi, forces):
    """Add -grad E_loc into ``forces`` (N, 3) and return E_loc (module docstring).

    vertices float64 (N, 3); faces int64 (F, 3) CCW; reference_areas float64 (N,) > 0;
    voronoi: True for the Voronoi vertex area, False for the barycentric one.
    """
    s = np.empty(vertices.shape[0])
    frames = np.empty((faces.shape[0], 7))
    _vertex_areas(vertices, faces, voronoi, s, frames)
    energy = 0.0
    for i in range(s.shape[0]):
        d = s[i] - reference_areas[i]
        energy += d * d / reference_areas[i]
        s[i] = 2.0 * k_loc * d / reference_areas[i]
    _add_weighted_area_forces(vertices, faces, frames, s, voronoi, forces)
    return k_loc * energy


def _as_vertices(vertices) -> np.ndarray:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (N, 3), got {v.shape}")
    return v


def _as_faces(faces, n_vertices: int) -> np.ndarray:
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= n_vertices):
        raise ValueError(f"faces index vertices outside [0, {n_vertices})")
    return f


def _check_area(area: str) -> None:
    if area not in AREAS:
        raise ValueError(f"area must be one of {AREAS}, got {area!r}")


def vertex_areas(vertices: np.ndarray, faces: np.ndarray, area: str = "voronoi") -> np.ndarray:
    """The vertex areas A_i that E_loc constrains, shape (N,) (see module docstring)."""
    _check_area(area)
    v = _as_vertices(vertices)
    f = _as_faces(faces, len(v))
    out = np.empty(len(v))
    _vertex_areas(v, f, area == "voronoi", out, np.empty((len(f), 7)))
    return out


def uniform_reference_areas(total_area: float, n_vertices: int) -> np.ndarray:
    """The default reference: A_i0 = total_area / n_vertices for every vertex, shape (N,)."""
    if total_area <= 0.0 or n_vertices <= 0:
        raise ValueError("total_area and n_vertices must be positive")
    return np.full(n_vertices, total_area / n_vertices)


def local_area_energy_forces(vertices: np.ndarray, faces: np.ndarray, k_loc: float,
                             reference_areas, forces: np.ndarray | None = None,
                             area: str = "voronoi"):
    """E_loc = k_loc sum_i (A_i - A_i0)^2 / A_i0 and its force -grad E_loc.

    ``reference_areas`` is a positive scalar or an (N,) array; ``area`` is "voronoi"
    (default) or "barycentric". The force is added into ``forces`` (float64 C-contiguous
    (N, 3)) when given, else into a new zero array. Returns (E_loc, forces).
    """
    _check_area(area)
    v = _as_vertices(vertices)
    f = _as_faces(faces, len(v))
    if k_loc < 0.0:
        raise ValueError(f"k_loc must be >= 0, got {k_loc}")
    ref = np.ascontiguousarray(np.broadcast_to(np.asarray(reference_areas, dtype=np.float64),
                                               (len(v),)))
    if not np.all(ref > 0.0):
        raise ValueError("reference_areas must be positive")
    if forces is None:
        forces = np.zeros_like(v)
    elif forces.shape != v.shape or forces.dtype != np.float64 or not forces.flags.c_contiguous:
        raise ValueError("forces must be a C-contiguous float64 array shaped like vertices")
    energy = _local_area_energy_forces(v, f, float(k_loc), ref, area == "voronoi", forces)
    return energy, forces
