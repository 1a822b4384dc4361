"""Reading mesh files, checking that a mesh is one closed oriented surface, and the
triangle predicates (distances, crossings) the checks and the particle placement use.

A mesh is ``(V, F)``: vertices float64 (N, 3), faces int64 (F, 3), counter-clockwise
seen from outside, so the face normal (b - a) x (c - a) points out of the body.

``check_mesh`` names the defect in a ``MeshError``; where ``trimesh`` can repair it
safely the message says which call does, but nothing is ever repaired silently.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components

from vwsim._numba import jit
from vwsim.errors import MeshError
from vwsim.geometry.cell_grid import FaceGrid, cell_range
from vwsim.geometry.pseudonormals import face_normals_areas

# ---------------------------------------------------------------------------
# reading files


TRIMESH_FORMATS = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf", ".3mf", ".dae")
"""Suffixes read with trimesh's own readers; any other file goes to meshio first."""


def _read_trimesh(path: Path):
    import trimesh

    mesh = trimesh.load(str(path), process=False, force="mesh")
    if not len(mesh.faces):
        raise ValueError("no triangles found")
    return mesh.vertices, mesh.faces


def _read_meshio(path: Path):
    import meshio

    m = meshio.read(str(path))
    tris = [c.data for c in m.cells if c.type == "triangle"]
    if not tris:
        kinds = sorted({c.type for c in m.cells}) or ["none"]
        raise ValueError(f"no triangle cells (cells: {', '.join(kinds)})")
    return np.asarray(m.points)[:, :3], np.concatenate(tris)


def load_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh from any file trimesh or meshio reads (STL, OBJ, PLY, OFF,
    glTF, VTK, VTU, Gmsh, ...). Returns ``(V, F)`` exactly as stored, not checked.

    STL stores a triangle soup (every face has its own three corners), so for STL the
    corners with bit-identical coordinates are joined into one vertex; nothing else is
    merged, moved or re-oriented. Raises ``MeshError(path, ...)`` if the file cannot be
    read or holds no triangles.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(str(path), "no such file")
    readers = [("trimesh", _read_trimesh), ("meshio", _read_meshio)]
    if path.suffix.lower() not in TRIMESH_FORMATS:
        readers.reverse()
    errors = []
    for name, read in readers:
        try:
            V, F = read(path)
            break
        except Exception as exc:  # every reader failure is reported together below
            errors.append(f"{name}: {exc}")
    else:
        raise MeshError(str(path), "cannot read a triangle mesh (" + "; ".join(errors) + ")")
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if path.suffix.lower() == ".stl":
        V, inverse = np.unique(V, axis=0, return_inverse=True)
        F = np.ascontiguousarray(inverse.reshape(-1)[F], dtype=np.int64)
        V = np.ascontiguousarray(V)
    return V, F


# ---------------------------------------------------------------------------
# triangle predicates (numba)


@jit
def segment_crosses_triangle(p, q, t, tol):
    """True if the segment p-q meets the triangle t (rows = corners), by Moller-Trumbore.

    ``tol`` widens the barycentric and segment-parameter ranges (0 = exact, > 0 also
    counts touching). A segment parallel to the triangle's plane never crosses it.
    """
    dx, dy, dz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    e1x, e1y, e1z = t[1, 0] - t[0, 0], t[1, 1] - t[0, 1], t[1, 2] - t[0, 2]
    e2x, e2y, e2z = t[2, 0] - t[0, 0], t[2, 1] - t[0, 1], t[2, 2] - t[0, 2]
    hx, hy, hz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * hx + e1y * hy + e1z * hz
    scale = math.sqrt((e1x * e1x + e1y * e1y + e1z * e1z) * (e2x * e2x + e2y * e2y + e2z * e2z)
                      * (dx * dx + dy * dy + dz * dz))
    if abs(det) <= 1e-14 * scale:
        return False
    inv = 1.0 / det
    sx, sy, sz = p[0] - t[0, 0], p[1] - t[0, 1], p[2] - t[0, 2]
    u = inv * (sx * hx + sy * hy + sz * hz)
    if u < -tol or u > 1.0 + tol:
        return False
    qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
    v = inv * (dx * qx + dy * qy + dz * qz)
    if v < -tol or u + v > 1.0 + tol:
        return False
    s = inv * (e2x * qx + e2y * qy + e2z * qz)
    return -tol <= s <= 1.0 + tol


@jit
def point_triangle_offset(px, py, pz, t):
    """p minus its nearest point on the triangle t (rows = corners), as a tuple: the
    regions of Ericson's ClosestPtPointTriangle (Real-Time Collision Detection 5.1.5)."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    d3 = d1 - (abx * abx + aby * aby + abz * abz)  # ab . (p - b)
    d4 = d2 - (abx * acx + aby * acy + abz * acz)  # ac . (p - b)
    d5 = d1 - (abx * acx + aby * acy + abz * acz)  # ab . (p - c)
    d6 = d2 - (acx * acx + acy * acy + acz * acz)  # ac . (p - c)
    if d1 <= 0.0 and d2 <= 0.0:
        s, w = 0.0, 0.0
    elif d3 >= 0.0 and d4 <= d3:
        s, w = 1.0, 0.0
    elif d6 >= 0.0 and d5 <= d6:
        s, w = 0.0, 1.0
    else:
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            s, w = d1 / (d1 - d3), 0.0
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            s, w = 0.0, d2 / (d2 - d6)
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            s = 1.0 - w
        else:
            s, w = vb / (va + vb + vc), vc / (va + vb + vc)
    return apx - s * abx - w * acx, apy - s * aby - w * acy, apz - s * abz - w * acz


@jit
def _segment_segment_distance(p1, q1, p2, q2):
    """Shortest distance between segments p1-q1 and p2-q2 (Ericson 5.1.9)."""
    d1x, d1y, d1z = q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2]
    d2x, d2y, d2z = q2[0] - p2[0], q2[1] - p2[1], q2[2] - p2[2]
    rx, ry, rz = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    if a <= 1e-300 or e <= 1e-300:  # a degenerate segment: not in a checked mesh
        s, t = 0.0, 0.0
    else:
        denom = a * e - b * b
        s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 0.0 else 0.0
        t = (b * s + f) / e
        if t < 0.0:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        elif t > 1.0:
            t = 1.0
            s = min(max((b - c) / a, 0.0), 1.0)
    wx = rx + d1x * s - d2x * t
    wy = ry + d1y * s - d2y * t
    wz = rz + d1z * s - d2z * t
    return math.sqrt(wx * wx + wy * wy + wz * wz)


@jit
def triangle_triangle_distance(t1, t2):
    """Shortest distance between two triangles (rows of t1, t2 are the corners);
    -1.0 if they intersect. For disjoint triangles the minimum is attained at a
    corner-face or an edge-edge pair, so those 6 + 9 cases are all that is needed.
    """
    for i in range(3):
        j = (i + 1) % 3
        if segment_crosses_triangle(t1[i], t1[j], t2, 0.0) or segment_crosses_triangle(t2[i], t2[j], t1, 0.0):
            return -1.0
    best = np.inf
    for i in range(3):
        dx, dy, dz = point_triangle_offset(t1[i, 0], t1[i, 1], t1[i, 2], t2)
        best = min(best, math.sqrt(dx * dx + dy * dy + dz * dz))
        dx, dy, dz = point_triangle_offset(t2[i, 0], t2[i, 1], t2[i, 2], t1)
        best = min(best, math.sqrt(dx * dx + dy * dy + dz * dz))
        for j in range(3):
            best = min(best, _segment_segment_distance(t1[i], t1[(i + 1) % 3], t2[j], t2[(j + 1) % 3]))
    return best


@jit
def _self_intersections(T, F, lo, hi, origin, cell, dims, ptr, idx, tol):
    """Count pairs of faces that meet away from their shared corners; return the count
    and one such pair. Faces sharing an edge are skipped (they meet along it); faces
    sharing one corner intersect only if the edge opposite that corner in one of them
    crosses the other face.
    """
    count = 0
    first_f = -1
    first_g = -1
    pad = tol * max(max(hi[:, 0].max() - lo[:, 0].min(), hi[:, 1].max() - lo[:, 1].min()),
                    hi[:, 2].max() - lo[:, 2].min())
    for f in range(F.shape[0]):
        i0, i1 = cell_range(lo[f] - pad, hi[f] + pad, origin, cell, dims)
        for x in range(i0[0], i1[0] + 1):
            for y in range(i0[1], i1[1] + 1):
                for z in range(i0[2], i1[2] + 1):
                    c = (x * dims[1] + y) * dims[2] + z
                    for s in range(ptr[c], ptr[c + 1]):
                        g = idx[s]
                        if g <= f:
                            continue
                        overlap = True
                        for k in range(3):
                            if lo[g, k] > hi[f, k] + pad or lo[f, k] > hi[g, k] + pad:
                                overlap = False
                        if not overlap:
                            continue
                        # visit each pair once: in the cell holding the low corner of the
                        # overlap (clamped into g's box, so g is listed there)
                        corner = np.minimum(np.maximum(lo[f], lo[g]), hi[g])
                        j0, _ = cell_range(corner, corner, origin, cell, dims)
                        if (j0[0] * dims[1] + j0[1]) * dims[2] + j0[2] != c:
                            continue
                        shared = 0
                        kf = -1
                        kg = -1
                        for a in range(3):
                            for b in range(3):
                                if F[f, a] == F[g, b]:
                                    shared += 1
                                    kf = a
                                    kg = b
                        if shared >= 2:
                            continue
                        hit = False
                        tf = T[f]
                        tg = T[g]
                        if shared == 1:
                            hit = segment_crosses_triangle(tf[(kf + 1) % 3], tf[(kf + 2) % 3], tg, tol) or \
                                segment_crosses_triangle(tg[(kg + 1) % 3], tg[(kg + 2) % 3], tf, tol)
                        else:
                            for i in range(3):
                                if segment_crosses_triangle(tf[i], tf[(i + 1) % 3], tg, tol) or \
                                        segment_crosses_triangle(tg[i], tg[(i + 1) % 3], tf, tol):
                                    hit = True
                                    break
                        if hit:
                            if count == 0:
                                first_f = f
                                first_g = g
                            count += 1
    return count, first_f, first_g


def self_intersections(V: np.ndarray, F: np.ndarray) -> tuple[int, tuple[int, int] | None]:
    """Number of pairs of faces that intersect (touching within 1e-9 of the barycentric
    range counts), and the first such pair, or ``(0, None)``. Degenerate faces must have
    been removed first. Grid-accelerated: ~10k faces take a few milliseconds.
    """
    grid = FaceGrid(V, F)
    n, f, g = _self_intersections(np.ascontiguousarray(V[F]), F, grid.lo, grid.hi, grid.origin, grid.cell,
                                  grid.dims, grid.ptr, grid.idx, 1e-9)
    return int(n), ((int(f), int(g)) if n else None)


# ---------------------------------------------------------------------------
# scalar measures


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area of each face, |(b - a) x (c - a)| / 2 (pseudonormals.face_normals_areas)."""
    return face_normals_areas(V, F)[1]


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Enclosed volume by the divergence theorem, sum over faces of a . (b x c) / 6;
    positive for outward normals. Computed about the vertex mean to avoid cancellation."""
    X = V - V.mean(axis=0)
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def volume_centroid(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Centroid of the solid enclosed by (V, F): the tetrahedron centroids (o+a+b+c)/4
    weighted by their signed volumes, o = vertex mean."""
    o = V.mean(axis=0)
    a, b, c = V[F[:, 0]] - o, V[F[:, 1]] - o, V[F[:, 2]] - o
    d = np.einsum("ij,ij->i", a, np.cross(b, c))
    return o + (d[:, None] * (a + b + c)).sum(axis=0) / (4.0 * d.sum())


# ---------------------------------------------------------------------------
# the check


def check_mesh(V: np.ndarray, F: np.ndarray, source: str) -> None:
    """Raise ``MeshError(source, ...)`` unless (V, F) is one closed, manifold, consistently
    outward-oriented, non-self-intersecting triangle surface without degenerate faces.

    Checked in order (the first group stops at the first failure because later checks
    need a manifold; the last group reports every defect it finds, joined by '; '):
      1. array shapes, finite coordinates, face indices in range;
      2. unused vertices; degenerate faces (a repeated corner, or area < 1e-12 x mean);
      3. edges: boundary edges (holes: not closed), edges of more than two faces
         (non-manifold), edges run twice the same way (inconsistent winding);
      4. vertices whose faces form more than one fan (non-manifold vertices);
      5. more than one connected component; inward normals (negative signed volume of
         a component); self-intersection.
    """
    V = np.asarray(V)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3 or len(V) < 4:
        raise MeshError(source, f"vertices must have shape (N >= 4, 3), got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or len(F) < 4:
        raise MeshError(source, f"faces must be triangles with shape (F >= 4, 3), got {F.shape}")
    if not np.all(np.isfinite(V)):
        raise MeshError(source, f"{int((~np.isfinite(V).all(axis=1)).sum())} vertices have non-finite coordinates")
    if F.min() < 0 or F.max() >= len(V):
        raise MeshError(source, f"face indices must lie in [0, {len(V) - 1}], found {F.min()}..{F.max()}")
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    n = len(V)

    used = np.zeros(n, dtype=bool)
    used[F.ravel()] = True
    if not used.all():
        raise MeshError(source, f"{int((~used).sum())} vertices belong to no face (e.g. vertex "
                                f"{int(np.argmin(used))}); `trimesh.Trimesh.remove_unreferenced_vertices()` "
                                "can fix this")
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    areas = face_areas(V, F)
    degenerate = repeated | (areas <= 1e-12 * areas.mean())
    if degenerate.any():
        raise MeshError(source, f"degenerate faces: {int(degenerate.sum())} faces have (near) zero area "
                                f"(e.g. face {int(np.argmax(degenerate))})")

    # directed half-edges a -> b of every face; an edge of a closed oriented manifold
    # is run exactly once each way
    a = F[:, [0, 1, 2]].ravel()
    b = F[:, [1, 2, 0]].ravel()
    key = np.minimum(a, b) * n + np.maximum(a, b)
    uniq, inverse, uses = np.unique(key, return_inverse=True, return_counts=True)
    forward = np.bincount(inverse, weights=(a < b).astype(float), minlength=len(uniq))
    boundary = uses == 1
    nonmanifold = uses > 2
    miswound = (uses == 2) & (forward != 1)
    if boundary.any():
        msg = f"not closed: {int(boundary.sum())} boundary edges (a hole in the surface)"
        if len(np.unique(V, axis=0)) < n:
            msg += ("; some vertices have identical coordinates, `trimesh.Trimesh.merge_vertices()` "
                    "may join them")
        raise MeshError(source, msg)
    if nonmanifold.any():
        raise MeshError(source, f"non-manifold: {int(nonmanifold.sum())} edges are shared by more than two faces")
    if miswound.any():
        raise MeshError(source, f"inconsistent winding: {int(miswound.sum())} edges are run the same way by "
                                "both of their faces (a flipped face); `trimesh.repair.fix_winding` can fix this")

    # one fan per vertex: join the two corners at each end of every edge
    face_of = np.repeat(np.arange(len(F)), 3)
    corner = np.arange(3 * len(F))
    order = np.argsort(inverse, kind="stable")
    h0, h1 = order[0::2], order[1::2]  # the two half-edges of each edge
    # half-edge h of face f runs corner h -> corner next(h); the edge's ends are the
    # tail of one half-edge and the head of the other
    nxt = face_of * 3 + (corner + 1) % 3
    rows = np.concatenate([h0, nxt[h0]])
    cols = np.concatenate([nxt[h1], h1])
    graph = sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * len(F),) * 2)
    n_fans, fan = connected_components(graph, directed=False)
    if n_fans > n:
        fans_per_vertex = np.bincount(np.unique(np.stack([F.ravel(), fan], axis=1), axis=0)[:, 0], minlength=n)
        bad = np.nonzero(fans_per_vertex > 1)[0]
        raise MeshError(source, f"non-manifold vertices: {len(bad)} vertices join separate sheets of faces "
                                f"(e.g. vertex {int(bad[0])})")

    defects = []
    edges_graph = sparse.coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    n_comp, label = connected_components(edges_graph, directed=False)
    if n_comp > 1:
        defects.append(f"{n_comp} connected components (expected one closed surface)")
    comp_of_face = label[F[:, 0]]
    X = V - V.mean(axis=0)
    tet = np.einsum("ij,ij->i", X[F[:, 0]], np.cross(X[F[:, 1]], X[F[:, 2]])) / 6.0
    vol = np.bincount(comp_of_face, weights=tet, minlength=n_comp)
    if np.any(vol <= 0):
        which = "the surface has" if n_comp == 1 else f"{int((vol <= 0).sum())} of {n_comp} components have"
        defects.append(f"inward normals: {which} negative signed volume ({vol.min():.6g}); "
                       "`trimesh.repair.fix_normals` can fix this")
    n_cross, pair = self_intersections(V, F)
    if n_cross:
        defects.append(f"self-intersecting: {n_cross} pairs of faces intersect (e.g. faces {pair[0]} and {pair[1]})")
    if defects:
        raise MeshError(source, "; ".join(defects))
