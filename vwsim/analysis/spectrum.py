"""Shape fluctuation spectrum of a quasi-spherical vesicle, and the Helfrich prediction.

A closed surface near a sphere of radius R is r(theta, phi) = R (1 + u(theta, phi)), with
u = sum_{l,m} u_lm Y_lm in orthonormal spherical harmonics. For a fluid membrane with
bending energy E = (kappa/2) int (2H)^2 dA, fixed area and free volume (no effective
tension: the sphere's radius takes up the area that the fluctuations store), the modes are
independent and equipartition gives (Milner & Safran 1987, sigma = 0)

    <|u_lm|^2> = kT / (kappa (l - 1) l (l + 1) (l + 2)),   l >= 2,

a dimensionless variance, the same for every m. Mem3DG, TriMem and HOOMD's membrane examples
check their bending discretisations against it.

Here u_i = r_i / R - 1 at the mesh vertices, measured from the surface's area centroid,
with R the area-weighted mean radius (so u has no l = 0 part and, to first order, no l = 1
part); u_lm is the quadrature sum_i w_i u_i conj(Y_lm(theta_i, phi_i)) with w_i the
vertex's share of the surface (a third of its faces' areas) divided by R^2, i.e. its solid
angle.
"""
from __future__ import annotations

import numpy as np
from scipy.special import sph_harm_y

from vwsim.geometry.kernels import barycentric_vertex_areas


def helfrich_mode_variance(l: np.ndarray | int, kT: float, kappa: float) -> np.ndarray:
    """<|u_lm|^2> = kT / (kappa (l-1) l (l+1) (l+2)) for l >= 2 (dimensionless; kT and kappa
    in energy units)."""
    l = np.asarray(l, dtype=np.float64)
    if np.any(l < 2):
        raise ValueError("the Helfrich mode variance is defined for l >= 2")
    return kT / (kappa * (l - 1) * l * (l + 1) * (l + 2))


def shape_modes(x: np.ndarray, faces: np.ndarray, l_max: int) -> dict[int, np.ndarray]:
    """The mode amplitudes |u_lm|^2 for l = 2..l_max of one surface (module docstring).

    x (N, 3) vertex positions, faces (F, 3) vertex indices. Returns {l: array of the 2l+1
    values |u_lm|^2, m = -l..l}.
    """
    x = np.asarray(x, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError("shape_modes needs vertices (N, 3) and faces (F, 3)")
    if l_max < 2:
        raise ValueError("l_max must be at least 2")
    area = barycentric_vertex_areas(x, faces)
    centre = (area[:, None] * x).sum(axis=0) / area.sum()
    d = x - centre
    r = np.linalg.norm(d, axis=1)
    radius = float((area * r).sum() / area.sum())
    u = r / radius - 1.0
    theta = np.arccos(np.clip(d[:, 2] / r, -1.0, 1.0))  # polar angle
    phi = np.arctan2(d[:, 1], d[:, 0])
    w = area / radius**2
    out = {}
    for l in range(2, l_max + 1):
        m = np.arange(-l, l + 1)
        y = sph_harm_y(l, m[:, None], theta[None, :], phi[None, :])  # (2l+1, N)
        u_lm = (np.conj(y) * (w * u)[None, :]).sum(axis=1)
        out[l] = np.abs(u_lm) ** 2
    return out
