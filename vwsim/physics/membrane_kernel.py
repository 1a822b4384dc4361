"""The fused membrane kernel: every membrane term's energy and exact force in five passes.

E = E_bend + E_a + E_v + E_loc + E_tether, each term's formula in its own module
(vwsim.physics.bending, .area, .volume, .local_area with the Voronoi vertex area,
.tethers). They share their geometry: the face area vectors feed bending, area, volume
and the Voronoi areas; the cotangents of the bending force pass are the local-area
kernel's; the edge lengths of the dihedral pass are the tethers'. So the run evaluates
them together, passing over the mesh once per stage instead of once per term:

1. faces: area vectors N_f, A and V, barycentric and Voronoi vertex areas;
2. edges: dihedral angles theta_e, integrated curvature M_i, tether walls;
3. vertices: H_i, E_bend, E_loc and the per-vertex weights of the force pass;
4. faces: every force, as alpha N + beta e0 + gamma e1 per corner;
5. vertices: chunk 1's forces added to chunk 0's.

Two cores. Each pass is cut into ``CHUNKS`` = 2 fixed halves (of the faces, edges or
vertices) run as a ``prange``: chunk 0 scatters into the output arrays, chunk 1 into its
own copies, which pass 3 and pass 5 add in. The split does not depend on the number of
threads, so one thread and two give the same bits, and a resumed run on another machine
continues the same trajectory. The halves of the faces are far apart on the mesh in
index order only roughly, which costs nothing: chunk 1's copies are whole arrays.

SIMD. Passes 1, 2 and 4 run over blocks of ``BLOCK`` elements in three loops each: gather
what the block reads through its indices into a block buffer, compute on the buffer only
(a loop LLVM vectorises, four doubles to an AVX2 register), scatter the results. One-thread
pass times at 10,242 vertices: docs/performance_notes.md.
"""
import math
from dataclasses import dataclass, fields

import numpy as np

from vwsim._numba import jit as strict_jit
from vwsim._numba import jit_kernel as jit, jit_kernel_parallel as jit_parallel, prange
from vwsim.errors import MeshError
from vwsim.geometry.topology import Topology, build_topology
from vwsim.physics.area import as_forces, as_positions, constraint_penalty
from vwsim.physics.bending import HALF_ANGLE_T_MAX, atan2_fast, atan_small, vertex_bending
from vwsim.physics.local_area import quarter_cotangents, voronoi_corner_areas
from vwsim.physics.tethers import tether_potential, tether_stretch

CHUNKS = 2
"""Fixed number of chunks of each pass (see the module docstring)."""

N_ENERGIES = 7
"""energies[:] = (E_bend, E_a, E_v, A, V, E_loc, E_tether)."""


@jit
def _zero(a):
    for i in range(a.shape[0]):
        a[i] = 0.0


BLOCK = 64
"""Elements per block of the face, edge and force passes (see below)."""

# The three large passes run block by block: a gather loop copies what BLOCK elements read
# through their vertex, face or edge indices into a chunk's block buffer, row r of it at
# block[r * BLOCK + k]; an arithmetic loop over the block reads and writes only those rows,
# so LLVM vectorises it (four elements per AVX2 instruction: the stride between rows is a
# compile-time constant, so it proves the rows apart without runtime alias checks); a scatter
# loop adds the results into the vertices. Rows of the face pass:
F_UX, F_UY, F_UZ, F_VX, F_VY, F_VZ, F_AX, F_AY, F_AZ = range(9)  # u = x_b - x_a, v = x_c - x_a, x_a
F_NX, F_NY, F_NZ, F_INV, F_THIRD, F_VORA, F_VORB, F_VORC = range(9, 17)  # N, 1/|N|, A/3, Voronoi corners
# of the edge pass:
E_EX, E_EY, E_EZ, E_AX, E_AY, E_AZ, E_AI, E_BX, E_BY, E_BZ, E_BI = range(11)  # x_j - x_i, N_f0, N_f1
E_LEN, E_TL, E_M, E_SIN, E_COS, E_STRETCH = range(11, 17)  # l_e, theta_e / l_e (inf: atan2), l_e theta_e / 4,
# sin and cos, and the tether stretch
# of the force pass:
P_C0, P_C1, P_C2, P_T0, P_T1, P_T2, P_E0X, P_E0Y, P_E0Z, P_E1X, P_E1Y, P_E1Z = range(12)
P_VS, P_W0, P_W1, P_W2, P_NX, P_NY, P_NZ, P_INV = range(12, 20)
P_FA = 20  # rows P_FA..P_FA + 8: the corner forces of a, b, c
BLOCK_ROWS = P_FA + 9
"""Rows of a block buffer (the force pass needs the most)."""


@jit
def _face_block(n, w):
    """Face pass arithmetic on one block; returns its (2 A, 6 V)."""
    area2 = 0.0
    vol6 = 0.0
    for k in range(n):
        ux = w[F_UX * BLOCK + k]  # e2 of the local-area docstring
        uy = w[F_UY * BLOCK + k]
        uz = w[F_UZ * BLOCK + k]
        vx = w[F_VX * BLOCK + k]  # -e1
        vy = w[F_VY * BLOCK + k]
        vz = w[F_VZ * BLOCK + k]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        inv_n = 1.0 / nn
        w[F_NX * BLOCK + k] = nx
        w[F_NY * BLOCK + k] = ny
        w[F_NZ * BLOCK + k] = nz
        w[F_INV * BLOCK + k] = inv_n
        area2 += nn
        # x_a . (x_b x x_c) = x_a . N_f
        vol6 += w[F_AX * BLOCK + k] * nx + w[F_AY * BLOCK + k] * ny + w[F_AZ * BLOCK + k] * nz
        w[F_THIRD * BLOCK + k] = nn * (1.0 / 6.0)  # A_f / 3
        # Voronoi corner areas (vwsim.physics.local_area) from the squared lengths of the
        # edges opposite a, b, c: |v - u|^2, |v|^2, |u|^2
        uu = ux * ux + uy * uy + uz * uz
        vv = vx * vx + vy * vy + vz * vz
        l0 = uu + vv - 2.0 * (ux * vx + uy * vy + uz * vz)
        va, vb, vc = voronoi_corner_areas(l0, vv, uu, *quarter_cotangents(l0, vv, uu, inv_n))
        w[F_VORA * BLOCK + k] = va
        w[F_VORB * BLOCK + k] = vb
        w[F_VORC * BLOCK + k] = vc
    return area2, vol6


@jit
def face_pass(x, faces, lo, hi, face_normal, bary, voronoi, sums, w):
    """Faces lo..hi: N_f into face_normal (1 / |N_f| in column 3, |N_f| = 2 A_f); A_f / 3 into ``bary``
    and the Voronoi corner areas into ``voronoi`` (scattered, +=); sums[0:2] = (2 A, 6 V)
    of the range. ``w``: a block buffer (BLOCK_ROWS * BLOCK,)."""
    area2 = 0.0
    vol6 = 0.0
    for start in range(lo, hi, BLOCK):
        n = min(BLOCK, hi - start)
        for k in range(n):
            f = start + k
            a = np.uint64(faces[f, 0])
            b = np.uint64(faces[f, 1])
            c = np.uint64(faces[f, 2])
            xa = x[a, 0]
            ya = x[a, 1]
            za = x[a, 2]
            w[F_UX * BLOCK + k] = x[b, 0] - xa
            w[F_UY * BLOCK + k] = x[b, 1] - ya
            w[F_UZ * BLOCK + k] = x[b, 2] - za
            w[F_VX * BLOCK + k] = x[c, 0] - xa
            w[F_VY * BLOCK + k] = x[c, 1] - ya
            w[F_VZ * BLOCK + k] = x[c, 2] - za
            w[F_AX * BLOCK + k] = xa
            w[F_AY * BLOCK + k] = ya
            w[F_AZ * BLOCK + k] = za
        a2, v6 = _face_block(n, w)
        area2 += a2
        vol6 += v6
        for k in range(n):
            f = start + k
            face_normal[f, 0] = w[F_NX * BLOCK + k]
            face_normal[f, 1] = w[F_NY * BLOCK + k]
            face_normal[f, 2] = w[F_NZ * BLOCK + k]
            face_normal[f, 3] = w[F_INV * BLOCK + k]
            a = np.uint64(faces[f, 0])
            b = np.uint64(faces[f, 1])
            c = np.uint64(faces[f, 2])
            third = w[F_THIRD * BLOCK + k]
            bary[a] += third
            bary[b] += third
            bary[c] += third
            voronoi[a] += w[F_VORA * BLOCK + k]
            voronoi[b] += w[F_VORB * BLOCK + k]
            voronoi[c] += w[F_VORC * BLOCK + k]
    sums[0] = area2
    sums[1] = vol6


@strict_jit
def _tether_walls(x, edges, start, n, w, k_tether, l_min, l_max, forces):
    """The block's edges outside the tether walls: their force into ``forces`` (+=); returns
    their energy.

    Strict IEEE arithmetic (no reassociation): a sparse, branchy loop, which reassociation
    only slowed (as one loop over all edges, 0.2 ms against 0.04 at 10,242 vertices)."""
    e_tether = 0.0
    for k in range(n):
        if w[E_STRETCH * BLOCK + k] == 0.0:
            continue
        le = w[E_LEN * BLOCK + k]
        v, dv = tether_potential(le, k_tether, l_min, l_max)
        e_tether += v
        if le == 0.0:
            continue
        i = np.uint64(edges[start + k, 0])
        j = np.uint64(edges[start + k, 1])
        # F_i = -V'(l) (x_i - x_j) / l
        scale = dv / le
        for d in range(3):
            g = scale * (x[j, d] - x[i, d])
            forces[i, d] += g
            forces[j, d] -= g
    return e_tether


@jit
def _edge_block(n, w, l_min, l_max):
    """Edge pass arithmetic on one block; returns how many edges need atan2 (E_TL = inf) and
    how many lie outside the tether walls (E_STRETCH != 0)."""
    n_wide = 0
    n_stretched = 0
    for k in range(n):
        ex = w[E_EX * BLOCK + k]
        ey = w[E_EY * BLOCK + k]
        ez = w[E_EZ * BLOCK + k]
        ax = w[E_AX * BLOCK + k]
        ay = w[E_AY * BLOCK + k]
        az = w[E_AZ * BLOCK + k]
        bx = w[E_BX * BLOCK + k]
        by = w[E_BY * BLOCK + k]
        bz = w[E_BZ * BLOCK + k]
        le = math.sqrt(ex * ex + ey * ey + ez * ez)
        q = w[E_AI * BLOCK + k] * w[E_BI * BLOCK + k]
        # f0 runs i -> j, so sin(theta) > 0 where the surface is convex
        sin_l = ((ay * bz - az * by) * ex + (az * bx - ax * bz) * ey + (ax * by - ay * bx) * ez) * q
        cos_t = (ax * bx + ay * by + az * bz) * q
        one_cos = 1.0 + cos_t
        r = 1.0 / (le * one_cos)  # inf for theta = pi or l_e = 0: t is then inf or nan
        t = sin_l * r
        small = abs(t) <= HALF_ANGLE_T_MAX  # false for nan
        theta = 2.0 * atan_small(t if small else 0.0)
        w[E_LEN * BLOCK + k] = le
        w[E_TL * BLOCK + k] = theta * (one_cos * r) if small else math.inf
        w[E_M * BLOCK + k] = 0.25 * le * theta
        w[E_SIN * BLOCK + k] = sin_l
        w[E_COS * BLOCK + k] = cos_t
        n_wide += 0 if small else 1
        stretch = tether_stretch(le, l_min, l_max)
        w[E_STRETCH * BLOCK + k] = stretch
        n_stretched += 0 if stretch == 0.0 else 1
    return n_wide, n_stretched


@jit
def edge_pass(x, edges, edge_faces, lo, hi, face_normal, edge_theta_over_l, edge_length, curvature,
              k_tether, l_min, l_max, forces, sums, w):
    """Edges lo..hi: theta_e / l_e and l_e; l_e theta_e / 4 into ``curvature`` at both ends
    (+=); the tether walls' force into ``forces`` (+=) and sums[2] = their energy. ``w``: a
    block buffer.

    theta_e = 2 atan(t), t = tan(theta_e / 2) = sin / (1 + cos) of the unit normals' angle;
    one division gives both t and 1 / l_e = (1 + cos) r. |t| <= HALF_ANGLE_T_MAX takes the
    polynomial atan_small, larger angles (and theta_e = pi, degenerate faces) atan2_fast.
    """
    e_tether = 0.0
    for start in range(lo, hi, BLOCK):
        n = min(BLOCK, hi - start)
        for k in range(n):
            e = start + k
            i = np.uint64(edges[e, 0])
            j = np.uint64(edges[e, 1])
            f0 = np.uint64(edge_faces[e, 0])
            f1 = np.uint64(edge_faces[e, 1])
            w[E_EX * BLOCK + k] = x[j, 0] - x[i, 0]
            w[E_EY * BLOCK + k] = x[j, 1] - x[i, 1]
            w[E_EZ * BLOCK + k] = x[j, 2] - x[i, 2]
            w[E_AX * BLOCK + k] = face_normal[f0, 0]
            w[E_AY * BLOCK + k] = face_normal[f0, 1]
            w[E_AZ * BLOCK + k] = face_normal[f0, 2]
            w[E_AI * BLOCK + k] = face_normal[f0, 3]
            w[E_BX * BLOCK + k] = face_normal[f1, 0]
            w[E_BY * BLOCK + k] = face_normal[f1, 1]
            w[E_BZ * BLOCK + k] = face_normal[f1, 2]
            w[E_BI * BLOCK + k] = face_normal[f1, 3]
        n_wide, n_stretched = _edge_block(n, w, l_min, l_max)
        if n_wide:  # rare: angles above 28 degrees, theta = pi, degenerate faces
            for k in range(n):
                if w[E_TL * BLOCK + k] == math.inf:
                    le = w[E_LEN * BLOCK + k]
                    theta = atan2_fast(w[E_SIN * BLOCK + k] / le, w[E_COS * BLOCK + k])
                    w[E_TL * BLOCK + k] = theta / le
                    w[E_M * BLOCK + k] = 0.25 * le * theta
        for k in range(n):
            e = start + k
            edge_theta_over_l[e] = w[E_TL * BLOCK + k]
            edge_length[e] = w[E_LEN * BLOCK + k]
            m = w[E_M * BLOCK + k]
            curvature[np.uint64(edges[e, 0])] += m
            curvature[np.uint64(edges[e, 1])] += m
        if n_stretched and k_tether > 0.0:
            e_tether += _tether_walls(x, edges, start, n, w, k_tether, l_min, l_max, forces)
    sums[2] = e_tether


@jit
def vertex_pass(lo, hi, kappa_b, H0, k_loc, reference_areas, vertex_area, vertex_H, vertex_voronoi,
                chunk_vertex, vertex_work, sums):
    """Vertices lo..hi: add chunk 1's sums into chunk 0's arrays, H_i = M_i / A_i, the force
    pass's per-vertex weights (kappa_b (H_i - H0), kappa_b (H_i^2 - H0^2) / 3, dE_loc/dA_i)
    and sums[3:5] = the range's sum (H_i - H0)^2 A_i and sum (A_i - A_i0)^2 / A_i0."""
    h0sq = H0 * H0
    k2 = 2.0 * k_loc
    bend = 0.0
    loc = 0.0
    for i in range(lo, hi):
        area = vertex_area[i] + chunk_vertex[0, i]
        vor = vertex_voronoi[i] + chunk_vertex[1, i]
        m = vertex_H[i] + chunk_vertex[2, i]
        h = m / area
        vertex_area[i] = area
        vertex_voronoi[i] = vor
        vertex_H[i] = h
        d = h - H0
        bend += vertex_bending(m, area, H0)
        vertex_work[i, 0] = kappa_b * d
        vertex_work[i, 1] = kappa_b * (h * h - h0sq) / 3.0
        strain = (vor - reference_areas[i]) / reference_areas[i]
        loc += (vor - reference_areas[i]) * strain
        vertex_work[i, 2] = k2 * strain
    sums[3] = bend
    sums[4] = loc


@jit
def _force_block(n, w, g_a, gv6):
    """Force pass arithmetic on one block: each corner's gradient into rows P_FA.. (see force_pass)."""
    for k in range(n):
        # c_k = u_{k+1} + u_{k+2} of the edge opposite corner k, and t_k = c_k theta_k /
        # (2 l_k): half that edge's length gradient, the other half from its other face
        c0 = w[P_C0 * BLOCK + k]
        c1 = w[P_C1 * BLOCK + k]
        c2 = w[P_C2 * BLOCK + k]
        t0 = 0.5 * c0 * w[P_T0 * BLOCK + k]
        t1 = 0.5 * c1 * w[P_T1 * BLOCK + k]
        t2 = 0.5 * c2 * w[P_T2 * BLOCK + k]
        e0x = w[P_E0X * BLOCK + k]
        e0y = w[P_E0Y * BLOCK + k]
        e0z = w[P_E0Z * BLOCK + k]
        e1x = w[P_E1X * BLOCK + k]
        e1y = w[P_E1Y * BLOCK + k]
        e1z = w[P_E1Z * BLOCK + k]
        p00 = e0x * e0x + e0y * e0y + e0z * e0z
        p11 = e1x * e1x + e1y * e1y + e1z * e1z
        p01 = e0x * e1x + e0y * e1y + e0z * e1z
        # D_k = |N| cot(angle at corner k)
        da = p11 + p01
        db = p00 + p01
        dc = -p01
        inv_n = w[P_INV * BLOCK + k]
        inv_n2 = inv_n * inv_n
        # dihedral part: N / |N|^2 times D_{k+1} (c_{k+2} - c_k) + D_{k+2} (c_{k+1} - c_k)
        alpha_a = inv_n2 * (db * (c2 - c0) + dc * (c1 - c0)) + gv6
        alpha_b = inv_n2 * (dc * (c0 - c1) + da * (c2 - c1)) + gv6
        # (d_f + dE_a/dA) grad A_f, grad A_f = N x e_k / (2 |N|) at corner k
        wf = (0.5 * g_a - w[P_VS * BLOCK + k]) * inv_n
        # local area: the spring factors h_m of sum_k s_k A_k^Voronoi (local_area docstring),
        # from w_m = s_{m+1} + s_{m+2}, C_m = c_m / 4 and u_m = w_m L_m / (4 |N|)
        w0 = w[P_W0 * BLOCK + k]
        w1 = w[P_W1 * BLOCK + k]
        w2 = w[P_W2 * BLOCK + k]
        q = 0.25 * inv_n
        cq0 = da * q
        cq1 = db * q
        cq2 = dc * q
        u0 = w0 * p00 * q
        u1 = w1 * p11 * q
        u2 = w2 * (p00 + p11 + 2.0 * p01) * q
        qq = 8.0 * (u0 * cq0 + u1 * cq1 + u2 * cq2)
        half = 0.5 * (u0 + u1 + u2)
        s0 = t0 + (w0 - qq) * cq0 + (half - u0)
        s1 = t1 + (w1 - qq) * cq1 + (half - u1)
        s2 = t2 + (w2 - qq) * cq2 + (half - u2)
        beta_a = -wf * p01 + s2
        gamma_a = wf * p00 + s1 + s2
        beta_b = -wf * p11 - s0 - s2
        gamma_b = wf * p01 - s2
        # the in-plane and dihedral parts sum to zero over the corners; the volume part doesn't
        alpha_c = 3.0 * gv6 - alpha_a - alpha_b
        beta_c = -beta_a - beta_b
        gamma_c = -gamma_a - gamma_b
        nx = w[P_NX * BLOCK + k]
        ny = w[P_NY * BLOCK + k]
        nz = w[P_NZ * BLOCK + k]
        w[(P_FA + 0) * BLOCK + k] = alpha_a * nx + beta_a * e0x + gamma_a * e1x
        w[(P_FA + 1) * BLOCK + k] = alpha_a * ny + beta_a * e0y + gamma_a * e1y
        w[(P_FA + 2) * BLOCK + k] = alpha_a * nz + beta_a * e0z + gamma_a * e1z
        w[(P_FA + 3) * BLOCK + k] = alpha_b * nx + beta_b * e0x + gamma_b * e1x
        w[(P_FA + 4) * BLOCK + k] = alpha_b * ny + beta_b * e0y + gamma_b * e1y
        w[(P_FA + 5) * BLOCK + k] = alpha_b * nz + beta_b * e0z + gamma_b * e1z
        w[(P_FA + 6) * BLOCK + k] = alpha_c * nx + beta_c * e0x + gamma_c * e1x
        w[(P_FA + 7) * BLOCK + k] = alpha_c * ny + beta_c * e0y + gamma_c * e1y
        w[(P_FA + 8) * BLOCK + k] = alpha_c * nz + beta_c * e0z + gamma_c * e1z


@jit
def force_pass(x, faces, face_edges, lo, hi, face_normal, edge_theta_over_l, vertex_work, g_a, g_v, forces, w):
    """Faces lo..hi: -grad E into ``forces`` (+=). ``w``: a block buffer.

    Face f = (a, b, c), edge vectors e0 = x_c - x_b, e1 = x_a - x_c (e2 = -e0 - e1),
    N = e0 x e1. The gradient at each corner is alpha N + beta e0 + gamma e1: the in-plane
    vectors N x e_k of grad A_f are expanded with (e0 x e1) x e0 = |e0|^2 e1 - (e0.e1) e0
    and cyclically; an edge m whose length gradient enters with weight T_m (the dihedral's
    l_e term and the Voronoi areas' spring factor h_m, vwsim.physics.local_area) pulls its
    ends together as T_m e_m.
    """
    gv6 = g_v / 6.0  # grad V = 1/6 sum_f N_f at each corner
    for start in range(lo, hi, BLOCK):
        n = min(BLOCK, hi - start)
        for k in range(n):
            f = start + k
            a = np.uint64(faces[f, 0])
            b = np.uint64(faces[f, 1])
            c = np.uint64(faces[f, 2])
            ua = vertex_work[a, 0]
            ub = vertex_work[b, 0]
            uc = vertex_work[c, 0]
            w[P_C0 * BLOCK + k] = ub + uc
            w[P_C1 * BLOCK + k] = uc + ua
            w[P_C2 * BLOCK + k] = ua + ub
            w[P_T0 * BLOCK + k] = edge_theta_over_l[np.uint64(face_edges[f, 0])]
            w[P_T1 * BLOCK + k] = edge_theta_over_l[np.uint64(face_edges[f, 1])]
            w[P_T2 * BLOCK + k] = edge_theta_over_l[np.uint64(face_edges[f, 2])]
            xc = x[c, 0]
            yc = x[c, 1]
            zc = x[c, 2]
            w[P_E0X * BLOCK + k] = xc - x[b, 0]
            w[P_E0Y * BLOCK + k] = yc - x[b, 1]
            w[P_E0Z * BLOCK + k] = zc - x[b, 2]
            w[P_E1X * BLOCK + k] = x[a, 0] - xc
            w[P_E1Y * BLOCK + k] = x[a, 1] - yc
            w[P_E1Z * BLOCK + k] = x[a, 2] - zc
            w[P_VS * BLOCK + k] = vertex_work[a, 1] + vertex_work[b, 1] + vertex_work[c, 1]
            sa = vertex_work[a, 2]
            sb = vertex_work[b, 2]
            sc = vertex_work[c, 2]
            w[P_W0 * BLOCK + k] = sb + sc
            w[P_W1 * BLOCK + k] = sc + sa
            w[P_W2 * BLOCK + k] = sa + sb
            w[P_NX * BLOCK + k] = face_normal[f, 0]
            w[P_NY * BLOCK + k] = face_normal[f, 1]
            w[P_NZ * BLOCK + k] = face_normal[f, 2]
            w[P_INV * BLOCK + k] = face_normal[f, 3]
        _force_block(n, w, g_a, gv6)
        for k in range(n):
            f = start + k
            a = np.uint64(faces[f, 0])
            b = np.uint64(faces[f, 1])
            c = np.uint64(faces[f, 2])
            forces[a, 0] -= w[(P_FA + 0) * BLOCK + k]
            forces[a, 1] -= w[(P_FA + 1) * BLOCK + k]
            forces[a, 2] -= w[(P_FA + 2) * BLOCK + k]
            forces[b, 0] -= w[(P_FA + 3) * BLOCK + k]
            forces[b, 1] -= w[(P_FA + 4) * BLOCK + k]
            forces[b, 2] -= w[(P_FA + 5) * BLOCK + k]
            forces[c, 0] -= w[(P_FA + 6) * BLOCK + k]
            forces[c, 1] -= w[(P_FA + 7) * BLOCK + k]
            forces[c, 2] -= w[(P_FA + 8) * BLOCK + k]


@jit_parallel
def membrane_kernel(x, faces, edges, edge_faces, face_edges,
                     kappa_b, H0, kappa_a, area_target, kappa_v, volume_target,
                     k_loc, reference_areas, k_tether, l_min, l_max, zero_forces,
                     forces, vertex_area, vertex_H, face_normal, edge_theta_over_l, edge_length,
                     vertex_work, vertex_voronoi, chunk_vertex, chunk_forces, chunk_sums, block, energies):
    """Add every membrane term's force into ``forces`` (Nv, 3) (set it to zero first if
    ``zero_forces``); return their total energy.

    Topology arrays as in vwsim.geometry.topology (faces must index vertices in [0, Nv));
    moduli and targets as in the term modules (a zero modulus switches its term off);
    reference_areas (Nv,) > 0 the local-area reference A_i0. The scratch arrays
    (``MembraneScratch``, in this order) are overwritten; on return they hold
    ``vertex_area`` (Nv,) barycentric A_i, ``vertex_H`` (Nv,) mean curvature H_i,
    ``face_normal`` (F, 4) outward area vector N_f with 1 / |N_f| in column 3 (|N_f| = 2 A_f),
    ``edge_theta_over_l`` (E,) theta_e / l_e, ``edge_length`` (E,) l_e, ``vertex_work`` (Nv, 3) kappa_b (H_i - H0),
    kappa_b (H_i^2 - H0^2) / 3 and dE_loc/dA_i, ``vertex_voronoi`` (Nv,) the Voronoi A_i,
    and ``energies`` (7,) = (E_bend, E_a, E_v, A, V, E_loc, E_tether); ``chunk_vertex``
    (3, Nv), ``chunk_forces`` (Nv, 3) and ``chunk_sums`` (2, 8) are chunk 1's accumulators,
    ``block`` (2, BLOCK_ROWS * BLOCK) each chunk's block buffer.
    Nothing is allocated.
    """
    nv = x.shape[0]
    nf = faces.shape[0]
    ne = edges.shape[0]
    for t in prange(CHUNKS):
        if zero_forces:  # by the halves the last pass writes, so each core clears its own lines
            for i in range(0 if t == 0 else nv // 2, nv // 2 if t == 0 else nv):
                forces[i, 0] = 0.0
                forces[i, 1] = 0.0
                forces[i, 2] = 0.0
        if t == 0:
            _zero(vertex_area)
            _zero(vertex_voronoi)
            face_pass(x, faces, 0, nf // 2, face_normal, vertex_area, vertex_voronoi, chunk_sums[0], block[0])
        else:
            _zero(chunk_vertex[0])
            _zero(chunk_vertex[1])
            face_pass(x, faces, nf // 2, nf, face_normal, chunk_vertex[0], chunk_vertex[1], chunk_sums[1],
                      block[1])
    for t in prange(CHUNKS):
        if t == 0:
            _zero(vertex_H)
            edge_pass(x, edges, edge_faces, 0, ne // 2, face_normal, edge_theta_over_l, edge_length, vertex_H,
                      k_tether, l_min, l_max, forces, chunk_sums[0], block[0])
        else:
            _zero(chunk_vertex[2])
            for i in range(nv):
                chunk_forces[i, 0] = 0.0
                chunk_forces[i, 1] = 0.0
                chunk_forces[i, 2] = 0.0
            edge_pass(x, edges, edge_faces, ne // 2, ne, face_normal, edge_theta_over_l, edge_length,
                      chunk_vertex[2], k_tether, l_min, l_max, chunk_forces, chunk_sums[1], block[1])
    for t in prange(CHUNKS):
        lo = 0 if t == 0 else nv // 2
        hi = nv // 2 if t == 0 else nv
        vertex_pass(lo, hi, kappa_b, H0, k_loc, reference_areas, vertex_area, vertex_H, vertex_voronoi,
                    chunk_vertex, vertex_work, chunk_sums[t])

    s0 = chunk_sums[0]
    s1 = chunk_sums[1]
    area = 0.5 * (s0[0] + s1[0])
    volume = (s0[1] + s1[1]) / 6.0
    e_bend = 2.0 * kappa_b * (s0[3] + s1[3])
    e_loc = k_loc * (s0[4] + s1[4])
    e_tether = s0[2] + s1[2]
    e_a, g_a = constraint_penalty(area, kappa_a, area_target)
    e_v, g_v = constraint_penalty(volume, kappa_v, volume_target)
    energies[0] = e_bend
    energies[1] = e_a
    energies[2] = e_v
    energies[3] = area
    energies[4] = volume
    energies[5] = e_loc
    energies[6] = e_tether

    for t in prange(CHUNKS):
        if t == 0:
            force_pass(x, faces, face_edges, 0, nf // 2, face_normal, edge_theta_over_l, vertex_work, g_a, g_v,
                       forces, block[0])
        else:
            force_pass(x, faces, face_edges, nf // 2, nf, face_normal, edge_theta_over_l, vertex_work, g_a, g_v,
                       chunk_forces, block[1])
    for t in prange(CHUNKS):
        lo = 0 if t == 0 else nv // 2
        hi = nv // 2 if t == 0 else nv
        for i in range(lo, hi):
            forces[i, 0] += chunk_forces[i, 0]
            forces[i, 1] += chunk_forces[i, 1]
            forces[i, 2] += chunk_forces[i, 2]
    return e_bend + e_a + e_v + e_loc + e_tether


@dataclass(frozen=True)
class MembraneScratch:
    """Preallocated work arrays of ``membrane_kernel`` for one mesh (see its docstring)."""

    vertex_area: np.ndarray
    vertex_H: np.ndarray
    face_normal: np.ndarray
    edge_theta_over_l: np.ndarray
    edge_length: np.ndarray
    vertex_work: np.ndarray
    vertex_voronoi: np.ndarray
    chunk_vertex: np.ndarray
    chunk_forces: np.ndarray
    chunk_sums: np.ndarray
    block: np.ndarray
    energies: np.ndarray

    @classmethod
    def for_topology(cls, topology: Topology) -> "MembraneScratch":
        nv, nf, ne = topology.n_vertices, topology.n_faces, topology.n_edges
        return cls(np.zeros(nv), np.zeros(nv), np.zeros((nf, 4)), np.zeros(ne), np.zeros(ne),
                   np.zeros((nv, 3)), np.zeros(nv), np.zeros((3, nv)), np.zeros((nv, 3)),
                   np.zeros((CHUNKS, 8)), np.zeros((CHUNKS, BLOCK_ROWS * BLOCK)), np.zeros(N_ENERGIES))

    def arrays(self) -> tuple:
        """The arrays in the order ``membrane_kernel`` takes them."""
        return tuple(getattr(self, f.name) for f in fields(self))


def run_membrane_kernel(vertices, mesh, forces, kappa_b=0.0, H0=0.0, kappa_a=0.0, area_target=1.0,
                         kappa_v=0.0, volume_target=1.0, k_loc=0.0, reference_areas=None, k_tether=0.0,
                         l_min=0.0, l_max=np.inf):
    """Validate, allocate scratch and run ``membrane_kernel``; ``mesh`` is a Topology or faces.

    Returns (energies (7,), forces). Moduli and targets are checked by the public callers;
    ``reference_areas`` None is 1 per vertex (only read when k_loc > 0).
    """
    x = as_positions(vertices)
    if isinstance(mesh, Topology):
        topology = mesh
    else:
        faces = np.asarray(mesh)
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.size == 0:
            raise ValueError(f"faces must have shape (F, 3) with F > 0, got {faces.shape}")
        if faces.min() < 0 or faces.max() >= len(x):
            raise MeshError("faces", f"vertex index out of range 0..{len(x) - 1}")
        topology = build_topology(faces, len(x), source="faces")
    if topology.n_vertices != len(x):
        raise ValueError(f"the mesh has {topology.n_vertices} vertices, positions have {len(x)}")
    forces = as_forces(forces, len(x))
    ref = np.ones(len(x)) if reference_areas is None else np.ascontiguousarray(reference_areas, dtype=np.float64)
    s = MembraneScratch.for_topology(topology)
    membrane_kernel(x, topology.faces, topology.edges, topology.edge_faces, topology.face_edges,
                     kappa_b, H0, kappa_a, area_target, kappa_v, volume_target, k_loc, ref, k_tether, l_min, l_max,
                     False, forces, *s.arrays())
    return s.energies, forces
