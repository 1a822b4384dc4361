"""Local area constraint: lipid bilayers are locally incompressible.

Energy (units: energy; k_loc in energy / length^2, i.e. a tension)::

    E_loc = k_loc * sum_i (A_i - A_i0)^2 / A_i0

over the vertices i, with A_i the vertex area and A_i0 its reference. For small strain
eps_i = A_i / A_i0 - 1 this is k_loc * sum_i A_i0 eps_i^2, an area-stretch modulus
K_A = 2 k_loc, so a patch pulled by a tension sigma (adhesion at contact: sigma = U)
stretches by eps = sigma / (2 k_loc): 1 % at U = 2 with the run's default k_loc = 100
(membrane.k_local_area; why 100 and not 50: docs/mesh_upkeep.md).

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

Kernel form. Phi_f depends on the corners only through the squared edge lengths L_m, so
dPhi/dp_k = h_{k+1} e_{k+1} - h_{k+2} e_{k+2} with h_m = 2 dPhi/dL_m (dL_m/dp_{m+2} = 2 e_m,
dL_m/dp_{m+1} = -2 e_m), and d|N|/dL_m = c_m / 2, which gives

    h_m = w_m c_m / 4 + (sum_j w_j L_j - 2 w_m L_m) / (8 |N|) - Phi c_m / |N|   (Voronoi)
    h_m = (s_0 + s_1 + s_2) c_m / 6                                             (barycentric)

(the formula above, expanded with e_k = -e_{k+1} - e_{k+2}). Each edge m of a face pulls its
two endpoints together like a spring of stiffness h_m: F_head -= h_m e_m, F_tail += h_m e_m.
The kernels compute c_m = (L_{m+1} + L_{m+2} - L_m) / (2 |N|), the same cotangent.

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
from vwsim.config import VERTEX_AREAS

DEFAULT_K_LOC = 50.0
"""Default local area modulus (energy / length^2): eps = U / (2 k_loc) = 2 % at U = 2."""

AREAS = VERTEX_AREAS[1:]  # "voronoi", "barycentric": the mesh's own vertex areas (config's vocabulary)
"""The vertex-area definitions, see the module docstring."""


# Speed notes (scripts/bench_local_area.py measures these; docs/performance.md has the
# numbers). The kernels are written out per component, one loop per pass; the two face
# formulas below (shared with the fused membrane kernel and the Metropolis flips) are small
# functions that numba inlines. Vertex indices are read as uint64 so that numba drops its
# negative-index wraparound from every gather and scatter (18% off the vertex-area pass): faces must index
# vertices in [0, N), as every caller's faces do. The force pass reads what the area pass
# stored per face (cotangents and squared edge lengths, scaled so that it needs no 1/|N|) and
# forms only the three spring factors h_m: 2.7x faster at 10,242 vertices than the
# per-corner gradients (cross products and all) it replaces. A zero-area face is stored as
# zeros, so it gives h_m = 0 and adds exactly nothing (for finite weights) without a branch
# (the branch cost 8% of the force pass). Storing 1/|N|-scaled lengths costs the area pass 4
# multiplies but saves the force pass more: the layout with the least total time.


@jit
def quarter_cotangents(l0, l1, l2, inv_n):
    """cot(angle m) / 4 at the corners m = 0, 1, 2 of a face, from the squared lengths L_m of
    the edges opposite them and 1 / |N| (|N| = 2 A_f): (L_{m+1} + L_{m+2} - L_m) / (8 |N|)."""
    k8 = 0.125 * inv_n
    return (l1 + l2 - l0) * k8, (l2 + l0 - l1) * k8, (l0 + l1 - l2) * k8


@jit
def voronoi_corner_areas(l0, l1, l2, c0, c1, c2):
    """Each corner's part of a face's Voronoi vertex areas (units: length^2), from the squared
    edge lengths L_m and ``quarter_cotangents`` c_m = cot(angle m) / 4: corner m gets
    (L_{m+1} cot_{m+1} + L_{m+2} cot_{m+2}) / 8 (signed for an obtuse face; the three sum to A_f)."""
    t0 = l0 * c0
    t1 = l1 * c1
    t2 = l2 * c2
    return 0.5 * (t1 + t2), 0.5 * (t2 + t0), 0.5 * (t0 + t1)


@jit
def vertex_area_kernel(vertices, faces, voronoi, areas, frames):
    """Vertex areas into ``areas`` (N,) (Voronoi if ``voronoi`` else barycentric) and, per
    face, frames[f] = (1 / |N|, c_0 / 4, c_1 / 4, c_2 / 4, L_0 / (4 |N|), L_1 / (4 |N|),
    L_2 / (4 |N|)) into ``frames`` (F, 7) for :func:`add_weighted_area_forces` (N = e_1 x e_2,
    c_m the corner cotangents, L_m = |e_m|^2; all zeros for a zero-area face)."""
    _face_pass(vertices, faces, voronoi, areas, frames)


@jit
def _face_pass(vertices, faces, voronoi, areas, frames):
    """The vertex-area pass of :func:`vertex_area_kernel`."""
    for i in range(areas.shape[0]):
        areas[i] = 0.0
    for f in range(faces.shape[0]):
        p0 = np.uint64(faces[f, 0])
        p1 = np.uint64(faces[f, 1])
        p2 = np.uint64(faces[f, 2])
        e0x = vertices[p2, 0] - vertices[p1, 0]
        e0y = vertices[p2, 1] - vertices[p1, 1]
        e0z = vertices[p2, 2] - vertices[p1, 2]
        e1x = vertices[p0, 0] - vertices[p2, 0]
        e1y = vertices[p0, 1] - vertices[p2, 1]
        e1z = vertices[p0, 2] - vertices[p2, 2]
        e2x = vertices[p1, 0] - vertices[p0, 0]
        e2y = vertices[p1, 1] - vertices[p0, 1]
        e2z = vertices[p1, 2] - vertices[p0, 2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        n2a = np.sqrt(nx * nx + ny * ny + nz * nz)
        l0 = e0x * e0x + e0y * e0y + e0z * e0z
        l1 = e1x * e1x + e1y * e1y + e1z * e1z
        l2 = e2x * e2x + e2y * e2y + e2z * e2z
        if n2a == 0.0:
            for k in range(7):
                frames[f, k] = 0.0
            continue
        inv = 1.0 / n2a
        c0, c1, c2 = quarter_cotangents(l0, l1, l2, inv)
        frames[f, 0] = inv
        frames[f, 1] = c0
        frames[f, 2] = c1
        frames[f, 3] = c2
        q = 0.25 * inv
        frames[f, 4] = l0 * q
        frames[f, 5] = l1 * q
        frames[f, 6] = l2 * q
        if voronoi:
            a0, a1, a2 = voronoi_corner_areas(l0, l1, l2, c0, c1, c2)
            areas[p0] += a0
            areas[p1] += a1
            areas[p2] += a2
        else:
            areas[p0] += n2a / 6.0
            areas[p1] += n2a / 6.0
            areas[p2] += n2a / 6.0


@jit
def add_weighted_area_forces(vertices, faces, frames, weights, voronoi, forces):
    """forces -= grad (sum_i weights_i A_i), weights fixed; Voronoi A_i if ``voronoi``.

    ``frames`` from :func:`vertex_area_kernel` at the same vertices and with the same
    ``voronoi``. The building block of every energy of the form sum_i s_i A_i: E_loc
    (s_i = dE/dA_i) and the area part of adhesion, sum_i V(d_i) A_i. Zero-area faces add
    nothing. Per face, the spring factors h_m of the module docstring, then
    dPhi/dp_k = h_{k+1} e_{k+1} - h_{k+2} e_{k+2}.
    """
    for f in range(faces.shape[0]):
        p0 = np.uint64(faces[f, 0])
        p1 = np.uint64(faces[f, 1])
        p2 = np.uint64(faces[f, 2])
        c0 = frames[f, 1]
        c1 = frames[f, 2]
        c2 = frames[f, 3]
        s0 = weights[p0]
        s1 = weights[p1]
        s2 = weights[p2]
        if voronoi:
            w0 = s1 + s2
            w1 = s2 + s0
            w2 = s0 + s1
            u0 = w0 * frames[f, 4]  # w_m L_m / (4 |N|)
            u1 = w1 * frames[f, 5]
            u2 = w2 * frames[f, 6]
            qq = 8.0 * (u0 * c0 + u1 * c1 + u2 * c2)  # 4 Phi / |N|
            b = 0.5 * (u0 + u1 + u2)  # sum_j w_j L_j / (8 |N|)
            h0 = (w0 - qq) * c0 + (b - u0)
            h1 = (w1 - qq) * c1 + (b - u1)
            h2 = (w2 - qq) * c2 + (b - u2)
        else:
            sc = (s0 + s1 + s2) / 6.0
            h0 = sc * (4.0 * c0)
            h1 = sc * (4.0 * c1)
            h2 = sc * (4.0 * c2)
        x0x = vertices[p0, 0]
        x0y = vertices[p0, 1]
        x0z = vertices[p0, 2]
        x1x = vertices[p1, 0]
        x1y = vertices[p1, 1]
        x1z = vertices[p1, 2]
        x2x = vertices[p2, 0]
        x2y = vertices[p2, 1]
        x2z = vertices[p2, 2]
        g0x = h0 * (x2x - x1x)  # h_m e_m
        g0y = h0 * (x2y - x1y)
        g0z = h0 * (x2z - x1z)
        g1x = h1 * (x0x - x2x)
        g1y = h1 * (x0y - x2y)
        g1z = h1 * (x0z - x2z)
        g2x = h2 * (x1x - x0x)
        g2y = h2 * (x1y - x0y)
        g2z = h2 * (x1z - x0z)
        forces[p0, 0] -= g1x - g2x
        forces[p0, 1] -= g1y - g2y
        forces[p0, 2] -= g1z - g2z
        forces[p1, 0] -= g2x - g0x
        forces[p1, 1] -= g2y - g0y
        forces[p1, 2] -= g2z - g0z
        forces[p2, 0] -= g0x - g1x
        forces[p2, 1] -= g0y - g1y
        forces[p2, 2] -= g0z - g1z


@jit
def _area_strain_weights(s, reference_areas, k_loc):
    """E_loc from the vertex areas in ``s``, which it overwrites with s_i = dE_loc/dA_i."""
    energy = 0.0
    k2 = 2.0 * k_loc
    for i in range(s.shape[0]):
        d = s[i] - reference_areas[i]
        r = d / reference_areas[i]
        energy += d * r
        s[i] = k2 * r
    return k_loc * energy


@jit
def local_area_kernel(vertices, faces, k_loc, reference_areas, voronoi, forces):
    """Add -grad E_loc into ``forces`` (N, 3) and return E_loc (module docstring).

    vertices float64 (N, 3); faces int64 (F, 3) CCW, indices in [0, N);
    reference_areas float64 (N,) > 0; voronoi: True for the Voronoi vertex area, False for
    the barycentric one. The run evaluates the Voronoi term inside the fused membrane
    kernel (vwsim.physics.membrane_kernel); this kernel is the independent implementation
    its tests compare with.
    """
    s = np.empty(vertices.shape[0])
    frames = np.empty((faces.shape[0], 7))
    vertex_area_kernel(vertices, faces, voronoi, s, frames)
    energy = _area_strain_weights(s, reference_areas, k_loc)
    add_weighted_area_forces(vertices, faces, frames, s, voronoi, forces)
    return energy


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
    vertex_area_kernel(v, f, area == "voronoi", out, np.empty((len(f), 7)))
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
    energy = local_area_kernel(v, f, float(k_loc), ref, area == "voronoi", forces)
    return energy, forces

