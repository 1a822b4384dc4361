"""Initial pose of the particle: a site on the vesicle, an orientation, a surface gap.

Sites (on the vesicle mesh; c = the vesicle's volume centroid):
  north_pole  where the ray from c along +z leaves the surface (for a biconcave
              vesicle that is the centre of its upper dimple, as in the paper's Fig. 5);
  south_pole  the same along -z;
  waist       the same along +x: the equator of a sphere or oblate vesicle, the middle
              of the long side of a prolate (cigar) vesicle with its long axis z, the rim
              of a biconcave one;
  dimple      the north pole, accepted only if the surface rises above it elsewhere
              (a vesicle with a dimple there), else ValueError.
The outward normal n at the site is the barycentric blend, over the face hit, of the
angle-weighted vertex normals (Thurmer & Wuthrich;
:func:`vwsim.geometry.pseudonormals.vertex_pseudonormals`): within 1e-2 rad of the smooth
surface's normal on the built vesicles from 642 vertices up, exact at a symmetric
vertex. The site's reference tangent t (used to fix the roll about n) is the lab x axis
for the poles and the dimple and the lab z axis for the waist, both projected on the
tangent plane.

Orientation names give two body directions (in the frame of the mesh as built by
``build_particle``): ``toward`` is turned to -n (pointing at the membrane) and
``along`` to t. See ``BODY_DIRECTIONS`` and docs/meshes.md for the table.

The particle is then moved out along n until the shortest distance between the two
triangulated surfaces equals ``gap`` (found by bisection on that offset using exact
triangle-triangle distances; gap = 0 means touching without overlap).
"""
from __future__ import annotations

import math

import numpy as np

from vwsim._numba import jit
from vwsim.config import SHAPE_ORIENTATIONS, orientation_names  # noqa: F401 (re-exported)
from vwsim.geometry.cell_grid import FaceGrid, cell_range
from vwsim.geometry.checks import triangle_triangle_distance, volume_centroid
from vwsim.geometry.pseudonormals import vertex_pseudonormals
from vwsim.geometry.rotation import quat_from_matrix as quaternion_from_matrix
from vwsim.geometry.rotation import quat_to_matrix


def rotation_matrix(q) -> np.ndarray:
    """R(q) of a quaternion [w, x, y, z] (normalised): lab = R @ body."""
    return quat_to_matrix(np.asarray(q, dtype=np.float64))


SITES = ("north_pole", "south_pole", "waist", "dimple")

_CUBE = {"corner": ((1, 1, 1), (1, -1, 0)), "face": ((0, 0, -1), (1, 0, 0)), "edge": ((1, 1, 0), (0, 0, 1))}
_BOWL_CONCAVE = ((0, 0, -1), (1, 0, 0))
BODY_DIRECTIONS: dict[str, dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]] = {
    "cube": _CUBE,
    "rounded_cube": _CUBE,
    "rod": {"tip": ((0, 0, -1), (1, 0, 0)), "side": ((1, 0, 0), (0, 0, 1))},
    "bowl": {"concave": _BOWL_CONCAVE, "face": _BOWL_CONCAVE, "convex": ((0, 0, 1), (1, 0, 0)),
             "rim": ((1, 0, 0), (0, 0, 1))},
    "tetrahedron": {"corner": ((1, 1, 1), (1, -1, 0)), "face": ((-1, -1, -1), (1, -1, 0)),
                    "edge": ((1, 0, 0), (0, 1, 1))},
    "sphere": {name: ((0, 0, -1), (1, 0, 0)) for name in ("corner", "face", "edge", "tip", "side", "rim",
                                                          "concave", "convex")},
}
"""shape -> orientation name -> (toward, along) in the as-built body frame. ``identity``
(body frame = lab frame, whatever the site) is valid for every shape and for files; a
sphere accepts every name (all give the same pose)."""


if {s: tuple(d) for s, d in BODY_DIRECTIONS.items()} != SHAPE_ORIENTATIONS:  # pragma: no cover
    raise ImportError("BODY_DIRECTIONS and vwsim.config.SHAPE_ORIENTATIONS name different orientations")


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _default_tangent(normal: np.ndarray) -> np.ndarray:
    return np.array([0.0, 0.0, 1.0]) if abs(normal[0]) > 0.9 else np.array([1.0, 0.0, 0.0])


def orientation_quaternion(shape: str, orientation: str, normal, tangent=None, body_frame=None) -> np.ndarray:
    """Quaternion [w, x, y, z] turning the body frame so that the named ``toward`` direction
    points along -normal (at the membrane below) and ``along`` along the tangent
    (default: lab x, or lab z if the normal is within 26 degrees of x), both projected.

    body_frame: (3, 3) matrix B with particle coordinates = (as-built coordinates - origin)
    @ B (e.g. the principal axes as columns); the named directions are converted with
    B^T. Raises ValueError for a name the shape does not have.
    """
    names = orientation_names(shape)
    if orientation not in names:
        kind = f"particle shape '{shape}'" if shape in BODY_DIRECTIONS else "a particle mesh file"
        raise ValueError(f"orientation '{orientation}' is not defined for {kind}; "
                         f"valid: {', '.join(names)} (or give an explicit quaternion)")
    if orientation == "identity":
        return np.array([1.0, 0.0, 0.0, 0.0])
    toward, along = (np.asarray(d, dtype=np.float64) for d in BODY_DIRECTIONS[shape][orientation])
    B = np.eye(3) if body_frame is None else np.asarray(body_frame, dtype=np.float64)
    d1 = _unit(B.T @ toward)
    d2 = B.T @ along
    d2 = _unit(d2 - (d2 @ d1) * d1)
    w1 = -_unit(normal)
    t = _default_tangent(-w1) if tangent is None else np.asarray(tangent, dtype=np.float64)
    w2 = t - (t @ w1) * w1
    if np.linalg.norm(w2) < 1e-9:
        w2 = _default_tangent(-w1) - (_default_tangent(-w1) @ w1) * w1
    w2 = _unit(w2)
    body = np.stack([d1, d2, np.cross(d1, d2)], axis=1)
    lab = np.stack([w1, w2, np.cross(w1, w2)], axis=1)
    return quaternion_from_matrix(lab @ body.T)


# ---------------------------------------------------------------------------
# sites


def _ray_exit(V: np.ndarray, F: np.ndarray, origin: np.ndarray, direction: np.ndarray):
    """Farthest crossing of the ray origin + s direction (s > 0) with the mesh: (s, face,
    barycentric weights of its corners). Moller-Trumbore on all faces at once."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e1, e2 = b - a, c - a
    h = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - a
    u = inv * np.einsum("ij,ij->i", s, h)
    qv = np.cross(s, e1)
    v = inv * (qv @ direction)
    t = inv * np.einsum("ij,ij->i", e2, qv)
    eps = 1e-12
    hit = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps) & (t > 0)
    if not hit.any():
        raise ValueError("the ray from the vesicle's centroid does not meet its surface")
    f = int(np.argmax(np.where(hit, t, -np.inf)))
    return float(t[f]), f, np.array([1.0 - u[f] - v[f], u[f], v[f]])


def site_frame(vesicle_V: np.ndarray, vesicle_F: np.ndarray, site: str):
    """(point, outward unit normal, reference tangent) of a named site on the vesicle."""
    V = np.asarray(vesicle_V, dtype=np.float64)
    F = np.asarray(vesicle_F, dtype=np.int64)
    rays = {"north_pole": (0, 0, 1), "dimple": (0, 0, 1), "south_pole": (0, 0, -1), "waist": (1, 0, 0)}
    if site not in rays:
        raise ValueError(f"unknown site '{site}' (expected one of {', '.join(SITES)})")
    direction = np.asarray(rays[site], dtype=np.float64)
    c = volume_centroid(V, F)
    s, f, w = _ray_exit(V, F, c, direction)
    point = c + s * direction
    if site == "dimple":
        size = float(np.ptp(V, axis=0).max())
        if V[:, 2].max() - point[2] <= 1e-3 * size:
            raise ValueError("site 'dimple': the vesicle has no dimple at its north pole "
                             "(nothing rises above it); use site 'north_pole'")
    normal = _unit(w @ vertex_pseudonormals(V, F, "vesicle mesh")[F[f]])
    tangent = np.array([0.0, 0.0, 1.0]) if site == "waist" else np.array([1.0, 0.0, 0.0])
    tangent = _unit(tangent - (tangent @ normal) * normal)
    return point, normal, tangent


# ---------------------------------------------------------------------------
# distances between meshes


@jit
def _closest_pair(PT, VT, lo, hi, origin, cell, dims, ptr, idx, cutoff, first_below):
    """Smallest triangle-triangle distance below ``cutoff`` between the triangles PT and VT
    ((F, 3, 3) corner arrays; VT's boxes in the grid), -1 if two faces intersect,
    ``cutoff`` if no pair is closer. With first_below, returns as soon as any pair is
    closer than the cutoff."""
    best = cutoff
    q_lo = np.empty(3)
    q_hi = np.empty(3)
    for f in range(PT.shape[0]):
        tp = PT[f]
        for k in range(3):
            q_lo[k] = min(tp[0, k], tp[1, k], tp[2, k]) - best
            q_hi[k] = max(tp[0, k], tp[1, k], tp[2, k]) + best
        i0, i1 = cell_range(q_lo, q_hi, origin, cell, dims)
        for x in range(i0[0], i1[0] + 1):
            for y in range(i0[1], i1[1] + 1):
                for z in range(i0[2], i1[2] + 1):
                    c = (x * dims[1] + y) * dims[2] + z
                    for s in range(ptr[c], ptr[c + 1]):
                        g = idx[s]
                        if lo[g, 0] > q_hi[0] or lo[g, 1] > q_hi[1] or lo[g, 2] > q_hi[2] or \
                                hi[g, 0] < q_lo[0] or hi[g, 1] < q_lo[1] or hi[g, 2] < q_lo[2]:
                            continue
                        d = triangle_triangle_distance(tp, VT[g])
                        if d < best:
                            if d < 0.0 or first_below:
                                return d
                            best = d
                            for k in range(3):
                                q_lo[k] = min(tp[0, k], tp[1, k], tp[2, k]) - best
                                q_hi[k] = max(tp[0, k], tp[1, k], tp[2, k]) + best
    return best


def surface_distance(V1: np.ndarray, F1: np.ndarray, V2: np.ndarray, F2: np.ndarray) -> float:
    """Shortest distance between two triangulated surfaces (0 if they intersect).
    The closest vertex pair bounds it from above; only face pairs whose boxes come within
    that bound are measured exactly."""
    from scipy.spatial import cKDTree

    V1 = np.ascontiguousarray(V1, dtype=np.float64)
    V2 = np.ascontiguousarray(V2, dtype=np.float64)
    F1 = np.ascontiguousarray(F1, dtype=np.int64)
    F2 = np.ascontiguousarray(F2, dtype=np.int64)
    bound = float(cKDTree(V2).query(V1)[0].min())
    g = FaceGrid(V2, F2)
    d = _closest_pair(np.ascontiguousarray(V1[F1]), np.ascontiguousarray(V2[F2]), g.lo, g.hi, g.origin,
                      g.cell, g.dims, g.ptr, g.idx, bound * (1 + 1e-12) + 1e-300, False)
    return max(float(d), 0.0)


def _winding_number(V: np.ndarray, F: np.ndarray, p: np.ndarray) -> float:
    """Solid angle of (V, F) seen from p over 4 pi: 1 inside, 0 outside (Van Oosterom &
    Strackee: tan(Omega/2) = a.(b x c) / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|))."""
    a, b, c = V[F[:, 0]] - p, V[F[:, 1]] - p, V[F[:, 2]] - p
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la \
        + np.einsum("ij,ij->i", c, a) * lb
    return float(2.0 * np.arctan2(num, den).sum() / (4.0 * math.pi))


# ---------------------------------------------------------------------------
# placement


def place_particle(vesicle_V: np.ndarray, vesicle_F: np.ndarray, particle_V: np.ndarray, particle_F: np.ndarray,
                   site: str, gap: float, orientation: str, quaternion=None, shape: str = "file",
                   body_frame=None) -> tuple[np.ndarray, np.ndarray]:
    """Pose ``(center (3,), quaternion (4,) [w, x, y, z])`` putting the particle outside
    the vesicle at ``site``, with lab vertices = center + R(q) @ particle_V.

    particle_V are the particle's vertices in its body frame; ``shape`` (a built-in shape
    name, anything else meaning a mesh file) and ``body_frame`` (see
    ``orientation_quaternion``) say what the orientation names mean there. An explicit
    ``quaternion`` (body -> lab, normalised here) overrides ``orientation``.
    The centre lies on the site's normal line, at the offset where the shortest distance
    between the particle and vesicle surfaces is ``gap`` (>= 0), to about 1e-12 of the
    particle size. Raises ValueError for an unknown site or an invalid orientation.
    """
    if not (math.isfinite(gap) and gap >= 0):
        raise ValueError(f"gap must be >= 0, got {gap}")
    VV = np.ascontiguousarray(vesicle_V, dtype=np.float64)
    VF = np.ascontiguousarray(vesicle_F, dtype=np.int64)
    PF = np.ascontiguousarray(particle_F, dtype=np.int64)
    point, normal, tangent = site_frame(VV, VF, site)
    if quaternion is not None:
        q = np.asarray(quaternion, dtype=np.float64)
        if q.shape != (4,) or not np.linalg.norm(q) > 0:
            raise ValueError(f"quaternion must be 4 numbers [w, x, y, z], not all zero, got {quaternion}")
        q = q / np.linalg.norm(q)
    else:
        q = orientation_quaternion(shape, orientation, normal, tangent, body_frame)
    P = np.asarray(particle_V, dtype=np.float64) @ rotation_matrix(q).T
    along = P @ normal
    reach = -along.min()  # how far the particle extends toward the membrane
    extent = float(along.max() - along.min())
    grid = FaceGrid(VV, VF)
    VT = np.ascontiguousarray(VV[VF])
    PT = np.ascontiguousarray(P[PF])

    def too_close(offset: float) -> bool:
        shift = point + offset * normal
        d = _closest_pair(PT + shift, VT, grid.lo, grid.hi, grid.origin, grid.cell, grid.dims, grid.ptr,
                          grid.idx, gap, True)
        return d < gap or _winding_number(VV, VF, P[0] + shift) > 0.5

    lo = reach - 0.01 * extent
    for _ in range(60):
        if too_close(lo):
            break
        lo -= extent
    else:
        raise ValueError("cannot find an overlapping start for the placement search")
    hi = reach + gap + 0.01 * extent
    for _ in range(60):
        if not too_close(hi):
            break
        hi += extent
    else:
        raise ValueError(f"the particle cannot be moved clear of the vesicle along the {site} normal")
    while hi - lo > 1e-12 * extent:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if too_close(mid):
            lo = mid
        else:
            hi = mid
    return point + hi * normal, q
