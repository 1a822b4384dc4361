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

The run evaluates this term in ``vwsim.physics.membrane_kernel.membrane_kernel``, together
with every other membrane term, because they share the face area vectors, edge lengths and
cotangents; each term is switched off by its modulus being zero, and the functions of this
module call that kernel with the other moduli zero.
"""
import math

from vwsim._numba import jit
from vwsim.geometry.topology import Topology
from vwsim.physics.area import check_scalar


# atan2 from Cephes' atan (S. L. Moshier): reduce to z = min/max in [0, 1], take z <= 0.66
# directly or (z - 1)/(z + 1) about pi/4, then a degree-4/5 rational approximation in z^2;
# max relative error 2.4e-16 against math.atan2 (tested). Used instead of math.atan2, whose
# libm call costs about 25 ns here, a third of the whole kernel. The polynomials are
# evaluated by Estrin's scheme (shorter dependency chains than Horner's: 4% off the kernel),
# and it is one small function so that numba inlines it into the edge loop.
_PI_4_LOW = 3.061616997868382943065e-17  # pi/4 - float(pi/4)


@jit
def atan2_fast(y, x):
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
def vertex_bending(m, a, H0):
    """(M_i / A_i - H0)^2 A_i (dimensionless): vertex i's part of E_bend / (2 kappa_b), from its
    integrated curvature M_i [length] and area A_i [length^2]."""
    d = m / a - H0
    return d * d * a


# atan(t) for |t| <= HALF_ANGLE_T_MAX: t + t u P(u), u = t^2, P a degree-7 Chebyshev
# interpolant of (atan(t) - t) / (t u) on u in [0, 1/16], evaluated by Estrin's scheme;
# max relative error 1.1e-16 against long-double arctan (scripts/fit_atan.py reproduces the
# coefficients and the error). The membrane kernel takes a dihedral angle as
# 2 atan(tan(theta / 2)), which for |theta| up to 28 degrees (almost every edge of a
# membrane mesh) costs one division and this polynomial instead of atan2_fast's two divisions
# and branches.
HALF_ANGLE_T_MAX = 0.25
ATAN_SMALL_COEFFS = (-0.3333333333333329, 0.19999999999926443, -0.14285714262605764, 0.11111108272689307,
           -0.09090734578057891, 0.07686387281864882, -0.06553496420383453, 0.0472412109375)


@jit
def atan_small(t):
    """atan(t) for |t| <= HALF_ANGLE_T_MAX, to round-off (see ATAN_SMALL_COEFFS)."""
    c0, c1, c2, c3, c4, c5, c6, c7 = ATAN_SMALL_COEFFS
    u = t * t
    u2 = u * u
    u4 = u2 * u2
    p = ((c0 + c1 * u) + u2 * (c2 + c3 * u)) + u4 * ((c4 + c5 * u) + u2 * (c6 + c7 * u))
    return t + t * u * p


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
    kappa_b = check_scalar("kappa_b", kappa_b, nonnegative=True)
    H0 = check_scalar("H0", H0)
    from vwsim.physics.membrane_kernel import run_membrane_kernel  # it imports atan2_fast from here
    energies, forces = run_membrane_kernel(vertices, topology, forces, kappa_b=kappa_b, H0=H0)
    return float(energies[0]), forces

