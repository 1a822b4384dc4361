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


def energy_vertex_to_surface(x, faces, particle_vertices, particle_faces, U, rho, r_switch, r_cut, area="voronoi"):
    d = signed_distances(x, particle_vertices, particle_faces)[0]
    return float(np.sum(switched_morse(d, U, rho, r_switch, r_cut) * vertex_areas(x, faces, area)))


def energy_vertex_to_vertex(x, faces, particle_vertices, particle_faces, U, rho, r_switch, r_cut, area="voronoi"):
    normals = vertex_pseudonormals(particle_vertices, particle_faces)
    areas = vertex_areas(x, faces, area)
    energy = 0.0
    for i, j in mutual_nearest_bonds(x, particle_vertices):
        r = x[i] - particle_vertices[j]
        d = np.linalg.norm(r) * (1.0 if np.dot(r, normals[j]) >= 0.0 else -1.0)
        energy += float(switched_morse(d, U, rho, r_switch, r_cut)) * areas[i]
    return energy


def energy_analytic_sphere(x, faces, centre, radius, U, rho, r_switch, r_cut, area="voronoi"):
    d = np.linalg.norm(x - centre, axis=1) - radius
    return float(np.sum(switched_morse(d, U, rho, r_switch, r_cut) * vertex_areas(x, faces, area)))
