"""Signed closest-point queries against a rigid triangle mesh, in its body frame.

Everything here is built once on the particle mesh (body frame) and then queried with points
already moved into that frame (x_b = R^T (x - c)). Lengths are in simulation units.

Signed distance
---------------
d(p) = s |p - C|, C the closest point of the mesh surface to p (a face interior, an edge or a
vertex: Ericson, *Real-Time Collision Detection*, 5.1.5), and s = sign(n_a . (p - C)) with
n_a the angle-weighted pseudonormal of that feature (Baerentzen & Aanaes 2005): the face
normal for a face interior, the normalised sum of the two face normals for an edge, the
normalised sum of incident face normals weighted by their corner angles for a vertex. The sign
is then exact at sharp edges, corners and in concave regions. Where the closest feature is
unique, grad_p d = (p - C) / d.

Acceleration (cutoff queries)
-----------------------------
The adhesion query needs d exactly only where |d| < r_c (and the side everywhere, for deep
penetration). A *near grid* of small cells (about a third of min(r_c, particle edge)) covers
the bounding box grown by r_c; each cell lists, once, at build time, the few triangles that
can be the closest one within r_c for some point of the cell (proved with Lipschitz bounds on
sub-cells, see ``_near_lists``), nearest first. A query reads its cell's list: about 5-10
triangle tests, most settled by a prism bound (see ``prism_planes``) before the full
closest-point test. If no listed triangle is within r_c, the point is outside and beyond r_c
when its cell's list is empty and the cell lies outside (its side is stored), or when it is
outside the grid box; otherwise (a cell the surface crosses, or an inside cell) the exact
search below gives d, however deep inside.

Exact search: a coarse grid lists each triangle in every cell its bounding box overlaps, so a
triangle within r of p has its closest point in a listed cell within r of p. Shells of cells
(Chebyshev rings) around p's cell are visited until the next shell is farther than the best
distance so far; a triangle is skipped when its bounding sphere is farther than the best.

Feature codes (index into the (F, 7, 3) pseudonormal table): 0 face interior, 1-3 vertex a, b,
c, 4-6 edge ab, bc, ca of the face (a, b, c).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vwsim._numba import jit, jit_parallel, prange
from vwsim.errors import MeshError
from vwsim.geometry.cell_grid import CellGrid, bin_boxes, cell_index, grid_geometry
from vwsim.geometry.pseudonormals import face_normals_areas, feature_pseudonormals, vertex_pseudonormals  # noqa: F401
from vwsim.geometry.topology import build_topology


@jit
def _gap(p, lo, h):
    """Distance from coordinate p to the slab [lo, lo + h]."""
    if p < lo:
        return lo - p
    if p > lo + h:
        return p - lo - h
    return 0.0


@jit
def _box_distance2(px, py, pz, i, j, k, origin, h):
    """Squared distance from p to cell (i, j, k)."""
    gx = _gap(px, origin[0] + i * h, h)
    gy = _gap(py, origin[1] + j * h, h)
    gz = _gap(pz, origin[2] + k * h, h)
    return gx * gx + gy * gy + gz * gz


# --- closest point on a triangle and on the mesh ---------------------------------------------


@jit
def closest_point_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle (a, b, c) to p and its feature code (Ericson 5.1.5).

    Returns (qx, qy, qz, feature): 0 interior, 1-3 vertex a, b, c, 4-6 edge ab, bc, ca.
    """
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 1
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 4
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 5
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return (ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 0)


@jit
def triangle_test(px, py, pz, tri, t):
    """closest_point_on_triangle for triangle t of the (F, 3, 3) corner array, plus |p - q|^2."""
    qx, qy, qz, feat = closest_point_on_triangle(px, py, pz, tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2],
                                                 tri[t, 1, 0], tri[t, 1, 1], tri[t, 1, 2],
                                                 tri[t, 2, 0], tri[t, 2, 1], tri[t, 2, 2])
    return qx, qy, qz, feat, (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2


def prism_planes(tri):
    """(F, 4, 4) rows [n, -n.a], [m_ab, -m_ab.a], [m_bc, -m_bc.b], [m_ca, -m_ca.c] of triangles
    (F, 3, 3): n the unit normal, m the unit outward in-plane edge normals (edge x n).

    With h = n.p - n.a and e_k = m_k.p - m_k.u_k: inside the prism over the triangle (every
    e_k <= 0) the closest point is p - h n; otherwise the distance is at least
    sqrt(h^2 + max_k(e_k)^2), the in-plane offset being at least max_k e_k.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    out = np.empty((len(tri), 4, 4))
    out[:, 0, :3] = n
    out[:, 0, 3] = -np.einsum("ij,ij->i", n, a)
    for k, (u, v) in enumerate(((a, b), (b, c), (c, a))):
        m = np.cross(v - u, n)
        m /= np.linalg.norm(m, axis=1, keepdims=True)
        out[:, k + 1, :3] = m
        out[:, k + 1, 3] = -np.einsum("ij,ij->i", m, u)
    return out


@jit
def _closest_triangle(px, py, pz, tri, tri_centre, tri_radius, origin, h, shape, start, items):
    """Exact closest point of the whole mesh to p, by a shell search of the bounding-box grid.

    Returns (dist, qx, qy, qz, face, feature); face = -1 only for non-finite p.
    """
    nx, ny, nz = shape[0], shape[1], shape[2]
    ix = cell_index(px, origin[0], h, nx)
    iy = cell_index(py, origin[1], h, ny)
    iz = cell_index(pz, origin[2], h, nz)
    best, best2 = np.inf, np.inf
    face, feat = -1, -1
    qx, qy, qz = 0.0, 0.0, 0.0
    for s in range(max(nx, max(ny, nz))):
        if (s - 1) * h > best:  # every cell of shell s is at least (s - 1) h away
            break
        for i in range(max(ix - s, 0), min(ix + s, nx - 1) + 1):
            for j in range(max(iy - s, 0), min(iy + s, ny - 1) + 1):
                for k in range(max(iz - s, 0), min(iz + s, nz - 1) + 1):
                    if max(abs(i - ix), max(abs(j - iy), abs(k - iz))) != s:
                        continue
                    if _box_distance2(px, py, pz, i, j, k, origin, h) > best2:
                        continue
                    cell = (i * ny + j) * nz + k
                    for n in range(start[cell], start[cell + 1]):
                        t = items[n]
                        reach = best + tri_radius[t]
                        if ((px - tri_centre[t, 0]) ** 2 + (py - tri_centre[t, 1]) ** 2
                                + (pz - tri_centre[t, 2]) ** 2) > reach * reach:
                            continue
                        sx, sy, sz, sf, d2 = triangle_test(px, py, pz, tri, t)
                        if d2 < best2:
                            best2, best = d2, math.sqrt(d2)
                            face, feat, qx, qy, qz = t, sf, sx, sy, sz
    return best, qx, qy, qz, face, feat


@jit
def _signed(dist, px, py, pz, qx, qy, qz, normals, face, feat):
    """dist with the sign of n_feature . (p - q): negative inside."""
    side = (normals[face, feat, 0] * (px - qx) + normals[face, feat, 1] * (py - qy)
            + normals[face, feat, 2] * (pz - qz))
    return -dist if side < 0.0 else dist


@jit
def exact_signed_distance(px, py, pz, tri, tri_centre, tri_radius, normals, origin, h, shape, start, items):
    """Exact signed distance of p to the mesh, wherever p is. Returns (d, qx, qy, qz, face, feature)."""
    dist, qx, qy, qz, face, feat = _closest_triangle(px, py, pz, tri, tri_centre, tri_radius, origin, h,
                                                     shape, start, items)
    if face < 0:
        return np.nan, 0.0, 0.0, 0.0, -1, -1
    return _signed(dist, px, py, pz, qx, qy, qz, normals, face, feat), qx, qy, qz, face, feat


@jit
def _near_cell(px, py, pz, ox, oy, oz, h, nx, ny, nz):
    """Index of p's cell in the grid (origin o, cell h, shape n), -1 outside its box."""
    if px < ox or py < oy or pz < oz or px > ox + nx * h or py > oy + ny * h or pz > oz + nz * h:
        return -1
    return (cell_index(px, ox, h, nx) * ny + cell_index(py, oy, h, ny)) * nz + cell_index(pz, oz, h, nz)


@jit
def _beyond_cutoff(px, py, pz, has_candidates, side, tri, tri_centre, tri_radius, normals, origin, h, shape,
                   start, items):
    """The rare case of cutoff_signed_distances: no listed triangle within the cutoff."""
    if not has_candidates and side == 0:  # no surface crosses the cell and it lies outside
        return np.inf, 0.0, 0.0, 0.0, -1, -1
    d, qx, qy, qz, face, feat = exact_signed_distance(px, py, pz, tri, tri_centre, tri_radius, normals, origin,
                                                      h, shape, start, items)
    if not d < 0.0:  # outside beyond the cutoff (or non-finite p)
        return np.inf, 0.0, 0.0, 0.0, -1, -1
    return d, qx, qy, qz, face, feat


_PARALLEL_MIN_POINTS = 256  # below this, two threads were slower than one (about 90 points at 2,562 vertices)


@jit_parallel
def cutoff_signed_distances(points, tri, tri_centre, tri_radius, normals, planes, near_origin, near_h,
                            near_shape, near_start, near_items, near_side, origin, h, shape, start, items, cutoff,
                            d_out, q_out, face_out, feature_out):
    """Signed distances d of body-frame ``points`` to the mesh, for a cutoff query (positive outside).

    Exact when |d| < cutoff and for every inside point, however deep; +inf (face, feature -1)
    for a point outside and at least ``cutoff`` away. q_out gets the closest points (meaningful
    where d is finite). The closest triangle is searched among the candidates of the point's
    near-grid cell, then, only if none is within the cutoff, over the whole mesh.

    The points are independent: two halves run as a prange (two cores) when there are at
    least _PARALLEL_MIN_POINTS, each point's result the same whatever the thread count.
    """
    n = points.shape[0]
    if n < _PARALLEL_MIN_POINTS:  # the same numbers, without the threads' start-up
        _cutoff_range(points, 0, n, tri, tri_centre, tri_radius, normals, planes, near_origin, near_h, near_shape,
                      near_start, near_items, near_side, origin, h, shape, start, items, cutoff, d_out, q_out,
                      face_out, feature_out)
        return
    for t in prange(2):
        _cutoff_range(points, 0 if t == 0 else n // 2, n // 2 if t == 0 else n, tri, tri_centre, tri_radius,
                      normals, planes, near_origin, near_h, near_shape, near_start, near_items, near_side, origin,
                      h, shape, start, items, cutoff, d_out, q_out, face_out, feature_out)


@jit
def _cutoff_range(points, lo, hi, tri, tri_centre, tri_radius, normals, planes, near_origin, near_h,
                  near_shape, near_start, near_items, near_side, origin, h, shape, start, items, cutoff,
                  d_out, q_out, face_out, feature_out):
    """:func:`cutoff_signed_distances` for points lo..hi."""
    # One call per range, and no helper taking arrays in the loop: numba does not always
    # inline, and an out-of-line call costs reference counting on each array argument.
    cut2 = cutoff * cutoff
    ox, oy, oz = near_origin[0], near_origin[1], near_origin[2]
    nx, ny, nz = near_shape[0], near_shape[1], near_shape[2]
    for i in range(lo, hi):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        cell = _near_cell(px, py, pz, ox, oy, oz, near_h, nx, ny, nz)
        best2 = np.inf
        face, feat = -1, -1
        qx, qy, qz = 0.0, 0.0, 0.0
        if cell >= 0:
            for n in range(near_start[cell], near_start[cell + 1]):  # nearest to the cell centre first
                t = near_items[n]
                hh = planes[t, 0, 0] * px + planes[t, 0, 1] * py + planes[t, 0, 2] * pz + planes[t, 0, 3]
                e = max(planes[t, 1, 0] * px + planes[t, 1, 1] * py + planes[t, 1, 2] * pz + planes[t, 1, 3],
                        planes[t, 2, 0] * px + planes[t, 2, 1] * py + planes[t, 2, 2] * pz + planes[t, 2, 3],
                        planes[t, 3, 0] * px + planes[t, 3, 1] * py + planes[t, 3, 2] * pz + planes[t, 3, 3])
                out = max(e, 0.0)
                if hh * hh + out * out < best2:  # a lower bound of d^2 (see prism_planes)
                    if e <= 0.0:  # inside the prism: the projection onto the plane
                        best2, face, feat = hh * hh, t, 0
                        qx, qy, qz = px - hh * planes[t, 0, 0], py - hh * planes[t, 0, 1], pz - hh * planes[t, 0, 2]
                    else:
                        sx, sy, sz, sf, d2 = triangle_test(px, py, pz, tri, t)
                        if d2 < best2:
                            best2, face, feat, qx, qy, qz = d2, t, sf, sx, sy, sz
        if best2 < cut2:
            d = _signed(math.sqrt(best2), px, py, pz, qx, qy, qz, normals, face, feat)
        elif cell < 0:
            d = np.inf
        else:
            d, qx, qy, qz, face, feat = _beyond_cutoff(px, py, pz, face >= 0, near_side[cell], tri, tri_centre,
                                                       tri_radius, normals, origin, h, shape, start, items)
        d_out[i] = d
        q_out[i, 0], q_out[i, 1], q_out[i, 2] = qx, qy, qz
        face_out[i] = face
        feature_out[i] = feat


@jit
def _triangles_within(px, py, pz, radius, tri, tri_centre, tri_radius, origin, h, shape, start, items,
                      stamp, stamp_id, out_t, out_d):
    """Triangles closer than ``radius`` to p (each once: ``stamp`` marks those seen for
    ``stamp_id``); writes their indices and distances, returns how many."""
    n_found = 0
    lo_i = cell_index(px - radius, origin[0], h, shape[0])
    hi_i = cell_index(px + radius, origin[0], h, shape[0])
    lo_j = cell_index(py - radius, origin[1], h, shape[1])
    hi_j = cell_index(py + radius, origin[1], h, shape[1])
    lo_k = cell_index(pz - radius, origin[2], h, shape[2])
    hi_k = cell_index(pz + radius, origin[2], h, shape[2])
    for i in range(lo_i, hi_i + 1):
        for j in range(lo_j, hi_j + 1):
            for k in range(lo_k, hi_k + 1):
                if _box_distance2(px, py, pz, i, j, k, origin, h) > radius * radius:
                    continue
                cell = (i * shape[1] + j) * shape[2] + k
                for n in range(start[cell], start[cell + 1]):
                    t = items[n]
                    if stamp[t] == stamp_id:
                        continue
                    stamp[t] = stamp_id
                    reach = radius + tri_radius[t]
                    if ((px - tri_centre[t, 0]) ** 2 + (py - tri_centre[t, 1]) ** 2
                            + (pz - tri_centre[t, 2]) ** 2) > reach * reach:
                        continue
                    d2 = triangle_test(px, py, pz, tri, t)[4]
                    if d2 <= radius * radius:
                        out_t[n_found] = t
                        out_d[n_found] = math.sqrt(d2)
                        n_found += 1
    return n_found


SPLIT = 3  # the near-list test splits each cell into SPLIT^3 sub-cells


@jit
def _near_lists(tri, tri_centre, tri_radius, normals, planes, origin, h, shape, start, items, near_origin, near_h,
                near_shape, cutoff, near_side, near_start):
    """Candidate lists of the near grid: fills near_start and near_side, returns the items.

    A cell B's list holds every triangle that is the closest one, within the cutoff, for some
    point of B. Split B into SPLIT^3 sub-cells s (centre m_s, half-diagonal r): a point p of
    s has d(p) <= U_s = min_T d(m_s, T) + r and d(p, T) >= d(m_s, T) - r (distances are
    1-Lipschitz). So T can only be the closest within the cutoff somewhere in B if
    d(m_s, T) - r <= min(U_s, cutoff) for some s; the others are left out. The candidates
    are the triangles within cutoff + (half-diagonal of B) of its centre m (a range query on
    the bounding-box grid), first thinned the same way on B itself; each list is sorted by
    distance from m so the query finds a close triangle first.

    near_side[cell] = 1 if the cell lies inside, for cells with an empty list (no surface
    crosses them): from the exact signed distance of the centre, or, for a cell with no
    triangle within cutoff + half-diagonal, copied from such a neighbour along k (the
    segment joining the two centres stays farther than the cutoff from the surface).
    """
    nx, ny, nz = near_shape[0], near_shape[1], near_shape[2]
    half_diag = 0.5 * math.sqrt(3.0) * near_h
    sub_h = near_h / SPLIT
    sub_diag = half_diag / SPLIT
    n_tri = tri.shape[0]
    stamp = np.full(n_tri, -1, dtype=np.int64)
    found_t = np.empty(n_tri, dtype=np.int64)
    found_d = np.empty(n_tri)
    keep = np.empty(n_tri, dtype=np.int64)
    dist_sub = np.empty((SPLIT ** 3, n_tri))
    best_sub = np.empty(SPLIT ** 3)
    slack = 1e-12 * (cutoff + near_h)  # keeps a triangle that rounding would put just past a bound
    out = np.empty(max(1024, 8 * n_tri), dtype=np.int64)
    n_out = 0
    for i in range(nx):
        for j in range(ny):
            far_side = -1  # side of the last far cell in this run along k, -1 if none
            for k in range(nz):
                cell = (i * ny + j) * nz + k
                near_start[cell] = n_out
                near_side[cell] = 0
                mx = near_origin[0] + (i + 0.5) * near_h
                my = near_origin[1] + (j + 0.5) * near_h
                mz = near_origin[2] + (k + 0.5) * near_h
                n_found = _triangles_within(mx, my, mz, cutoff + half_diag + slack, tri, tri_centre, tri_radius,
                                            origin, h, shape, start, items, stamp, cell, found_t, found_d)
                if n_found == 0:
                    if far_side < 0:
                        d_m = exact_signed_distance(mx, my, mz, tri, tri_centre, tri_radius, normals, origin, h,
                                                    shape, start, items)[0]
                        far_side = 1 if d_m < 0.0 else 0
                    near_side[cell] = far_side
                    continue
                far_side = -1
                order = np.argsort(found_d[:n_found])
                upper = found_d[order[0]] + half_diag
                n_keep = 0
                for n in order:
                    if found_d[n] - half_diag <= min(upper, cutoff) + slack:
                        keep[n_keep] = found_t[n]
                        n_keep += 1
                for s in range(SPLIT ** 3):
                    sx = mx + ((s % SPLIT) + 0.5) * sub_h - 0.5 * near_h
                    sy = my + (((s // SPLIT) % SPLIT) + 0.5) * sub_h - 0.5 * near_h
                    sz = mz + ((s // (SPLIT * SPLIT)) + 0.5) * sub_h - 0.5 * near_h
                    best_sub[s] = np.inf
                    for n in range(n_keep):
                        dist_sub[s, n] = math.sqrt(triangle_test(sx, sy, sz, tri, keep[n])[4])
                        best_sub[s] = min(best_sub[s], dist_sub[s, n])
                for n in range(n_keep):  # keep is sorted by distance from m: the query meets close ones first
                    for s in range(SPLIT ** 3):
                        if dist_sub[s, n] - sub_diag <= min(best_sub[s] + sub_diag, cutoff) + slack:
                            if n_out == out.shape[0]:
                                grown = np.empty(2 * n_out, dtype=np.int64)
                                grown[:n_out] = out
                                out = grown
                            out[n_out] = keep[n]
                            n_out += 1
                            break
                if n_out == near_start[cell]:  # empty list: the cell lies on one side
                    d_m = exact_signed_distance(mx, my, mz, tri, tri_centre, tri_radius, normals, origin, h, shape,
                                                start, items)[0]
                    near_side[cell] = 1 if d_m < 0.0 else 0
    near_start[nx * ny * nz] = n_out
    return out[:n_out].copy()


@jit
def _exact_signed_distances(points, tri, tri_centre, tri_radius, normals, origin, h, shape, start, items, d_out,
                            q_out, face_out, feature_out):
    for i in range(points.shape[0]):
        d, qx, qy, qz, f, ft = exact_signed_distance(points[i, 0], points[i, 1], points[i, 2], tri, tri_centre,
                                                     tri_radius, normals, origin, h, shape, start, items)
        d_out[i] = d
        q_out[i, 0], q_out[i, 1], q_out[i, 2] = qx, qy, qz
        face_out[i] = f
        feature_out[i] = ft


@dataclass(frozen=True)
class TriangleMeshQuery:
    """Signed-distance structure on a closed, outward-oriented triangle mesh (body frame).

    Build with :func:`build_mesh_query`; query with :meth:`signed_distance`, or from numba
    with :func:`cutoff_signed_distances` (points, the arrays of :meth:`kernel_args`, ``cutoff``,
    outputs).
    """

    tri: np.ndarray           # (F, 3, 3) corner coordinates
    tri_centre: np.ndarray    # (F, 3) centroids
    tri_radius: np.ndarray    # (F,) largest centroid-corner distance (bounding sphere)
    normals: np.ndarray       # (F, 7, 3) feature pseudonormals
    planes: np.ndarray        # (F, 4, 4) face and edge planes (see prism_planes)
    near: CellGrid            # candidate lists for the cutoff query (box grown by the cutoff)
    near_side: np.ndarray     # (near cells,) int8: 1 if a cell with an empty list lies inside
    grid: CellGrid            # triangles by bounding-box overlap, for exact searches
    cutoff: float             # the cutoff the candidate lists serve
    sphere_centre: np.ndarray  # (3,) bounding sphere (centre of the bounding box)
    sphere_radius: float
    area: float               # total surface area

    def kernel_args(self):
        n, g = self.near, self.grid
        return (self.tri, self.tri_centre, self.tri_radius, self.normals, self.planes, n.origin, n.cell_size,
                n.shape, n.start, n.items, self.near_side, g.origin, g.cell_size, g.shape, g.start, g.items)

    def signed_distance(self, points, exact=False):
        """Signed distances of body-frame ``points`` (M, 3), with closest points, faces and features.

        ``exact``: everywhere. Otherwise the cutoff query: exact for |d| < cutoff and for
        every inside point, +inf (face and feature -1) for points outside beyond the cutoff.
        """
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        m = len(points)
        d, q = np.empty(m), np.empty((m, 3))
        face, feature = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        if exact:
            g = self.grid
            _exact_signed_distances(points, self.tri, self.tri_centre, self.tri_radius, self.normals, g.origin,
                                    g.cell_size, g.shape, g.start, g.items, d, q, face, feature)
        else:
            cutoff_signed_distances(points, *self.kernel_args(), self.cutoff, d, q, face, feature)
        return d, q, face, feature


def closed_mesh_areas(vertices, faces, source="particle mesh"):
    """Face areas of a closed, manifold mesh with outward (CCW) faces; MeshError otherwise
    (also for a zero-area face)."""
    build_topology(faces, len(vertices), source=source)
    n, areas = face_normals_areas(vertices, faces)
    if np.any(areas <= 1e-14 * max(float(areas.max()), 1e-300)):
        raise MeshError(source, "a face has zero area")
    if float(np.einsum("ij,ij->", vertices[faces[:, 0]], n)) <= 0.0:  # 6 x the enclosed volume
        raise MeshError(source, "faces are oriented inward (the enclosed volume is negative)")
    return areas


def bounding_sphere(vertices):
    """A sphere holding every vertex (hence the mesh): the bounding-box centre and the largest
    distance from it."""
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    return centre, float(np.linalg.norm(vertices - centre, axis=1).max())


def build_mesh_query(vertices, faces, cutoff, cell_size=None, source="particle mesh") -> TriangleMeshQuery:
    """Build the signed-distance structure of a closed mesh with outward (CCW) faces.

    ``cutoff`` (length) is the query range; ``cell_size`` the near-grid cell (default: a
    third of the smaller of the cutoff and the mean particle edge, grown if the grid would
    exceed 2^18 cells). Raises MeshError if the mesh is not closed and manifold, has a
    zero-area face, or is oriented inward.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    areas = closed_mesh_areas(vertices, faces, source)
    normals = feature_pseudonormals(vertices, faces, source)
    cutoff = float(cutoff)
    tri = np.ascontiguousarray(vertices[faces])
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None, :], axis=2).max(axis=1)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    mean_edge = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).mean())
    origin, h, shape = grid_geometry(lo, hi, max(cutoff, mean_edge))
    grid = bin_boxes(tri.min(axis=1), tri.max(axis=1), origin, h, shape)
    near_h = min(cutoff, mean_edge) / 3.0 if cell_size is None else float(cell_size)
    near_origin, near_h, near_shape = grid_geometry(lo - cutoff, hi + cutoff, near_h)
    n_cells = int(np.prod(near_shape))
    near_side = np.empty(n_cells, dtype=np.int8)
    near_start = np.empty(n_cells + 1, dtype=np.int64)
    planes = prism_planes(tri)
    near_items = _near_lists(tri, centre, radius, normals, planes, origin, h, shape, grid.start, grid.items,
                             near_origin, near_h, near_shape, cutoff, near_side, near_start)
    sphere_centre, sphere_radius = bounding_sphere(vertices)
    near = CellGrid(near_origin, near_h, near_shape, near_start, near_items)
    return TriangleMeshQuery(tri, centre, radius, normals, planes, near, near_side, grid, cutoff, sphere_centre,
                             sphere_radius, float(areas.sum()))


# --- nearest point of a point set ------------------------------------------------------------


@jit
def nearest_point(px, py, pz, r_max, points, origin, h, shape, start, items):
    """Nearest of ``points`` (binned in the grid) to p, closer than ``r_max`` (may be inf).

    Ties go to the smaller index. Returns (dist, index); index = -1 if none is within r_max.
    Points binned into clamped border cells (outside the grid box) are found too: the shell
    bound (s - 1) h only uses p's own position.
    """
    nx, ny, nz = shape[0], shape[1], shape[2]
    ix = cell_index(px, origin[0], h, nx)
    iy = cell_index(py, origin[1], h, ny)
    iz = cell_index(pz, origin[2], h, nz)
    best, best2, idx = r_max, r_max * r_max, -1
    for s in range(max(nx, max(ny, nz))):
        if (s - 1) * h > best:
            break
        for i in range(max(ix - s, 0), min(ix + s, nx - 1) + 1):
            for j in range(max(iy - s, 0), min(iy + s, ny - 1) + 1):
                for k in range(max(iz - s, 0), min(iz + s, nz - 1) + 1):
                    if max(abs(i - ix), max(abs(j - iy), abs(k - iz))) != s:
                        continue
                    cell = (i * ny + j) * nz + k
                    for n in range(start[cell], start[cell + 1]):
                        m = items[n]
                        d2 = (px - points[m, 0]) ** 2 + (py - points[m, 1]) ** 2 + (pz - points[m, 2]) ** 2
                        if d2 < best2 or (d2 == best2 and 0 <= m < idx):
                            best2, idx = d2, m
                            best = math.sqrt(d2)
    if idx < 0:
        return np.inf, -1
    return best, idx

