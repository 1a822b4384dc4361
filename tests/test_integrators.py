"""Integrators judged by what they must conserve or how they must decay."""
import math

import numpy as np
import pytest

from vwsim.dynamics.integrators import (drift, free_rotor, friction_noise, kick, lab_angular_velocity,
                                        rotational_kinetic_energy, torque_kick, body_angular_momentum)
from vwsim.geometry.rotation import (euler_vector_angles, quat_from_axis_angle, quat_from_matrix, quat_mul,
                                     quat_to_matrix, rotation_between)

INERTIA = np.array([1.0, 2.0, 3.0])


def lab_L(q, L):
    return quat_to_matrix(q) @ L


def test_free_rotor_conserves_lab_angular_momentum_exactly_and_energy_to_dt2():
    q0 = quat_from_axis_angle([1, 2, 3], 0.7)
    L0 = np.array([0.3, 1.1, -0.4])
    drifts = []
    for dt in (0.02, 0.01):
        q, L = q0.copy(), L0.copy()
        E0 = rotational_kinetic_energy(L, INERTIA)
        Llab0 = lab_L(q, L)
        worst = 0.0
        for _ in range(int(round(20.0 / dt))):
            free_rotor(q, L, INERTIA, dt)
            worst = max(worst, abs(rotational_kinetic_energy(L, INERTIA) - E0) / E0)
        assert np.allclose(lab_L(q, L), Llab0, rtol=0, atol=1e-12)
        assert abs(np.linalg.norm(q) - 1) < 1e-14
        drifts.append(worst)
    assert drifts[0] < 1e-3
    # second order: halving dt divides the energy error by about 4
    assert 3.0 < drifts[0] / drifts[1] < 5.0


def test_free_rotor_matches_torque_free_euler_equations():
    """Compare with a fine RK4 integration of Euler's equations and dq/dt = q (0, w_b)/2."""
    q0 = quat_from_axis_angle([0.2, -1, 0.5], 1.1)
    L0 = np.array([0.5, -0.2, 0.9])

    def rhs(y):
        q, L = y[:4], y[4:]
        w = L / INERTIA
        dL = np.cross(L, w)  # body frame: dL_b/dt = L_b x omega_b
        dq = 0.5 * quat_mul(q, np.array([0.0, *w]))
        return np.concatenate([dq, dL])

    y = np.concatenate([q0, L0])
    h = 1e-3
    for _ in range(2000):
        k1 = rhs(y)
        k2 = rhs(y + h / 2 * k1)
        k3 = rhs(y + h / 2 * k2)
        k4 = rhs(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    q, L = q0.copy(), L0.copy()
    for _ in range(2000):
        free_rotor(q, L, INERTIA, 1e-3)
    R_ref = quat_to_matrix(y[:4] / np.linalg.norm(y[:4]))
    assert np.allclose(quat_to_matrix(q), R_ref, atol=1e-5)
    assert np.allclose(L, y[4:], atol=1e-5)


@pytest.mark.parametrize("axis,unstable", [(0, False), (1, True), (2, False)])
def test_only_the_intermediate_axis_is_unstable(axis, unstable):
    q = np.array([1.0, 0.0, 0.0, 0.0])
    L = np.full(3, 1e-3)
    L[axis] = 1.0 * INERTIA[axis]
    body_axis = np.eye(3)[axis]
    worst = 0.0
    for _ in range(20000):
        free_rotor(q, L, INERTIA, 0.002)
        worst = max(worst, 1 - abs(quat_to_matrix(q) @ body_axis @ lab_L(q, L)) / np.linalg.norm(L))
    # the spin axis leaves the angular-momentum direction only about the intermediate axis
    assert (worst > 0.5) == unstable


def test_rotational_drag_decays_angular_momentum_as_exp_minus_gamma_t():
    gamma_rot, dt = 1.0, 0.001
    q = np.array([1.0, 0.0, 0.0, 0.0])
    L = np.array([0.4, -0.3, 0.8])
    L0 = np.linalg.norm(L)
    decay = math.exp(-gamma_rot * dt)
    for step in range(1, 3001):
        free_rotor(q, L, INERTIA, dt / 2)
        L *= decay
        free_rotor(q, L, INERTIA, dt / 2)
        if step % 1000 == 0:
            assert np.linalg.norm(L) == pytest.approx(L0 * math.exp(-gamma_rot * step * dt), rel=1e-12)


def test_translational_drag_decays_velocity_exactly():
    m, gamma, dt = 2.0, 0.5, 0.01
    v = np.array([[1.0, -2.0, 0.5]])
    v0 = v.copy()
    for _ in range(100):
        friction_noise(v, math.exp(-gamma * dt / m), 0.0, v)
    assert np.allclose(v, v0 * math.exp(-gamma * 1.0 / m), rtol=1e-12)


def test_velocity_verlet_harmonic_oscillator_energy_error_is_second_order():
    errs = []
    for dt in (0.02, 0.01):
        x = np.array([[1.0, 0.0, 0.0]])
        v = np.zeros((1, 3))
        k = 4.0
        f = -k * x
        worst = 0.0
        for _ in range(int(10 / dt)):
            kick(v, f, 1.0, dt / 2)
            drift(x, v, dt / 2)
            drift(x, v, dt / 2)
            f = -k * x
            kick(v, f, 1.0, dt / 2)
            worst = max(worst, abs(0.5 * (v ** 2).sum() + 0.5 * k * (x ** 2).sum() - 2.0) / 2.0)
        errs.append(worst)
    assert 3.5 < errs[0] / errs[1] < 4.5


def test_torque_kick_is_body_frame_transform():
    q = quat_from_axis_angle([1, 1, 0], 0.9)
    L = np.zeros(3)
    tau = np.array([0.1, -0.2, 0.3])
    torque_kick(q, L, tau, 0.5)
    assert np.allclose(quat_to_matrix(q) @ L, 0.5 * tau, atol=1e-15)


def test_constant_torque_spins_up_in_the_right_sense():
    q = np.array([1.0, 0.0, 0.0, 0.0])
    L = np.zeros(3)
    dt = 0.001
    for _ in range(1000):
        torque_kick(q, L, np.array([0.0, 0.0, 1.0]), dt / 2)
        free_rotor(q, L, INERTIA, dt)
        torque_kick(q, L, np.array([0.0, 0.0, 1.0]), dt / 2)
    # theta = tau t^2 / (2 I_z) about +z
    angle, _, polar = euler_vector_angles(q)
    assert angle == pytest.approx(1.0 / (2 * INERTIA[2]), rel=1e-6)
    assert polar == pytest.approx(0.0, abs=1e-9)


def test_angular_velocity_round_trip():
    q = quat_from_axis_angle([0.3, 0.1, -1], 2.0)
    w = np.array([0.5, -1.0, 2.0])
    L = body_angular_momentum(q, w, INERTIA)
    assert np.allclose(lab_angular_velocity(q, L, INERTIA), w)


def test_quaternion_helpers():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[0] >= 0 else -q
        R = quat_to_matrix(q)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-14) and np.linalg.det(R) == pytest.approx(1)
        assert np.allclose(quat_from_matrix(R), q, atol=1e-12)
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(quat_to_matrix(rotation_between(a, b)) @ (a / np.linalg.norm(a)), b / np.linalg.norm(b))
    p, r = quat_from_axis_angle([1, 0, 0], 0.3), quat_from_axis_angle([0, 1, 0], 0.4)
    assert np.allclose(quat_to_matrix(quat_mul(p, r)), quat_to_matrix(p) @ quat_to_matrix(r))
    angle, az, pol = euler_vector_angles(quat_from_axis_angle([0, 1, 1], 0.5))
    assert angle == pytest.approx(0.5) and az == pytest.approx(math.pi / 2) and pol == pytest.approx(math.pi / 4)


@pytest.mark.parametrize("kicks", [1, 2])
def test_opening_passes_return_the_runaway_guards_max_speed(kicks):
    """vertex_open / kick_open return max |v|^2 of the velocities they wrote, the same bits as
    max_speed2 on them, inf when a velocity is NaN; x and v are those of the unfused kernels."""
    from vwsim.dynamics.integrators import kick_open, max_speed2, vertex_open

    rng = np.random.default_rng(3)
    x0, v0, F = rng.normal(size=(101, 3)), rng.normal(size=(101, 3)), rng.normal(size=(101, 3))
    half = np.empty(2)
    for bad in (False, True):
        x, v = x0.copy(), v0.copy()
        if bad:
            v[77, 1] = np.nan
        xr, vr = x.copy(), v.copy()
        opener = vertex_open if kicks == 1 else kick_open
        got = opener(x, v, F, 0.5, 0.01, 0.9, 0.0, v, half)
        if bad:
            assert got == np.inf
        else:
            assert got == max_speed2(v, np.empty(2)) == np.max(np.sum(v * v, axis=1))
        for _ in range(kicks):
            kick(vr, F, 0.5, 0.01)
        drift(xr, vr, 0.01)
        vr *= 0.9
        drift(xr, vr, 0.01)
        np.testing.assert_array_equal(x, xr)
        np.testing.assert_array_equal(v, vr)


@pytest.mark.parametrize("gamma_rot,dt_eq12", [(0.0, 0.001), (1.0, 0.001), (50.0, 0.001), (1.0, 0.0005)])
def test_paper_eq12_rotation_turns_at_the_overdamped_rate_without_memory(gamma_rot, dt_eq12):
    """Eq. 12 read literally: L = dt_eq12 (tau - gamma_rot L_prev) each step, so under a
    constant torque about a principal axis L goes to tau dt_eq12 / (1 + gamma_rot dt_eq12) at
    once (no spin-up) and the angle grows linearly, by L / I per unit time whatever the run's
    dt; Newton would give tau t^2 / (2 I)."""
    from vwsim.dynamics.integrators import paper_eq12_rotation

    inertia = np.array([0.02, 0.03, 0.05])
    dt, tau, n = 0.001, 0.04, 2000
    q = np.array([1.0, 0.0, 0.0, 0.0])
    Lb = np.zeros(3)
    torque = np.array([0.0, 0.0, tau])
    for _ in range(n):
        paper_eq12_rotation(q, Lb, torque, inertia, gamma_rot, dt, dt_eq12)
    L_star = tau * dt_eq12 / (1 + gamma_rot * dt_eq12)
    assert Lb[2] == pytest.approx(L_star, rel=1e-12)
    # the angle: sum over steps of L_k dt / I, L_k = L* (1 - (-gamma dt)^k) (the geometric series)
    r = -gamma_rot * dt_eq12
    expect = sum(L_star * (1 - r ** (k + 1)) for k in range(n)) * dt / inertia[2]
    angle = 2 * math.atan2(np.linalg.norm(q[1:]), q[0])
    assert angle == pytest.approx(expect, rel=1e-9)
    assert angle < 1e-2 * tau * (n * dt) ** 2 / (2 * inertia[2])  # ~1/(n dt) of Newton's


def test_paper_eq12_rate_does_not_change_with_the_runs_dt():
    """With Eq. 12's Delta t fixed (particle.eq12_dt), the same torque over the same time turns
    the particle by the same angle at run dt 0.001 and 0.004 (gamma_rot = 0: exactly)."""
    from vwsim.dynamics.integrators import paper_eq12_rotation

    inertia = np.array([0.02, 0.03, 0.05])
    angles = []
    for dt in (0.001, 0.004):
        q, Lb = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
        for _ in range(round(2.0 / dt)):
            paper_eq12_rotation(q, Lb, np.array([0.0, 0.0, 0.04]), inertia, 0.0, dt, 0.001)
        angles.append(2 * math.atan2(np.linalg.norm(q[1:]), q[0]))
    assert angles[0] == pytest.approx(angles[1], rel=1e-9)
    assert angles[0] == pytest.approx(0.04 * 0.001 * 2.0 / 0.05, rel=1e-9)
