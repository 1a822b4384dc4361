"""Geometry kernels: equal to the slow references in tests/naive.py, and to analytic values."""
import functools

import numpy as np
import pytest
import scipy.integrate
import scipy.spatial
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from vwsim.geometry import kernels as gk
from vwsim.geometry.topology import build_topology

import naive


def _mesh(vertices, faces):
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    return vertices, faces, build_topology(faces, len(vertices))


def jittered_icosphere(subdivisions=2, seed=0, amplitude=0.25):
    """Unit icosphere with every coordinate moved by up to ``amplitude`` mean edge lengths."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    h = sphere.edges_unique_length.mean()
    return _mesh(sphere.vertices + amplitude * h * rng.uniform(-1, 1, sphere.vertices.shape), sphere.faces)


def random_star_mesh(seed, n=80):
    """Hull triangulation of random points on the unit sphere, then random radii in [0.7, 1.3].

    Closed, outward-oriented, non-convex, irregular (slivers and many obtuse triangles).
    """
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    faces = scipy.spatial.ConvexHull(points).simplices.astype(np.int64)
    inward = np.einsum("ij,ij->i", points[faces[:, 0]], np.cross(points[faces[:, 1]], points[faces[:, 2]])) < 0
    faces[inward] = faces[inward][:, ::-1]
    return _mesh(points * rng.uniform(0.7, 1.3, size=(n, 1)), faces)


def jittered_torus(seed=3):
    torus = trimesh.creation.torus(1.0, 0.35, major_sections=24, minor_sections=12)
    rng = np.random.default_rng(seed)
    return _mesh(torus.vertices + 0.02 * rng.uniform(-1, 1, torus.vertices.shape), torus.faces)


MESHES = {
    "jittered_icosphere": jittered_icosphere,
    "random_star_1": functools.partial(random_star_mesh, 1),
    "random_star_2": functools.partial(random_star_mesh, 2),
    "jittered_torus": jittered_torus,
}


@functools.cache
def mesh(name):
    return MESHES[name]()


def assert_close(fast, slow):
    """Equal to 1e-12, relative to the largest reference value."""
    slow = np.asarray(slow, dtype=np.float64)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12 * max(np.abs(slow).max(), 1e-300))


def rotation(quaternion):
    w, x, y, z = np.asarray(quaternion) / np.linalg.norm(quaternion)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


# --- fast kernels equal the naive references ---------------------------------------------

mesh_names = pytest.mark.parametrize("name", list(MESHES))


def test_test_meshes_are_irregular():
    for name in MESHES:
        vertices, faces, _ = mesh(name)
        assert (naive.naive_corner_angles(vertices, faces) > np.pi / 2).any(), name


@mesh_names
def test_face_quantities_match_naive(name):
    vertices, faces, _ = mesh(name)
    assert_close(gk.face_area_vectors(vertices, faces), naive.naive_face_area_vectors(vertices, faces))
    areas, normals = gk.face_areas_normals(vertices, faces)
    ref_areas, ref_normals = naive.naive_face_areas_normals(vertices, faces)
    assert_close(areas, ref_areas)
    assert_close(normals, ref_normals)
    assert_close(gk.enclosed_volume(vertices, faces), naive.naive_enclosed_volume(vertices, faces))
    assert_close(gk.total_area(vertices, faces), naive.naive_total_area(vertices, faces))
    assert_close(gk.corner_angles(vertices, faces), naive.naive_corner_angles(vertices, faces))
    assert_close(gk.min_angle(vertices, faces), naive.naive_min_angle(vertices, faces))


@mesh_names
def test_vertex_areas_match_naive(name):
    vertices, faces, _ = mesh(name)
    assert_close(gk.barycentric_vertex_areas(vertices, faces), naive.naive_barycentric_vertex_areas(vertices, faces))
    assert_close(gk.mixed_vertex_areas(vertices, faces), naive.naive_mixed_vertex_areas(vertices, faces))


@mesh_names
def test_edge_quantities_match_naive(name):
    vertices, faces, topology = mesh(name)
    edges = topology.edges
    assert_close(gk.cotan_weights(vertices, topology), naive.naive_cotan_weights(vertices, faces, edges))
    assert_close(gk.edge_lengths(vertices, edges), naive.naive_edge_lengths(vertices, edges))
    assert_close(gk.edge_length_spread(vertices, edges), naive.naive_edge_length_spread(vertices, edges))


@mesh_names
def test_curvature_and_pseudonormals_match_naive(name):
    vertices, faces, topology = mesh(name)
    k_vec, h = gk.mean_curvature(vertices, topology)
    ref_k, ref_h = naive.naive_mean_curvature(vertices, faces)
    assert_close(k_vec, ref_k)
    assert_close(h, ref_h)
    ref_vertex = naive.naive_vertex_pseudonormals(vertices, faces)
    ref_edge = naive.naive_edge_pseudonormals(vertices, faces, topology.edges)
    assert_close(gk.vertex_pseudonormals(vertices, faces), ref_vertex)
    assert_close(gk.edge_pseudonormals(vertices, topology), ref_edge)
    vertex_pn, edge_pn, face_pn = gk.pseudonormals(vertices, topology)
    assert_close(vertex_pn, ref_vertex)
    assert_close(edge_pn, ref_edge)
    assert_close(face_pn, naive.naive_face_areas_normals(vertices, faces)[1])


# --- exact identities ----------------------------------------------------------------------


@mesh_names
def test_vertex_areas_sum_to_total_area(name):
    vertices, faces, _ = mesh(name)
    area = gk.total_area(vertices, faces)
    np.testing.assert_allclose(gk.mixed_vertex_areas(vertices, faces).sum(), area, rtol=1e-13)
    np.testing.assert_allclose(gk.barycentric_vertex_areas(vertices, faces).sum(), area, rtol=1e-13)


@mesh_names
def test_closed_mesh_area_vectors_sum_to_zero_and_angles_to_pi(name):
    vertices, faces, _ = mesh(name)
    assert np.abs(gk.face_area_vectors(vertices, faces).sum(axis=0)).max() < 1e-13
    np.testing.assert_allclose(gk.corner_angles(vertices, faces).sum(axis=1), np.pi, rtol=1e-14)


def test_mixed_areas_of_single_triangles():
    faces = np.array([[0, 1, 2]])
    equilateral = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]])
    area = np.sqrt(3) / 4
    np.testing.assert_allclose(gk.mixed_vertex_areas(equilateral, faces), area / 3, rtol=1e-14)
    obtuse_at_2 = np.array([[0.0, 0, 0], [1, 0, 0], [0.3, 0.2, 0]])
    np.testing.assert_allclose(gk.mixed_vertex_areas(obtuse_at_2, faces), [0.025, 0.025, 0.05], rtol=1e-14)
    right_at_0 = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0]])  # both formulas agree: A/2, A/4, A/4
    np.testing.assert_allclose(gk.mixed_vertex_areas(right_at_0, faces), [0.5, 0.25, 0.25], rtol=1e-14)


def test_regular_tetrahedron_quality_metrics():
    vertices = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    vertices, faces, topology = _mesh(vertices, [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    np.testing.assert_allclose(gk.min_angle(vertices, faces), np.pi / 3, rtol=1e-14)
    np.testing.assert_allclose(gk.edge_lengths(vertices, topology.edges), np.sqrt(8), rtol=1e-14)
    assert gk.edge_length_spread(vertices, topology.edges) < 1e-15
    np.testing.assert_allclose(gk.enclosed_volume(vertices, faces), 8 / 3, rtol=1e-14)


# --- analytic shapes ------------------------------------------------------------------------


def icosphere(subdivisions, radius=1.0):
    sphere = trimesh.creation.icosphere(subdivisions, radius)
    return _mesh(sphere.vertices, sphere.faces)


@pytest.mark.parametrize("k", range(5))
def test_icosphere_counts(k):
    vertices, faces, topology = icosphere(k)
    assert len(vertices) == 10 * 4 ** k + 2
    assert len(faces) == 20 * 4 ** k
    assert topology.n_edges == 30 * 4 ** k


def test_sphere_area_and_volume_converge():
    radius = 1.7
    area_errors, volume_errors = [], []
    for k in range(1, 6):
        vertices, faces, _ = icosphere(k, radius)
        area_errors.append(1 - gk.total_area(vertices, faces) / (4 * np.pi * radius ** 2))
        volume_errors.append(1 - gk.enclosed_volume(vertices, faces) / (4 / 3 * np.pi * radius ** 3))
    for errors in (area_errors, volume_errors):
        errors = np.array(errors)
        assert np.all(errors > 0)  # inscribed polyhedron
        np.testing.assert_allclose(errors[:-1] / errors[1:], 4.0, rtol=0.1)  # O(h^2)
    assert area_errors[-1] < 5e-4 and volume_errors[-1] < 1e-3


def ellipsoid_area(a, b, c):
    """Exact surface area of the ellipsoid with semi-axes a, b, c by quadrature."""
    def integrand(theta, phi):
        s = np.sin(theta)
        return s * np.sqrt((b * c * s * np.cos(phi)) ** 2 + (a * c * s * np.sin(phi)) ** 2
                           + (a * b * np.cos(theta)) ** 2)
    value, _ = scipy.integrate.dblquad(integrand, 0, 2 * np.pi, 0, np.pi, epsabs=1e-12, epsrel=1e-12)
    return value


def test_ellipsoid_area_and_volume_converge():
    axes = np.array([1.3, 0.8, 0.5])
    np.testing.assert_allclose(ellipsoid_area(1.0, 1.0, 1.0), 4 * np.pi, rtol=1e-12)
    exact_area = ellipsoid_area(*axes)
    exact_volume = 4 / 3 * np.pi * axes.prod()
    area_errors, volume_errors = [], []
    for k in range(1, 6):
        vertices, faces, _ = icosphere(k)
        vertices = np.ascontiguousarray(vertices * axes)
        area_errors.append(abs(1 - gk.total_area(vertices, faces) / exact_area))
        volume_errors.append(abs(1 - gk.enclosed_volume(vertices, faces) / exact_volume))
    for errors in (area_errors, volume_errors):
        assert np.all(np.diff(errors) < 0)
        assert errors[-1] < 1e-3
        assert errors[-1] < errors[0] / 100


def test_sphere_mean_curvature_is_inverse_radius():
    radius = 2.5
    errors, tilts = [], []
    for k in range(2, 6):
        vertices, _, topology = icosphere(k, radius)
        k_vec, h = gk.mean_curvature(vertices, topology)
        errors.append(np.abs(h * radius - 1).max())
        cosines = np.einsum("ij,ij->i", k_vec, vertices) / (np.linalg.norm(k_vec, axis=1) * radius)
        tilts.append(np.arccos(min(cosines.min(), 1.0)))  # largest angle between K_i and the radius
    assert np.all(np.diff(errors) < 0) and errors[-1] < 3e-6  # |H R - 1| = O(h^2)
    assert np.all(np.diff(tilts) < 0) and tilts[-1] < 3e-3  # direction of K: O(h)


def test_sign_conventions_flip_with_orientation():
    vertices, faces, topology = icosphere(3)
    _, normals = gk.face_areas_normals(vertices, faces)
    centroids = vertices[faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", normals, centroids) > 0)
    assert np.all(np.einsum("ij,ij->i", gk.vertex_pseudonormals(vertices, faces), vertices) > 0.99)
    assert gk.enclosed_volume(vertices, faces) > 0
    assert np.all(gk.mean_curvature(vertices, topology)[1] > 0)
    flipped, flipped_faces, flipped_topology = _mesh(vertices, faces[:, ::-1])
    np.testing.assert_allclose(gk.enclosed_volume(flipped, flipped_faces), -gk.enclosed_volume(vertices, faces))
    assert np.all(gk.mean_curvature(flipped, flipped_topology)[1] < 0)


def test_dimple_has_negative_mean_curvature():
    vertices, _, topology = icosphere(3)
    vertices[0] *= 0.9  # push one vertex in: concave there, seen from outside
    h = gk.mean_curvature(vertices, topology)[1]
    assert h[0] < 0
    assert np.all(h[topology.vn_idx[topology.vn_ptr[0]:topology.vn_ptr[1]]] > 0)


def test_cube_pseudonormals():
    box = trimesh.creation.box()
    vertices, faces, topology = _mesh(box.vertices, box.faces)

    def unit_sign(points):
        s = np.sign(points)
        return s / np.linalg.norm(s, axis=1, keepdims=True)

    corners = vertices[faces]
    face_axis = np.where(np.all(corners == corners[:, :1], axis=1), np.sign(corners[:, 0]), 0.0)

    vertex_pn, edge_pn, face_pn = gk.pseudonormals(vertices, topology)
    # corners (+-1, +-1, +-1)/sqrt3, cube edges (+-1, +-1, 0)/sqrt2, face diagonals the face axis
    np.testing.assert_allclose(vertex_pn, unit_sign(vertices), atol=1e-15)
    np.testing.assert_allclose(edge_pn, unit_sign(vertices[topology.edges].mean(axis=1)), atol=1e-15)
    np.testing.assert_allclose(face_pn, face_axis, atol=1e-15)
    assert np.sum(np.abs(edge_pn).max(axis=1) < 0.9) == 12  # the 12 cube edges
    np.testing.assert_allclose(np.abs(vertex_pn), 1 / np.sqrt(3), rtol=1e-15)


# --- invariance under rigid motions ---------------------------------------------------------

quaternions = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)
translations = st.tuples(*[st.floats(-10, 10)] * 3)


@settings(max_examples=25, deadline=None)
@given(quaternion=quaternions, translation=translations)
def test_rigid_motion_invariance(quaternion, translation):
    vertices, faces, topology = mesh("random_star_1")
    moved = np.ascontiguousarray(vertices @ rotation(quaternion).T + np.array(translation))
    np.testing.assert_allclose(gk.total_area(moved, faces), gk.total_area(vertices, faces), rtol=1e-12)
    np.testing.assert_allclose(gk.face_areas_normals(moved, faces)[0], gk.face_areas_normals(vertices, faces)[0],
                               rtol=1e-10)
    np.testing.assert_allclose(gk.mixed_vertex_areas(moved, faces), gk.mixed_vertex_areas(vertices, faces),
                               rtol=1e-10)
    np.testing.assert_allclose(gk.enclosed_volume(moved, faces), gk.enclosed_volume(vertices, faces), rtol=1e-10)
    np.testing.assert_allclose(gk.min_angle(moved, faces), gk.min_angle(vertices, faces), rtol=1e-10)
    np.testing.assert_allclose(gk.mean_curvature(moved, topology)[1], gk.mean_curvature(vertices, topology)[1],
                               rtol=1e-8, atol=1e-8)


@settings(max_examples=25, deadline=None)
@given(quaternion=quaternions, translation=translations)
def test_open_mesh_volume_depends_on_origin(quaternion, translation):
    """Without two faces the mesh is open: rotations about the origin keep V, translations
    add t . (sum_f S_f) / 3, which vanishes only for a closed mesh."""
    vertices, faces, _ = mesh("jittered_icosphere")
    faces = np.ascontiguousarray(faces[2:])
    volume = gk.enclosed_volume(vertices, faces)
    rotated = np.ascontiguousarray(vertices @ rotation(quaternion).T)
    np.testing.assert_allclose(gk.enclosed_volume(rotated, faces), volume, rtol=1e-12)
    t = np.array(translation)
    expected_shift = t @ gk.face_area_vectors(vertices, faces).sum(axis=0) / 3
    shifted = gk.enclosed_volume(np.ascontiguousarray(vertices + t), faces)
    np.testing.assert_allclose(shifted - volume, expected_shift, atol=1e-12 * (1 + np.abs(t).max()))


# --- wrappers ---------------------------------------------------------------------------


def test_out_buffers_are_filled_in_place():
    vertices, faces, topology = mesh("jittered_icosphere")
    n, nf, ne = len(vertices), len(faces), topology.n_edges
    out = np.full(n, np.nan)
    assert gk.mixed_vertex_areas(vertices, faces, out=out) is out
    assert_close(out, gk.mixed_vertex_areas(vertices, faces))
    out_k, out_h = np.empty((n, 3)), np.empty(n)
    k_vec, h = gk.mean_curvature(vertices, topology, out_k=out_k, out_h=out_h)
    assert k_vec is out_k and h is out_h
    for function, args, shape in [
        (gk.face_area_vectors, (vertices, faces), (nf, 3)),
        (gk.barycentric_vertex_areas, (vertices, faces), (n,)),
        (gk.cotan_weights, (vertices, topology), (ne,)),
        (gk.vertex_pseudonormals, (vertices, faces), (n, 3)),
        (gk.edge_pseudonormals, (vertices, topology), (ne, 3)),
        (gk.corner_angles, (vertices, faces), (nf, 3)),
        (gk.edge_lengths, (vertices, topology.edges), (ne,)),
    ]:
        out = np.full(shape, np.nan)
        assert function(*args, out=out) is out
        np.testing.assert_array_equal(out, function(*args))


def test_wrappers_reject_bad_arrays():
    vertices, faces, topology = mesh("jittered_icosphere")
    with pytest.raises(ValueError, match="vertices"):
        gk.total_area(vertices.astype(np.float32), faces)
    with pytest.raises(ValueError, match="vertices"):
        gk.total_area(np.asfortranarray(vertices), faces)
    with pytest.raises(ValueError, match="faces"):
        gk.total_area(vertices, faces.astype(np.int32))
    with pytest.raises(ValueError, match="outside"):
        gk.total_area(vertices[:-1].copy(), faces)
    with pytest.raises(ValueError, match="topology"):
        gk.cotan_weights(vertices[:-1].copy(), topology)
    with pytest.raises(ValueError, match="out"):
        gk.face_area_vectors(vertices, faces, out=np.empty((len(faces), 2)))
