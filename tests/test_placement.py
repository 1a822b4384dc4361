"""Particle placement: sites, the requested surface gap, the named direction toward the membrane."""
import math
from functools import lru_cache

import numpy as np
import pytest
import trimesh

import naive_adhesion as naive
from vwsim.geometry.mass import mass_properties
from vwsim.geometry.particle import build_particle
from vwsim.geometry.placement import (BODY_DIRECTIONS, orientation_names, orientation_quaternion, place_particle,
                                      rotation_matrix, site_frame)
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
    point, normal, tangent = site_frame(V, F, site)
    # the gap against brute force over every vertex-triangle and edge-edge pair
    # (tests/naive_adhesion.py), which shares no code with place_particle
    if gap > 0:
        assert not naive.meshes_intersect(X, PF, V, F)
        assert naive.mesh_distance(X, PF, V, F) == pytest.approx(gap, rel=1e-6)
    else:
        assert naive.mesh_distance(X, PF, V, F) < 1e-9
        # touching, not overlapping: a step out opens a gap, a step in overlaps
        out = X + 1e-4 * normal
        assert not naive.meshes_intersect(out, PF, V, F) and naive.mesh_distance(out, PF, V, F) > 0.5e-4
        assert naive.meshes_intersect(X - 1e-4 * normal, PF, V, F)
    R = rotation_matrix(q)
    toward, along = BODY_DIRECTIONS[shape][orientation]
    assert np.allclose(R @ unit(toward), -normal, atol=1e-9)
    along = unit(np.asarray(along) - np.dot(along, unit(toward)) * unit(toward))
    assert np.allclose(R @ along, tangent, atol=1e-9)
    # the centre is on the normal line through the site, outside
    offset = center - point
    assert np.allclose(offset, np.dot(offset, normal) * normal, atol=1e-9)
    assert np.dot(offset, normal) > 0


def test_brute_force_mesh_distance_reference():
    """The reference itself: two unit cubes, edge to crossed edge, where the closest pair
    is two edges (no vertex comes within 0.5 of the other cube), and face to face."""
    a = trimesh.creation.box(extents=(1, 1, 1))
    b = trimesh.creation.box(extents=(1, 1, 1))
    a.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 4, [0, 0, 1]))  # edge along z at x = 1/sqrt2
    b.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 4, [0, 1, 0]))  # edge along y at x = -1/sqrt2
    for gap in (0.01, 0.3):
        shifted = b.vertices + [math.sqrt(2) + gap, 0, 0]
        assert not naive.meshes_intersect(a.vertices, a.faces, shifted, b.faces)
        assert naive.mesh_distance(a.vertices, a.faces, shifted, b.faces) == pytest.approx(gap, rel=1e-12)
        vertex_only = min(naive.closest_points(a.vertices, shifted, b.faces)[0].min(),
                          naive.closest_points(shifted, a.vertices, a.faces)[0].min())
        assert vertex_only > gap + 0.1  # the edge-edge pairs are what found it
    assert naive.meshes_intersect(a.vertices, a.faces, b.vertices + [math.sqrt(2) - 0.01, 0, 0], b.faces)
    c = trimesh.creation.box(extents=(1, 1, 1))
    assert naive.mesh_distance(c.vertices, c.faces, c.vertices + [1.25, 0.3, -0.2], c.faces) == pytest.approx(0.25)
    assert naive.meshes_intersect(c.vertices, c.faces, 0.2 * c.vertices, c.faces)  # one inside the other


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
    assert naive.mesh_distance(lab(center, q, PV), PF, V, F) == pytest.approx(0.02, rel=1e-6)


def test_principal_body_frame():
    """As the case builder uses it: the particle in its principal frame, names still in the built frame."""
    V, F = vesicle("biconcave")
    PV, PF = particle("bowl")
    mp = mass_properties(PV, PF, 1.0)
    body = (PV - mp.center_of_mass) @ mp.principal_axes
    center, q = place_particle(V, F, body, PF, "waist", 0.03, "concave", shape="bowl", body_frame=mp.principal_axes)
    X = lab(center, q, body)
    assert not naive.meshes_intersect(X, PF, V, F)
    assert naive.mesh_distance(X, PF, V, F) == pytest.approx(0.03, rel=1e-6)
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
