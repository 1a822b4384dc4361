"""Angle-weighted pseudonormals of a closed triangle mesh (Baerentzen & Aanaes 2005): the one home.

For a point P whose closest point on the mesh is C, sign(n . (P - C)) with n the pseudonormal
of the feature holding C (face interior, edge or vertex) is > 0 outside and < 0 inside, also
at sharp edges, corners and in concave regions:

* face: the unit face normal n_f = N_f / |N_f|, N_f = (x_b - x_a) x (x_c - x_a) (outward for
  CCW faces);
* edge e between faces f0, f1: (n_f0 + n_f1) / |n_f0 + n_f1| (each face sees the edge under
  the angle pi, so this is the angle-weighted sum too);
* vertex i: m_i / |m_i|, m_i = sum_{f incident to i} theta_{f,i} n_f, theta_{f,i} the corner
  angle atan2(|u x v|, u . v) of f at i.

Built once per rigid mesh (numpy, not a hot loop). A vanishing normal (a zero-area face, a
folded edge or vertex) raises MeshError naming ``source``. Users: the particle's
signed-distance query (:mod:`vwsim.geometry.closest_point`), the adhesion schemes' vertex
normals, the mesh-geometry wrappers of :mod:`vwsim.geometry.kernels`, and the site normal
of the placement (:mod:`vwsim.geometry.placement`).

Also the home of the area-weighted vertex normals, sum_f N_f / |sum_f N_f| over the faces
incident to the vertex (:func:`area_weighted_vertex_normals`), along which the mesh building
(:mod:`vwsim.geometry.vesicle`) projects its spring forces and the refinement
(:mod:`vwsim.geometry.refine`) bends its new edge points.
"""
import numpy as np

from vwsim.errors import MeshError
from vwsim.geometry.topology import build_topology


def face_normals_areas(vertices, faces):
    """(N_f (F, 3), A_f (F,)): the area vectors (x_b - x_a) x (x_c - x_a) (length 2 A_f) and areas."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    n = np.cross(b - a, c - a)
    twice_area = np.linalg.norm(n, axis=1)
    return n, 0.5 * twice_area


def accumulate_rows(index, values, n):
    """out[i] = the sum of the rows of ``values`` (M, 3) whose ``index`` is i, shape (n, 3), each
    sum taken in the order of the rows (np.bincount by column: np.add.at's sums, faster)."""
    return np.stack([np.bincount(index, weights=values[:, k], minlength=n) for k in range(3)], axis=1)


def area_weighted_vertex_normals(vertices, faces):
    """Unit vertex normals m_i / |m_i|, m_i = sum_{f incident to i} N_f (the area vectors of
    :func:`face_normals_areas`, so each face weighs with its area; outward for CCW faces),
    shape (N, 3); a vertex whose sum vanishes gets 0 (no MeshError: the building's meshes
    are mid-relaxation)."""
    n = accumulate_rows(faces.ravel(), np.repeat(face_normals_areas(vertices, faces)[0], 3, axis=0),
                        len(vertices))
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def corner_angles(vertices, faces):
    """Corner angles theta_{f,k} = atan2(|u x v|, u . v) at vertex faces[f, k], shape (F, 3), in
    radians; u, v the two edges leaving the corner. The one home of the corner angle: the
    vertex pseudonormals' weights here, and :func:`vwsim.geometry.kernels.corner_angles` and
    ``min_angle``."""
    out = np.empty(faces.shape, dtype=np.float64)
    for k in range(3):
        p = vertices[faces[:, k]]
        u = vertices[faces[:, (k + 1) % 3]] - p
        v = vertices[faces[:, (k + 2) % 3]] - p
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.einsum("ij,ij->i", u, v))
    return out


def _unit_rows(v, source, what):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n <= 1e-300):
        raise MeshError(source, f"a {what} pseudonormal vanishes (folded or degenerate mesh)")
    return v / n


def face_pseudonormals(vertices, faces, source="particle mesh"):
    """Unit face normals n_f, shape (F, 3)."""
    return _unit_rows(face_normals_areas(vertices, faces)[0], source, "face")


def vertex_pseudonormals(vertices, faces, source="particle mesh"):
    """Angle-weighted vertex pseudonormals n_v = sum_f theta_f n_f / |...| (unit, (N, 3))."""
    n = face_pseudonormals(vertices, faces, source)
    weighted = corner_angles(vertices, faces)[:, :, None] * n[:, None, :]
    acc = np.zeros((len(vertices), 3))
    np.add.at(acc, faces.ravel(), weighted.reshape(-1, 3))
    return _unit_rows(acc, source, "vertex")


def edge_pseudonormals(face_normals, edge_faces, source="particle mesh"):
    """Edge pseudonormals (n_f0 + n_f1) / |n_f0 + n_f1|, shape (E, 3), from the unit face
    normals (F, 3) and each edge's two faces ``edge_faces`` (E, 2)."""
    return _unit_rows(face_normals[edge_faces[:, 0]] + face_normals[edge_faces[:, 1]], source, "edge")


def feature_pseudonormals(vertices, faces, source="particle mesh"):
    """(F, 7, 3) unit pseudonormals of each face's features, indexed by the feature codes.

    Row 0 is the face normal, rows 1-3 the vertex pseudonormals of corners a, b, c, rows 4-6
    the edge pseudonormals of edges ab, bc, ca.
    """
    topo = build_topology(faces, len(vertices), source=source)
    n = face_pseudonormals(vertices, faces, source)
    edge_n = edge_pseudonormals(n, topo.edge_faces, source)
    vert_n = vertex_pseudonormals(vertices, faces, source)
    out = np.empty((len(faces), 7, 3))
    out[:, 0] = n
    out[:, 1:4] = vert_n[faces]
    # face_edges[f, k] is the edge opposite corner k: ab is opposite c (k = 2), bc opposite a, ca opposite b
    out[:, 4] = edge_n[topo.face_edges[:, 2]]
    out[:, 5] = edge_n[topo.face_edges[:, 0]]
    out[:, 6] = edge_n[topo.face_edges[:, 1]]
    return out
