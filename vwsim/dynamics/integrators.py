"""Time integration: membrane vertices and the rigid particle, BAOAB splitting.

One step of length h (Leimkuhler & Matthews 2013), for every degree of freedom:

    B  half kick        p += h/2 F
    A  half drift       x += h/2 p/m          (rigid body: free-rotor rotation by h/2)
    O  friction+noise   p  = a p + sqrt((1 - a^2) m kT) xi,  a = exp(-gamma h / m)
    A  half drift
       forces at the new positions
    B  half kick

With gamma = 0 and kT = 0 the O step is the identity and B A A B is exactly velocity
Verlet: symplectic, time-reversible, energy error O(h^2). With kT = 0 and gamma > 0 it is
the paper's deterministic damped dynamics (Eqs. 7-8), with the drag -gamma v integrated
exactly over the step (so a free velocity decays as exp(-gamma t / m) to round-off).
With kT > 0 it samples the Boltzmann distribution (fluctuation-dissipation with the same
drag coefficients).

Rigid rotation. The state is the unit quaternion q (body -> lab) and the body-frame
angular momentum L_b (principal frame, moments I_k). The free rotor is split into
rotations about the principal axes, R_3(h/4) R_2(h/4) R_1(h/2) R_2(h/4) R_3(h/4) per
half drift of h/2 (the NO_SQUISH splitting of Miller et al. 2002, written in (q, L_b)
variables; Dullweber, Leimkuhler & McLachlan 1997): a rotation by theta = dt L_k / I_k
about body axis k turns the orientation, q <- q * (cos theta/2, sin theta/2 e_k), and
counter-rotates L_b about e_k. Each sub-step conserves |L_b| and the kinetic energy
exactly. Torques kick L_b += h/2 R(q)^T tau. The body-frame drag torque of Eqs. 10-11,
tau_d = -gamma_rot [I_k omega_k] = -gamma_rot L_b, is integrated exactly in the O step:
L_b <- exp(-gamma_rot h) L_b. The paper's Eq. 12 as printed (L = tau_tot dt) would
discard the angular momentum already present; here dL = tau_tot dt inside the scheme.
"""
from __future__ import annotations

import math

import numpy as np

from vwsim._numba import jit, jit_parallel, prange


@jit
def kick(velocities, forces, inv_mass, half_dt):
    """B: v += (h/2) F / m for every vertex."""
    n = velocities.shape[0]
    c = half_dt * inv_mass
    for i in range(n):
        for k in range(3):
            velocities[i, k] += c * forces[i, k]


@jit
def drift(positions, velocities, half_dt):
    """A: x += (h/2) v for every vertex."""
    n = positions.shape[0]
    for i in range(n):
        for k in range(3):
            positions[i, k] += half_dt * velocities[i, k]


@jit
def friction_noise(velocities, decay, noise_sigma, noise):
    """O: v <- a v + sigma xi, with xi standard normal (noise has the shape of velocities).

    ``noise_sigma`` = sqrt((1 - a^2) kT / m); pass 0.0 (and any array) for kT = 0.
    """
    n = velocities.shape[0]
    if noise_sigma == 0.0:
        for i in range(n):
            for k in range(3):
                velocities[i, k] *= decay
    else:
        for i in range(n):
            for k in range(3):
                velocities[i, k] = decay * velocities[i, k] + noise_sigma * noise[i, k]


@jit
def _rotate_about_body_axis(q, L, k, theta):
    """q <- q * (cos theta/2, sin theta/2 e_k); L_b <- R_k(-theta) L_b (in place)."""
    c = math.cos(0.5 * theta)
    s = math.sin(0.5 * theta)
    w, x, y, z = q[0], q[1], q[2], q[3]
    if k == 0:
        q[0] = c * w - s * x
        q[1] = c * x + s * w
        q[2] = c * y + s * z
        q[3] = c * z - s * y
    elif k == 1:
        q[0] = c * w - s * y
        q[1] = c * x - s * z
        q[2] = c * y + s * w
        q[3] = c * z + s * x
    else:
        q[0] = c * w - s * z
        q[1] = c * x + s * y
        q[2] = c * y - s * x
        q[3] = c * z + s * w
    # the body frame turned by +theta about e_k, so L_b (fixed in the lab) turns by -theta
    i = (k + 1) % 3
    j = (k + 2) % 3
    ct = math.cos(theta)
    st = math.sin(theta)
    li = L[i]
    lj = L[j]
    L[i] = ct * li + st * lj
    L[j] = -st * li + ct * lj


@jit
def free_rotor(q, L, inertia, dt):
    """Advance a free rigid rotor by dt with the symmetric principal-axis splitting.

    ``inertia`` holds the principal moments I_k; q and L (body frame) are updated in place
    and q is renormalised (it drifts from unit length only by round-off).
    """
    h = 0.5 * dt
    _rotate_about_body_axis(q, L, 2, h * L[2] / inertia[2])
    _rotate_about_body_axis(q, L, 1, h * L[1] / inertia[1])
    _rotate_about_body_axis(q, L, 0, dt * L[0] / inertia[0])
    _rotate_about_body_axis(q, L, 1, h * L[1] / inertia[1])
    _rotate_about_body_axis(q, L, 2, h * L[2] / inertia[2])
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for a in range(4):
        q[a] /= n


@jit
def torque_kick(q, L, torque_lab, half_dt):
    """L_b += (h/2) R(q)^T tau (lab-frame torque into the body frame)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    tx, ty, tz = torque_lab[0], torque_lab[1], torque_lab[2]
    # R^T tau, R from the unit quaternion
    L[0] += half_dt * ((1 - 2 * (y * y + z * z)) * tx + 2 * (x * y + w * z) * ty + 2 * (x * z - w * y) * tz)
    L[1] += half_dt * (2 * (x * y - w * z) * tx + (1 - 2 * (x * x + z * z)) * ty + 2 * (y * z + w * x) * tz)
    L[2] += half_dt * (2 * (x * z + w * y) * tx + 2 * (y * z - w * x) * ty + (1 - 2 * (x * x + y * y)) * tz)


@jit
def _open_range(positions, velocities, forces, lo, hi, c, half_dt, decay, noise_sigma, noise, kicks):
    """Vertices lo..hi: ``kicks`` times v += c F, then x += (h/2) v, the O step, x += (h/2) v;
    returns the largest |v|^2 of the new velocities (inf if one is NaN), as ``max_speed2``."""
    thermal = noise_sigma != 0.0
    m = 0.0
    for i in range(lo, hi):
        s = 0.0
        for k in range(3):
            vi = velocities[i, k]
            for _ in range(kicks):
                vi += c * forces[i, k]
            xi = positions[i, k] + half_dt * vi
            if thermal:
                vi = decay * vi + noise_sigma * noise[i, k]
            else:
                vi *= decay
            positions[i, k] = xi + half_dt * vi
            velocities[i, k] = vi
            s += vi * vi
        if not s <= m:  # also catches NaN
            m = s if s == s else np.inf
    return m


@jit_parallel
def vertex_open(positions, velocities, forces, inv_mass, half_dt, decay, noise_sigma, noise, half):
    """B A O A for every vertex: ``kick``, ``drift``, ``friction_noise``, ``drift`` fused into
    one pass, element by element with the same operations in the same order (so the same
    bits). Two fixed halves of the vertices on two cores: the halves the membrane kernel's
    vertex passes use, so each core updates the positions it reads next (a serial update
    moved every line of x, v and F between the cores each step: +0.1 ms at 10,242).

    Returns ``max_speed2`` of the new velocities (the runaway guard's input, found on the
    way instead of in a pass of its own); ``half`` a (2,) float64 scratch for the halves."""
    n = positions.shape[0]
    for t in prange(2):
        half[t] = _open_range(positions, velocities, forces, 0 if t == 0 else n // 2, n // 2 if t == 0 else n,
                              half_dt * inv_mass, half_dt, decay, noise_sigma, noise, 1)
    return max(half[0], half[1])


@jit_parallel
def kick_open(positions, velocities, forces, inv_mass, half_dt, decay, noise_sigma, noise, half):
    """The closing B of one step and the B A O A of the next in one pass (both kicks use the
    same forces): the same bits as ``kick`` then ``vertex_open``; returns ``max_speed2`` of the
    new velocities (``half`` as in ``vertex_open``)."""
    n = positions.shape[0]
    for t in prange(2):
        half[t] = _open_range(positions, velocities, forces, 0 if t == 0 else n // 2, n // 2 if t == 0 else n,
                              half_dt * inv_mass, half_dt, decay, noise_sigma, noise, 2)
    return max(half[0], half[1])


@jit_parallel
def closing_kick(velocities, forces, inv_mass, half_dt):
    """The closing B (``kick``) on the two halves of ``vertex_open``."""
    n = velocities.shape[0]
    c = half_dt * inv_mass
    for t in prange(2):
        for i in range(0 if t == 0 else n // 2, n // 2 if t == 0 else n):
            for k in range(3):
                velocities[i, k] += c * forces[i, k]


@jit_parallel
def max_speed2(velocities, half):
    """The largest |v|^2 over the vertices, inf if any is NaN: the runaway guard's quantity, on
    its own (the step takes it from ``vertex_open`` / ``kick_open``, which compute it while they
    write v); ``half`` a (2,) float64 scratch for the two chunks' maxima."""
    n = velocities.shape[0]
    for t in prange(2):
        m = 0.0
        for i in range(0 if t == 0 else n // 2, n // 2 if t == 0 else n):
            s = velocities[i, 0] * velocities[i, 0] + velocities[i, 1] * velocities[i, 1] \
                + velocities[i, 2] * velocities[i, 2]
            if not s <= m:  # also catches NaN
                m = s if s == s else np.inf
        half[t] = m
    return max(half[0], half[1])


@jit
def particle_open(c, vc, force_p, inv_mass, q, Lb, torque, inertia, half_dt, decay_p, sigma_p, noise_p,
                  decay_r, sigma_r, noise_r, translates, rotates):
    """B A O A for the rigid particle (translation if ``translates``, rotation if
    ``rotates``), the operations of kick, torque_kick, drift, free_rotor and friction_noise
    in the step's order; ``sigma_p`` / ``sigma_r`` zero (any noise arrays) for kT = 0."""
    if translates:
        kick(vc, force_p, inv_mass, half_dt)
    if rotates:
        torque_kick(q, Lb, torque, half_dt)
    if translates:
        drift(c, vc, half_dt)
    if rotates:
        free_rotor(q, Lb, inertia, half_dt)
    if translates:
        friction_noise(vc, decay_p, sigma_p, noise_p)
    if rotates:
        for k in range(3):
            Lb[k] *= decay_r
        if sigma_r[0] != 0.0 or sigma_r[1] != 0.0 or sigma_r[2] != 0.0:
            for k in range(3):
                Lb[k] += sigma_r[k] * noise_r[k]
    if translates:
        drift(c, vc, half_dt)
    if rotates:
        free_rotor(q, Lb, inertia, half_dt)


@jit
def particle_close(vc, force_p, inv_mass, q, Lb, torque, half_dt, translates, rotates):
    """The closing B of the particle."""
    if translates:
        kick(vc, force_p, inv_mass, half_dt)
    if rotates:
        torque_kick(q, Lb, torque, half_dt)


@jit
def paper_eq12_rotation(q, Lb, torque, inertia, gamma_rot, dt, dt_eq12):
    """One step of the paper's Eqs. 10-14 read literally (``particle.rotation = "paper_eq12"``).

    L_b = dt_eq12 (R^T tau - gamma_rot L_b'), with L_b' the step before's (Eq. 10's drag
    -gamma_rot I omega, omega = I^-1 L_b'), is recomputed from the torque every step
    (Eq. 12, whose Delta t is the paper's step, ``particle.eq12_dt``); q is then turned by
    omega = I^-1 L_b for the run's dt (Eqs. 13-14, by free_rotor). The rotation is
    overdamped with mobility dt_eq12 / I: no angular momentum is carried over, and with
    dt_eq12 fixed the rate does not change with the run's dt.
    """
    for k in range(3):
        Lb[k] *= -gamma_rot * dt_eq12
    torque_kick(q, Lb, torque, dt_eq12)
    free_rotor(q, Lb, inertia, dt)


def lab_angular_velocity(q: np.ndarray, L_body: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """omega_lab = R(q) (L_b / I)."""
    from vwsim.geometry.rotation import quat_to_matrix

    return quat_to_matrix(q) @ (L_body / inertia)


def body_angular_momentum(q: np.ndarray, omega_lab: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """L_b = I (R(q)^T omega_lab), the inverse of lab_angular_velocity."""
    from vwsim.geometry.rotation import quat_to_matrix

    return inertia * (quat_to_matrix(q).T @ np.asarray(omega_lab, dtype=np.float64))


def rotational_kinetic_energy(L_body: np.ndarray, inertia: np.ndarray) -> float:
    """E_rot = sum_k L_k^2 / (2 I_k)."""
    return float(0.5 * np.sum(L_body * L_body / inertia))
