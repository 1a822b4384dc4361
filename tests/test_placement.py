"""Particle placement: sites, the requested surface gap, the named direction toward the membrane."""
import math
from functools import lru_cache

import numpy as np
import pytest

from vwsim.geometry.mass import mass_properties
from vwsim.geometry.particle import build_particle
from vwsim.geometry.placement import (BODY_DIRECTIONS, orientation_names, orientation_quaternion, place_particle,
                                      rotation_matrix, site_frame, surface_distance)
from vwsim.geometry.vesicle import build_vesicle


@lru_cache(maxsize=None)
def vesicle(shape, n=642):
    return build_vesicle(shape, n, 4 * math.pi)


@lru_cache(maxsize=None)
def particle(shape):
    return build_particle(shape, 252)


def lab(center, q, V):
    return center + V @ rotation_matrix(q).T


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def test_sites_on_a_sphere():
    V, F = vesicle("sphere")
    R = np.linalg.norm(V, axis=1).max()
    for site, expect, tangent in (("north_pole", [0, 0, 1], [1, 0, 0]), ("south_pole", [0, 0, -1], [1, 0, 0]),
                                  ("waist", [1, 0, 0], [0, 0, 1])):
        point, normal, t = site_frame(V, F, site)
        assert np.allclose(point, R * np.asarray(expect), atol=1e-3)
        assert np.allclose(normal, expect, atol=1e-2)  # exact at the pole vertices
        assert np.allclose(t, tangent, atol=1e-2)
        assert abs(t @ normal) < 1e-12
    with pytest.raises(ValueError, match="no dimple"):
        site_frame(V, F, "dimple")
    with pytest.raises(ValueError, match="unknown site"):
        site_frame(V, F, "equator")


def test_sites_on_shaped_vesicles():
    V, F = vesicle("biconcave", 2562)
    point, normal, _ = site_frame(V, F, "dimple")
    assert abs(point[0]) < 1e-9 and abs(point[1]) < 1e-9
    assert point[2] < V[:, 2].max() - 0.1  # the bottom of the dimple, below the rim crest
    assert np.allclose(normal, [0, 0, 1], atol=1e-3)
    assert np.allclose(site_frame(V, F, "north_pole")[0], point)
    V, F = vesicle("prolate")
    point, normal, _ = site_frame(V, F, "waist")  # middle of the cigar's long side
    assert abs(point[2]) < 1e-9 and point[0] == pytest.approx(V[:, 0].max(), rel=1e-2)
    assert np.allclose(normal, [1, 0, 0], atol=1e-2)


CASES = [  # shape, orientation, vesicle, site
    ("cube", "corner", "sphere", "north_pole"),
    ("cube", "face", "biconcave", "dimple"),
    ("cube", "edge", "prolate", "waist"),
    ("rounded_cube", "corner", "biconcave", "north_pole"),
    ("rod", "tip", "sphere", "south_pole"),
    ("rod", "side", "prolate", "waist"),
    ("bowl", "rim", "biconcave", "dimple"),
    ("bowl", "concave", "biconcave", "waist"),
    ("bowl", "convex", "sphere", "north_pole"),
    ("tetrahedron", "corner", "oblate", "north_pole"),
    ("tetrahedron", "face", "oblate", "waist"),
    ("tetrahedron", "edge", "biconcave", "dimple"),
    ("sphere", "corner", "sphere", "waist"),
]


@pytest.mark.parametrize("shape, orientation, ves, site", CASES)
@pytest.mark.parametrize("gap", [0.0, 0.05])
def test_gap_and_direction(shape, orientation, ves, site, gap):
    V, F = vesicle(ves)
    PV, PF = particle(shape)
    center, q = place_particle(V, F, PV, PF, site, gap, orientation, shape=shape)
    assert q.shape == (4,) and np.linalg.norm(q) == pytest.approx(1.0)
    X = lab(center, q, PV)
    d = surface_distance(X, PF, V, F)
    point, normal, tangent = site_frame(V, F, site)
    if gap > 0:
        assert d == pytest.approx(gap, rel=1e-6)
    else:
        assert d < 1e-9
        # touching, not overlapping: a step out opens a gap, a step in overlaps
        assert surface_distance(X + 1e-4 * normal, PF, V, F) > 0.5e-4
        assert surface_distance(X - 1e-4 * normal, PF, V, F) == 0.0
    R = rotation_matrix(q)
    toward, along = BODY_DIRECTIONS[shape][orientation]
    assert np.allclose(R @ unit(toward), -normal, atol=1e-9)
    along = unit(np.asarray(along) - np.dot(along, unit(toward)) * unit(toward))
    assert np.allclose(R @ along, tangent, atol=1e-9)
    # the centre is on the normal line through the site, outside
    offset = center - point
    assert np.allclose(offset, np.dot(offset, normal) * normal, atol=1e-9)
    assert np.dot(offset, normal) > 0


def test_rod_axes():
    V, F = vesicle("prolate")
    PV, PF = particle("rod")
    _, normal, _ = site_frame(V, F, "waist")
    _, q = place_particle(V, F, PV, PF, "waist", 0.01, "tip", shape="rod")
    assert abs(rotation_matrix(q)[:, 2] @ normal) == pytest.approx(1.0, abs=1e-12)  # long axis along the normal
    _, q = place_particle(V, F, PV, PF, "waist", 0.01, "side", shape="rod")
    assert rotation_matrix(q)[:, 2] @ normal == pytest.approx(0.0, abs=1e-9)  # lying on the surface
    assert abs(rotation_matrix(q)[2, 2]) == pytest.approx(1.0, abs=1e-4)  # along the cigar's axis


def test_explicit_quaternion():
    V, F = vesicle("sphere")
    PV, PF = particle("cube")
    q0 = np.array([2.0, 0.3, -0.4, 0.1])
    center, q = place_particle(V, F, PV, PF, "north_pole", 0.02, "corner", quaternion=q0, shape="cube")
    assert np.allclose(q, q0 / np.linalg.norm(q0))
    assert surface_distance(lab(center, q, PV), PF, V, F) == pytest.approx(0.02, rel=1e-6)


def test_principal_body_frame():
    """As the case builder uses it: the particle in its principal frame, names still in the built frame."""
    V, F = vesicle("biconcave")
    PV, PF = particle("bowl")
    mp = mass_properties(PV, PF, 1.0)
    body = (PV - mp.center_of_mass) @ mp.principal_axes
    center, q = place_particle(V, F, body, PF, "waist", 0.03, "concave", shape="bowl", body_frame=mp.principal_axes)
    X = lab(center, q, body)
    assert surface_distance(X, PF, V, F) == pytest.approx(0.03, rel=1e-6)
    _, normal, _ = site_frame(V, F, "waist")
    concave_axis = mp.principal_axes.T @ np.array([0, 0, -1.0])  # built -z in the principal frame
    assert np.allclose(rotation_matrix(q) @ concave_axis, -normal, atol=1e-9)
    # nearly the same pose as placing the mesh as built: the bowl's centre of mass is on
    # its axis (to the mesh's asymmetry, ~1e-5), which here lies along the normal, so both
    # reference points are on the normal line
    c2, q2 = place_particle(V, F, PV, PF, "waist", 0.03, "concave", shape="bowl")
    assert np.allclose(X, lab(c2, q2, PV), atol=1e-4)


def test_orientation_names():
    assert set(orientation_names("cube")) == {"corner", "face", "edge", "identity"}
    assert set(orientation_names("rod")) == {"tip", "side", "identity"}
    assert set(orientation_names("bowl")) == {"rim", "concave", "convex", "face", "identity"}
    assert set(orientation_names("tetrahedron")) == {"corner", "face", "edge", "identity"}
    assert orientation_names("my_particle.stl") == ("identity",)
    with pytest.raises(ValueError, match="'corner' is not defined for particle shape 'rod'; valid: tip, side"):
        orientation_quaternion("rod", "corner", [0, 0, 1])
    with pytest.raises(ValueError, match="mesh file"):
        orientation_quaternion("shape.stl", "face", [0, 0, 1])
    assert np.allclose(orientation_quaternion("shape.stl", "identity", [0, 0, 1]), [1, 0, 0, 0])
    # face-down cube at the north pole is not turned at all
    assert np.allclose(orientation_quaternion("cube", "face", [0, 0, 1]), [1, 0, 0, 0])


def test_bad_gap():
    V, F = vesicle("sphere")
    PV, PF = particle("cube")
    with pytest.raises(ValueError, match="gap"):
        place_particle(V, F, PV, PF, "north_pole", -0.1, "corner", shape="cube")
