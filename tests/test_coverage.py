"""Geometric coverage and the engulfed signal (vwsim.geometry.coverage) on constructed states."""
import math

import numpy as np
import pytest
import trimesh

from vwsim.geometry.coverage import ENGULFED_COVERAGE, coverage, is_engulfed, particle_vertex_areas


def _sphere(radius, subdivisions=4):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_vertex_areas_sum_to_the_mesh_area():
    v, f = _sphere(0.3)
    a = particle_vertex_areas(v, f)
    assert a.sum() == pytest.approx(trimesh.Trimesh(v, f).area, rel=1e-12)


@pytest.mark.parametrize("h_cap", [0.1, 0.3, 0.5, 0.9])
def test_a_spherical_cap_of_membrane_covers_its_area_share(h_cap):
    """Membrane points on a shell just outside the particle, only above z = R (1 - 2 h_cap):
    the covered share is the cap's area share h_cap (Archimedes), to the resolution of the
    particle mesh."""
    R = 0.3
    pv, pf = _sphere(R, 4)
    mv, _ = _sphere(R + 0.01, 5)
    z_cut = R * (1 - 2 * h_cap)
    mem = mv[mv[:, 2] * R / (R + 0.01) >= z_cut]
    cov = coverage(pv, particle_vertex_areas(pv, pf), mem, d_cov=0.02)
    # the covered band reaches about sqrt(d^2 - 0.01^2) beyond the cut along the surface
    slack = math.sqrt(0.02**2 - 0.01**2) / (2 * R)
    assert h_cap - 0.01 <= cov <= h_cap + slack + 0.01


def test_far_membrane_covers_nothing_and_a_closed_shell_everything():
    R = 0.2
    pv, pf = _sphere(R, 3)
    a = particle_vertex_areas(pv, pf)
    far, _ = _sphere(R + 0.1, 5)
    assert coverage(pv, a, far, d_cov=0.04) == 0.0
    near, _ = _sphere(R + 0.01, 5)
    assert coverage(pv, a, near, d_cov=0.04) == 1.0
    assert is_engulfed(1.0) and not is_engulfed(ENGULFED_COVERAGE - 1e-9)


def test_membrane_bridging_a_cube_edge_covers_it_while_the_adhesion_well_would_not():
    """A flat sheet resting on a cube's top face and a second sheet on a side face, meeting
    in a bridge one edge length above the rounded-off edge: the edge strip counts as covered
    at d_cov = one edge length, which is the point of the measure."""
    box = trimesh.creation.box(extents=(0.4, 0.4, 0.4)).subdivide().subdivide().subdivide()
    pv, pf = np.asarray(box.vertices), np.asarray(box.faces)
    a = particle_vertex_areas(pv, pf)
    l = 0.04
    g = np.arange(-0.2, 0.2 + 1e-9, l / 2)
    top = np.array([(x, y, 0.2 + 0.005) for x in g for y in g])
    side = np.array([(0.2 + 0.005, y, z) for y in g for z in g])
    cov = coverage(pv, a, np.vstack([top, side]), d_cov=l)
    # two of six faces, plus the strips of the four neighbouring faces within l of the sheets
    assert 2 / 6 <= cov <= 2 / 6 + 8 * 0.4 * l / (6 * 0.16) + 1e-9


def test_coverage_rejects_bad_input():
    with pytest.raises(ValueError):
        coverage(np.zeros((3, 3)), np.ones(2), np.zeros((4, 3)), 0.1)
    with pytest.raises(ValueError):
        coverage(np.zeros((3, 3)), np.ones(3), np.zeros((4, 3)), 0.0)
