"""Local refinement of a closed triangle mesh: red-green subdivision of a marked region.

Faces marked for refinement are split 1-to-4 (red: a new vertex at each edge's midpoint).
The closure makes the result conforming: a face with two or three split edges is made red
as well (repeated until nothing changes), and a face with exactly one split edge is bisected
(green) from that edge's midpoint to the opposite corner. One level halves the edge length
inside the region; the green ring between fine and coarse keeps angles within a factor of
two of the coarse mesh's.

A new vertex on edge (a, b) lies on the arc through a and b that the vertex normals n_a,
n_b describe: p = (a + b)/2 + (l^2/8) k n, with the normal curvature along the edge
k = (n_b - n_a).(b - a) / l^2 and n the normalised mean of n_a and n_b, so that a refined
smooth surface stays on it (a plain midpoint dents a sphere by l^2 / (8 R); Loop's edge
rule, meant to go with moving the old vertices too, by more). Old vertices keep their places.
The vertex normals are the area-weighted ones of
:func:`vwsim.geometry.pseudonormals.area_weighted_vertex_normals`.
"""
from __future__ import annotations

import numpy as np

from vwsim.geometry.pseudonormals import area_weighted_vertex_normals


def _edge_key(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)


def refine_faces(vertices: np.ndarray, faces: np.ndarray, marked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Refine the faces where ``marked`` (bool, one per face) is true, with the red-green
    closure; returns (vertices, faces). The first len(vertices) vertices are the old ones,
    unmoved; faces keep their orientation."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    red = np.asarray(marked, dtype=bool).copy()
    if red.shape != (len(F),):
        raise ValueError(f"refine_faces: expected one mark per face ({len(F)}), got shape {red.shape}")
    face_edges = [(_edge_key(b, c), _edge_key(c, a), _edge_key(a, b)) for a, b, c in F]  # edge m opposite corner m
    split: set[tuple[int, int]] = set()
    while True:
        for f in np.flatnonzero(red):
            split.update(face_edges[f])
        count = np.array([sum(k in split for k in face_edges[f]) for f in range(len(F))])
        grow = (count >= 2) & ~red
        if not grow.any():
            break
        red |= grow
    normals = area_weighted_vertex_normals(V, F)
    new_points = []
    index: dict[tuple[int, int], int] = {}
    for key in sorted(split):
        a, b = key
        d = V[b] - V[a]
        n = normals[a] + normals[b]
        norm = np.linalg.norm(n)
        p = 0.5 * (V[a] + V[b])
        if norm > 1e-12:
            p = p + 0.125 * float((normals[b] - normals[a]) @ d) * n / norm
        index[key] = len(V) + len(new_points)
        new_points.append(p)
    out = []
    for f, (a, b, c) in enumerate(F):
        m = [index.get(k) for k in face_edges[f]]  # midpoints opposite a, b, c: of bc, ca, ab
        n_split = sum(x is not None for x in m)
        if n_split == 0:
            out.append((a, b, c))
        elif n_split == 3:
            ma, mb, mc = m
            out += [(a, mc, mb), (mc, b, ma), (mb, ma, c), (ma, mb, mc)]
        else:  # exactly one split edge (the closure leaves no face with two)
            k = next(i for i in range(3) if m[i] is not None)
            corners = (a, b, c)
            p, q, r = corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]
            out += [(p, q, m[k]), (p, m[k], r)]
    V_new = np.vstack([V, np.asarray(new_points).reshape(-1, 3)]) if new_points else V.copy()
    return V_new, np.asarray(out, dtype=np.int64)


def refine_near(vertices: np.ndarray, faces: np.ndarray, center: np.ndarray, radius: float,
                levels: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Refine, ``levels`` times, the faces with a corner within ``radius`` of ``center``."""
    V, F = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    c = np.asarray(center, dtype=np.float64).reshape(3)
    for _ in range(levels):
        near = np.linalg.norm(V - c, axis=1) < radius
        V, F = refine_faces(V, F, near[F].any(axis=1))
    return V, F
