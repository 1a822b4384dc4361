"""Geometry of triangle meshes: areas, volume, curvature, pseudonormals, quality metrics.

Each quantity has a private numba kernel (``_name``) that takes only arrays and scalars and
writes into preallocated output arrays, and a public wrapper that checks shapes and dtypes,
allocates the output when ``out`` is not given, and calls the kernel. Kernels never allocate.
The wrappers of face- and edge-local quantities allocate nothing when given ``out``;
``mean_curvature`` allocates its intermediates (mixed areas, weights, normals), so a hot
loop that owns those buffers chains the kernels instead: ``_mixed_vertex_areas`` +
``_cotan_weights`` + vertex pseudonormals -> ``_mean_curvature``. The pseudonormals and the
corner angles (``corner_angles``, ``min_angle``) are those of
:mod:`vwsim.geometry.pseudonormals` (numpy, built once per mesh, not hot).

Inputs
------
vertices: float64 C-contiguous (N, 3).
faces: int64 C-contiguous (F, 3), counter-clockwise seen from outside (see
    :mod:`vwsim.geometry.topology`), so the face normal (b - a) x (c - a) points outward.
edges: int64 C-contiguous (E, 2).
topology: a :class:`~vwsim.geometry.topology.Topology` of a closed oriented manifold; the
    functions that take one use its ``faces``, ``edges``, ``edge_faces``, ``edge_opposite``.

Sign conventions
----------------
The enclosed volume is positive for a closed mesh with outward (CCW) faces. The mean
curvature normal K_i points to the convex side of the surface (outward on a sphere); the
signed mean curvature H_i = sign(K_i . n_i) |K_i| / 2 with n_i the outward angle-weighted
vertex normal, so H = +1/R on a sphere of radius R and H < 0 where the surface is concave
(a dimple pushed in from outside). Reversing every face flips V and H, not K.
Angles are in radians.

Degenerate (zero-area) faces get a zero unit normal in ``face_areas_normals``; the
pseudonormals raise MeshError for them.
"""
import numpy as np

from vwsim._numba import jit
from vwsim.geometry import pseudonormals as pn
from vwsim.geometry.topology import Topology

# ---------------------------------------------------------------------------------------
# small 3-vector helpers on tuples (inlined into the kernels, no allocation)


@jit
def _diff(x, i, j):
    """x[i] - x[j] as a tuple."""
    return (x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2])


@jit
def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@jit
def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


@jit
def _norm(u):
    return np.sqrt(_dot(u, u))


@jit
def _cot(u, v):
    """Cotangent of the angle between u and v, (u . v) / |u x v|."""
    return _dot(u, v) / _norm(_cross(u, v))


@jit
def _corner_vectors(vertices, faces, f, k):
    """The two edge vectors leaving corner k of face f."""
    p = faces[f, k]
    return _diff(vertices, faces[f, (k + 1) % 3], p), _diff(vertices, faces[f, (k + 2) % 3], p)


# ---------------------------------------------------------------------------------------
# kernels


@jit
def _face_area_vectors(vertices, faces, out):
    for f in range(faces.shape[0]):
        u, v = _corner_vectors(vertices, faces, f, 0)
        s = _cross(u, v)
        for d in range(3):
            out[f, d] = 0.5 * s[d]


@jit
def _face_areas_normals(vertices, faces, areas, normals):
    for f in range(faces.shape[0]):
        u, v = _corner_vectors(vertices, faces, f, 0)
        s = _cross(u, v)
        length = _norm(s)
        areas[f] = 0.5 * length
        inv = 1.0 / length if length > 0.0 else 0.0
        for d in range(3):
            normals[f, d] = s[d] * inv


@jit
def _enclosed_volume(vertices, faces):
    total = 0.0
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        xa = (vertices[a, 0], vertices[a, 1], vertices[a, 2])
        xb = (vertices[b, 0], vertices[b, 1], vertices[b, 2])
        xc = (vertices[c, 0], vertices[c, 1], vertices[c, 2])
        total += _dot(xa, _cross(xb, xc))
    return total / 6.0


@jit
def _total_area(vertices, faces):
    total = 0.0
    for f in range(faces.shape[0]):
        u, v = _corner_vectors(vertices, faces, f, 0)
        total += 0.5 * _norm(_cross(u, v))
    return total


@jit
def _barycentric_vertex_areas(vertices, faces, out):
    out[:] = 0.0
    for f in range(faces.shape[0]):
        u, v = _corner_vectors(vertices, faces, f, 0)
        third = _norm(_cross(u, v)) / 6.0
        for k in range(3):
            out[faces[f, k]] += third


@jit
def _mixed_vertex_areas(vertices, faces, out):
    out[:] = 0.0
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ab = _diff(vertices, b, a)
        ac = _diff(vertices, c, a)
        bc = _diff(vertices, c, b)
        area = 0.5 * _norm(_cross(ab, ac))
        # u . v of the two edges leaving each corner (< 0 iff the corner is obtuse) and the
        # squared length of the edge opposite it
        da, db, dc = _dot(ab, ac), -_dot(ab, bc), _dot(ac, bc)
        la, lb, lc = _dot(bc, bc), _dot(ac, ac), _dot(ab, ab)
        if da < 0.0 or db < 0.0 or dc < 0.0:
            out[a] += area / (2.0 if da < 0.0 else 4.0)
            out[b] += area / (2.0 if db < 0.0 else 4.0)
            out[c] += area / (2.0 if dc < 0.0 else 4.0)
        else:
            # Voronoi area: cot(corner) = d / (2 A), so e.g. a gets (lc cot c + lb cot b) / 8
            s = 1.0 / (16.0 * area)
            out[a] += (lc * dc + lb * db) * s
            out[b] += (la * da + lc * dc) * s
            out[c] += (lb * db + la * da) * s


@jit
def _cotan_weights(vertices, edges, edge_opposite, out):
    for e in range(edges.shape[0]):
        i, j = edges[e, 0], edges[e, 1]
        total = 0.0
        for s in range(2):
            o = edge_opposite[e, s]
            total += _cot(_diff(vertices, i, o), _diff(vertices, j, o))
        out[e] = 0.5 * total


@jit
def _mean_curvature(vertices, edges, weights, areas, normals, out_k, out_h):
    out_k[:, :] = 0.0
    for e in range(edges.shape[0]):
        i, j = edges[e, 0], edges[e, 1]
        w = weights[e]
        for d in range(3):
            g = w * (vertices[i, d] - vertices[j, d])
            out_k[i, d] += g
            out_k[j, d] -= g
    for i in range(out_k.shape[0]):
        inv = 1.0 / areas[i]
        for d in range(3):
            out_k[i, d] *= inv
        kn = out_k[i, 0] * normals[i, 0] + out_k[i, 1] * normals[i, 1] + out_k[i, 2] * normals[i, 2]
        magnitude = np.sqrt(out_k[i, 0] ** 2 + out_k[i, 1] ** 2 + out_k[i, 2] ** 2)
        out_h[i] = np.sign(kn) * 0.5 * magnitude


@jit
def _edge_lengths(vertices, edges, out):
    for e in range(edges.shape[0]):
        out[e] = _norm(_diff(vertices, edges[e, 1], edges[e, 0]))


@jit
def _edge_length_spread(vertices, edges):
    n = edges.shape[0]
    mean = 0.0
    for e in range(n):
        mean += _norm(_diff(vertices, edges[e, 1], edges[e, 0]))
    mean /= n
    var = 0.0
    for e in range(n):
        var += (_norm(_diff(vertices, edges[e, 1], edges[e, 0])) - mean) ** 2
    return np.sqrt(var / n) / mean


# ---------------------------------------------------------------------------------------
# validation


def _check_vertices(vertices) -> int:
    if not (isinstance(vertices, np.ndarray) and vertices.dtype == np.float64
            and vertices.ndim == 2 and vertices.shape[1] == 3 and vertices.flags.c_contiguous):
        raise ValueError(f"vertices must be a float64 C-contiguous (N, 3) array, got {_describe(vertices)}")
    return vertices.shape[0]


def _check_indices(name: str, array, width: int, bound: int) -> int:
    if not (isinstance(array, np.ndarray) and array.dtype == np.int64 and array.ndim == 2
            and array.shape[1] == width and array.flags.c_contiguous):
        raise ValueError(f"{name} must be an int64 C-contiguous (M, {width}) array, got {_describe(array)}")
    if len(array) == 0:
        raise ValueError(f"{name} is empty")
    if array.min() < 0 or array.max() >= bound:
        raise ValueError(f"{name} holds an index outside [0, {bound})")
    return array.shape[0]


def _check_topology(topology: Topology, n_vertices: int) -> None:
    if not isinstance(topology, Topology):
        raise ValueError(f"topology must be a Topology, got {type(topology).__name__}")
    if topology.n_vertices != n_vertices:
        raise ValueError(f"topology has {topology.n_vertices} vertices, vertices has {n_vertices}")


def _output(out, shape: tuple, name: str = "out") -> np.ndarray:
    """``out`` checked to be a writable float64 C-contiguous array of ``shape``, or a new one."""
    if out is None:
        return np.empty(shape, dtype=np.float64)
    if not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == shape
            and out.flags.c_contiguous and out.flags.writeable):
        raise ValueError(f"{name} must be a writable float64 C-contiguous array of shape {shape}, "
                         f"got {_describe(out)}")
    return out


def _describe(array) -> str:
    if isinstance(array, np.ndarray):
        layout = "C-contiguous" if array.flags.c_contiguous else "non-contiguous"
        return f"{array.dtype} {layout} {array.shape}"
    return type(array).__name__


# ---------------------------------------------------------------------------------------
# public wrappers


def face_area_vectors(vertices: np.ndarray, faces: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Face area vectors S_f = (1/2) (x_b - x_a) x (x_c - x_a), shape (F, 3).

    |S_f| is the face area and S_f points outward for CCW faces.
    """
    n = _check_vertices(vertices)
    nf = _check_indices("faces", faces, 3, n)
    out = _output(out, (nf, 3))
    _face_area_vectors(vertices, faces, out)
    return out


def face_areas_normals(vertices: np.ndarray, faces: np.ndarray, out_areas: np.ndarray | None = None,
                       out_normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Face areas A_f = |S_f|, shape (F,), and unit normals n_f = S_f / |S_f|, shape (F, 3).

    S_f = (1/2) (x_b - x_a) x (x_c - x_a); n_f is outward for CCW faces, zero for a
    zero-area face. The face normal is also the face pseudonormal.
    """
    n = _check_vertices(vertices)
    nf = _check_indices("faces", faces, 3, n)
    out_areas = _output(out_areas, (nf,), "out_areas")
    out_normals = _output(out_normals, (nf, 3), "out_normals")
    _face_areas_normals(vertices, faces, out_areas, out_normals)
    return out_areas, out_normals


def enclosed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume V = (1/6) sum_f x_a . (x_b x x_c).

    Positive for a closed mesh with outward (CCW) faces. For a closed mesh V does not depend
    on the origin; for an open one it is the volume of the cone from the origin.
    """
    n = _check_vertices(vertices)
    _check_indices("faces", faces, 3, n)
    return float(_enclosed_volume(vertices, faces))


def total_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Total area A = sum_f (1/2) |(x_b - x_a) x (x_c - x_a)|."""
    n = _check_vertices(vertices)
    _check_indices("faces", faces, 3, n)
    return float(_total_area(vertices, faces))


def barycentric_vertex_areas(vertices: np.ndarray, faces: np.ndarray,
                             out: np.ndarray | None = None) -> np.ndarray:
    """Barycentric vertex areas A_i = (1/3) sum_{f incident to i} A_f, shape (N,)."""
    n = _check_vertices(vertices)
    _check_indices("faces", faces, 3, n)
    out = _output(out, (n,))
    _barycentric_vertex_areas(vertices, faces, out)
    return out


def mixed_vertex_areas(vertices: np.ndarray, faces: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Mixed Voronoi vertex areas of Meyer, Desbrun, Schroeder & Barr (2003), shape (N,).

    A_i = sum over faces f incident to i of:
      * if f has no obtuse angle: its Voronoi area at i,
        (1/8) (|x_i - x_j|^2 cot(angle at k) + |x_i - x_k|^2 cot(angle at j)), f = (i, j, k);
      * if f is obtuse at i: A_f / 2;
      * if f is obtuse at another corner: A_f / 4.
    Each face is split entirely among its corners, so sum_i A_i equals the total area.
    """
    n = _check_vertices(vertices)
    _check_indices("faces", faces, 3, n)
    out = _output(out, (n,))
    _mixed_vertex_areas(vertices, faces, out)
    return out


def cotan_weights(vertices: np.ndarray, topology: Topology, out: np.ndarray | None = None) -> np.ndarray:
    """Cotangent weights w_e = (cot alpha_e + cot beta_e) / 2 per edge, shape (E,).

    alpha_e, beta_e are the angles opposite edge e = (i, j) at ``topology.edge_opposite[e]``;
    cot = (x_i - x_o) . (x_j - x_o) / |(x_i - x_o) x (x_j - x_o)|. w_e < 0 when
    alpha_e + beta_e > pi.
    """
    n = _check_vertices(vertices)
    _check_topology(topology, n)
    out = _output(out, (topology.n_edges,))
    _cotan_weights(vertices, topology.edges, topology.edge_opposite, out)
    return out


def mean_curvature(vertices: np.ndarray, topology: Topology, out_k: np.ndarray | None = None,
                   out_h: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean-curvature normals K_i, shape (N, 3), and signed mean curvatures H_i, shape (N,).

    K_i = (1 / (2 A_i)) sum_{j in N(i)} (cot a_ij + cot b_ij) (x_i - x_j)
        = (1 / A_i) sum_{edges e = (i, j)} w_e (x_i - x_j),
    with A_i the mixed Voronoi area and w_e the cotangent weight; K_i ~ 2 H n points to the
    convex side. H_i = sign(K_i . n_i) |K_i| / 2 with n_i the angle-weighted vertex normal:
    H = +1/R on a sphere of radius R with outward faces (H_i = 0 where K_i . n_i = 0).
    Intermediate mixed areas, weights and normals are allocated on each call.
    """
    n = _check_vertices(vertices)
    _check_topology(topology, n)
    out_k = _output(out_k, (n, 3), "out_k")
    out_h = _output(out_h, (n,), "out_h")
    faces = topology.faces
    areas = np.empty(n)
    _mixed_vertex_areas(vertices, faces, areas)
    weights = np.empty(topology.n_edges)
    _cotan_weights(vertices, topology.edges, topology.edge_opposite, weights)
    normals = pn.vertex_pseudonormals(vertices, faces, "mesh")
    _mean_curvature(vertices, topology.edges, weights, areas, normals, out_k, out_h)
    return out_k, out_h


def vertex_pseudonormals(vertices: np.ndarray, faces: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Angle-weighted vertex pseudonormals (Baerentzen & Aanaes 2005), shape (N, 3).

    n_i = m_i / |m_i|, m_i = sum_{f incident to i} theta_{f,i} n_f, with theta_{f,i} the
    corner angle of f at i and n_f the unit face normal. Also the vertex normal used to sign H.
    Computed by :func:`vwsim.geometry.pseudonormals.vertex_pseudonormals`.
    """
    n = _check_vertices(vertices)
    _check_indices("faces", faces, 3, n)
    out = _output(out, (n, 3))
    out[...] = pn.vertex_pseudonormals(vertices, faces, "mesh")
    return out


def edge_pseudonormals(vertices: np.ndarray, topology: Topology, out: np.ndarray | None = None) -> np.ndarray:
    """Edge pseudonormals n_e = (n_f0 + n_f1) / |n_f0 + n_f1|, shape (E, 3).

    f0, f1 = ``topology.edge_faces[e]``; equal to the angle-weighted pseudonormal (each face
    sees the edge under the angle pi). Computed by :mod:`vwsim.geometry.pseudonormals`.
    """
    n = _check_vertices(vertices)
    _check_topology(topology, n)
    out = _output(out, (topology.n_edges, 3))
    out[...] = pn.edge_pseudonormals(pn.face_pseudonormals(vertices, topology.faces, "mesh"), topology.edge_faces,
                                     "mesh")
    return out


def pseudonormals(vertices: np.ndarray, topology: Topology) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All angle-weighted pseudonormals of a closed mesh: (vertex (N, 3), edge (E, 3), face (F, 3)).

    Those of :func:`vertex_pseudonormals`, :func:`edge_pseudonormals` and the unit face
    normals (:mod:`vwsim.geometry.pseudonormals`). For a point P with closest point C on the
    mesh, sign(n . (P - C)) with n the pseudonormal of the feature (vertex, edge or face)
    holding C is > 0 outside and < 0 inside.
    """
    n = _check_vertices(vertices)
    _check_topology(topology, n)
    face_normals = pn.face_pseudonormals(vertices, topology.faces, "mesh")
    vertex_normals = pn.vertex_pseudonormals(vertices, topology.faces, "mesh")
    edge_normals = pn.edge_pseudonormals(face_normals, topology.edge_faces, "mesh")
    return vertex_normals, edge_normals, face_normals


def corner_angles(vertices: np.ndarray, faces: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Corner angles theta_{f,k} at vertex faces[f, k], shape (F, 3), in radians.

    theta = atan2(|u x v|, u . v) with u, v the two edges leaving the corner; rows sum to pi.
    Computed by :func:`vwsim.geometry.pseudonormals.corner_angles`.
    """
    n = _check_vertices(vertices)
    nf = _check_indices("faces", faces, 3, n)
    out = _output(out, (nf, 3))
    out[...] = pn.corner_angles(vertices, faces)
    return out


def min_angle(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Smallest corner angle of the mesh, min_{f,k} theta_{f,k}, in radians (pi/3 at best),
    of :func:`vwsim.geometry.pseudonormals.corner_angles`."""
    n = _check_vertices(vertices)
    _check_indices("faces", faces, 3, n)
    return float(pn.corner_angles(vertices, faces).min())


def edge_lengths(vertices: np.ndarray, edges: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Edge lengths l_e = |x_j - x_i| for e = (i, j), shape (E,)."""
    n = _check_vertices(vertices)
    ne = _check_indices("edges", edges, 2, n)
    out = _output(out, (ne,))
    _edge_lengths(vertices, edges, out)
    return out


def edge_length_spread(vertices: np.ndarray, edges: np.ndarray) -> float:
    """Relative spread of edge lengths, std(l) / mean(l) (population std, ddof = 0)."""
    n = _check_vertices(vertices)
    _check_indices("edges", edges, 2, n)
    return float(_edge_length_spread(vertices, edges))
