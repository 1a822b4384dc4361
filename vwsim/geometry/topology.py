"""Connectivity of a closed, consistently oriented triangle mesh.

All arrays are contiguous int64 so numba kernels can take them directly.

Conventions
-----------
faces[f] = (a, b, c), counter-clockwise seen from outside (outward normal (b-a) x (c-a)).
edges[e] = (i, j) with i < j, sorted lexicographically.
edge_faces[e] = (f0, f1): f0 is the face in which the edge runs i -> j, f1 the face in
    which it runs j -> i (each edge of a closed oriented manifold is used once each way).
edge_opposite[e] = (o0, o1): the vertex of f0 (resp. f1) that is not on the edge.
face_edges[f, k] = the edge opposite corner k of face f, i.e. between
    faces[f, (k+1) % 3] and faces[f, (k+2) % 3].
vertex_faces: CSR (vf_ptr, vf_idx) of the faces around each vertex.
vertex_neighbors: CSR (vn_ptr, vn_idx) of the one-ring vertices of each vertex.
"""
from dataclasses import dataclass

import numpy as np

from vwsim.errors import MeshError


@dataclass(frozen=True)
class Topology:
    faces: np.ndarray
    edges: np.ndarray
    edge_faces: np.ndarray
    edge_opposite: np.ndarray
    face_edges: np.ndarray
    vf_ptr: np.ndarray
    vf_idx: np.ndarray
    vn_ptr: np.ndarray
    vn_idx: np.ndarray

    @property
    def n_vertices(self) -> int:
        return len(self.vf_ptr) - 1

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def n_faces(self) -> int:
        return len(self.faces)


def _csr(keys: np.ndarray, values: np.ndarray, n: int):
    order = np.argsort(keys, kind="stable")
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(ptr, keys + 1, 1)
    ptr = np.cumsum(ptr)
    return ptr, np.ascontiguousarray(values[order], dtype=np.int64)


def build_topology(faces: np.ndarray, n_vertices: int | None = None, source: str = "mesh") -> Topology:
    """Build the connectivity of a closed oriented manifold triangle mesh.

    Raises MeshError (naming ``source``) if an edge is not shared by exactly two faces
    used in opposite directions, or if a vertex is used by no face.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(source, f"faces must have shape (F, 3), got {faces.shape}")
    if n_vertices is None:
        n_vertices = int(faces.max()) + 1
    nf = len(faces)
    # directed half-edges: corner k of face f owns the half-edge opposite k
    a = faces[:, [1, 2, 0]].ravel()
    b = faces[:, [2, 0, 1]].ravel()
    corner = np.tile(np.arange(3), nf)
    face_of = np.repeat(np.arange(nf), 3)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    key = lo * n_vertices + hi
    order = np.argsort(key, kind="stable")
    skey = key[order]
    if len(skey) % 2 or np.any(skey[0::2] != skey[1::2]) or np.any(skey[1:-1:2] == skey[2::2]):
        raise MeshError(source, "not a closed manifold: some edge is not shared by exactly two faces")
    h0 = order[0::2]
    h1 = order[1::2]
    forward0 = a[h0] < b[h0]
    forward1 = a[h1] < b[h1]
    if np.any(forward0 == forward1):
        raise MeshError(source, "inconsistent winding: an edge is used twice in the same direction")
    # f0 holds the half-edge running i -> j (i < j)
    hf = np.where(forward0, h0, h1)
    hr = np.where(forward0, h1, h0)
    edges = np.stack([lo[hf], hi[hf]], axis=1)
    edge_faces = np.stack([face_of[hf], face_of[hr]], axis=1)
    edge_opposite = np.stack([faces[face_of[hf], corner[hf]], faces[face_of[hr], corner[hr]]], axis=1)
    face_edges = np.empty(3 * nf, dtype=np.int64)
    eidx = np.arange(len(edges))
    face_edges[hf] = eidx
    face_edges[hr] = eidx
    face_edges = face_edges.reshape(nf, 3)

    vf_ptr, vf_idx = _csr(faces.ravel(), face_of, n_vertices)
    if np.any(np.diff(vf_ptr) == 0):
        raise MeshError(source, "a vertex belongs to no face")
    nb_keys = np.concatenate([edges[:, 0], edges[:, 1]])
    nb_vals = np.concatenate([edges[:, 1], edges[:, 0]])
    vn_ptr, vn_idx = _csr(nb_keys, nb_vals, n_vertices)
    c = np.ascontiguousarray
    return Topology(c(faces), c(edges, dtype=np.int64), c(edge_faces, dtype=np.int64),
                    c(edge_opposite, dtype=np.int64), c(face_edges, dtype=np.int64),
                    vf_ptr, vf_idx, vn_ptr, vn_idx)
