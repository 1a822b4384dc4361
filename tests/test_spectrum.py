"""The shape-mode analysis, and a free thermal vesicle's spectrum against Helfrich's.

<|u_lm|^2> = kT / (kappa (l-1) l (l+1) (l+2)) (vwsim.analysis.spectrum) for a fluid,
tensionless, quasi-spherical vesicle: a test of the bending discretisation, the Langevin
integrator and the Metropolis flips together, at the paper's temperature kT = kappa_b / 20.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy.special import sph_harm_y

from vwsim.analysis.spectrum import helfrich_mode_variance, shape_modes
from vwsim.assemble import build_case_meshes
from vwsim.config import case_from_dict
from vwsim.dynamics.simulation import Simulation

KT = 5e-4


def test_shape_modes_recover_the_harmonics_a_surface_was_built_from():
    """r = R (1 + e Y_20 + e sqrt(2) Re Y_32) on a 2,562-vertex icosphere, shifted and scaled:
    |u_20|^2 = e^2, |u_3,+-2|^2 = e^2 / 2, every other mode (l <= 6) below 1e-3 e^2. The 1 %
    left on u_20 is second order in e (the mean radius, the quadrature)."""
    mesh = trimesh.creation.icosphere(subdivisions=4)
    v = mesh.vertices
    theta, phi = np.arccos(np.clip(v[:, 2], -1, 1)), np.arctan2(v[:, 1], v[:, 0])
    e = 0.02
    u = e * sph_harm_y(2, 0, theta, phi).real + e * math.sqrt(2) * sph_harm_y(3, 2, theta, phi).real
    x = 1.7 * v * (1 + u)[:, None] + np.array([0.3, -0.2, 0.1])
    modes = shape_modes(x, mesh.faces, 6)
    expected = {l: np.zeros(2 * l + 1) for l in range(2, 7)}
    expected[2][2] = e**2  # m = 0
    expected[3][3 - 2] = expected[3][3 + 2] = e**2 / 2
    for l in modes:
        np.testing.assert_allclose(modes[l], expected[l], rtol=0.02, atol=1e-3 * e**2, err_msg=f"l = {l}")


def test_helfrich_variance_is_the_bending_equipartition():
    """l = 2: kT / (24 kappa); the l^-4 tail; l < 2 refused (translation and size are not modes)."""
    assert helfrich_mode_variance(2, KT, 0.01) == pytest.approx(KT / (0.01 * 24))
    assert helfrich_mode_variance(10, 1.0, 1.0) == pytest.approx(1 / (9 * 10 * 11 * 12))
    with pytest.raises(ValueError):
        helfrich_mode_variance(1, KT, 0.01)


@pytest.mark.parametrize("subdivisions, low", [(4, 0.94), (5, 0.98)])
def test_one_mode_carries_the_continuum_bending_energy(subdivisions, low):
    """The unit sphere deformed by e Y_l0 (e = 0.01): E_bend - 8 pi kappa against the
    continuum (kappa/2) (l-1) l (l+1) (l+2) e^2, l = 2..8. Measured: 0.997 falling to 0.950 at
    l = 8 on 2,562 vertices, 0.998 to 0.986 on 10,242 (the mesh's dihedral-angle bending
    converges onto Helfrich's); never above 1.0 (the discrete modes are softer, not stiffer)."""
    from vwsim.geometry.topology import build_topology
    from vwsim.physics.bending import bending_energy_forces

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.ascontiguousarray(mesh.vertices)
    theta, phi = np.arccos(np.clip(v[:, 2], -1, 1)), np.arctan2(v[:, 1], v[:, 0])
    topology = build_topology(np.asarray(mesh.faces, dtype=np.int64), len(v))
    kappa, e = 0.01, 0.01
    e0 = bending_energy_forces(v, topology, kappa)[0]
    for l in range(2, 9):
        x = np.ascontiguousarray(v * (1 + e * sph_harm_y(l, 0, theta, phi).real)[:, None])
        ratio = (bending_energy_forces(x, topology, kappa)[0] - e0) / (0.5 * kappa * (l - 1) * l * (l + 1) * (l + 2)
                                                                      * e**2)
        assert low <= ratio <= 1.0, (l, ratio)


def free_vesicle_spectrum(n_vertices, t_end, dt=0.004, gamma=0.1, l_max=8, seed=3):
    """A free vesicle (no adhesion, kappa_v = 0: area held, volume free) at kT = 5e-4 with
    the default mesh upkeep (local area, tethers, Metropolis flips every 20 steps), sampled
    every time unit after a burn-in of t_end / 5. The drag gamma = 0.1 per vertex instead of
    the paper's 1 shortens the slow modes' relaxation tenfold (the statics do not depend on
    it). Returns ({l: mean over m and samples of |u_lm|^2 / Helfrich}, {l: its standard error
    from 10 block means}, smallest angle, largest local area change, most inverted faces)."""
    raw = {"run": {"dt": dt, "seed": seed, "threads": 1},
           "vesicle": {"shape": "sphere", "vertices": n_vertices, "kappa_v": 0.0, "gamma": gamma},
           "particle": {"shape": "sphere", "radius": 0.2, "vertices": 42, "site": "north_pole", "gap": 0.5},
           "adhesion": {"u_mod": 0.0}, "thermal": {"kT": KT}}
    case = case_from_dict(raw)
    sim = Simulation.from_case(case, build_case_meshes(case))
    every = int(round(1.0 / dt))
    sim.advance(int(round(0.2 * t_end / dt)))
    n = int(round(0.8 * t_end / dt)) // every
    samples = {l: np.empty(n) for l in range(2, l_max + 1)}
    worst = [90.0, 0.0, 0]
    for k in range(n):
        sim.advance(every)
        for l, amp in shape_modes(sim.x, sim.topology.faces, l_max).items():
            samples[l][k] = amp.mean()
        if k % 10 == 0:
            q = sim.observables()
            worst = [min(worst[0], q["min_angle_deg"]), max(worst[1], q["max_local_area_change"]),
                     max(worst[2], q["inverted_faces"])]
    kappa = case.vesicle.kappa_b
    ratio, error = {}, {}
    for l, s in samples.items():
        h = float(helfrich_mode_variance(l, KT, kappa))
        ratio[l] = s.mean() / h
        error[l] = np.std([b.mean() for b in np.array_split(s, 10)], ddof=1) / math.sqrt(10) / h
    return ratio, error, *worst


def spectral_slope(ratio):
    """The least-squares slope of log <|u_lm|^2> against log((l-1) l (l+1) (l+2)): -1 for a
    bending-dominated spectrum (a tension sigma would flatten it towards -1/2 at the low l)."""
    l = np.array(sorted(ratio), dtype=float)
    q = np.log((l - 1) * l * (l + 1) * (l + 2))
    var = np.log(np.array([ratio[int(k)] for k in l]) / ((l - 1) * l * (l + 1) * (l + 2)))
    return np.polyfit(q, var, 1)[0]


@pytest.mark.slow  # 500 time units on 642 vertices, ~30 s
def test_free_vesicle_spectrum_follows_helfrich_on_642_vertices():
    """Measured (seed 3, the thermal upkeep defaults): |u_lm|^2 / Helfrich = 1.22, 1.24,
    1.27, 1.19 for l = 2..5 (standard errors 0.19, 0.17, 0.08, 0.06); slope -1.00 over
    l = 2..5. A factor two in kappa, or the wrong curvature convention ((kappa/2) (2H)^2
    against kappa H^2), fails it; so does a tension (the slope). Tolerance: 40 % per mode on
    this coarse mesh, 0.15 on the slope; no inverted face."""
    ratio, error, min_angle, max_area, inverted = free_vesicle_spectrum(642, 500.0, l_max=5)
    for l in range(2, 6):
        assert abs(ratio[l] - 1) < 0.4, (l, ratio[l], error[l])
    assert abs(spectral_slope(ratio) + 1) < 0.15, ratio
    assert inverted == 0


@pytest.mark.validate
@pytest.mark.timeout(1800)  # 1,500 time units on 2,562 vertices, ~6 min
def test_free_vesicle_spectrum_follows_helfrich_on_2562_vertices():
    """The issue's test at 2,562 vertices. Measured (seed 3, t = 1,500, the thermal upkeep
    defaults): ratios 0.96, 1.10, 1.06, 1.12, 1.20 for l = 2..6 (standard errors 0.10, 0.11,
    0.07, 0.03, 0.03), 1.13 and 1.18 at l = 7, 8; slope -0.97 over l = 2..8; smallest angle
    25.0 deg. A static icosphere deformed by one Y_l0 carries 0.95-1.00 of the continuum
    energy for l <= 8 (test_one_mode_carries_the_continuum_bending_energy), so the 10-22 %
    excess at l >= 3 is the thermal, randomly triangulated mesh's softer discrete bending,
    not the integrator. Tolerance: 30 % per mode for l = 2..6, 0.1 on the slope; no inverted
    face."""
    ratio, error, min_angle, max_area, inverted = free_vesicle_spectrum(2562, 1500.0)
    for l in range(2, 7):
        assert abs(ratio[l] - 1) < 0.3, (l, ratio[l], error[l])
    assert abs(spectral_slope(ratio) + 1) < 0.1, ratio
    assert inverted == 0
