"""Global area constraint of a closed triangulated membrane, with exact forces.

Energy (units: energy; ``kappa_a`` energy/length^2, areas length^2)::

    E_a = kappa_a (A - A_t)^2 / A,    A = sum_f A_f = sum_f |(x_b - x_a) x (x_c - x_a)| / 2

Force on vertex a of face f: -dE_a/dA * dA_f/dx_a, with

    dE_a/dA = kappa_a (1 - A_t^2 / A^2)     (the 1/A makes this differ from 2 kappa_a (A - A_t)/A)
    dA_f/dx_a = n_f x (x_c - x_b) / 2        (n_f the unit outward normal; cyclic in a, b, c)

For speed the term is evaluated inside ``vwsim.physics.membrane_kernel.membrane_kernel``, which
computes bending, area and volume in the same passes over the mesh; this module holds the
formula (``constraint_penalty``, shared with the volume term) and the public function, which
runs that same kernel with the other terms switched off, so the tested code is the code the
run loop runs. The argument checks shared by the three membrane modules live here too.
"""
import math

import numpy as np

from vwsim._numba import jit


@jit
def constraint_penalty(value, kappa, target):
    """kappa (X - X_t)^2 / X and its derivative kappa (1 - X_t^2 / X^2); exactly (0, 0) when
    kappa == 0. The global area term (X = A, E_a) and the volume term (X = V, E_v)."""
    if kappa == 0.0:
        return 0.0, 0.0
    d = value - target
    return kappa * d * d / value, kappa * (1.0 - (target / value) ** 2)


@jit
def constraint_penalty_change(value, dx, kappa, target):
    """constraint_penalty(X + dx) - constraint_penalty(X) (energies), without the cancellation
    of the difference: kappa dx (1 - X_t^2 / (X (X + dx)))."""
    if kappa == 0.0:
        return 0.0
    return kappa * dx * (1.0 - target * target / (value * (value + dx)))


def area_energy_forces(vertices, faces, kappa_a: float, area_target: float, forces=None):
    """Global area energy E_a = kappa_a (A - A_t)^2 / A and its force.

    vertices: (Nv, 3) positions [length]; faces: (F, 3) vertex indices of a closed oriented
    manifold, counter-clockwise seen from outside, or its Topology (saves rebuilding it);
    kappa_a: modulus [energy/length^2], >= 0; area_target: A_t [length^2], > 0.
    ``forces``: optional (Nv, 3) float64 C-contiguous array the force -dE_a/dx
    [energy/length] is added into (+=); new zeros if None.

    Returns (energy, forces).
    """
    # imported here because the kernel imports constraint_penalty from this module
    from vwsim.physics.membrane_kernel import run_membrane_kernel

    kappa_a = check_scalar("kappa_a", kappa_a, nonnegative=True)
    area_target = check_scalar("area_target", area_target, positive=True)
    energies, forces = run_membrane_kernel(vertices, faces, forces, kappa_a=kappa_a,
                                            area_target=area_target)
    return float(energies[1]), forces


def as_positions(vertices):
    """(N, 3) finite float64 C-contiguous positions, or ValueError."""
    x = np.ascontiguousarray(vertices, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"vertices must have shape (N, 3), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("vertices contain non-finite values")
    return x


def as_forces(forces, n_vertices):
    """The caller's force array, checked so kernels can add into it, or new zeros."""
    if forces is None:
        return np.zeros((n_vertices, 3))
    if (not isinstance(forces, np.ndarray) or forces.dtype != np.float64
            or forces.shape != (n_vertices, 3) or not forces.flags.c_contiguous
            or not forces.flags.writeable):
        raise ValueError(
            f"forces must be a writeable C-contiguous float64 array of shape ({n_vertices}, 3)")
    return forces


def check_scalar(name, value, nonnegative=False, positive=False):
    """float(value), or ValueError if it is not finite (or negative / not positive as asked)."""
    v = float(value)
    if not math.isfinite(v) or (nonnegative and v < 0.0) or (positive and v <= 0.0):
        need = " positive" if positive else " non-negative" if nonnegative else ""
        raise ValueError(f"{name} must be a finite{need} number, got {value!r}")
    return v
