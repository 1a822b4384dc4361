"""Metropolis Monte Carlo edge flips: the membrane's fluidity at finite temperature.

At kT = 0 the run loop flips every non-Delaunay edge (:mod:`vwsim.geometry.flips`). At
kT > 0 that move is not reversible (a flipped edge is Delaunay, so it is never proposed
back) and takes no account of the energy, so it breaks detailed balance and pumps energy
into a thermal membrane. This module replaces it there by the move of dynamically
triangulated membrane codes (Kroll & Gompper; TriMem, HOOMD's flip MC): a Metropolis
flip that keeps the Boltzmann distribution exp(-E / kT) over triangulations at fixed
vertex positions.

Move
----
One call proposes ``round(fraction * E)`` distinct edge slots in a uniformly random order
(``rng.permutation``; the caller's seeded Generator, so a checkpointed run resumes bit for
bit), and one uniform number per proposal (``rng.random``), both drawn up front. An edge
slot holds one edge; flipping slot e turns (i, j) with faces f0 = (i, j, o0),
f1 = (j, i, o1) into (o0, o1) with faces (o0, i, o1), (o1, j, o0) (the convention of
:mod:`vwsim.geometry.flips`), and flipping the same slot again turns it back. So the
proposal of a flip and of its reverse are equally likely: which slots are proposed depends
on neither the Delaunay criterion nor the state.

Validity (symmetric: the same test applied to the two states of a pair)
-----------------------------------------------------------------------
A flip is refused when the state it leads to is not in the allowed set; every test
below is a property of a STATE, applied to exactly the parts of it the flip changes, so
that the flip from an allowed state to an allowed state and its reverse are refused or
allowed together:

* duplicate (reused from ``flips.flip_sweeps``, with its ``are_joined`` walk): o0 == o1 or
  o0 and o1 already joined. The flipped mesh would not be a manifold (a double edge); a
  manifold's reverse flip never fails it (i and j are joined by no other edge). The walk
  is the costliest test, so it is made last, only for flips the Metropolis test accepts
  (which flips are made does not depend on the order of the tests);
* degree (reused from ``flips.flip_sweeps``): i or j would drop below ``min_degree``
  (default 4 as for the Delaunay sweep, hard limit 3). As a state property "every vertex
  has degree >= min_degree": the flip lowers only deg i and deg j;
* angle (new): a new face has a corner angle below ``min_angle_deg`` (default 10), or zero
  area. State property "every face's smallest angle >= min_angle_deg": only the two new
  faces change. Tested as dot <= cot(min angle) |N| at each corner (cot = dot / |N|), no
  trigonometric call;
* fold (new): an edge whose two faces' normals differ by more than ``max_fold_deg``
  (default 90; 180 disables). State property "no edge is folded sharper than
  max_fold_deg": a flip changes the face pairs of five edges, the new diagonal and the four
  rim edges of the quad (each now between a new face and its unchanged outer face), and
  all five are tested.

The vertices move between calls (Langevin dynamics), and the dynamics does not know the
allowed set: a state it leaves there is judged by the same rules (a flip from it into the
allowed set can be made, none back). The defaults are loose so that this stays rare: on a
thermal 162-vertex vesicle (kT = 5e-4) the smallest angle stayed >= 11.9 deg and the
sharpest fold <= 52 deg at every call (docs/mesh_upkeep.md).

The Delaunay sweep's other two rules are properties of the move, not of a state, and are
not used: its crease rule tests the new faces' normals and the distance between the two
diagonals against a bound proportional to the NEW diagonal's length (so a flip can pass it
while its reverse fails), and its degenerate rule compares the new face areas with the new
diagonal's length (the angle rule covers zero-area faces). Above all, the Delaunay
criterion itself selects which flips are made; here the energy does.

Acceptance
----------
min(1, exp(-dE / kT)), dE the exact change of the potential energy the simulation logs,
computed locally (the flip changes only the quad): with the membrane terms of
:mod:`vwsim.physics.membrane`,

* bending (Juelicher, :mod:`vwsim.physics.bending`): M and the barycentric A of the four
  vertices i, j, o0, o1 (M_v = 1/4 sum l_e theta_e loses the old diagonal, gains the new
  one, and the four rim edges' dihedrals change with their face pairs), so
  dE_bend = 2 kappa_b sum over the four of (M'/A' - H0)^2 A' - (M/A - H0)^2 A;
* global area and volume penalties: the exact new totals A' = A + dA (the two new faces'
  areas minus the old two) and V' = V + dV (dV the signed volume of the tetrahedron
  (i, j, o0, o1) between the old and the new faces), and
  dE = kappa (dX) (1 - X_t^2 / (X X')) for E = kappa (X - X_t)^2 / X, free of cancellation;
* local area (:mod:`vwsim.physics.local_area`, Voronoi areas as MembraneModel uses): the
  circumcentric areas of the four vertices, from the two old and two new faces;
* tethers: V(l_o0o1) - V(l_ij);
* adhesion, optional (:func:`adhesion_flip_terms` reads the AdhesionModel): with mesh
  vertex areas ("voronoi", "barycentric"), sum over the four of w_v (A'_v - A_v),
  w_v = W(d_v) for the contact vertices (0 elsewhere; distances do not change with a
  flip); with fixed areas ("reference") the vertex quadrature does not change, and the
  edge-midpoint quadrature changes by the new diagonal's midpoint term minus the old
  one's. A model without an ``area`` attribute counts as "voronoi". The umbrella bias
  E_umb = k/2 (chi - chi0)^2, chi = E_adh * chi_per_energy (= E_adh / (-U A_p)), adds
  k/2 (chi' - chi)(chi' + chi - 2 chi0).

The per-vertex M, barycentric and Voronoi areas, per-edge l theta / 4, per-face area
vectors and the running totals (A, V, E_adh) are computed once per call (one pass, as the
membrane kernel's first passes) and updated after each accepted flip, so a proposal costs
five dihedral angles and four face evaluations, not a mesh pass.

The returned Topology is array-for-array ``build_topology(new_faces)`` (the canonical
re-sort of :mod:`vwsim.geometry.flips`), or the input object when nothing was accepted.

Numba cache: the kernels here call jitted helpers of vwsim.geometry.flips (corner_of,
are_joined, triangle_normal, flip_edge_arrays) and of the physics terms (bending:
atan2_fast, vertex_bending; area: constraint_penalty_change; local_area:
quarter_cotangents, voronoi_corner_areas; tethers: tether_potential; adhesion_potential:
morse, smooth_switch), which give the energy change the same formulas as the run. numba's on-disk
cache of this module is not invalidated when those change: delete the *.nbi / *.nbc files
under vwsim/ after editing them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vwsim._numba import jit
from vwsim.geometry.flips import (DEFAULT_MIN_DEGREE, are_joined, canonical_topology, corner_of, flip_edge_arrays,
                                  triangle_normal)
from vwsim.geometry.topology import Topology
from vwsim.physics.adhesion_potential import morse, smooth_switch
from vwsim.physics.area import constraint_penalty_change
from vwsim.physics.bending import atan2_fast, vertex_bending
from vwsim.physics.local_area import quarter_cotangents, voronoi_corner_areas
from vwsim.physics.tethers import tether_potential

DEFAULT_MIN_ANGLE_DEG = 10.0
"""Smallest corner angle a flip may create (degrees); see the module docstring."""

DEFAULT_MAX_FOLD_DEG = 90.0
"""Sharpest fold (angle between the normals of an edge's faces) a flip may leave, degrees."""

ADHESION_AREAS = ("voronoi", "barycentric", "reference")
"""Vertex-area modes of the adhesion energy; "reference" does not change with flips."""

# outcome codes of a proposal, also indices of the stats array
_OK, _DUPLICATE, _DEGREE, _ANGLE, _FOLD, _ENERGY, _ACCEPTED = range(7)

# parameter vector layout
(_KAPPA_B, _H0, _KAPPA_A, _AREA_T, _KAPPA_V, _VOLUME_T, _K_LOC, _K_TETHER, _L_MIN, _L_MAX,
 _COT_MIN, _COS_FOLD, _UMB_K, _UMB_CHI0, _CHI_PER_E, _ADH_U, _ADH_RHO, _ADH_RS, _ADH_RC,
 _N_PARAMS) = range(20)

# adhesion modes of the kernel (adh: the (N, 2) per-vertex adhesion array)
_ADH_NONE = 0         # no area- or edge-dependent adhesion
_ADH_VORONOI = 1      # sum_i W(d_i) A_i, Voronoi A_i; adh[:, 0] = W(d_i)
_ADH_BARYCENTRIC = 2  # the same with barycentric A_i
_ADH_MIDPOINTS = 3    # fixed areas, edge-midpoint quadrature; adh[:, 0] = d_i, adh[:, 1] = a_i

# work vector layout: what _mc_sweep found for a valid flip, read back by _apply_flip
_W_N0 = 0      # area vector and norm of the new face (o0, i, o1)
_W_N1 = 4      # area vector and norm of the new face (o1, j, o0)
_W_EM = 8      # new l theta / 4 of [new diagonal, r1 = (j, o0), r2 = (o0, i), r3 = (i, o1), r4 = (o1, j)]
_W_M = 13      # new M of [i, j, o0, o1]
_W_AB = 17     # new barycentric area of [i, j, o0, o1]
_W_AV = 21     # new Voronoi area of [i, j, o0, o1]
_W_DA, _W_DV, _W_DADH = 25, 26, 27
_W_SIZE = 28


@dataclass(frozen=True)
class MCFlipStats:
    """Outcome of one Monte Carlo flip call.

    ``n_proposed`` edge slots were proposed; each was refused by the first validity rule
    it failed (degree, angle, fold), rejected by the Metropolis test, refused as a
    duplicate edge (tested last, being the costliest: only the flips that passed the
    Metropolis test are counted there, and o0 == o1), or accepted. ``energy_change`` is
    the sum of dE over the accepted flips (the change of the potential energy, as the
    local kernel computed it).
    """

    n_proposed: int
    n_accepted: int
    refused_duplicate: int
    refused_degree: int
    refused_angle: int
    refused_fold: int
    rejected_energy: int
    energy_change: float

    @property
    def n_flipped(self) -> int:
        return self.n_accepted


# ----------------------------------------------------------------------------- kernels


@jit
def _voronoi_face(x, p0, p1, p2):
    """Circumcentric area of face (p0, p1, p2) given to each corner, as
    vwsim.physics.local_area.vertex_area_kernel computes it; zeros for a zero-area face."""
    e0x, e0y, e0z = x[p2, 0] - x[p1, 0], x[p2, 1] - x[p1, 1], x[p2, 2] - x[p1, 2]
    e1x, e1y, e1z = x[p0, 0] - x[p2, 0], x[p0, 1] - x[p2, 1], x[p0, 2] - x[p2, 2]
    e2x, e2y, e2z = x[p1, 0] - x[p0, 0], x[p1, 1] - x[p0, 1], x[p1, 2] - x[p0, 2]
    nx = e1y * e2z - e1z * e2y
    ny = e1z * e2x - e1x * e2z
    nz = e1x * e2y - e1y * e2x
    n2a = np.sqrt(nx * nx + ny * ny + nz * nz)
    if n2a == 0.0:
        return 0.0, 0.0, 0.0
    l0 = e0x * e0x + e0y * e0y + e0z * e0z
    l1 = e1x * e1x + e1y * e1y + e1z * e1z
    l2 = e2x * e2x + e2y * e2y + e2z * e2z
    return voronoi_corner_areas(l0, l1, l2, *quarter_cotangents(l0, l1, l2, 1.0 / n2a))


@jit
def _edge_m(x, u, v, nax, nay, naz, nbx, nby, nbz):
    """l theta / 4 of edge (u, v), run u -> v by face A (area vector na), v -> u by face B;
    theta the signed dihedral (positive where convex), as in membrane_kernel."""
    ex = x[v, 0] - x[u, 0]
    ey = x[v, 1] - x[u, 1]
    ez = x[v, 2] - x[u, 2]
    le = math.sqrt(ex * ex + ey * ey + ez * ez)
    inv_l = 1.0 / le
    s = ((nay * nbz - naz * nby) * ex + (naz * nbx - nax * nbz) * ey + (nax * nby - nay * nbx) * ez) * inv_l
    c = nax * nbx + nay * nby + naz * nbz
    return 0.25 * le * atan2_fast(s, c)


@jit
def _folded(nax, nay, naz, na_norm, nbx, nby, nbz, nb_norm, cos_fold):
    """True if the normals differ by more than the fold limit (cos_fold = cos of it)."""
    return nax * nbx + nay * nby + naz * nbz < cos_fold * (na_norm * nb_norm)


@jit
def _angles_ok(x, a, b, c, nn, cot_min):
    """Every corner angle of face (a, b, c) (|area vector| = nn) >= the minimum angle,
    i.e. cot(angle) = dot / nn <= cot_min; False for a zero-area face."""
    if not nn > 0.0:
        return False
    bound = cot_min * nn
    d = ((x[b, 0] - x[a, 0]) * (x[c, 0] - x[a, 0]) + (x[b, 1] - x[a, 1]) * (x[c, 1] - x[a, 1])
         + (x[b, 2] - x[a, 2]) * (x[c, 2] - x[a, 2]))
    if d > bound:
        return False
    d = ((x[c, 0] - x[b, 0]) * (x[a, 0] - x[b, 0]) + (x[c, 1] - x[b, 1]) * (x[a, 1] - x[b, 1])
         + (x[c, 2] - x[b, 2]) * (x[a, 2] - x[b, 2]))
    if d > bound:
        return False
    d = ((x[a, 0] - x[c, 0]) * (x[b, 0] - x[c, 0]) + (x[a, 1] - x[c, 1]) * (x[b, 1] - x[c, 1])
         + (x[a, 2] - x[c, 2]) * (x[b, 2] - x[c, 2]))
    return d <= bound


@jit
def _length(x, a, b):
    dx = x[a, 0] - x[b, 0]
    dy = x[a, 1] - x[b, 1]
    dz = x[a, 2] - x[b, 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@jit
def _is_duplicate(faces, edges, edge_faces, edge_opposite, face_edges, e):
    """The flip of slot e would double an edge: o0 and o1 already joined (or equal)."""
    o0, o1 = edge_opposite[e, 0], edge_opposite[e, 1]
    return o0 == o1 or are_joined(faces, face_edges, edge_faces, o0, edge_faces[e, 0], o1)


@jit
def _midpoint_term(du, dv, au, av, U, rho, r_s, r_c):
    """Edge (u, v)'s term of the edge-midpoint adhesion quadrature (vwsim.physics.adhesion.
    _assemble_midpoints): (a_u + a_v) / 12 V((d_u + d_v) / 2) S(d_u) S(d_v) if both ends are
    contacts (d < r_c), else 0."""
    if not (du < r_c and dv < r_c):
        return 0.0
    v, _ = morse(0.5 * (du + dv), U, rho)
    su, _ = smooth_switch(du, r_s, r_c)
    sv, _ = smooth_switch(dv, r_s, r_c)
    return (au + av) / 12.0 * v * su * sv


@jit
def _other_face(edge_faces, e, f):
    return edge_faces[e, 1] if edge_faces[e, 0] == f else edge_faces[e, 0]


@jit
def _rim(faces, face_edges, f0, f1, i, j):
    """The quad's rim edges r1 = (j, o0), r2 = (o0, i) (of f0), r3 = (i, o1), r4 = (o1, j) (of f1)."""
    ki = corner_of(faces, f0, i)
    kj = corner_of(faces, f1, j)
    return face_edges[f0, ki], face_edges[f0, (ki + 1) % 3], face_edges[f1, kj], face_edges[f1, (kj + 1) % 3]


@jit
def _apply_flip(faces, edges, edge_faces, edge_opposite, face_edges, degree, face_n, edge_m, vert_m,
                vert_ab, vert_av, totals, e, work):
    """Flip edge slot e (after _mc_sweep found it valid and filled ``work``): the topology
    arrays as ``flips.flip_sweeps`` updates them, then the cached state."""
    i, j = edges[e, 0], edges[e, 1]
    o0, o1 = edge_opposite[e, 0], edge_opposite[e, 1]
    f0, f1 = edge_faces[e, 0], edge_faces[e, 1]
    e_j_o0, e_o0_i, e_i_o1, e_o1_j = flip_edge_arrays(faces, edges, edge_faces, edge_opposite, face_edges,
                                                      degree, e)
    for k in range(4):
        face_n[f0, k] = work[_W_N0 + k]
        face_n[f1, k] = work[_W_N1 + k]
    edge_m[e] = work[_W_EM]
    edge_m[e_j_o0] = work[_W_EM + 1]
    edge_m[e_o0_i] = work[_W_EM + 2]
    edge_m[e_i_o1] = work[_W_EM + 3]
    edge_m[e_o1_j] = work[_W_EM + 4]
    vert_m[i], vert_m[j], vert_m[o0], vert_m[o1] = work[_W_M], work[_W_M + 1], work[_W_M + 2], work[_W_M + 3]
    vert_ab[i], vert_ab[j] = work[_W_AB], work[_W_AB + 1]
    vert_ab[o0], vert_ab[o1] = work[_W_AB + 2], work[_W_AB + 3]
    vert_av[i], vert_av[j] = work[_W_AV], work[_W_AV + 1]
    vert_av[o0], vert_av[o1] = work[_W_AV + 2], work[_W_AV + 3]
    totals[0] += work[_W_DA]
    totals[1] += work[_W_DV]
    totals[2] += work[_W_DADH]


@jit
def _mc_state(x, faces, edges, edge_faces, face_n, edge_m, vert_m, vert_ab, vert_av, totals):
    """The cached state of the current topology, by the passes of membrane_kernel
    (face area vectors, barycentric areas, A, V; dihedrals; M) plus the Voronoi areas.
    totals[0:2] = (A, V); totals[2] (E_adh) is left to the caller."""
    nv = x.shape[0]
    for v in range(nv):
        vert_m[v] = 0.0
        vert_ab[v] = 0.0
        vert_av[v] = 0.0
    area2 = 0.0
    vol6 = 0.0
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        n = triangle_normal(x, a, b, c)
        nn = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        face_n[f, 0], face_n[f, 1], face_n[f, 2], face_n[f, 3] = n[0], n[1], n[2], nn
        area2 += nn
        vol6 += x[a, 0] * n[0] + x[a, 1] * n[1] + x[a, 2] * n[2]
        third = nn * (1.0 / 6.0)
        vert_ab[a] += third
        vert_ab[b] += third
        vert_ab[c] += third
        va, vb, vc = _voronoi_face(x, a, b, c)
        vert_av[a] += va
        vert_av[b] += vb
        vert_av[c] += vc
    for e in range(edges.shape[0]):
        i, j = edges[e, 0], edges[e, 1]
        f0, f1 = edge_faces[e, 0], edge_faces[e, 1]
        m = _edge_m(x, i, j, face_n[f0, 0], face_n[f0, 1], face_n[f0, 2], face_n[f1, 0], face_n[f1, 1],
                    face_n[f1, 2])
        edge_m[e] = m
        vert_m[i] += m
        vert_m[j] += m
    totals[0] = 0.5 * area2
    totals[1] = vol6 / 6.0


@jit
def _mc_sweep(x, faces, edges, edge_faces, edge_opposite, face_edges, degree, face_n, edge_m, vert_m, vert_ab,
              vert_av, totals, ref_areas, adh, adh_mode, p, min_degree, kT, order, uniforms, apply, flipped, stats,
              energy_changes):
    """Propose the edge slots ``order`` in turn; accept each valid flip with probability
    min(1, exp(-dE / kT)) (uniforms[k] < exp(-dE / kT)) and, if ``apply``, make it at once.

    State: face_n (F, 4) area vectors and norms, edge_m (E,) l theta / 4, vert_m (N,) M,
    vert_ab / vert_av (N,) barycentric / Voronoi areas, totals = (A, V, E_adh), all of the
    current topology (from _mc_state), updated with each flip made. adh_mode and the
    per-vertex adhesion array adh (N, 2): see _ADH_NONE etc.; p the parameter vector.
    stats (int64 (7,)) counts the outcomes by code (_OK: valid, counted whatever the
    Metropolis test says); energy_changes[k] receives dE of proposal k (NaN if refused);
    flipped (uint8 (E,)) marks the slots that flipped. Returns the sum of accepted dE.

    The rules are tested in order of cost; whether o0 and o1 are already joined (a walk
    around o0, the costliest test) only for flips the Metropolis test would accept. dE of
    such a flip is well defined (nothing is written before the flip is made), so the order
    of the tests does not change which flips are made. The loop body is one function on
    purpose: a helper taking the ~20 arrays costs more in reference counting per call
    than the tests it makes.
    """
    work = np.zeros(_W_SIZE)
    total = 0.0
    for k in range(order.shape[0]):
        e = order[k]
        energy_changes[k] = np.nan
        i, j = edges[e, 0], edges[e, 1]
        o0, o1 = edge_opposite[e, 0], edge_opposite[e, 1]
        f0, f1 = edge_faces[e, 0], edge_faces[e, 1]
        if o0 == o1:
            stats[_DUPLICATE] += 1
            continue
        if degree[i] <= min_degree or degree[j] <= min_degree:
            stats[_DEGREE] += 1
            continue
        # the new faces (o0, i, o1) and (o1, j, o0)
        n0 = triangle_normal(x, o0, i, o1)
        n1 = triangle_normal(x, o1, j, o0)
        nn0 = math.sqrt(n0[0] * n0[0] + n0[1] * n0[1] + n0[2] * n0[2])
        nn1 = math.sqrt(n1[0] * n1[0] + n1[1] * n1[1] + n1[2] * n1[2])
        cot_min = p[_COT_MIN]
        if not (_angles_ok(x, o0, i, o1, nn0, cot_min) and _angles_ok(x, o1, j, o0, nn1, cot_min)):
            stats[_ANGLE] += 1
            continue
        r1, r2, r3, r4 = _rim(faces, face_edges, f0, f1, i, j)
        g1 = _other_face(edge_faces, r1, f0)
        g2 = _other_face(edge_faces, r2, f0)
        g3 = _other_face(edge_faces, r3, f1)
        g4 = _other_face(edge_faces, r4, f1)
        cos_fold = p[_COS_FOLD]
        # new diagonal between the new faces; r2, r3 between f0' and g; r1, r4 between f1' and g
        if (_folded(n0[0], n0[1], n0[2], nn0, n1[0], n1[1], n1[2], nn1, cos_fold)
                or _folded(n1[0], n1[1], n1[2], nn1, face_n[g1, 0], face_n[g1, 1], face_n[g1, 2], face_n[g1, 3],
                           cos_fold)
                or _folded(n0[0], n0[1], n0[2], nn0, face_n[g2, 0], face_n[g2, 1], face_n[g2, 2], face_n[g2, 3],
                           cos_fold)
                or _folded(n0[0], n0[1], n0[2], nn0, face_n[g3, 0], face_n[g3, 1], face_n[g3, 2], face_n[g3, 3],
                           cos_fold)
                or _folded(n1[0], n1[1], n1[2], nn1, face_n[g4, 0], face_n[g4, 1], face_n[g4, 2], face_n[g4, 3],
                           cos_fold)):
            stats[_FOLD] += 1
            continue
        work[_W_N0], work[_W_N0 + 1], work[_W_N0 + 2], work[_W_N0 + 3] = n0[0], n0[1], n0[2], nn0
        work[_W_N1], work[_W_N1 + 1], work[_W_N1 + 2], work[_W_N1 + 3] = n1[0], n1[1], n1[2], nn1

        # bending: l theta / 4 of the five edges whose face pairs change. In f1' = (o1, j, o0)
        # the new diagonal runs o0 -> o1, r1 runs j -> o0 and r4 o1 -> j; in f0' = (o0, i, o1)
        # r2 runs o0 -> i and r3 i -> o1.
        m_d = _edge_m(x, o0, o1, n1[0], n1[1], n1[2], n0[0], n0[1], n0[2])
        m_1 = _edge_m(x, j, o0, n1[0], n1[1], n1[2], face_n[g1, 0], face_n[g1, 1], face_n[g1, 2])
        m_2 = _edge_m(x, o0, i, n0[0], n0[1], n0[2], face_n[g2, 0], face_n[g2, 1], face_n[g2, 2])
        m_3 = _edge_m(x, i, o1, n0[0], n0[1], n0[2], face_n[g3, 0], face_n[g3, 1], face_n[g3, 2])
        m_4 = _edge_m(x, o1, j, n1[0], n1[1], n1[2], face_n[g4, 0], face_n[g4, 1], face_n[g4, 2])
        work[_W_EM], work[_W_EM + 1], work[_W_EM + 2], work[_W_EM + 3], work[_W_EM + 4] = m_d, m_1, m_2, m_3, m_4
        mi = vert_m[i] - edge_m[e] - edge_m[r2] - edge_m[r3] + m_2 + m_3
        mj = vert_m[j] - edge_m[e] - edge_m[r1] - edge_m[r4] + m_1 + m_4
        mo0 = vert_m[o0] - edge_m[r1] - edge_m[r2] + m_1 + m_2 + m_d
        mo1 = vert_m[o1] - edge_m[r3] - edge_m[r4] + m_3 + m_4 + m_d
        work[_W_M], work[_W_M + 1], work[_W_M + 2], work[_W_M + 3] = mi, mj, mo0, mo1
        # barycentric areas: A_f / 3 = |N_f| / 6 per corner
        t0 = face_n[f0, 3] * (1.0 / 6.0)
        t1 = face_n[f1, 3] * (1.0 / 6.0)
        s0 = nn0 * (1.0 / 6.0)
        s1 = nn1 * (1.0 / 6.0)
        ai = vert_ab[i] - t0 - t1 + s0
        aj = vert_ab[j] - t0 - t1 + s1
        ao0 = vert_ab[o0] - t0 + s0 + s1
        ao1 = vert_ab[o1] - t1 + s0 + s1
        work[_W_AB], work[_W_AB + 1], work[_W_AB + 2], work[_W_AB + 3] = ai, aj, ao0, ao1
        dE = 0.0
        kappa_b = p[_KAPPA_B]
        if kappa_b != 0.0:
            H0 = p[_H0]
            db = (vertex_bending(mi, ai, H0) - vertex_bending(vert_m[i], vert_ab[i], H0)
                  + vertex_bending(mj, aj, H0) - vertex_bending(vert_m[j], vert_ab[j], H0)
                  + vertex_bending(mo0, ao0, H0) - vertex_bending(vert_m[o0], vert_ab[o0], H0)
                  + vertex_bending(mo1, ao1, H0) - vertex_bending(vert_m[o1], vert_ab[o1], H0))
            dE += 2.0 * kappa_b * db

        # global area and volume: exact new totals
        d_area = 0.5 * ((nn0 + nn1) - (face_n[f0, 3] + face_n[f1, 3]))
        # the new faces minus the old close the tetrahedron (o0, i, o1, j); with the origin at
        # x_i only the new face (o1, j, o0) does not contain it
        yjx, yjy, yjz = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
        y0x, y0y, y0z = x[o0, 0] - x[i, 0], x[o0, 1] - x[i, 1], x[o0, 2] - x[i, 2]
        y1x, y1y, y1z = x[o1, 0] - x[i, 0], x[o1, 1] - x[i, 1], x[o1, 2] - x[i, 2]
        d_vol = (y1x * (yjy * y0z - yjz * y0y) + y1y * (yjz * y0x - yjx * y0z)
                 + y1z * (yjx * y0y - yjy * y0x)) / 6.0
        work[_W_DA] = d_area
        work[_W_DV] = d_vol
        dE += constraint_penalty_change(totals[0], d_area, p[_KAPPA_A], p[_AREA_T])
        dE += constraint_penalty_change(totals[1], d_vol, p[_KAPPA_V], p[_VOLUME_T])

        # Voronoi areas of the four corners: old faces (i, j, o0), (j, i, o1) out, new in
        a_i0, a_j0, a_o0 = _voronoi_face(x, i, j, o0)
        b_j1, b_i1, b_o1 = _voronoi_face(x, j, i, o1)
        c_o0, c_i, c_o1 = _voronoi_face(x, o0, i, o1)
        d_o1, d_j, d_o0 = _voronoi_face(x, o1, j, o0)
        dvi = c_i - a_i0 - b_i1
        dvj = d_j - a_j0 - b_j1
        dvo0 = c_o0 + d_o0 - a_o0
        dvo1 = c_o1 + d_o1 - b_o1
        work[_W_AV] = vert_av[i] + dvi
        work[_W_AV + 1] = vert_av[j] + dvj
        work[_W_AV + 2] = vert_av[o0] + dvo0
        work[_W_AV + 3] = vert_av[o1] + dvo1
        k_loc = p[_K_LOC]
        if k_loc != 0.0:
            dl = (dvi * (2.0 * vert_av[i] + dvi - 2.0 * ref_areas[i]) / ref_areas[i]
                  + dvj * (2.0 * vert_av[j] + dvj - 2.0 * ref_areas[j]) / ref_areas[j]
                  + dvo0 * (2.0 * vert_av[o0] + dvo0 - 2.0 * ref_areas[o0]) / ref_areas[o0]
                  + dvo1 * (2.0 * vert_av[o1] + dvo1 - 2.0 * ref_areas[o1]) / ref_areas[o1])
            dE += k_loc * dl

        k_t = p[_K_TETHER]
        if k_t != 0.0:
            dE += (tether_potential(_length(x, o0, o1), k_t, p[_L_MIN], p[_L_MAX])[0]
                   - tether_potential(_length(x, i, j), k_t, p[_L_MIN], p[_L_MAX])[0])

        d_adh = 0.0
        if adh_mode == _ADH_VORONOI:
            d_adh = adh[i, 0] * dvi + adh[j, 0] * dvj + adh[o0, 0] * dvo0 + adh[o1, 0] * dvo1
        elif adh_mode == _ADH_BARYCENTRIC:
            d_adh = (adh[i, 0] * (ai - vert_ab[i]) + adh[j, 0] * (aj - vert_ab[j])
                     + adh[o0, 0] * (ao0 - vert_ab[o0]) + adh[o1, 0] * (ao1 - vert_ab[o1]))
        elif adh_mode == _ADH_MIDPOINTS:
            # the vertex terms stay; edge (i, j)'s midpoint term goes, (o0, o1)'s comes
            d_adh = (_midpoint_term(adh[o0, 0], adh[o1, 0], adh[o0, 1], adh[o1, 1], p[_ADH_U], p[_ADH_RHO],
                                    p[_ADH_RS], p[_ADH_RC])
                     - _midpoint_term(adh[i, 0], adh[j, 0], adh[i, 1], adh[j, 1], p[_ADH_U], p[_ADH_RHO],
                                      p[_ADH_RS], p[_ADH_RC]))
        work[_W_DADH] = d_adh
        if adh_mode != 0:
            dE += d_adh
            umb_k = p[_UMB_K]
            if umb_k != 0.0:
                chi = totals[2] * p[_CHI_PER_E]
                d_chi = d_adh * p[_CHI_PER_E]
                dE += 0.5 * umb_k * d_chi * (2.0 * (chi - p[_UMB_CHI0]) + d_chi)
        energy_changes[k] = dE
        stats[_OK] += 1
        # dE <= 0 always accepts; a NaN dE never does
        if not (dE <= 0.0 or uniforms[k] < math.exp(-dE / kT)):
            stats[_ENERGY] += 1
            continue
        if _is_duplicate(faces, edges, edge_faces, edge_opposite, face_edges, e):
            stats[_DUPLICATE] += 1
            energy_changes[k] = np.nan
            continue
        if not apply:
            continue
        _apply_flip(faces, edges, edge_faces, edge_opposite, face_edges, degree, face_n, edge_m, vert_m,
                    vert_ab, vert_av, totals, e, work)
        flipped[e] = 1
        stats[_ACCEPTED] += 1
        total += dE
    return total



# ----------------------------------------------------------------------------- public


def _params(membrane, min_angle_deg, max_fold_deg, umbrella_k, umbrella_chi0, chi_per_energy,
            potential=(1.0, 1.0, 0.0, 1.0)) -> np.ndarray:
    if not 0.0 <= min_angle_deg < 60.0:
        raise ValueError(f"min_angle_deg must be in [0, 60), got {min_angle_deg}")
    if not 0.0 < max_fold_deg <= 180.0:
        raise ValueError(f"max_fold_deg must be in (0, 180], got {max_fold_deg}")
    p = np.zeros(_N_PARAMS)
    m = membrane
    p[_KAPPA_B], p[_H0] = m.kappa_b, m.H0
    p[_KAPPA_A], p[_AREA_T] = m.kappa_a, m.area_target
    p[_KAPPA_V], p[_VOLUME_T] = m.kappa_v, m.volume_target
    p[_K_LOC] = m.k_local_area
    p[_K_TETHER], p[_L_MIN], p[_L_MAX] = m.k_tether, m.tether_min, m.tether_max
    p[_COT_MIN] = np.inf if min_angle_deg == 0.0 else 1.0 / math.tan(math.radians(min_angle_deg))
    # disabled outright at 180: a rounded cos(pi) could still refuse a fold
    p[_COS_FOLD] = -2.0 if max_fold_deg >= 180.0 else math.cos(math.radians(max_fold_deg))
    p[_UMB_K], p[_UMB_CHI0], p[_CHI_PER_E] = umbrella_k, umbrella_chi0, chi_per_energy
    p[_ADH_U], p[_ADH_RHO], p[_ADH_RS], p[_ADH_RC] = potential
    if not np.all(np.isfinite(p[[_KAPPA_B, _H0, _KAPPA_A, _AREA_T, _KAPPA_V, _VOLUME_T, _K_LOC, _K_TETHER,
                                 _L_MIN, _L_MAX, _UMB_K, _UMB_CHI0, _CHI_PER_E, _ADH_U, _ADH_RHO, _ADH_RS,
                                 _ADH_RC]])):
        raise ValueError("membrane moduli, targets and umbrella parameters must be finite")
    return p


def _adhesion_args(n_vertices, adhesion_weight, adhesion_area, adhesion_midpoints):
    """(adh (N, 2), mode, potential) for the kernel from the public adhesion arguments."""
    if adhesion_area not in ADHESION_AREAS:
        raise ValueError(f"adhesion_area must be one of {ADHESION_AREAS}, got {adhesion_area!r}")
    none = (np.zeros((0, 2)), _ADH_NONE, (1.0, 1.0, 0.0, 1.0))
    if adhesion_area == "reference":
        if adhesion_midpoints is None:
            return none
        distance, areas, U, rho, r_s, r_c = adhesion_midpoints
        adh = np.empty((n_vertices, 2))
        adh[:, 0] = np.asarray(distance, dtype=np.float64).reshape(-1)  # +inf off contact
        adh[:, 1] = np.asarray(areas, dtype=np.float64).reshape(-1)
        if np.isnan(adh).any() or not np.all(np.isfinite(adh[:, 1])):
            raise ValueError("adhesion_midpoints: distances must not be NaN, areas must be finite")
        return adh, _ADH_MIDPOINTS, (float(U), float(rho), float(r_s), float(r_c))
    if adhesion_weight is None:
        return none
    w = np.asarray(adhesion_weight, dtype=np.float64)
    if w.shape != (n_vertices,) or not np.all(np.isfinite(w)):
        raise ValueError(f"adhesion_weight must be a finite array of shape ({n_vertices},)")
    adh = np.zeros((n_vertices, 2))
    adh[:, 0] = w
    return adh, (_ADH_VORONOI if adhesion_area == "voronoi" else _ADH_BARYCENTRIC), none[2]


def _check(vertices, topology, min_degree):
    if not isinstance(topology, Topology):
        raise TypeError("topology must be a vwsim.geometry.topology.Topology")
    x = np.ascontiguousarray(vertices, dtype=np.float64)
    if x.shape != (topology.n_vertices, 3) or not np.all(np.isfinite(x)):
        raise ValueError(f"vertices must be finite with shape ({topology.n_vertices}, 3), got {x.shape}")
    if min_degree < 3:
        raise ValueError(f"min_degree must be >= 3 (degree 2 is not manifold), got {min_degree}")
    return x


class _State:
    """Copies of the topology arrays and the cached state of one call (see _mc_sweep)."""

    def __init__(self, x, topology, membrane, adhesion_energy):
        nv = len(x)
        self.x = x
        self.faces = topology.faces.copy()
        self.edges = topology.edges.copy()
        self.edge_faces = topology.edge_faces.copy()
        self.edge_opposite = topology.edge_opposite.copy()
        self.face_edges = topology.face_edges.copy()
        self.degree = np.diff(topology.vn_ptr)
        self.face_n = np.empty((topology.n_faces, 4))
        self.edge_m = np.empty(topology.n_edges)
        self.vert_m, self.vert_ab, self.vert_av = np.empty(nv), np.empty(nv), np.empty(nv)
        self.totals = np.zeros(3)
        _mc_state(x, self.faces, self.edges, self.edge_faces, self.face_n, self.edge_m, self.vert_m,
                  self.vert_ab, self.vert_av, self.totals)
        self.totals[2] = float(adhesion_energy)
        self.ref = np.ascontiguousarray(membrane.reference_areas, dtype=np.float64)
        if self.ref.shape != (nv,) or not np.all(self.ref > 0.0):
            raise ValueError(f"membrane.reference_areas must be positive with shape ({nv},)")
        self.flipped = np.zeros(topology.n_edges, dtype=np.uint8)
        self.stats = np.zeros(7, dtype=np.int64)

    def sweep(self, adh, mode, p, min_degree, kT, order, uniforms, apply):
        self.energy_changes = np.empty(len(order))
        return _mc_sweep(self.x, self.faces, self.edges, self.edge_faces, self.edge_opposite, self.face_edges,
                         self.degree, self.face_n, self.edge_m, self.vert_m, self.vert_ab, self.vert_av,
                         self.totals, self.ref, adh, mode, p, int(min_degree), float(kT), order, uniforms, apply,
                         self.flipped, self.stats, self.energy_changes)


def mc_flip_topology(vertices: np.ndarray, topology: Topology, membrane, kT: float, rng: np.random.Generator, *,
                     fraction: float = 1.0, min_degree: int = DEFAULT_MIN_DEGREE,
                     min_angle_deg: float = DEFAULT_MIN_ANGLE_DEG, max_fold_deg: float = DEFAULT_MAX_FOLD_DEG,
                     adhesion_weight: np.ndarray | None = None, adhesion_area: str = "voronoi",
                     adhesion_midpoints: tuple | None = None, adhesion_energy: float = 0.0,
                     umbrella_k: float = 0.0, umbrella_chi0: float = 0.0,
                     chi_per_energy: float = 0.0) -> tuple[Topology, MCFlipStats]:
    """One Metropolis flip pass at temperature kT > 0; return (topology, stats).

    ``membrane``: the vwsim.physics.membrane.MembraneModel whose energy the run logs (its
    moduli, targets, reference areas and tether bounds are read). ``rng``: the run's seeded
    numpy Generator; a call draws ``rng.permutation(E)`` and ``rng.random(n)``,
    n = round(fraction * E) the number of slots proposed (fraction in (0, 1]). Guard rules:
    ``min_degree``, ``min_angle_deg``, ``max_fold_deg`` (module docstring).

    Adhesion (optional; :func:`adhesion_flip_terms` builds these from an AdhesionModel):
    ``adhesion_area`` the vertex area the adhesion energy weights. "voronoi" or
    "barycentric": ``adhesion_weight`` (N,) = W(d_i) for the vertices in contact, 0
    elsewhere, and E_adh changes by sum_i W(d_i) dA_i. "reference" (fixed areas a_i, which
    flips do not change): no change, unless ``adhesion_midpoints`` = (d (N,) with +inf off
    contact, a (N,), U, rho, r_switch, r_cut) gives the edge-midpoint quadrature, whose
    per-edge terms (a_i + a_j)/12 V((d_i + d_j)/2) S(d_i) S(d_j) follow the edges.
    ``adhesion_energy`` the current E_adh and ``umbrella_k``, ``umbrella_chi0``,
    ``chi_per_energy`` = 1 / (-U A_p) the umbrella bias on chi = E_adh chi_per_energy
    (k = 0: none).

    ``topology`` must come from build_topology (sorted edges) and is not modified; the
    result equals build_topology of the new faces, or is ``topology`` itself when no flip
    was accepted. Face indices are kept.
    """
    x = _check(vertices, topology, min_degree)
    kT = float(kT)
    if not (kT > 0.0 and math.isfinite(kT)):
        raise ValueError(f"kT must be a positive finite number, got {kT}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    adh, mode, potential = _adhesion_args(len(x), adhesion_weight, adhesion_area, adhesion_midpoints)
    p = _params(membrane, min_angle_deg, max_fold_deg, umbrella_k, umbrella_chi0, chi_per_energy, potential)
    n_edges = topology.n_edges
    n = n_edges if fraction == 1.0 else max(1, int(round(fraction * n_edges)))
    order = rng.permutation(n_edges)[:n].astype(np.int64)
    uniforms = rng.random(n)
    state = _State(x, topology, membrane, adhesion_energy)
    energy_change = state.sweep(adh, mode, p, min_degree, kT, order, uniforms, True)
    stats = state.stats
    result = MCFlipStats(n_proposed=n, n_accepted=int(stats[_ACCEPTED]),
                         refused_duplicate=int(stats[_DUPLICATE]), refused_degree=int(stats[_DEGREE]),
                         refused_angle=int(stats[_ANGLE]), refused_fold=int(stats[_FOLD]),
                         rejected_energy=int(stats[_ENERGY]), energy_change=float(energy_change))
    if result.n_accepted == 0:
        return topology, result
    (edges, edge_faces, edge_opposite, face_edges,
     vf_ptr, vf_idx, vn_ptr, vn_idx) = canonical_topology(state.faces, state.edges, state.edge_faces,
                                                          state.edge_opposite, state.face_edges, state.flipped,
                                                          len(x))
    new = Topology(faces=state.faces, edges=edges, edge_faces=edge_faces, edge_opposite=edge_opposite,
                   face_edges=face_edges, vf_ptr=vf_ptr, vf_idx=vf_idx, vn_ptr=vn_ptr, vn_idx=vn_idx)
    return new, result


FLIP_OUTCOMES = {_OK: "ok", _DUPLICATE: "duplicate", _DEGREE: "degree", _ANGLE: "angle", _FOLD: "fold"}


def flip_energy_change(vertices: np.ndarray, topology: Topology, membrane, edge: int, *,
                       min_degree: int = DEFAULT_MIN_DEGREE, min_angle_deg: float = DEFAULT_MIN_ANGLE_DEG,
                       max_fold_deg: float = DEFAULT_MAX_FOLD_DEG, adhesion_weight: np.ndarray | None = None,
                       adhesion_area: str = "voronoi", adhesion_midpoints: tuple | None = None,
                       adhesion_energy: float = 0.0, umbrella_k: float = 0.0, umbrella_chi0: float = 0.0,
                       chi_per_energy: float = 0.0) -> tuple[str, float]:
    """(outcome, dE) of flipping ``topology.edges[edge]``, by the kernel the MC pass uses.

    outcome is "ok" (dE the exact change of the potential energy) or the guard rule that
    refuses the flip ("duplicate", "degree", "angle", "fold"; dE = nan). Same options as
    :func:`mc_flip_topology`. Builds the cached state from scratch (O(N)): for tests and
    diagnostics, not for loops.
    """
    x = _check(vertices, topology, min_degree)
    if not 0 <= edge < topology.n_edges:
        raise IndexError(f"edge {edge} out of range 0..{topology.n_edges - 1}")
    adh, mode, potential = _adhesion_args(len(x), adhesion_weight, adhesion_area, adhesion_midpoints)
    p = _params(membrane, min_angle_deg, max_fold_deg, umbrella_k, umbrella_chi0, chi_per_energy, potential)
    t = topology
    if _is_duplicate(t.faces, t.edges, t.edge_faces, t.edge_opposite, t.face_edges, int(edge)):
        return "duplicate", math.nan
    state = _State(x, topology, membrane, adhesion_energy)
    # one proposal, never made (apply False; the uniform 2 rejects any dE > 0)
    state.sweep(adh, mode, p, min_degree, 1.0, np.array([edge], dtype=np.int64), np.array([2.0]), False)
    code = int(np.nonzero(state.stats[:_ENERGY])[0][0])
    return FLIP_OUTCOMES[code], (float(state.energy_changes[0]) if code == _OK else math.nan)


def adhesion_flip_terms(adhesion, vertices: np.ndarray, topology: Topology, centre, quaternion) -> dict:
    """The adhesion keyword arguments of :func:`mc_flip_topology` at the current positions.

    ``adhesion``: a vwsim.physics.adhesion.AdhesionModel or None. Its ``area`` attribute
    (missing: "voronoi", the model's default) says which vertex area E_adh weights and its
    ``quadrature`` (missing: "vertices") where it is evaluated. With fixed areas
    ("reference") at the vertices only, flips leave E_adh unchanged and {} is returned (also
    without a model). Otherwise one adhesion pass (into scratch arrays) gives the distances
    d_i and E_adh at these positions: the weights W(d_i) (0 beyond the cutoff) for mesh
    areas, or the distances and fixed areas for the edge-midpoint quadrature.
    """
    if adhesion is None:
        return {}
    area = getattr(adhesion, "area", "voronoi")
    midpoints = getattr(adhesion, "quadrature", "vertices") == "edge_midpoints"
    if area == "reference" and not midpoints:
        return {}
    from vwsim.physics.adhesion_potential import adhesion_potential

    x = np.ascontiguousarray(vertices, dtype=np.float64)
    dist = np.empty(len(x))
    t = topology
    extra = {"edges": t.edges} if midpoints else {}
    res = adhesion.energy_forces(x, t.faces, centre, quaternion, np.zeros_like(x), dist, np.empty_like(x),
                                 vertex_faces=(t.vf_ptr, t.vf_idx), **extra)
    # the flips change the bonds' energy only (vertex_to_vertex's surface wall weighs each
    # vertex by a fixed area), and chi is that energy's
    out = {"adhesion_area": area, "adhesion_energy": float(res.energy - res.energy_wall)}
    if area == "reference":
        out["adhesion_midpoints"] = (dist, adhesion.fixed_area, adhesion.U, adhesion.rho, adhesion.r_switch,
                                     adhesion.cutoff)
    else:
        out["adhesion_weight"] = adhesion_potential(dist, adhesion.U, adhesion.rho, adhesion.r_switch,
                                                    adhesion.cutoff)[0]
    if adhesion.umbrella_k > 0.0:
        out.update(umbrella_k=adhesion.umbrella_k, umbrella_chi0=adhesion.umbrella_chi0,
                   chi_per_energy=-1.0 / (adhesion.U * adhesion.particle_area))
    return out
