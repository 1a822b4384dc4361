"""Slow, plainly written references for the adhesion energy and its distance schemes.

Nothing here shares code with vwsim.physics.adhesion or vwsim.geometry.closest_point: the
closest point is the minimum over every triangle of the plane projection (when it falls
inside) and the clamped projections onto the three edges; inside/outside comes from the
generalised winding number (solid angles, Van Oosterom & Strackee 1983), not from
pseudonormals; vertex-to-vertex bonds follow the paper's Appendix over all vertex pairs; the
vertex areas (Voronoi or barycentric) are summed corner by corner with no shared kernel.
Meshes are in the lab frame here.
"""
import numpy as np

FACE, EDGE, VERTEX = 0, 1, 2


def closest_points(points, vertices, faces):
    """Unsigned distance, closest point and closest feature of each point, by brute force.

    Returns (dist, closest, kind, key): kind FACE/EDGE/VERTEX; key the face index, the edge
    as i * N + j (i < j), or the vertex index.
    """
    points = np.asarray(points, float)
    n_vert = len(vertices)
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    segments = [(faces[:, 0], faces[:, 1]), (faces[:, 1], faces[:, 2]), (faces[:, 2], faces[:, 0])]
    m = len(points)
    dist, closest = np.empty(m), np.empty((m, 3))
    kind, key = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    for n, p in enumerate(points):
        cand_d, cand_q, cand_kind, cand_key = [], [], [], []
        # projection onto each triangle's plane, kept when its barycentric coordinates are >= 0
        h = np.einsum("ij,ij->i", p - a, normal)
        q = p - h[:, None] * normal
        inside = np.ones(len(faces), dtype=bool)
        for u, v in segments:
            e = vertices[v] - vertices[u]
            inside &= np.einsum("ij,ij->i", np.cross(e, q - vertices[u]), normal) >= 0.0
        cand_d.append(np.where(inside, np.abs(h), np.inf))
        cand_q.append(q)
        cand_kind.append(np.full(len(faces), FACE))
        cand_key.append(np.arange(len(faces)))
        # clamped projection onto each edge segment
        for u, v in segments:
            e = vertices[v] - vertices[u]
            t = np.clip(np.einsum("ij,ij->i", p - vertices[u], e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
            qe = vertices[u] + t[:, None] * e
            cand_d.append(np.linalg.norm(p - qe, axis=1))
            cand_q.append(qe)
            at_u, at_v = t == 0.0, t == 1.0
            cand_kind.append(np.where(at_u | at_v, VERTEX, EDGE))
            cand_key.append(np.where(at_u, u, np.where(at_v, v, np.minimum(u, v) * n_vert + np.maximum(u, v))))
        all_d = np.concatenate(cand_d)
        best = int(np.argmin(all_d))
        dist[n] = all_d[best]
        closest[n] = np.concatenate(cand_q)[best]
        kind[n] = np.concatenate(cand_kind)[best]
        key[n] = np.concatenate(cand_key)[best]
    return dist, closest, kind, key


def winding_numbers(points, vertices, faces):
    """Generalised winding number of a closed outward mesh: 1 inside, 0 outside."""
    out = np.empty(len(points))
    for n, p in enumerate(np.asarray(points, float)):
        a, b, c = (vertices[faces[:, k]] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb
               + np.einsum("ij,ij->i", b, c) * la)
        out[n] = np.sum(2.0 * np.arctan2(num, den)) / (4.0 * np.pi)
    return out


def signed_distances(points, vertices, faces):
    """Signed distance (negative inside) with closest points and features."""
    dist, closest, kind, key = closest_points(points, vertices, faces)
    inside = winding_numbers(points, vertices, faces) > 0.5
    return np.where(inside, -dist, dist), closest, kind, key


def barycentric_areas(x, faces):
    """A_i = one third of the areas of the faces around vertex i."""
    areas = np.zeros(len(x))
    for f in faces:
        area = 0.5 * np.linalg.norm(np.cross(x[f[1]] - x[f[0]], x[f[2]] - x[f[0]]))
        for v in f:
            areas[v] += area / 3.0
    return areas


def voronoi_areas(x, faces):
    """Circumcentric (signed Voronoi) areas: face by face, corner i of (i, j, k) gets
    (|x_i - x_j|^2 cot(angle at k) + |x_i - x_k|^2 cot(angle at j)) / 8."""
    areas = np.zeros(len(x))

    def cot(at, p, q):
        u, v = x[p] - x[at], x[q] - x[at]
        return np.dot(u, v) / np.linalg.norm(np.cross(u, v))

    for f in faces:
        for n in range(3):
            i, j, k = f[n], f[(n + 1) % 3], f[(n + 2) % 3]
            areas[i] += (np.sum((x[i] - x[j]) ** 2) * cot(k, i, j) + np.sum((x[i] - x[k]) ** 2) * cot(j, k, i)) / 8
    return areas


def vertex_areas(x, faces, area):
    return voronoi_areas(x, faces) if area == "voronoi" else barycentric_areas(x, faces)


def switched_morse(d, U, rho, r_switch, r_cut):
    """U (exp(-2d/rho) - 2 exp(-d/rho)) times the quintic switch, zero from r_cut on."""
    d = np.asarray(d, float)
    morse = U * (np.exp(-2.0 * d / rho) - 2.0 * np.exp(-d / rho))
    t = np.clip((d - r_switch) / (r_cut - r_switch), 0.0, 1.0)
    switch = 1.0 - 10.0 * t**3 + 15.0 * t**4 - 6.0 * t**5
    return np.where(d < r_cut, morse * switch, 0.0)


def vertex_pseudonormals(vertices, faces):
    """Sum over faces of (corner angle) x (unit face normal), normalised, face by face."""
    acc = np.zeros((len(vertices), 3))
    for f in faces:
        n = np.cross(vertices[f[1]] - vertices[f[0]], vertices[f[2]] - vertices[f[0]])
        n /= np.linalg.norm(n)
        for k in range(3):
            u = vertices[f[(k + 1) % 3]] - vertices[f[k]]
            v = vertices[f[(k + 2) % 3]] - vertices[f[k]]
            angle = np.arccos(np.clip(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))
            acc[f[k]] += angle * n
    return acc / np.linalg.norm(acc, axis=1, keepdims=True)


def mutual_nearest_bonds(x, particle_vertices):
    """The paper's Appendix: pairs (i, j) of mutually nearest vesicle and particle vertices."""
    dist = np.linalg.norm(x[:, None, :] - particle_vertices[None, :, :], axis=2)
    nearest_particle = np.argmin(dist, axis=1)
    nearest_vesicle = np.argmin(dist, axis=0)
    return [(i, int(nearest_particle[i])) for i in range(len(x))
            if nearest_vesicle[nearest_particle[i]] == i]


def _energy(d, x, faces, area, edges, U, rho, r_switch, r_cut):
    """sum_i W(d_i) A_i, or with ``edges`` the edge-midpoint quadrature (fixed areas only)."""
    if edges is not None:
        return midpoint_energy(d, np.asarray(area, float), edges, U, rho, r_switch, r_cut)
    return float(np.sum(switched_morse(d, U, rho, r_switch, r_cut) * weights(x, faces, area)))


def energy_vertex_to_surface(x, faces, particle_vertices, particle_faces, U, rho, r_switch, r_cut, area="voronoi",
                             edges=None):
    d = signed_distances(x, particle_vertices, particle_faces)[0]
    return _energy(d, x, faces, area, edges, U, rho, r_switch, r_cut)


def switch(d, r_switch, r_cut):
    """The quintic switch S(d) alone: 1 up to r_switch, 0 from r_cut on."""
    t = np.clip((np.asarray(d, float) - r_switch) / (r_cut - r_switch), 0.0, 1.0)
    return 1.0 - 10.0 * t**3 + 15.0 * t**4 - 6.0 * t**5


def midpoint_energy(d, areas, edges, U, rho, r_switch, r_cut):
    """The edge-midpoint quadrature, written out: sum_i a_i/2 W(d_i) + sum over edges with both
    ends inside r_cut of (a_i + a_j)/12 V((d_i + d_j)/2) S(d_i) S(d_j)."""
    energy = float(np.sum(0.5 * areas * switched_morse(d, U, rho, r_switch, r_cut)))
    for i, j in edges:
        if d[i] < r_cut and d[j] < r_cut:
            m = 0.5 * (d[i] + d[j])
            morse = U * (np.exp(-2.0 * m / rho) - 2.0 * np.exp(-m / rho))
            energy += (areas[i] + areas[j]) / 12.0 * morse * switch(d[i], r_switch, r_cut) * switch(d[j], r_switch,
                                                                                                    r_cut)
    return energy


def weights(x, faces, area):
    """A_i: fixed per-vertex areas if ``area`` is an array (area="reference"), else the mesh's."""
    return np.asarray(area, dtype=float) if isinstance(area, np.ndarray) else vertex_areas(x, faces, area)


def surface_wall(x, particle_vertices, particle_faces, U, rho, wall_area):
    """The surface wall, written out: wall_area U sum over the vertices inside (signed distance
    s < 0, by the winding number) of (e^t - 1)^2 - t^2, t = -s / rho."""
    s = signed_distances(x, particle_vertices, particle_faces)[0]
    t = np.maximum(0.0, -s / rho)
    return float(wall_area * U * np.sum((np.exp(t) - 1.0) ** 2 - t**2))


def energy_vertex_to_vertex(x, faces, particle_vertices, particle_faces, U, rho, r_switch, r_cut, area="voronoi",
                            edges=None, bond_sign="surface_wall", wall_area=None):
    """Bond lengths |x_i - X_j|, with bond_sign "surface_wall" plus the surface wall (weight
    ``wall_area``, default the particle's area per vertex); "unsigned" the lengths alone;
    negative for a vertex inside the particle by the winding number (bond_sign="one_ring",
    whose one-ring closest point is meant to judge the side exactly as the whole surface
    does), or by n_j . (x_i - X_j) < 0 ("vertex_normal")."""
    normals = vertex_pseudonormals(particle_vertices, particle_faces)
    d = np.full(len(x), np.inf)  # unbonded vertices feel nothing
    for i, j in mutual_nearest_bonds(x, particle_vertices):
        r = x[i] - particle_vertices[j]
        if bond_sign in ("surface_wall", "unsigned"):
            inside = False
        elif bond_sign == "one_ring":
            inside = winding_numbers(x[i:i + 1], particle_vertices, particle_faces)[0] > 0.5
        else:
            inside = np.dot(r, normals[j]) < 0.0
        d[i] = -np.linalg.norm(r) if inside else np.linalg.norm(r)
    energy = _energy(d, x, faces, area, edges, U, rho, r_switch, r_cut)
    if bond_sign == "surface_wall":
        if wall_area is None:
            wall_area = closed_mesh_area(particle_vertices, particle_faces) / len(particle_vertices)
        energy += surface_wall(x, particle_vertices, particle_faces, U, rho, wall_area)
    return energy


def closed_mesh_area(vertices, faces):
    t = vertices[faces]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def energy_analytic_sphere(x, faces, centre, radius, U, rho, r_switch, r_cut, area="voronoi", edges=None):
    d = np.linalg.norm(x - centre, axis=1) - radius
    return _energy(d, x, faces, area, edges, U, rho, r_switch, r_cut)


def _mesh_edges(faces):
    """The undirected edges of a triangle mesh, each once, as (E, 2) with i < j."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def segment_segment_distances(p1, q1, p2, q2):
    """Distance between segment p1-q1 and each segment p2[k]-q2[k] (Ericson, Real-Time
    Collision Detection 5.1.9: the closest parameters s on the first, t on the others,
    clamped to [0, 1]; parallel pairs take s = 0, and the endpoint distances cover them)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = d1 @ d1
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = r @ d1
    b = d2 @ d1
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-14 * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
    low, high = t < 0.0, t > 1.0
    s = np.where(low, np.clip(-c / a, 0.0, 1.0), np.where(high, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p1 + s[:, None] * d1 - (p2 + t[:, None] * d2), axis=1)


def mesh_distance(v1, f1, v2, f2):
    """The shortest distance between two disjoint triangle meshes, by brute force over
    every pair: each vertex of either mesh to every triangle of the other (closest_points:
    plane projections and clamped edge projections), and every edge of one against every
    edge of the other. Between two disjoint triangles the closest pair is one of these, so
    this is the distance when the meshes do not intersect (check meshes_intersect first)."""
    best = min(closest_points(v1, v2, f2)[0].min(), closest_points(v2, v1, f1)[0].min())
    e2 = _mesh_edges(f2)
    p2, q2 = v2[e2[:, 0]], v2[e2[:, 1]]
    for i, j in _mesh_edges(f1):
        best = min(best, segment_segment_distances(v1[i], v1[j], p2, q2).min())
    return float(best)


def segments_cross_triangles(v1, f1, v2, f2):
    """Whether an edge of mesh 1 passes through a triangle of mesh 2 (Moeller-Trumbore,
    every edge against every triangle; touching at the boundary counts)."""
    a, b, c = v2[f2[:, 0]], v2[f2[:, 1]], v2[f2[:, 2]]
    e1, e2 = b - a, c - a
    for i, j in _mesh_edges(f1):
        o, d = v1[i], v1[j] - v1[i]
        h = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-300
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o - a
            u = inv * np.einsum("ij,ij->i", s, h)
            q = np.cross(s, e1)
            v = inv * (q @ d)
            t = inv * np.einsum("ij,ij->i", e2, q)
            hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
        if np.any(hit):
            return True
    return False


def meshes_intersect(v1, f1, v2, f2):
    """Whether two closed triangle meshes overlap: an edge of either crosses a triangle of
    the other, or one lies wholly inside the other (a vertex's winding number)."""
    return bool(segments_cross_triangles(v1, f1, v2, f2) or segments_cross_triangles(v2, f2, v1, f1)
                or winding_numbers(v1[:1], v2, f2)[0] > 0.5 or winding_numbers(v2[:1], v1, f1)[0] > 0.5)
