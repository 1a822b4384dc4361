"""Particle meshes: every shape at its default and at the paper's 252/702/2802 vertices;
closed and checked, vertex count met, volumes against independently computed references."""
import math
from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import quad

from vwsim.geometry.checks import check_mesh, load_mesh, signed_volume
from vwsim.geometry.particle import (DEFAULT_VERTICES, PARTICLE_DEFAULTS, build_particle, reference_area,
                                     reference_volume)
from vwsim.geometry.vesicle import surface_area

SHAPES = ["sphere", "cube", "rod", "rounded_cube", "bowl", "tetrahedron"]


def particle(shape, n=None, **params):
    return _particle(shape, DEFAULT_VERTICES[shape] if n is None else n, **params)


@lru_cache(maxsize=None)
def _particle(shape, n, **params):
    return build_particle(shape, n, **params)


def min_angle_and_spread(V, F):
    e = np.stack([V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 1]], V[F[:, 0]] - V[F[:, 2]]], axis=1)
    L = np.linalg.norm(e, axis=2)
    cos = [np.einsum("ij,ij->i", -e[:, k - 1], e[:, k]) / (L[:, k - 1] * L[:, k]) for k in range(3)]
    return math.degrees(np.arccos(np.clip(np.max(cos), -1, 1))), L.std() / L.mean()


# --- references computed here, independently of vwsim's formulas --------------------

def tetra_steiner(s, r):
    """Volume and area of a regular tetrahedron (edge s) + ball r from its geometry."""
    P = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) * s / (2 * math.sqrt(2))
    vol = abs(np.linalg.det(P[1:] - P[0])) / 6
    n1 = np.cross(P[1] - P[0], P[2] - P[0])
    n2 = np.cross(P[3] - P[0], P[1] - P[0])
    dihedral = math.pi - math.acos(np.dot(n1, n2) / np.linalg.norm(n1) / np.linalg.norm(n2))
    faces = 4 * math.sqrt(3) / 4 * s**2
    wedge = 6 * s * (math.pi - dihedral) / 2
    return vol + faces * r + wedge * r**2 + 4 / 3 * math.pi * r**3, faces + 2 * wedge * r + 4 * math.pi * r**2


def bowl_volume(a=0.33, c=0.24, D=0.27, R=0.33):
    top = lambda r: c * math.sqrt(max(1 - (r / a) ** 2, 0.0))  # noqa: E731
    bottom = lambda r: -top(r) + (D * math.cos(math.pi * r / (2 * R)) if r < R else 0.0)  # noqa: E731
    return quad(lambda r: 2 * math.pi * r * (top(r) - bottom(r)), 0, a, limit=200)[0]


REFERENCE_VOLUME = {
    "sphere": 4 / 3 * math.pi * 0.3**3,
    "cube": 8 * 0.2**3 * math.gamma(1 + 1 / 6) ** 3 / math.gamma(1 + 3 / 6),
    # cross-section at height z is a disc of radius a (1 - |z/b|^n)^(1/n)
    "rod": quad(lambda z: math.pi * (0.15 * (1 - abs(z / 0.3) ** 6) ** (1 / 6)) ** 2, -0.3, 0.3)[0],
    "rounded_cube": 0.2**3 + 6 * 0.2**2 * 0.2 + 3 * math.pi * 0.2 * 0.2**2 + 4 / 3 * math.pi * 0.2**3,
    "tetrahedron": tetra_steiner(0.6 - 2 * math.sqrt(6) * 0.05, 0.05)[0],
    "bowl": bowl_volume(),
}
REFERENCE_AREA = {
    "sphere": 4 * math.pi * 0.3**2,
    "rounded_cube": 6 * 0.2**2 + 6 * math.pi * 0.2 * 0.2 + 4 * math.pi * 0.2**2,
    "tetrahedron": tetra_steiner(0.6 - 2 * math.sqrt(6) * 0.05, 0.05)[1],
}


def test_paper_defaults():
    assert PARTICLE_DEFAULTS["sphere"] == {"radius": 0.3}
    assert PARTICLE_DEFAULTS["cube"] == {"R_p": 0.2, "n": 6}
    assert PARTICLE_DEFAULTS["rod"] == {"a": 0.15, "b": 0.3, "n": 6}
    assert PARTICLE_DEFAULTS["rounded_cube"] == {"edge": 0.6, "radius": 0.2, "edge_is": "overall"}
    assert PARTICLE_DEFAULTS["bowl"] == {"a": 0.33, "c": 0.24, "D_max": 0.27, "R_bowl": 0.33}
    assert PARTICLE_DEFAULTS["tetrahedron"] == {"edge": 0.6, "radius": 0.05, "edge_is": "overall"}
    assert all("vertices" not in p for p in PARTICLE_DEFAULTS.values())


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("n", [None, 252, 702, 2802])
def test_shape_builds_closed_uniform_and_with_the_right_volume(shape, n):
    V, F = particle(shape, n)
    assert V.dtype == np.float64 and F.dtype == np.int64 and V.flags.c_contiguous and F.flags.c_contiguous
    assert len(V) == (DEFAULT_VERTICES[shape] if n is None else n)
    check_mesh(V, F, shape)
    # vertices on the smooth surface: the mesh is an inscribed polyhedron, its volume is a
    # little low, by O(h^2) ~ 1/N (1% at ~700 vertices, 0.3% at 2802)
    rel = signed_volume(V, F) / REFERENCE_VOLUME[shape] - 1
    assert -10 / len(V) < rel < 0
    if len(V) >= 2802:
        assert abs(rel) < 0.01
    assert reference_volume(shape) == pytest.approx(REFERENCE_VOLUME[shape], rel=1e-9)
    if shape in REFERENCE_AREA:
        rel_area = surface_area(V, F) / REFERENCE_AREA[shape] - 1
        assert -7 / len(V) < rel_area < 0
        assert reference_area(shape) == pytest.approx(REFERENCE_AREA[shape], rel=1e-12)
    angle, spread = min_angle_and_spread(V, F)
    assert angle > 30 and spread < 0.12


def test_sphere_uses_the_icosphere_at_icosphere_counts():
    V, F = particle("sphere", 642)
    assert np.allclose(np.linalg.norm(V, axis=1), 0.3, rtol=1e-14)
    V, F = particle("sphere", 602)
    assert len(V) == 602 and np.allclose(np.linalg.norm(V, axis=1), 0.3, rtol=1e-14)


def test_body_frames_as_built():
    V, _ = particle("cube")
    assert np.allclose(V.max(axis=0), 0.2, rtol=1e-3)  # faces at +-R_p on x, y, z
    V, _ = particle("rod")
    assert np.ptp(V[:, 2]) == pytest.approx(0.6, rel=2e-3) and np.ptp(V[:, 0]) == pytest.approx(0.3, rel=2e-3)
    V, _ = particle("bowl")
    r = np.hypot(V[:, 0], V[:, 1])
    assert V[:, 2].max() == pytest.approx(0.24, rel=3e-3)
    assert V[r < 0.04, 2].min() == pytest.approx(0.03, abs=3e-3)  # bottom centre raised to -0.24 + 0.27
    assert V[:, 2].min() < -0.05  # the rim is the lowest part: concave face toward -z
    assert np.ptp(V[:, 0]) == pytest.approx(0.66, rel=2e-3)


def test_rounded_cube_edge_readings():
    V, _ = particle("rounded_cube")
    assert np.ptp(V, axis=0) == pytest.approx([0.6, 0.6, 0.6], rel=1e-3)  # overall edge 0.6
    V, _ = particle("rounded_cube", 252, edge_is="inner")
    assert np.ptp(V, axis=0) == pytest.approx([1.0, 1.0, 1.0], rel=1e-2)  # inner 0.6 + 2 r
    assert reference_volume("rounded_cube", edge_is="inner") == pytest.approx(
        0.6**3 + 6 * 0.36 * 0.2 + 3 * math.pi * 0.6 * 0.04 + 4 / 3 * math.pi * 0.008)


def test_tetrahedron_faces_are_flush_with_the_edge_06_tetrahedron():
    V, _ = particle("tetrahedron", 2802)
    inradius = 0.6 / (2 * math.sqrt(6))
    for corner in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]):
        face_normal = -np.asarray(corner) / math.sqrt(3)
        assert (V @ face_normal).max() == pytest.approx(inradius, rel=1e-6)
    # the corners are rounded: they stop 2 r = 0.1 short of the sharp corners
    assert np.linalg.norm(V, axis=1).max() == pytest.approx(3 * inradius - 0.1, rel=1e-3)


@pytest.mark.parametrize("shape, params, message", [
    ("cube", {"R": 0.2}, "unknown parameter"),
    ("rod", {"n": 1}, "n must be >= 2"),
    ("rounded_cube", {"radius": 0.4}, "leaves no inner cube"),
    ("tetrahedron", {"radius": 0.2}, "leaves no inner tetrahedron"),
    ("rounded_cube", {"edge_is": "outer"}, "edge_is"),
    ("bowl", {"R_bowl": 0.4}, "must not exceed"),
    ("bowl", {"D_max": 0.6}, "cuts through"),
    ("sphere", {"radius": -1.0}, "positive"),
    ("hexagon", {}, "unknown particle shape"),
])
def test_bad_parameters(shape, params, message):
    with pytest.raises(ValueError, match=message):
        build_particle(shape, 252, **params)


def test_bad_vertex_count():
    with pytest.raises(ValueError, match="vertices"):
        build_particle("cube", 5)


def test_file_particle_is_read_as_stored(tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=(0.3, 0.2, 0.1))
    box.apply_translation([1.0, 2.0, 3.0])
    path = tmp_path / "box.stl"
    box.export(path)
    V, F = build_particle("file", path=path)
    assert len(V) == 8 and len(F) == 12  # the STL soup's corners joined, nothing else done
    assert np.allclose(V.mean(axis=0), [1.0, 2.0, 3.0])  # not centred
    assert signed_volume(V, F) == pytest.approx(0.3 * 0.2 * 0.1, rel=1e-5)  # STL is float32
    assert np.array_equal(load_mesh(path)[1], F)
