"""Slow, plainly written reference versions of vwsim kernels, for tests only.

Each ``naive_*`` function recomputes one quantity the obvious way (Python loops over faces,
edges or vertices, textbook formulas, no shared helpers with the fast code) so the fast
kernels can be checked against it. Geometry references take meshes as arrays only and find
neighbours by searching the face list, not through ``vwsim.geometry.topology``.
"""
import numpy as np


# --- geometry kernels (vwsim.geometry.kernels) -----------------------------------------


def _corners(vertices, face):
    return vertices[face[0]], vertices[face[1]], vertices[face[2]]


def _angle_at(p, q, r):
    """Angle of triangle (p, q, r) at p, by the arccos of the normalised dot product."""
    u = q - p
    v = r - p
    c = np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def _triangle_area(p, q, r):
    return 0.5 * float(np.linalg.norm(np.cross(q - p, r - p)))


def _faces_with_edge(faces, i, j):
    return [f for f in range(len(faces)) if i in faces[f] and j in faces[f]]


def naive_face_area_vectors(vertices, faces):
    out = np.zeros((len(faces), 3))
    for f, face in enumerate(faces):
        a, b, c = _corners(vertices, face)
        out[f] = 0.5 * np.cross(b - a, c - a)
    return out


def naive_face_areas_normals(vertices, faces):
    areas = np.zeros(len(faces))
    normals = np.zeros((len(faces), 3))
    for f, face in enumerate(faces):
        a, b, c = _corners(vertices, face)
        n = np.cross(b - a, c - a)
        areas[f] = 0.5 * np.linalg.norm(n)
        if areas[f] > 0:
            normals[f] = n / np.linalg.norm(n)
    return areas, normals


def naive_enclosed_volume(vertices, faces):
    total = 0.0
    for face in faces:
        a, b, c = _corners(vertices, face)
        total += np.dot(a, np.cross(b, c)) / 6.0
    return total


def naive_total_area(vertices, faces):
    return sum(_triangle_area(*_corners(vertices, face)) for face in faces)


def naive_barycentric_vertex_areas(vertices, faces):
    out = np.zeros(len(vertices))
    for face in faces:
        area = _triangle_area(*_corners(vertices, face))
        for i in face:
            out[i] += area / 3.0
    return out


def naive_mixed_vertex_areas(vertices, faces):
    """Meyer et al. 2003; the Voronoi part is built from the circumcentre, not from cotangents."""
    out = np.zeros(len(vertices))
    for face in faces:
        p = _corners(vertices, face)
        area = _triangle_area(*p)
        angles = [_angle_at(p[k], p[(k + 1) % 3], p[(k + 2) % 3]) for k in range(3)]
        obtuse = [angle > np.pi / 2 for angle in angles]
        if any(obtuse):
            for k in range(3):
                out[face[k]] += area / 2 if obtuse[k] else area / 4
            continue
        # circumcentre O of the triangle: equidistant from the corners, in their plane
        ab = p[1] - p[0]
        ac = p[2] - p[0]
        n = np.cross(ab, ac)
        centre = p[0] + (np.dot(ac, ac) * np.cross(n, ab) + np.dot(ab, ab) * np.cross(ac, n)) / (
            2.0 * np.dot(n, n))
        for k in range(3):
            here, nxt, prev = p[k], p[(k + 1) % 3], p[(k + 2) % 3]
            # Voronoi cell of this corner: the quadrilateral corner, mid(corner, next), O, mid(prev, corner)
            out[face[k]] += (_triangle_area(here, (here + nxt) / 2, centre)
                             + _triangle_area(here, centre, (here + prev) / 2))
    return out


def naive_cotan_weights(vertices, faces, edges):
    faces = faces.tolist()
    out = np.zeros(len(edges))
    for e, (i, j) in enumerate(edges):
        for f in _faces_with_edge(faces, i, j):
            (o,) = [k for k in faces[f] if k != i and k != j]
            out[e] += 0.5 / np.tan(_angle_at(vertices[o], vertices[i], vertices[j]))
    return out


def naive_vertex_pseudonormals(vertices, faces):
    out = np.zeros((len(vertices), 3))
    _, face_normals = naive_face_areas_normals(vertices, faces)
    for f, face in enumerate(faces):
        p = _corners(vertices, face)
        for k in range(3):
            out[face[k]] += _angle_at(p[k], p[(k + 1) % 3], p[(k + 2) % 3]) * face_normals[f]
    for i in range(len(vertices)):
        out[i] /= np.linalg.norm(out[i])
    return out


def naive_edge_pseudonormals(vertices, faces, edges):
    out = np.zeros((len(edges), 3))
    _, face_normals = naive_face_areas_normals(vertices, faces)
    faces = faces.tolist()
    for e, (i, j) in enumerate(edges):
        for f in _faces_with_edge(faces, i, j):
            out[e] += face_normals[f]
        out[e] /= np.linalg.norm(out[e])
    return out


def naive_mean_curvature(vertices, faces):
    """K_i = (1/(2 A_i)) sum over incident faces (i, j, k) of cot(k)(x_i - x_j) + cot(j)(x_i - x_k)."""
    areas = naive_mixed_vertex_areas(vertices, faces)
    normals = naive_vertex_pseudonormals(vertices, faces)
    k_vec = np.zeros((len(vertices), 3))
    h = np.zeros(len(vertices))
    for i in range(len(vertices)):
        total = np.zeros(3)
        for face in faces.tolist():
            if i not in face:
                continue
            j, k = [m for m in face if m != i]
            xi, xj, xk = vertices[i], vertices[j], vertices[k]
            total += (xi - xj) / np.tan(_angle_at(xk, xi, xj))
            total += (xi - xk) / np.tan(_angle_at(xj, xi, xk))
        k_vec[i] = total / (2.0 * areas[i])
        h[i] = np.sign(np.dot(k_vec[i], normals[i])) * np.linalg.norm(k_vec[i]) / 2.0
    return k_vec, h


def naive_corner_angles(vertices, faces):
    out = np.zeros((len(faces), 3))
    for f, face in enumerate(faces):
        p = _corners(vertices, face)
        for k in range(3):
            out[f, k] = _angle_at(p[k], p[(k + 1) % 3], p[(k + 2) % 3])
    return out


def naive_min_angle(vertices, faces):
    return min(min(row) for row in naive_corner_angles(vertices, faces))


def naive_edge_lengths(vertices, edges):
    return np.array([np.linalg.norm(vertices[j] - vertices[i]) for i, j in edges])


def naive_edge_length_spread(vertices, edges):
    lengths = naive_edge_lengths(vertices, edges)
    mean = sum(lengths) / len(lengths)
    return float(np.sqrt(sum((length - mean) ** 2 for length in lengths) / len(lengths)) / mean)
