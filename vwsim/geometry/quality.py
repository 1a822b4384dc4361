"""Mesh-quality measures of a closed triangulated membrane, in one fused numba kernel.

* min_angle_deg / max_angle_deg: smallest and largest corner angle over all faces.
* edge_length_mean, edge_length_spread = std / mean over the edges. Computed over the
  3F half-edges: on a closed manifold each edge is two half-edges, so the mean and the
  (population) std are exactly those over edges, and no edge list is needed.
* max_area_change = max_i |A_i / A_i0 - 1| with A_i the vertex area the local area
  constraint holds (Voronoi by default, or barycentric; see
  :mod:`vwsim.physics.local_area`) and A_i0 its reference; NaN without reference.
* rms_area_change = sqrt(mean_i (A_i / A_i0 - 1)^2), the spread of the same ratios (at
  kT > 0 to be compared with equipartition, sqrt(kT / (2 k_loc A_i0)); NaN without
  reference).
* n_inverted: faces whose normal n_f points against the local surface: the sum over its
  three corners of the vertex's area-weighted normal, with this face's own contribution
  removed, has a negative dot with n_f (so n_f is judged by the faces around its corners).
  A vertex dragged along the surface past its ring folds some of its faces over their
  neighbours and is caught. (A vertex pushed straight through its ring plane inverts
  nothing: it makes a dimple.) A zero-area face counts as not inverted; its smallest
  angle, 0, reports it.
"""
from dataclasses import dataclass

import numpy as np

from vwsim._numba import jit


@dataclass(frozen=True)
class MeshQuality:
    min_angle_deg: float
    max_angle_deg: float
    edge_length_mean: float
    edge_length_spread: float
    max_area_change: float
    n_inverted: int
    rms_area_change: float


@jit
def mesh_quality_kernel(vertices, faces, reference_areas, voronoi, out):
    """Fill out (float64 (7,)) with min angle, max angle (degrees), edge mean, edge
    std/mean, max |A_i/A_i0 - 1| (NaN if reference_areas is empty; A_i Voronoi if
    ``voronoi`` else barycentric), n_inverted and the rms of A_i/A_i0 - 1."""
    n = vertices.shape[0]
    nf = faces.shape[0]
    face_normal = np.empty((nf, 3))
    vertex_normal = np.zeros((n, 3))
    vertex_area = np.zeros(n)
    # the cotangent falls monotonically on (0, pi): track its extremes, not the angles
    max_cot = -np.inf
    min_cot = np.inf
    sum_l = 0.0
    sum_l2 = 0.0
    cots = np.empty(3)
    lengths2 = np.empty(3)
    for f in range(nf):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ux = vertices[b, 0] - vertices[a, 0]
        uy = vertices[b, 1] - vertices[a, 1]
        uz = vertices[b, 2] - vertices[a, 2]
        wx = vertices[c, 0] - vertices[a, 0]
        wy = vertices[c, 1] - vertices[a, 1]
        wz = vertices[c, 2] - vertices[a, 2]
        nx = uy * wz - uz * wy
        ny = uz * wx - ux * wz
        nz = ux * wy - uy * wx
        n2a = np.sqrt(nx * nx + ny * ny + nz * nz)
        face_normal[f, 0] = nx
        face_normal[f, 1] = ny
        face_normal[f, 2] = nz
        for k in range(3):
            o = faces[f, k]
            p = faces[f, (k + 1) % 3]
            q = faces[f, (k + 2) % 3]
            px = vertices[p, 0] - vertices[o, 0]
            py = vertices[p, 1] - vertices[o, 1]
            pz = vertices[p, 2] - vertices[o, 2]
            qx = vertices[q, 0] - vertices[o, 0]
            qy = vertices[q, 1] - vertices[o, 1]
            qz = vertices[q, 2] - vertices[o, 2]
            dot = px * qx + py * qy + pz * qz
            # |u x w| is 2A at every corner; a zero-area face has angles 0 (and pi)
            if n2a > 0.0:
                cots[k] = dot / n2a
            else:
                cots[k] = np.inf if dot >= 0.0 else -np.inf
            max_cot = max(max_cot, cots[k])
            min_cot = min(min_cot, cots[k])
            dx, dy, dz = px - qx, py - qy, pz - qz
            lengths2[k] = dx * dx + dy * dy + dz * dz
            sum_l += np.sqrt(lengths2[k])
            sum_l2 += lengths2[k]
        if n2a == 0.0:
            continue
        for k in range(3):
            v = faces[f, k]
            if voronoi:
                k1 = (k + 1) % 3
                k2 = (k + 2) % 3
                vertex_area[v] += 0.125 * (lengths2[k1] * cots[k1] + lengths2[k2] * cots[k2])
            else:
                vertex_area[v] += n2a / 6.0
            vertex_normal[v, 0] += nx
            vertex_normal[v, 1] += ny
            vertex_normal[v, 2] += nz
    half_edges = 3.0 * nf
    mean_l = sum_l / half_edges
    var_l = max(sum_l2 / half_edges - mean_l * mean_l, 0.0)
    max_change = np.nan
    rms_change = np.nan
    if reference_areas.shape[0] > 0:
        max_change = 0.0
        sum_change2 = 0.0
        for i in range(n):
            change = vertex_area[i] / reference_areas[i] - 1.0
            max_change = max(max_change, abs(change))
            sum_change2 += change * change
        rms_change = np.sqrt(sum_change2 / n)
    n_inverted = 0
    for f in range(nf):
        dot = 0.0
        for k in range(3):
            v = faces[f, k]
            for d in range(3):
                dot += face_normal[f, d] * (vertex_normal[v, d] - face_normal[f, d])
        if dot < 0.0:
            n_inverted += 1
    # angle = atan2(1, cot), which maps +-inf to 0 and pi
    out[0] = np.degrees(np.arctan2(1.0, max_cot))
    out[1] = np.degrees(np.arctan2(1.0, min_cot))
    out[2] = mean_l
    out[3] = np.sqrt(var_l) / mean_l if mean_l > 0.0 else np.nan
    out[4] = max_change
    out[5] = n_inverted
    out[6] = rms_change


def mesh_quality(vertices: np.ndarray, faces: np.ndarray, reference_areas=None,
                 area: str = "voronoi") -> MeshQuality:
    """Quality of a closed oriented mesh (see module docstring).

    ``reference_areas``: positive scalar or (N,) array of A_i0 (as given to the local area
    constraint), or None to skip max_area_change (then NaN). ``area``: "voronoi" or
    "barycentric", the vertex area the local area constraint uses.
    """
    if area not in ("voronoi", "barycentric"):
        raise ValueError(f"area must be 'voronoi' or 'barycentric', got {area!r}")
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (N, 3), got {v.shape}")
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"faces must have shape (F, 3) with F > 0, got {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"faces index vertices outside [0, {len(v)})")
    if reference_areas is None:
        ref = np.empty(0)
    else:
        ref = np.ascontiguousarray(np.broadcast_to(np.asarray(reference_areas, dtype=np.float64),
                                                   (len(v),)))
        if not np.all(ref > 0.0):
            raise ValueError("reference_areas must be positive")
    out = np.empty(7)
    mesh_quality_kernel(v, f, ref, area == "voronoi", out)
    return MeshQuality(min_angle_deg=float(out[0]), max_angle_deg=float(out[1]),
                       edge_length_mean=float(out[2]), edge_length_spread=float(out[3]),
                       max_area_change=float(out[4]), n_inverted=int(out[5]), rms_area_change=float(out[6]))
