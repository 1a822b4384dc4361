"""The adhesion potential (paper Eqs. 4-5): the switched Morse W(d) = V(d) S(d) and the surface wall.

Formulas, units and why: vwsim.physics.adhesion's module docstring. Every function takes and
returns plain numbers or arrays; the scheme kernels (vwsim.physics.adhesion_schemes) call the
njit ones inline.
"""
from __future__ import annotations

import math

import numpy as np

from vwsim._numba import jit


def default_cutoff(mean_edge_length: float, paper_cutoff: float = 0.05) -> float:
    """r_c = max(paper_cutoff, 1.5 x mean vesicle edge length) (length).

    A cutoff shorter than an edge leaves the next ring of vertices beyond reach and pins the
    contact line; the paper's 0.05 is below the edge of a 2,562-vertex unit sphere (~0.07).
    """
    return max(float(paper_cutoff), 1.5 * float(mean_edge_length))


# --- potential --------------------------------------------------------------------------------


@jit
def morse_of_exp(e1, U, rho):
    """V and dV/dd of the Morse potential (Eq. 6) from e1 = exp(-d / rho)."""
    return U * (e1 * e1 - 2.0 * e1), U * (-2.0 * e1 * e1 + 2.0 * e1) / rho


@jit
def morse(d, U, rho):
    """V(d) and dV/dd, unswitched (Eq. 6)."""
    return morse_of_exp(math.exp(-d / rho), U, rho)


@jit
def smooth_switch(d, r_s, r_c):
    """S(d) and dS/dd: 1 up to r_s, the C2 quintic on [r_s, r_c], 0 from r_c on."""
    if d <= r_s:
        return 1.0, 0.0
    if d >= r_c:
        return 0.0, 0.0
    width = r_c - r_s
    t = (d - r_s) / width
    return 1.0 - t * t * t * (10.0 - 15.0 * t + 6.0 * t * t), -30.0 * t * t * (1.0 - t) * (1.0 - t) / width


@jit
def switched_morse(d, U, rho, r_s, r_c):
    """W(d) = V(d) S(d) and dW/dd (see the module docstring); (0, 0) for d >= r_c."""
    if d >= r_c:
        return 0.0, 0.0
    v, dv = morse(d, U, rho)
    if d <= r_s:
        return v, dv
    s, ds = smooth_switch(d, r_s, r_c)
    return v * s, dv * s + v * ds


@jit
def switched_morse_many(d, U, rho, r_s, r_c, w, dw):
    for n in range(d.shape[0]):
        w[n], dw[n] = switched_morse(d[n], U, rho, r_s, r_c)


def adhesion_potential(d, U, rho, r_switch, r_cut):
    """W(d) [E/L^2] and dW/dd [E/L^3] at the distances ``d`` (array), as used by the energy."""
    d = np.ascontiguousarray(d, dtype=np.float64).ravel()
    w, dw = np.empty_like(d), np.empty_like(d)
    switched_morse_many(d, float(U), float(rho), float(r_switch), float(r_cut), w, dw)
    return w, dw



@jit
def surface_wall(t):
    """phi(t) = (e^t - 1)^2 - t^2 and dphi/dt, t = -d / rho >= 0 the depth inside the particle.

    (e^t - 1)^2 = (V(d) + U) / U is the Morse potential's own repulsive wall; the t^2 taken
    off makes phi start as t^3 (phi = phi' = phi'' = 0 at the surface), so that the wall is
    C2 in d and vanishes outside. phi = (e^t - 1 - t)(e^t - 1 + t) >= 0.
    """
    e = math.exp(t)
    return (e - 1.0) ** 2 - t * t, 2.0 * (e - 1.0) * e - 2.0 * t


