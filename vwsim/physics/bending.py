"""Canham-Helfrich bending energy of a closed triangulated membrane, with exact forces.

Energy (units: energy; ``kappa_b`` energy, ``H0`` and ``H`` 1/length, ``A`` length^2)::

    E_bend = sum_i 2 kappa_b (H_i - H0)^2 A_i

the discrete form of ``integral 2 kappa_b (H - H0)^2 dA`` (the Gaussian term is dropped: it
is constant for a closed surface of fixed topology), so any sphere gives 8 pi kappa_b at
H0 = 0 and 8 pi kappa_b (1 - H0 R)^2 otherwise, with H = +1/R on a sphere whose normals
point outwards.

Discretisation (Juelicher dihedral-angle scheme; docs/membrane.md has the accuracy
comparison that chose it)::

    M_i = 1/4 sum_{edges e at i} l_e theta_e     integrated mean curvature at vertex i
    A_i = 1/3 sum_{faces f at i} A_f              barycentric vertex area
    H_i = M_i / A_i

``l_e`` is the edge length and ``theta_e`` the signed dihedral angle between the outward
normals of the edge's two faces, positive where the surface is convex.

Force = -grad E, exact. With c_e = kappa_b (H_i + H_j - 2 H0) for edge e = (i, j) and
d_f = -(2 kappa_b / 3) sum_{k in f} (H_k^2 - H0^2)::

    grad E = sum_e c_e (theta_e grad l_e + l_e grad theta_e) + sum_f d_f grad A_f

l_e grad theta_e is, summed over the edge's two faces f = (u, v, o) (u -> v counter-
clockwise, o opposite, area vector N_f), N_f / |N_f|^2 times (x_o - x_v).(x_u - x_v) at u,
(x_o - x_u).(x_v - x_u) at v and -l_e^2 at o. So every term of grad E is a sum over faces
of combinations of N_f and the face's edge vectors, and the force pass is one loop over
faces (docs/membrane.md derives it).

``_membrane_kernel`` also evaluates the global area and volume penalties
(vwsim.physics.area, vwsim.physics.volume) in the same passes, because the face areas and
area vectors are already at hand; each term is switched off by its modulus being zero.
"""
import math
from dataclasses import dataclass

import numpy as np

from vwsim._numba import jit
from vwsim.errors import MeshError
from vwsim.geometry.topology import Topology, build_topology
from vwsim.physics.area import _area_penalty, _as_forces, _as_positions, _check_scalar
from vwsim.physics.volume import _volume_penalty


# atan2 from Cephes' atan (S. L. Moshier): reduce to z = min/max in [0, 1], take z <= 0.66
# directly or (z - 1)/(z + 1) about pi/4, then a degree-4/5 rational approximation in z^2;
# max relative error 2.4e-16 against math.atan2 (tested). Used instead of math.atan2, whose
# libm call costs about 25 ns here, a third of the whole kernel. The polynomials are
# evaluated by Estrin's scheme (shorter dependency chains than Horner's: 4% off the kernel),
# and it is one small function so that numba inlines it into the edge loop.
_PI_4_LOW = 3.061616997868382943065e-17  # pi/4 - float(pi/4)


@jit
def _atan2(y, x):
    """atan2(y, x) in [-pi, pi], as math.atan2 to round-off (atan2(0, 0) = 0)."""
    ay = abs(y)
    ax = abs(x)
    swap = ay > ax
    if swap:
        z = ax / ay
    elif ax > 0.0:
        z = ay / ax
    else:
        z = 0.0
    if z > 0.66:
        base = 0.25 * math.pi
        low = _PI_4_LOW
        z = (z - 1.0) / (z + 1.0)
    else:
        base = 0.0
        low = 0.0
    zz = z * z
    z4 = zz * zz
    z8 = z4 * z4
    p = ((-1.228866684490136173410e2 * zz - 6.485021904942025371773e1)
         + z4 * (-1.615753718733365076637e1 * zz - 7.500855792314704667340e1)
         + z8 * -8.750608600031904122785e-1)
    q = ((4.853903996359136964868e2 * zz + 1.945506571482613964425e2)
         + z4 * (1.650270098316988542046e2 * zz + 4.328810604912902668951e2)
         + z8 * (zz + 2.485846490142306297962e1))
    t = base + (z * zz * p / q + z + low)
    if swap:
        t = 0.5 * math.pi - t
    if x < 0.0:
        t = math.pi - t
    # copysign, not a branch: the sign of a dihedral on a fluctuating membrane is random
    return math.copysign(t, y)


@jit
def _membrane_kernel(x, faces, edges, edge_faces, face_edges,
                     kappa_b, H0, kappa_a, area_target, kappa_v, volume_target,
                     forces, vertex_area, vertex_H, face_normal, edge_theta_over_l, edge_work,
                     vertex_work, energies):
    """Add the bending, area and volume forces into ``forces`` (Nv, 3); return their energy.

    Topology arrays as in vwsim.geometry.topology; moduli and targets as in the bending,
    area and volume modules (a zero modulus switches its term off). The scratch arrays
    (``MembraneScratch``, in this order) are overwritten; on return they hold
    ``vertex_area`` (Nv,) barycentric A_i, ``vertex_H`` (Nv,) mean curvature H_i,
    ``face_normal`` (F, 4) outward area vector N_f with |N_f| = 2 A_f in column 3,
    ``edge_theta_over_l`` (E,) theta_e / l_e, ``edge_work`` (E, 3) the dihedral's sine and
    cosine times |N0||N1| and l_e, ``vertex_work`` (Nv, 2) kappa_b (H_i - H0) and
    kappa_b (H_i^2 - H0^2) / 3, and ``energies`` (5,) = (E_bend, E_a, E_v, A, V).
    Passes: faces, edges (twice), vertices, then one force pass over faces; nothing is
    allocated.
    """
    nv = x.shape[0]
    nf = faces.shape[0]
    for i in range(nv):
        vertex_area[i] = 0.0
        vertex_H[i] = 0.0  # accumulates M_i first, divided by A_i below

    area2 = 0.0  # 2 A
    vol6 = 0.0  # 6 V
    for f in range(nf):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ux = x[b, 0] - x[a, 0]
        uy = x[b, 1] - x[a, 1]
        uz = x[b, 2] - x[a, 2]
        vx = x[c, 0] - x[a, 0]
        vy = x[c, 1] - x[a, 1]
        vz = x[c, 2] - x[a, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        face_normal[f, 0] = nx
        face_normal[f, 1] = ny
        face_normal[f, 2] = nz
        face_normal[f, 3] = nn
        area2 += nn
        # x_a . (x_b x x_c) = x_a . N_f
        vol6 += x[a, 0] * nx + x[a, 1] * ny + x[a, 2] * nz
        third = nn * (1.0 / 6.0)  # A_f / 3
        vertex_area[a] += third
        vertex_area[b] += third
        vertex_area[c] += third

    # Dihedral angles in two loops: the first gathers (N0 x N1).e/l and N0.N1, the second
    # takes their atan2; kept apart, each loop's dependency chain is short enough for the
    # CPU to overlap iterations (fused, the edge pass was 1.2x slower).
    for e in range(edges.shape[0]):
        i = edges[e, 0]
        j = edges[e, 1]
        f0 = edge_faces[e, 0]
        f1 = edge_faces[e, 1]
        ex = x[j, 0] - x[i, 0]
        ey = x[j, 1] - x[i, 1]
        ez = x[j, 2] - x[i, 2]
        le = math.sqrt(ex * ex + ey * ey + ez * ez)
        inv_l = 1.0 / le
        ax = face_normal[f0, 0]
        ay = face_normal[f0, 1]
        az = face_normal[f0, 2]
        bx = face_normal[f1, 0]
        by = face_normal[f1, 1]
        bz = face_normal[f1, 2]
        # f0 runs i -> j, so sin(theta) > 0 where the surface is convex
        edge_work[e, 0] = ((ay * bz - az * by) * ex + (az * bx - ax * bz) * ey
                           + (ax * by - ay * bx) * ez) * inv_l
        edge_work[e, 1] = ax * bx + ay * by + az * bz
        edge_work[e, 2] = le
        edge_theta_over_l[e] = inv_l
    for e in range(edges.shape[0]):
        # atan2 of sine and cosine: accurate at every angle, unlike acos
        theta = _atan2(edge_work[e, 0], edge_work[e, 1])
        edge_theta_over_l[e] *= theta
        m = 0.25 * edge_work[e, 2] * theta
        vertex_H[edges[e, 0]] += m
        vertex_H[edges[e, 1]] += m

    h0sq = H0 * H0
    e_bend = 0.0
    for i in range(nv):
        h = vertex_H[i] / vertex_area[i]
        vertex_H[i] = h
        d = h - H0
        e_bend += d * d * vertex_area[i]
        # per-vertex factors of the force pass: dE/dM_i / 4 and -dE/dA_i / 6
        vertex_work[i, 0] = kappa_b * d
        vertex_work[i, 1] = kappa_b * (h * h - h0sq) / 3.0
    e_bend *= 2.0 * kappa_b

    area = 0.5 * area2
    volume = vol6 / 6.0
    e_a, g_a = _area_penalty(area, kappa_a, area_target)
    e_v, g_v = _volume_penalty(volume, kappa_v, volume_target)
    energies[0] = e_bend
    energies[1] = e_a
    energies[2] = e_v
    energies[3] = area
    energies[4] = volume

    # Force pass. Face f = (a, b, c), edge vectors e0 = x_c - x_b, e1 = x_a - x_c
    # (e2 = x_b - x_a = -e0 - e1), N = e0 x e1. The gradient at each corner is written as
    # alpha N + beta e0 + gamma e1: the in-plane vectors N x e_k of grad A_f are expanded
    # with (e0 x e1) x e0 = |e0|^2 e1 - (e0.e1) e0 and cyclically.
    gv6 = g_v / 6.0  # grad V = 1/6 sum_f N_f at each corner
    for f in range(nf):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ua = vertex_work[a, 0]
        ub = vertex_work[b, 0]
        uc = vertex_work[c, 0]
        # c_k = u_{k+1} + u_{k+2} of the edge opposite corner k, and t_k = c_k theta_k /
        # (2 l_k): half that edge's length gradient, the other half from its other face
        c0 = ub + uc
        c1 = uc + ua
        c2 = ua + ub
        t0 = 0.5 * c0 * edge_theta_over_l[face_edges[f, 0]]
        t1 = 0.5 * c1 * edge_theta_over_l[face_edges[f, 1]]
        t2 = 0.5 * c2 * edge_theta_over_l[face_edges[f, 2]]
        e0x = x[c, 0] - x[b, 0]
        e0y = x[c, 1] - x[b, 1]
        e0z = x[c, 2] - x[b, 2]
        e1x = x[a, 0] - x[c, 0]
        e1y = x[a, 1] - x[c, 1]
        e1z = x[a, 2] - x[c, 2]
        p00 = e0x * e0x + e0y * e0y + e0z * e0z
        p11 = e1x * e1x + e1y * e1y + e1z * e1z
        p01 = e0x * e1x + e0y * e1y + e0z * e1z
        # D_k = |N| cot(angle at corner k)
        da = p11 + p01
        db = p00 + p01
        dc = -p01
        inv_n = 1.0 / face_normal[f, 3]
        inv_n2 = inv_n * inv_n
        # dihedral part: N / |N|^2 times D_{k+1} (c_{k+2} - c_k) + D_{k+2} (c_{k+1} - c_k)
        alpha_a = inv_n2 * (db * (c2 - c0) + dc * (c1 - c0)) + gv6
        alpha_b = inv_n2 * (dc * (c0 - c1) + da * (c2 - c1)) + gv6
        # (d_f + dE_a/dA) grad A_f, grad A_f = N x e_k / (2 |N|) at corner k
        w = (0.5 * g_a - vertex_work[a, 1] - vertex_work[b, 1] - vertex_work[c, 1]) * inv_n
        beta_a = -w * p01 + t2
        gamma_a = w * p00 + t1 + t2
        beta_b = -w * p11 - t0 - t2
        gamma_b = w * p01 - t2
        # the in-plane and dihedral parts sum to zero over the corners; the volume part doesn't
        alpha_c = 3.0 * gv6 - alpha_a - alpha_b
        beta_c = -beta_a - beta_b
        gamma_c = -gamma_a - gamma_b
        nx = face_normal[f, 0]
        ny = face_normal[f, 1]
        nz = face_normal[f, 2]
        forces[a, 0] -= alpha_a * nx + beta_a * e0x + gamma_a * e1x
        forces[a, 1] -= alpha_a * ny + beta_a * e0y + gamma_a * e1y
        forces[a, 2] -= alpha_a * nz + beta_a * e0z + gamma_a * e1z
        forces[b, 0] -= alpha_b * nx + beta_b * e0x + gamma_b * e1x
        forces[b, 1] -= alpha_b * ny + beta_b * e0y + gamma_b * e1y
        forces[b, 2] -= alpha_b * nz + beta_b * e0z + gamma_b * e1z
        forces[c, 0] -= alpha_c * nx + beta_c * e0x + gamma_c * e1x
        forces[c, 1] -= alpha_c * ny + beta_c * e0y + gamma_c * e1y
        forces[c, 2] -= alpha_c * nz + beta_c * e0z + gamma_c * e1z
    return e_bend + e_a + e_v


@dataclass(frozen=True)
class MembraneScratch:
    """Preallocated work arrays of ``_membrane_kernel`` for one mesh (see its docstring)."""

    vertex_area: np.ndarray
    vertex_H: np.ndarray
    face_normal: np.ndarray
    edge_theta_over_l: np.ndarray
    edge_work: np.ndarray
    vertex_work: np.ndarray
    energies: np.ndarray

    @classmethod
    def for_topology(cls, topology: Topology) -> "MembraneScratch":
        nv, nf, ne = topology.n_vertices, topology.n_faces, topology.n_edges
        return cls(np.zeros(nv), np.zeros(nv), np.zeros((nf, 4)), np.zeros(ne),
                   np.zeros((ne, 3)), np.zeros((nv, 2)), np.zeros(5))


def bending_energy_forces(vertices, topology: Topology, kappa_b: float, H0: float = 0.0,
                          forces=None):
    """Canham-Helfrich bending energy E_bend = sum_i 2 kappa_b (H_i - H0)^2 A_i and its force.

    vertices: (Nv, 3) positions [length]; topology: from ``build_topology`` of the mesh;
    kappa_b: bending modulus [energy], >= 0; H0: spontaneous curvature [1/length], with
    H = +1/R on a sphere. ``forces``: optional (Nv, 3) float64 C-contiguous array the force
    -dE/dx [energy/length] is added into (+=); new zeros if None.

    Returns (energy, forces).
    """
    if not isinstance(topology, Topology):
        raise TypeError("topology must be a vwsim.geometry.topology.Topology")
    kappa_b = _check_scalar("kappa_b", kappa_b, nonnegative=True)
    H0 = _check_scalar("H0", H0)
    energies, forces = _run_membrane_kernel(vertices, topology, forces, kappa_b=kappa_b, H0=H0)
    return float(energies[0]), forces


def _run_membrane_kernel(vertices, mesh, forces, kappa_b=0.0, H0=0.0, kappa_a=0.0,
                         area_target=1.0, kappa_v=0.0, volume_target=1.0):
    """Validate, allocate scratch and run ``_membrane_kernel``; ``mesh`` is a Topology or faces.

    Returns (energies (5,), forces). Moduli and targets are checked by the public callers.
    """
    x = _as_positions(vertices)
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
    forces = _as_forces(forces, len(x))
    s = MembraneScratch.for_topology(topology)
    _membrane_kernel(x, topology.faces, topology.edges, topology.edge_faces, topology.face_edges,
                     kappa_b, H0, kappa_a, area_target, kappa_v, volume_target,
                     forces, s.vertex_area, s.vertex_H, s.face_normal, s.edge_theta_over_l,
                     s.edge_work, s.vertex_work, s.energies)
    return s.energies, forces
