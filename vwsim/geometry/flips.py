"""Delaunay edge flips: keep a fluid membrane mesh well shaped under large deformation.

An interior edge (i, j) shared by faces f0 = (i, j, o0) and f1 = (j, i, o1) (CCW, see
:mod:`vwsim.geometry.topology`) violates the Delaunay condition when the angles alpha at
o0 and beta at o1 sum to more than pi, i.e. when

    cot(alpha) + cot(beta) < -tol        (cot a + cot b = sin(a + b) / (sin a sin b)).

The angles are those of the two triangles in 3D, the intrinsic angles of the hinged quad.
Flipping replaces (i, j) by (o0, o1) and the two faces by (o0, i, o1) and (o1, j, o0),
which keeps the CCW orientation. The new edge is then strictly Delaunay: its opposite
angles at i and j are each at most the sum of the old angles there, and those four sum to
2 pi - alpha - beta < pi. So a quad never flips back, and a sweep over all edges,
repeated until none flips (at most ``max_sweeps`` times), converges in practice.

The mesh building's flips (:func:`vwsim.geometry.vesicle.flip_to_delaunay`) test the same
condition from the same corner terms (:func:`corner_dot_cross`), but as the angle sum
alpha + beta > pi + 1e-10 and with guard rules of their own; they keep that threshold so
that built meshes stay as they were (see there). They refuse a double edge with the same
walk, :func:`are_joined`.

A flip is refused (and counted by reason) when

* duplicate: o0 == o1, or o0 and o1 are already joined by an edge (the flip would make a
  non-manifold double edge; e.g. any edge of a tetrahedron);
* degree: i or j would drop below ``min_degree`` neighbours. The hard limit is 3 (below
  it two faces would share two edges); the default 4 is stricter on purpose: a degree-3
  vertex is a spike whose three faces can fold flat, which makes its area gradient and
  the bending stencil around it ill-conditioned;
* degenerate: a new face would have (numerically) zero area;
* crease: the flip would change the shape, or fold it. With theta = ``max_dihedral_deg``
  (default 30; 180 disables the rule) the flip is refused when the two new faces' normals
  differ by more than theta, or when the new diagonal passes farther than
  h_max = tan(theta / 2) / 2 * |o1 - o0| from the old one. For a symmetric quad folded
  along (i, j) so that its normals differ by phi, that distance is tan(phi / 2) / 2 times
  |o1 - o0|, so the rule is "no flip across a fold sharper than theta". The distance is
  used rather than the old faces' normals because a sliver (an angle near pi at o0, the
  triangle that most needs flipping) has an arbitrary normal on a curved surface, yet
  flipping it barely moves the surface.

A flip changes the surface only by the tetrahedron (i, j, o0, o1) (zero for a planar
quad), but it changes which vertices are joined and which faces each vertex owns, so
connectivity-dependent energies jump: bending, tethers (when either diagonal is outside
the flat bottom), a barycentric-area constraint. (The Voronoi vertex area is continuous
at the flip threshold.) The run loop must treat a flip sweep as a discrete event between
steps and not expect energy conservation across it.

:func:`flip_topology` is what the run loop calls: it flips in place on copies of the
per-edge arrays and returns a Topology identical to ``build_topology(new_faces)`` (edges
re-sorted, CSR rebuilt) at a fraction of its cost, or the input Topology itself when
nothing flipped.
"""
from dataclasses import dataclass

import numpy as np

from vwsim._numba import jit
from vwsim.geometry.topology import Topology, build_topology

DEFAULT_MAX_DIHEDRAL_DEG = 30.0
"""Sharpest fold (angle between face normals) a flip may cross or create, degrees."""

DEFAULT_MIN_DEGREE = 4
"""Smallest vertex degree a flip may leave (hard limit 3)."""

DEFAULT_MAX_SWEEPS = 10
"""Sweeps over all edges per call; a call normally converges in 2-4."""

DEFAULT_TOL = 1e-9
"""A flip needs cot(alpha) + cot(beta) < -tol; avoids flip-flopping cocircular quads."""

# stats layout of the kernel
_N_FLIPPED, _N_SWEEPS, _CREASE, _DEGREE, _DUPLICATE, _DEGENERATE, _CONVERGED = range(7)


@dataclass(frozen=True)
class FlipStats:
    """Outcome of one flip call.

    The refused counts are the edges still violating the Delaunay condition at the end,
    by the first rule that refused them; ``converged`` is False when ``max_sweeps`` ran
    out while edges were still flipping.
    """

    n_flipped: int
    n_sweeps: int
    refused_crease: int
    refused_degree: int
    refused_duplicate: int
    refused_degenerate: int
    converged: bool


@jit
def _corner_dot(vertices, o, p, q):
    """(x_p - x_o) . (x_q - x_o), the dot of corner_dot_cross (the same operations)."""
    return ((vertices[p, 0] - vertices[o, 0]) * (vertices[q, 0] - vertices[o, 0])
            + (vertices[p, 1] - vertices[o, 1]) * (vertices[q, 1] - vertices[o, 1])
            + (vertices[p, 2] - vertices[o, 2]) * (vertices[q, 2] - vertices[o, 2]))


@jit
def corner_dot_cross(vertices, o, p, q):
    """(u . w, |u x w|) with u = x_p - x_o, w = x_q - x_o: |u| |w| times the cosine and the
    sine of the angle at vertex o in triangle (o, p, q).

    The one home of the corner terms the two Delaunay tests are made of: the cotangent
    dot / cross here (the run's flips), the angle atan2(cross, dot) in the mesh building's
    flips (:func:`vwsim.geometry.vesicle.flip_to_delaunay`).
    """
    ux = vertices[p, 0] - vertices[o, 0]
    uy = vertices[p, 1] - vertices[o, 1]
    uz = vertices[p, 2] - vertices[o, 2]
    wx = vertices[q, 0] - vertices[o, 0]
    wy = vertices[q, 1] - vertices[o, 1]
    wz = vertices[q, 2] - vertices[o, 2]
    dot = ux * wx + uy * wy + uz * wz
    cx = uy * wz - uz * wy
    cy = uz * wx - ux * wz
    cz = ux * wy - uy * wx
    return dot, np.sqrt(cx * cx + cy * cy + cz * cz)


@jit
def _cot_at(vertices, o, p, q):
    """cot of the angle at vertex o in triangle (o, p, q); +-1e300 when degenerate."""
    dot, cross = corner_dot_cross(vertices, o, p, q)
    if cross == 0.0:
        return 1e300 if dot >= 0.0 else -1e300
    return dot / cross


@jit
def triangle_normal(vertices, a, b, c):
    """(b - a) x (c - a): twice the area times the unit normal, as a tuple."""
    ux = vertices[b, 0] - vertices[a, 0]
    uy = vertices[b, 1] - vertices[a, 1]
    uz = vertices[b, 2] - vertices[a, 2]
    wx = vertices[c, 0] - vertices[a, 0]
    wy = vertices[c, 1] - vertices[a, 1]
    wz = vertices[c, 2] - vertices[a, 2]
    return (uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx)


@jit
def _cos_between(n, m):
    """Cosine of the angle between n and m; 1 if either is zero (a degenerate face has
    no normal to object with)."""
    dot = n[0] * m[0] + n[1] * m[1] + n[2] * m[2]
    norms = np.sqrt((n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
                    * (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]))
    if norms == 0.0:
        return 1.0
    return dot / norms


@jit
def corner_of(faces, f, v):
    """Index k in 0..2 with faces[f, k] == v."""
    if faces[f, 0] == v:
        return 0
    if faces[f, 1] == v:
        return 1
    return 2


@jit
def are_joined(faces, face_edges, edge_faces, o, start_face, target):
    """True if vertex ``o`` already has ``target`` as a neighbour.

    Walks the faces around ``o`` from ``start_face``: each neighbour is the successor of o
    in exactly one of them, and crossing the edge (o, successor) gives the next face. The
    one home of the walk: the run's flips, the Monte Carlo flips
    (:mod:`vwsim.dynamics.mc_flips`) and the mesh building's
    (:func:`vwsim.geometry.vesicle.flip_to_delaunay`).
    """
    f = start_face
    for _ in range(faces.shape[0]):
        k = corner_of(faces, f, o)
        if faces[f, (k + 1) % 3] == target:
            return True
        e = face_edges[f, (k + 2) % 3]
        f = edge_faces[e, 1] if edge_faces[e, 0] == f else edge_faces[e, 0]
        if f == start_face:
            return False
    return False


@jit
def _replace_face(edge_faces, edge_opposite, e, old_face, new_face, new_opposite):
    """In edge e's slot that refers to old_face, store new_face and its opposite vertex."""
    s = 0 if edge_faces[e, 0] == old_face else 1
    edge_faces[e, s] = new_face
    edge_opposite[e, s] = new_opposite


@jit
def flip_edge_arrays(faces, edges, edge_faces, edge_opposite, face_edges, degree, e):
    """Flip edge slot e = (i, j), faces f0 = (i, j, o0), f1 = (j, i, o1), into (o0, o1) with
    faces (o0, i, o1), (o1, j, o0), updating every topology array in place (the flip's
    validity is the caller's). Returns the quad's rim edges (j-o0, o0-i, i-o1, o1-j)."""
    i, j = edges[e, 0], edges[e, 1]
    o0, o1 = edge_opposite[e, 0], edge_opposite[e, 1]
    f0, f1 = edge_faces[e, 0], edge_faces[e, 1]
    # f0 = (i, j, o0) and f1 = (j, i, o1) up to rotation; name their outer edges
    ki = corner_of(faces, f0, i)
    e_j_o0 = face_edges[f0, ki]
    e_o0_i = face_edges[f0, (ki + 1) % 3]
    kj = corner_of(faces, f1, j)
    e_i_o1 = face_edges[f1, kj]
    e_o1_j = face_edges[f1, (kj + 1) % 3]
    faces[f0, 0], faces[f0, 1], faces[f0, 2] = o0, i, o1
    faces[f1, 0], faces[f1, 1], faces[f1, 2] = o1, j, o0
    face_edges[f0, 0], face_edges[f0, 1], face_edges[f0, 2] = e_i_o1, e, e_o0_i
    face_edges[f1, 0], face_edges[f1, 1], face_edges[f1, 2] = e_j_o0, e, e_o1_j
    _replace_face(edge_faces, edge_opposite, e_i_o1, f1, f0, o0)
    _replace_face(edge_faces, edge_opposite, e_o1_j, f1, f1, o0)
    _replace_face(edge_faces, edge_opposite, e_j_o0, f0, f1, o1)
    _replace_face(edge_faces, edge_opposite, e_o0_i, f0, f0, o1)
    # the new edge runs o0 -> o1 in f1 and o1 -> o0 in f0
    if o0 < o1:
        edges[e, 0], edges[e, 1] = o0, o1
        edge_faces[e, 0], edge_faces[e, 1] = f1, f0
        edge_opposite[e, 0], edge_opposite[e, 1] = j, i
    else:
        edges[e, 0], edges[e, 1] = o1, o0
        edge_faces[e, 0], edge_faces[e, 1] = f0, f1
        edge_opposite[e, 0], edge_opposite[e, 1] = i, j
    degree[i] -= 1
    degree[j] -= 1
    degree[o0] += 1
    degree[o1] += 1
    return e_j_o0, e_o0_i, e_i_o1, e_o1_j


@jit
def flip_sweeps(vertices, faces, edges, edge_faces, edge_opposite, face_edges, degree,
                cos_max_dihedral, fold_ratio, min_degree, max_sweeps, tol, flipped, stats):
    """Flip non-Delaunay edges in place; see the module docstring for the rules.

    cos_max_dihedral = cos(theta) and fold_ratio = tan(theta / 2) / 2 (the crease rule).
    Updates faces, edges, edge_faces, edge_opposite, face_edges and degree (the vertex
    degrees, int64 (N,)) consistently with the topology conventions, except that edges
    are no longer sorted. ``flipped`` (uint8 (E,)) is set to 1 for every edge index that
    flipped. ``stats`` (int64 (7,)) receives n_flipped, n_sweeps, then the refusals of the
    last sweep (crease, degree, duplicate, degenerate), then converged (0/1).
    Returns n_flipped.
    """
    n_flipped = 0
    n_sweeps = 0
    converged = 0
    crease = degree_refused = duplicate = degenerate = 0
    for _ in range(max_sweeps):
        n_sweeps += 1
        crease = degree_refused = duplicate = degenerate = 0
        flipped_now = 0
        for e in range(edges.shape[0]):
            i, j = edges[e, 0], edges[e, 1]
            o0, o1 = edge_opposite[e, 0], edge_opposite[e, 1]
            # both opposite angles at most 90 degrees: both cotangents >= 0 (+1e300 when
            # degenerate), so the edge is Delaunay; decided without the square roots and
            # divisions of _cot_at, and exactly as it would decide (tol >= 0)
            if _corner_dot(vertices, o0, i, j) >= 0.0 and _corner_dot(vertices, o1, j, i) >= 0.0:
                continue
            if _cot_at(vertices, o0, i, j) + _cot_at(vertices, o1, j, i) >= -tol:
                continue
            f0 = edge_faces[e, 0]
            if o0 == o1 or are_joined(faces, face_edges, edge_faces, o0, f0, o1):
                duplicate += 1
                continue
            if degree[i] <= min_degree or degree[j] <= min_degree:
                degree_refused += 1
                continue
            m0 = triangle_normal(vertices, o0, i, o1)
            m1 = triangle_normal(vertices, o1, j, o0)
            dx = vertices[o1, 0] - vertices[o0, 0]
            dy = vertices[o1, 1] - vertices[o0, 1]
            dz = vertices[o1, 2] - vertices[o0, 2]
            tiny = 1e-12 * (dx * dx + dy * dy + dz * dz)
            if (m0[0] * m0[0] + m0[1] * m0[1] + m0[2] * m0[2] <= tiny * tiny
                    or m1[0] * m1[0] + m1[1] * m1[1] + m1[2] * m1[2] <= tiny * tiny):
                degenerate += 1
                continue
            # distance between the lines (i, j) and (o0, o1): |w . c| / |c|
            ax = vertices[j, 0] - vertices[i, 0]
            ay = vertices[j, 1] - vertices[i, 1]
            az = vertices[j, 2] - vertices[i, 2]
            cx = ay * dz - az * dy
            cy = az * dx - ax * dz
            cz = ax * dy - ay * dx
            w_dot_c = ((vertices[o0, 0] - vertices[i, 0]) * cx
                       + (vertices[o0, 1] - vertices[i, 1]) * cy
                       + (vertices[o0, 2] - vertices[i, 2]) * cz)
            c_norm = np.sqrt(cx * cx + cy * cy + cz * cz)
            new_length = np.sqrt(dx * dx + dy * dy + dz * dz)
            if (_cos_between(m0, m1) < cos_max_dihedral
                    or abs(w_dot_c) > fold_ratio * new_length * c_norm):
                crease += 1
                continue
            flip_edge_arrays(faces, edges, edge_faces, edge_opposite, face_edges, degree, e)
            flipped[e] = 1
            flipped_now += 1
        n_flipped += flipped_now
        if flipped_now == 0:
            converged = 1
            break
    stats[_N_FLIPPED] = n_flipped
    stats[_N_SWEEPS] = n_sweeps
    stats[_CREASE] = crease
    stats[_DEGREE] = degree_refused
    stats[_DUPLICATE] = duplicate
    stats[_DEGENERATE] = degenerate
    stats[_CONVERGED] = converged
    return n_flipped


@jit
def _sorted_edge_order(edges, flipped, n_vertices):
    """Permutation that sorts edges lexicographically again after flips.

    Unflipped edges kept their (sorted) keys, so only the flipped ones are sorted and
    merged in: O(E + k log k) for k flipped edges.
    """
    n_edges = edges.shape[0]
    keys = edges[:, 0] * n_vertices + edges[:, 1]
    moved = np.nonzero(flipped)[0]
    moved = moved[np.argsort(keys[moved])]
    order = np.empty(n_edges, dtype=np.int64)
    m = 0
    out = 0
    for e in range(n_edges):
        if flipped[e]:
            continue
        while m < moved.shape[0] and keys[moved[m]] < keys[e]:
            order[out] = moved[m]
            out += 1
            m += 1
        order[out] = e
        out += 1
    while m < moved.shape[0]:
        order[out] = moved[m]
        out += 1
        m += 1
    return order


@jit
def canonical_topology(faces, edges, edge_faces, edge_opposite, face_edges, flipped, n_vertices):
    """The Topology arrays build_topology would give for ``faces`` after a flip sweep.

    Sorts the edges again (:func:`_sorted_edge_order`), permutes the per-edge arrays,
    renumbers face_edges, and rebuilds the two CSR adjacencies by counting sort, keeping
    build_topology's order within a vertex (its stable argsort): faces by index; and the
    neighbours j > i (in edge order) before the neighbours j < i (in edge order).
    """
    n_edges = edges.shape[0]
    n_faces = faces.shape[0]
    order = _sorted_edge_order(edges, flipped, n_vertices)
    rank = np.empty(n_edges, dtype=np.int64)
    new_edges = np.empty_like(edges)
    new_edge_faces = np.empty_like(edge_faces)
    new_edge_opposite = np.empty_like(edge_opposite)
    for k in range(n_edges):
        e = order[k]
        rank[e] = k
        for s in range(2):
            new_edges[k, s] = edges[e, s]
            new_edge_faces[k, s] = edge_faces[e, s]
            new_edge_opposite[k, s] = edge_opposite[e, s]
    new_face_edges = np.empty_like(face_edges)
    for f in range(n_faces):
        for c in range(3):
            new_face_edges[f, c] = rank[face_edges[f, c]]
    vf_ptr = np.zeros(n_vertices + 1, dtype=np.int64)
    for f in range(n_faces):
        for c in range(3):
            vf_ptr[faces[f, c] + 1] += 1
    vn_ptr = np.zeros(n_vertices + 1, dtype=np.int64)
    for k in range(n_edges):
        vn_ptr[new_edges[k, 0] + 1] += 1
        vn_ptr[new_edges[k, 1] + 1] += 1
    for v in range(n_vertices):
        vf_ptr[v + 1] += vf_ptr[v]
        vn_ptr[v + 1] += vn_ptr[v]
    fill = vf_ptr[:-1].copy()
    vf_idx = np.empty(3 * n_faces, dtype=np.int64)
    for f in range(n_faces):
        for c in range(3):
            v = faces[f, c]
            vf_idx[fill[v]] = f
            fill[v] += 1
    fill = vn_ptr[:-1].copy()
    vn_idx = np.empty(2 * n_edges, dtype=np.int64)
    for s in range(2):
        for k in range(n_edges):
            v = new_edges[k, s]
            vn_idx[fill[v]] = new_edges[k, 1 - s]
            fill[v] += 1
    return (new_edges, new_edge_faces, new_edge_opposite, new_face_edges,
            vf_ptr, vf_idx, vn_ptr, vn_idx)


@jit
def _cot_sums(vertices, edges, edge_opposite, out):
    """out[e] = cot(alpha) + cot(beta) of edge e (negative: not Delaunay)."""
    for e in range(edges.shape[0]):
        i, j = edges[e, 0], edges[e, 1]
        out[e] = (_cot_at(vertices, edge_opposite[e, 0], i, j)
                  + _cot_at(vertices, edge_opposite[e, 1], j, i))


def _as_vertices(vertices, n_vertices: int) -> np.ndarray:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.shape != (n_vertices, 3):
        raise ValueError(f"vertices must have shape ({n_vertices}, 3), got {v.shape}")
    return v


def delaunay_cot_sums(vertices: np.ndarray, topology: Topology) -> np.ndarray:
    """cot(alpha) + cot(beta) for every edge of ``topology``, shape (E,).

    Negative entries are edges that violate the Delaunay condition.
    """
    v = _as_vertices(vertices, topology.n_vertices)
    out = np.empty(topology.n_edges)
    _cot_sums(v, topology.edges, topology.edge_opposite, out)
    return out


def flip_topology(vertices: np.ndarray, topology: Topology, *,
                  max_dihedral_deg: float = DEFAULT_MAX_DIHEDRAL_DEG,
                  min_degree: int = DEFAULT_MIN_DEGREE,
                  max_sweeps: int = DEFAULT_MAX_SWEEPS,
                  tol: float = DEFAULT_TOL) -> tuple[Topology, FlipStats]:
    """Flip every non-Delaunay edge the guard rules allow; return (topology, stats).

    ``topology`` must come from :func:`~vwsim.geometry.topology.build_topology` (sorted
    edges); it is not modified. The returned Topology equals ``build_topology`` of the
    new faces; it is ``topology`` itself when nothing flipped. Face indices are kept
    (only the two faces of each flipped edge change), so per-face arrays stay valid;
    edge indices are re-sorted.
    """
    if not 0.0 < max_dihedral_deg <= 180.0:
        raise ValueError(f"max_dihedral_deg must be in (0, 180], got {max_dihedral_deg}")
    if min_degree < 3:
        raise ValueError(f"min_degree must be >= 3 (degree 2 is not manifold), got {min_degree}")
    if max_sweeps < 1 or tol < 0.0:
        raise ValueError(f"need max_sweeps >= 1 and tol >= 0, got {max_sweeps}, {tol}")
    v = _as_vertices(vertices, topology.n_vertices)
    faces = topology.faces.copy()
    edges = topology.edges.copy()
    edge_faces = topology.edge_faces.copy()
    edge_opposite = topology.edge_opposite.copy()
    face_edges = topology.face_edges.copy()
    degree = np.diff(topology.vn_ptr)
    flipped = np.zeros(topology.n_edges, dtype=np.uint8)
    stats = np.zeros(7, dtype=np.int64)
    if max_dihedral_deg >= 180.0:
        # disabled outright: a rounded cos(pi) could still refuse a fold
        cos_max, fold_ratio = -2.0, np.inf
    else:
        theta = np.radians(max_dihedral_deg)
        cos_max, fold_ratio = float(np.cos(theta)), float(np.tan(theta / 2) / 2)
    flip_sweeps(v, faces, edges, edge_faces, edge_opposite, face_edges, degree, cos_max,
                fold_ratio, int(min_degree), int(max_sweeps), float(tol), flipped, stats)
    result = FlipStats(n_flipped=int(stats[_N_FLIPPED]), n_sweeps=int(stats[_N_SWEEPS]),
                       refused_crease=int(stats[_CREASE]), refused_degree=int(stats[_DEGREE]),
                       refused_duplicate=int(stats[_DUPLICATE]),
                       refused_degenerate=int(stats[_DEGENERATE]),
                       converged=bool(stats[_CONVERGED]))
    if result.n_flipped == 0:
        return topology, result
    (edges, edge_faces, edge_opposite, face_edges,
     vf_ptr, vf_idx, vn_ptr, vn_idx) = canonical_topology(faces, edges, edge_faces, edge_opposite,
                                                           face_edges, flipped, topology.n_vertices)
    new = Topology(faces=faces, edges=edges, edge_faces=edge_faces, edge_opposite=edge_opposite,
                   face_edges=face_edges, vf_ptr=vf_ptr, vf_idx=vf_idx, vn_ptr=vn_ptr,
                   vn_idx=vn_idx)
    return new, result


def flip_edges(vertices: np.ndarray, faces: np.ndarray, **options) -> tuple[np.ndarray, int]:
    """Delaunay-flip a closed oriented mesh: (new_faces, n_flipped).

    Convenience form of :func:`flip_topology` (same keyword options) for callers that
    hold only faces; raises MeshError if ``faces`` is not a closed oriented manifold.
    """
    v = np.asarray(vertices)
    topology, stats = flip_topology(v, build_topology(faces, len(v)), **options)
    return topology.faces, stats.n_flipped

