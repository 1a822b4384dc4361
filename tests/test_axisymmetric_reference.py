"""vwsim/validation/axisymmetric_reference.py: the independent axisymmetric reference for the relaxed
vesicle energies in docs/validation.md (Mechanics). Fast (5-10 s): the energy functional
on the sphere and on exact spheroids (scipy quad in the polar angle), the analytic gradients,
and the minimiser on the prolate (v = 0.7) and oblate/discocyte (v = 0.65) branches.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vwsim.validation import axisymmetric_reference as ar

ROOT = Path(__file__).resolve().parents[1]



# Literature: Seifert, Berndl & Lipowsky, Phys. Rev. A 44, 1182 (1991), Fig. 8 (C0 = 0), as
# digitised in cselab/corpuscles, example/min/data/1991_Seifert_et_al_PhysRevA/fig8_a.dat
# (prolate) and fig8_b.dat (oblate): (v, E / 8 pi kappa) of the two digitised points either
# side of the nominal v, linearly interpolated by hand:
#   prolate, v = 0.70: (0.71260, 1.60842) and (0.68873, 1.67970):
#     1.60842 + (0.71260 - 0.70) / (0.71260 - 0.68873) * (1.67970 - 1.60842) = 1.6460
#   oblate, v = 0.65: (0.67936, 1.75665) and (0.63891, 1.85801):
#     1.75665 + (0.67936 - 0.65) / (0.67936 - 0.63891) * (1.85801 - 1.75665) = 1.8302
SEIFERT_1991_PROLATE_V070 = 1.646
SEIFERT_1991_OBLATE_V065 = 1.830
# Reading points off a printed figure: the curves fall about 3 in E per unit v there, so a
# reading error of 1e-3 in v alone is 0.003 in E (0.2 %); 0.3 % allows that and the width of
# the printed line.
LITERATURE_REL = 3e-3
# Regression pins: this script's own earlier outputs (docs/validation.md), held to 2e-6 so a
# change to the minimiser or its quadrature shows; they are not independent of the script.
PIN_PROLATE_V070 = 1.643270
PIN_OBLATE_V065 = 1.826233


def test_literature_values_are_the_digitised_points_interpolated():
    """The two literature numbers are what the interpolation written out above gives."""
    prolate = 1.60842 + (0.71260 - 0.70) / (0.71260 - 0.68873) * (1.67970 - 1.60842)
    oblate = 1.75665 + (0.67936 - 0.65) / (0.67936 - 0.63891) * (1.85801 - 1.75665)
    assert round(prolate, 3) == SEIFERT_1991_PROLATE_V070
    assert round(oblate, 3) == SEIFERT_1991_OBLATE_V065


def test_sphere_energy_is_one():
    model = ar.Model(ar.modes_for(8, False))
    A, V, v, e, closure = model.measures(np.zeros(8))
    assert e == pytest.approx(1.0, abs=1e-12)
    assert v == pytest.approx(1.0, abs=1e-12)
    assert A == pytest.approx(4 / math.pi, rel=1e-12)        # L = 1: R = 1 / pi
    assert abs(closure) < 1e-14
    # the minimiser at v = 1, started from the sphere, stays there
    r = ar.minimise(1.0, 8, False, a0=(model.modes, np.zeros(8)))
    assert r.energy == pytest.approx(1.0, abs=1e-6)


def test_spheroid_quad_reference():
    """The quad reference itself: 8 pi kappa at a = c, and the value in tests/test_membrane_forces.py
    for the 1:1:2 spheroid (30.9032 kappa_b)."""
    assert ar.spheroid_energy(1.3, 1.3) == pytest.approx(1.0, rel=1e-12)
    assert ar.spheroid_energy(1.0, 2.0) * 8 * math.pi == pytest.approx(30.9032, abs=1e-4)
    assert ar.spheroid_reduced_volume(1.0, 1.0) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("ratio", [2.0, 0.5])
def test_series_energy_of_spheroid_matches_quad(ratio):
    """The exact spheroid's tangent angle, expanded in 32 sine modes, gives the energy and reduced
    volume that scipy quad of the exact spheroid gives."""
    model = ar.Model(ar.modes_for(32, False), 512)
    a = model.fit(ar.spheroid_psi(1.0, ratio))
    A, V, v, e, closure = model.measures(a)
    assert e == pytest.approx(ar.spheroid_energy(1.0, ratio), rel=1e-6)
    assert v == pytest.approx(ar.spheroid_reduced_volume(1.0, ratio), rel=1e-6)
    assert abs(closure) < 1e-12


def test_gradients_match_finite_differences():
    model = ar.Model(ar.modes_for(10, False))
    rng = np.random.default_rng(0)
    a = model.fit(ar.spheroid_psi(1.0, 1.7))
    a[1::2] += 0.02 * rng.standard_normal(5)     # even k: mirror symmetric, the curve stays closed
    assert model.embedded(a)[0]
    # odd k open the curve: x at the node next to the south pole is only 2e-5, so the central
    # difference step must stay well below it
    h = 1e-8
    for f in (model.energy, model.reduced_volume, model.closure, model.x_floor):
        g = np.atleast_2d(f(a)[1])
        fd = np.array([(f(a + h * e)[0] - f(a - h * e)[0]) / (2 * h) for e in np.eye(10)]).T
        assert np.max(np.abs(fd - g)) <= 1e-6 * np.max(np.abs(g))


def test_prolate_minimum_below_spheroid_and_converged():
    v = 0.7
    r8 = ar.minimise(v, 8, False, start="prolate")
    r16 = ar.minimise(v, 16, False, a0=(r8.model.modes, r8.coeffs))
    e_spheroid = ar.spheroid_energy(1.0, ar.spheroid_ratio_for(v, prolate=True))
    for r in (r8, r16):
        assert r.success
        assert r.v == pytest.approx(v, abs=1e-9)
        assert abs(r.closure) < 1e-9
        assert r.x_positive
    # the spheroid of the same v is an admissible shape: the minimum must lie below it
    assert r16.energy < e_spheroid - 0.2                   # 1.6433 vs 1.9121
    assert r16.energy == pytest.approx(r8.energy, abs=1e-7)
    assert r16.energy == pytest.approx(PIN_PROLATE_V070, abs=2e-6)  # regression pin
    assert r16.energy == pytest.approx(SEIFERT_1991_PROLATE_V070, rel=LITERATURE_REL)  # independent


def test_prolate_returns_to_up_down_symmetry_from_an_asymmetric_start():
    """Mirror symmetry is not imposed on the prolate branch: odd modes kicked off zero (an
    asymmetric, not even closed, start) relax back to zero and the same energy."""
    model = ar.Model(ar.modes_for(12, False))
    a = model.fit(ar.spheroid_psi(1.0, ar.spheroid_ratio_for(0.7, prolate=True)))
    odd = model.modes % 2 == 1
    a[odd] += 0.05 * np.random.default_rng(1).standard_normal(odd.sum())
    r = ar.minimise(0.7, 12, False, a0=(model.modes, a))
    assert r.success
    assert np.abs(r.coeffs[odd]).max() < 1e-6
    assert r.energy == pytest.approx(PIN_PROLATE_V070, abs=2e-6)  # regression pin


def test_oblate_branch_is_a_discocyte():
    v = 0.65
    r4 = ar.minimise(v, 4, True, start="oblate")
    r8 = ar.minimise(v, 8, True, a0=(r4.model.modes, r4.coeffs))
    assert r8.success and r8.x_positive and r8.pole_gap > 0.05
    assert r8.v == pytest.approx(v, abs=1e-9)
    assert r8.energy == pytest.approx(r4.energy, abs=1e-7)
    assert r8.energy == pytest.approx(PIN_OBLATE_V065, abs=2e-6)  # regression pin
    assert r8.energy == pytest.approx(SEIFERT_1991_OBLATE_V065, rel=LITERATURE_REL)  # independent
    # biconcave: the tangent angle turns negative (the dimple) near the poles
    psi = np.pi * r8.model.t + r8.model.S @ r8.coeffs
    assert psi.min() < -0.2
    # far below the oblate spheroid of the same v
    assert r8.energy < ar.spheroid_energy(1.0, ar.spheroid_ratio_for(v, prolate=False)) - 0.5
