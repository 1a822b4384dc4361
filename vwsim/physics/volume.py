"""Global volume constraint of a closed triangulated membrane, with exact forces.

Energy (units: energy; ``kappa_v`` energy/length^3, volumes length^3)::

    E_v = kappa_v (V - V_t)^2 / V,    V = 1/6 sum_f x_a . (x_b x x_c)

V is the enclosed volume for faces counter-clockwise seen from outside. Force on vertex i:
-dE_v/dV * dV/dx_i, with

    dE_v/dV = kappa_v (1 - V_t^2 / V^2),    dV/dx_i = 1/6 sum_{faces f at i} N_f

N_f = (x_b - x_a) x (x_c - x_a) the face's area vector. (Differentiating the sum face by
face gives 1/6 sum_f x_b x x_c; on a closed mesh the two are identical, and the N_f form
does not depend on where the origin is, so it rounds better far from it.)
The penalty assumes V > 0: an inverted or collapsed mesh is for the run loop's guards.

As for the area term, the kernel is ``vwsim.physics.membrane_kernel.membrane_kernel``; this module
holds the target volume and the public function; the penalty's formula is the area term's
(``vwsim.physics.area.constraint_penalty``, X = V).
"""
import math

from vwsim.physics.area import check_scalar
from vwsim.physics.membrane_kernel import run_membrane_kernel


def target_volume(area_target: float, reduced_volume: float) -> float:
    """V_t = v (4 pi / 3) (A_t / (4 pi))^(3/2) [length^3].

    The volume of the sphere of area A_t, times the reduced volume v (1 for a sphere,
    about 0.65 for a red-blood-cell-like biconcave shape).
    """
    area_target = check_scalar("area_target", area_target, positive=True)
    reduced_volume = check_scalar("reduced_volume", reduced_volume, positive=True)
    return reduced_volume * (4.0 * math.pi / 3.0) * (area_target / (4.0 * math.pi)) ** 1.5


def volume_energy_forces(vertices, faces, kappa_v: float, volume_target: float, forces=None):
    """Global volume energy E_v = kappa_v (V - V_t)^2 / V and its force.

    vertices: (Nv, 3) positions [length]; faces: (F, 3) vertex indices of a closed oriented
    manifold, counter-clockwise seen from outside, or its Topology (saves rebuilding it);
    kappa_v: modulus [energy/length^3], >= 0; volume_target: V_t [length^3], > 0.
    ``forces``: optional (Nv, 3) float64 C-contiguous array the force -dE_v/dx
    [energy/length] is added into (+=); new zeros if None.

    Returns (energy, forces).
    """
    kappa_v = check_scalar("kappa_v", kappa_v, nonnegative=True)
    volume_target = check_scalar("volume_target", volume_target, positive=True)
    energies, forces = run_membrane_kernel(vertices, faces, forces, kappa_v=kappa_v,
                                            volume_target=volume_target)
    return float(energies[2]), forces
