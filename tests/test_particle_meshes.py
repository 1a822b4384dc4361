"""Particle meshes: every shape at its default and at the paper's 252/702/2802 vertices;
closed and checked, vertex count met, volumes against independently computed references
(closed forms, quadrature, and manifold3d hulls of corner spheres for the rounded shapes)."""
import math
from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import quad

from vwsim.geometry.checks import check_mesh, load_mesh, signed_volume
from vwsim.geometry.particle import (DEFAULT_VERTICES, PARTICLE_DEFAULTS, build_particle, reference_area,
                                     reference_volume, secant_offset)
from vwsim.geometry.vesicle import icosphere, surface_area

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
    # an inscribed polyhedron would be low by O(h^2) ~ 10/N (2-3.5% at 252 vertices); the
    # secant offset cancels that term, so every count is within 1% and well inside 2/N
    rel = signed_volume(V, F) / REFERENCE_VOLUME[shape] - 1
    assert abs(rel) < 0.01
    assert abs(rel) < 2 / len(V)
    assert reference_volume(shape) == pytest.approx(REFERENCE_VOLUME[shape], rel=1e-9)
    if shape in REFERENCE_AREA:
        rel_area = surface_area(V, F) / REFERENCE_AREA[shape] - 1
        assert abs(rel_area) < 5 / len(V)
        assert reference_area(shape) == pytest.approx(REFERENCE_AREA[shape], rel=1e-12)
    angle, spread = min_angle_and_spread(V, F)
    assert angle > 30 and spread < 0.12


def test_sphere_uses_the_icosphere_at_icosphere_counts():
    V, F = particle("sphere", 642)
    assert np.array_equal(F, icosphere(642)[1])  # the subdivided icosahedron's connectivity
    # directions kept (to the mesh normals' 1e-5 tilt); radii just outside R by the secant
    # offset (a^2 / 8R ~ 0.3%)
    r = np.linalg.norm(V, axis=1)
    assert np.allclose(V / r[:, None], icosphere(642)[0], atol=1e-4)
    assert np.all((r > 0.3) & (r < 0.3 * 1.004))
    V, F = particle("sphere", 602)
    r = np.linalg.norm(V, axis=1)
    assert len(V) == 602 and np.all((r > 0.3) & (r < 0.3 * 1.005))


def test_secant_offset_from_local_geometry():
    """On a sphere the offset is the triangles' mean gap (1/24) sum |e|^2 / R, with no
    knowledge of the volume; flat regions are not moved; concave regions move inward."""
    U, F = icosphere(642)
    for R in (0.3, 2.0):
        d = secant_offset(R * U, F, U)
        A = np.linalg.norm(np.cross(U[F[:, 1]] - U[F[:, 0]], U[F[:, 2]] - U[F[:, 0]]), axis=1) / 2
        e2 = sum(np.sum((U[F[:, k]] - U[F[:, (k + 1) % 3]]) ** 2, axis=1) for k in range(3))
        expect = np.bincount(F.ravel(), np.repeat(A * R * e2 / 24, 3)) / np.bincount(F.ravel(), np.repeat(A, 3))
        assert np.allclose(d, expect, rtol=1e-12)
        # inscribed volume deficit ~ 3 d / R, which the offset cancels to O(h^4)
        assert signed_volume(R * U, F) / (4 / 3 * math.pi * R**3) - 1 < -0.008
        W = R * U + d[:, None] * U
        assert abs(signed_volume(W, F) / (4 / 3 * math.pi * R**3) - 1) < 1e-4
    assert np.allclose(secant_offset(R * U, F, -U), -secant_offset(R * U, F, U))  # inside-out: inward
    V, F = particle("tetrahedron", 2802)
    inradius = 0.6 / (2 * math.sqrt(6))
    on_face = np.abs(V @ (-np.ones(3) / math.sqrt(3)) - inradius) < 1e-9
    assert on_face.sum() > 100  # the flat face's interior vertices did not move


def as_manifold(V, F):
    import manifold3d

    M = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=V, tri_verts=F.astype(np.uint64)))
    assert M.status() == manifold3d.Error.NoError
    return M


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("n", [252, 702, 2802])
def test_manifold3d_accepts_the_meshes(shape, n):
    V, F = particle(shape, n)
    M = as_manifold(V, F)
    assert M.genus() == 0 and M.num_vert() == n and M.num_tri() == len(F)
    assert M.volume() == pytest.approx(signed_volume(V, F), rel=1e-9)
    assert M.surface_area() == pytest.approx(surface_area(V, F), rel=1e-9)


@pytest.mark.parametrize("shape, corners, r", [
    ("rounded_cube", 0.1 * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]), 0.2),
    ("tetrahedron", (0.6 - 2 * math.sqrt(6) * 0.05) / (2 * math.sqrt(2))
     * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]), 0.05),
])
def test_rounded_shapes_against_manifold3d_hull_of_corner_spheres(shape, corners, r):
    """K + B_r = convex hull of balls of radius r at K's corners, built independently by
    manifold3d; its (inscribed, polygonal) volume converges to Steiner's from below."""
    import manifold3d

    hull = {}
    for seg in (64, 256):
        balls = [manifold3d.Manifold.sphere(r, seg).translate(tuple(c)) for c in corners]
        hull[seg] = manifold3d.Manifold.batch_hull(balls)
        assert hull[seg].status() == manifold3d.Error.NoError and hull[seg].genus() == 0
    assert hull[64].volume() < hull[256].volume() < REFERENCE_VOLUME[shape]
    assert hull[256].volume() == pytest.approx(REFERENCE_VOLUME[shape], rel=5e-4)
    for n in (252, 702, 2802):
        V, F = particle(shape, n)
        assert signed_volume(V, F) == pytest.approx(hull[256].volume(), rel=0.01)
        # the two solids nearly coincide: their symmetric difference is a small fraction
        ours = as_manifold(V, F)
        sym = (ours - hull[256]).volume() + (hull[256] - ours).volume()
        assert sym < (0.02 if n == 252 else 0.01) * REFERENCE_VOLUME[shape]


def test_body_frames_as_built():
    # extents: the smooth solid's, plus at most the secant offset (< 0.5% of the size at 702)
    V, _ = particle("cube")
    assert np.allclose(V.max(axis=0), 0.2, rtol=1e-3)  # faces at +-R_p on x, y, z
    V, _ = particle("rod")
    assert np.ptp(V[:, 2]) == pytest.approx(0.6, rel=4e-3) and np.ptp(V[:, 0]) == pytest.approx(0.3, rel=4e-3)
    V, _ = particle("bowl")
    r = np.hypot(V[:, 0], V[:, 1])
    assert V[:, 2].max() == pytest.approx(0.24, rel=5e-3)
    assert V[r < 0.04, 2].min() == pytest.approx(0.03, abs=3e-3)  # bottom centre raised to -0.24 + 0.27
    assert V[:, 2].min() < -0.05  # the rim is the lowest part: concave face toward -z
    assert np.ptp(V[:, 0]) == pytest.approx(0.66, rel=4e-3)


def test_rounded_cube_edge_readings():
    V, _ = particle("rounded_cube")
    assert np.ptp(V, axis=0) == pytest.approx([0.6, 0.6, 0.6], rel=4e-3)  # overall edge 0.6 (+ offset)
    V, _ = particle("rounded_cube", 252, edge_is="inner")
    # inner 0.6 + 2 r; at 252 vertices the offset of the rounded edges (a^2 / 8r) adds ~1%
    assert np.ptp(V, axis=0) == pytest.approx([1.0, 1.0, 1.0], rel=2e-2)
    assert reference_volume("rounded_cube", edge_is="inner") == pytest.approx(
        0.6**3 + 6 * 0.36 * 0.2 + 3 * math.pi * 0.6 * 0.04 + 4 / 3 * math.pi * 0.008)


def test_tetrahedron_faces_are_flush_with_the_edge_06_tetrahedron():
    V, _ = particle("tetrahedron", 2802)
    inradius = 0.6 / (2 * math.sqrt(6))
    for corner in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]):
        face_normal = -np.asarray(corner) / math.sqrt(3)
        height = V @ face_normal
        # the flat face's vertices lie in the plane exactly (the secant offset is zero on
        # flat parts); vertices on the rounded edges next to it are pushed out by their offset
        assert np.sum(np.abs(height - inradius) < 1e-6 * inradius) > 100
        assert height.max() == pytest.approx(inradius, rel=3e-3)
    # the corners are rounded: they stop 2 r = 0.1 short of the sharp corners
    assert np.linalg.norm(V, axis=1).max() == pytest.approx(3 * inradius - 0.1, rel=3e-3)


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
