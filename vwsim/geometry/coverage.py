"""Geometric coverage of the particle by the membrane, independent of the Morse range.

The wrapping fraction chi = E_adh / (-U A_p) counts only membrane inside the adhesion well
(a few rho wide). Membrane that bridges a sharp particle edge at one membrane edge length
is wrapped in every sense that matters for engulfment, but its vertices sit outside the
well, so chi stays well below 1. Coverage measures the wrapped surface directly:

    coverage = sum_j a_j [min_i |X_j - x_i| < d_cov] / sum_j a_j

over the particle's vertices X_j (lab frame) with their vertex areas a_j (a third of the
adjacent faces' areas: the particle's mesh is not uniform), x_i the membrane vertices, and
d_cov = COVERAGE_EDGES * l_ref, l_ref the membrane's mean edge length at the start. One edge
length: a point under a flat membrane triangle is up to l/sqrt(3) from its nearest vertex,
so membrane lying on the surface or bridging an edge within ~0.8 l counts, free membrane
further out than one edge does not.

``engulfed`` is the neck-closed signal: coverage >= ENGULFED_COVERAGE. For a sphere of
radius R with a circular neck of radius r_n the uncovered cap is r_n^2 / (4 R^2) of the
surface, so 0.95 means a neck narrower than about 0.45 R (about two membrane edges for the
paper's particles at 10,242 vertices).
"""
from __future__ import annotations

import numpy as np

from vwsim._numba import jit
from vwsim.geometry.pseudonormals import face_normals_areas

COVERAGE_EDGES = 1.0
"""d_cov in units of the membrane's mean edge length at the start."""

ENGULFED_COVERAGE = 0.95
"""The coverage at and above which the neck counts as closed (engulfed = 1)."""


def particle_vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """a_j = (1/3) sum of the areas of the faces around vertex j (barycentric vertex areas)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    face_area = face_normals_areas(v, f)[1]
    a = np.zeros(len(v))
    for k in range(3):
        np.add.at(a, f[:, k], face_area / 3.0)
    return a


@jit
def _covered(points, membrane, d_cov, out):
    """out[j] = 1 where some membrane vertex lies within d_cov of points[j], else 0.

    Membrane vertices further than d_cov from the points' bounding sphere are skipped first
    (most of the vesicle)."""
    n = points.shape[0]
    cx = 0.0
    cy = 0.0
    cz = 0.0
    for j in range(n):
        cx += points[j, 0]
        cy += points[j, 1]
        cz += points[j, 2]
    cx /= n
    cy /= n
    cz /= n
    r2 = 0.0
    for j in range(n):
        dx = points[j, 0] - cx
        dy = points[j, 1] - cy
        dz = points[j, 2] - cz
        r2 = max(r2, dx * dx + dy * dy + dz * dz)
    reach = np.sqrt(r2) + d_cov
    reach2 = reach * reach
    d2 = d_cov * d_cov
    for j in range(n):
        out[j] = 0
    for i in range(membrane.shape[0]):
        dx = membrane[i, 0] - cx
        dy = membrane[i, 1] - cy
        dz = membrane[i, 2] - cz
        if dx * dx + dy * dy + dz * dz > reach2:
            continue
        for j in range(n):
            if out[j]:
                continue
            ex = membrane[i, 0] - points[j, 0]
            ey = membrane[i, 1] - points[j, 1]
            ez = membrane[i, 2] - points[j, 2]
            if ex * ex + ey * ey + ez * ez < d2:
                out[j] = 1


def coverage(particle_points: np.ndarray, point_areas: np.ndarray, membrane_points: np.ndarray,
             d_cov: float) -> float:
    """The area share of ``particle_points`` (weights ``point_areas``) with a membrane vertex
    within ``d_cov``; see the module docstring."""
    p = np.ascontiguousarray(particle_points, dtype=np.float64)
    a = np.asarray(point_areas, dtype=np.float64)
    m = np.ascontiguousarray(membrane_points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or m.ndim != 2 or m.shape[1] != 3 or a.shape != (len(p),):
        raise ValueError("coverage: expected (n, 3) particle points, (n,) areas and (m, 3) membrane points")
    if not d_cov > 0:
        raise ValueError(f"coverage: expected d_cov > 0, got {d_cov}")
    out = np.zeros(len(p), dtype=np.int64)
    _covered(p, m, float(d_cov), out)
    return float(a[out == 1].sum() / a.sum())


def is_engulfed(cov: float) -> bool:
    """The neck-closed signal: coverage >= ENGULFED_COVERAGE."""
    return cov >= ENGULFED_COVERAGE
