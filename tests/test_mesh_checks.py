"""check_mesh names each defect; load_mesh reads files or says why not."""

import numpy as np
import pytest

from vwsim.errors import MeshError
from vwsim.geometry.checks import (check_mesh, load_mesh, segment_crosses_triangle, self_intersections,
                                   triangle_triangle_distance)
from vwsim.geometry.vesicle import icosphere


def sphere(n=162, center=(0.0, 0.0, 0.0), radius=1.0):
    V, F = icosphere(n)
    return V * radius + np.asarray(center), F


def two(m1, m2):
    (V1, F1), (V2, F2) = m1, m2
    return np.concatenate([V1, V2]), np.concatenate([F1, F2 + len(V1)])


def defect(V, F):
    with pytest.raises(MeshError) as info:
        check_mesh(V, F, "test.ply")
    assert info.value.source == "test.ply"
    return info.value.message


def test_good_meshes_pass():
    check_mesh(*sphere(), "ok")
    check_mesh(*sphere(10242), "ok")


def test_hole():
    V, F = sphere()
    assert "not closed" in defect(V, F[1:])


def test_flipped_face():
    V, F = sphere()
    F = F.copy()
    F[7] = F[7, ::-1]
    msg = defect(V, F)
    assert "inconsistent winding" in msg and "fix_winding" in msg


def test_inverted_mesh():
    V, F = sphere()
    msg = defect(V, F[:, ::-1])
    assert "inward normals" in msg and "fix_normals" in msg


def test_two_components():
    msg = defect(*two(sphere(), sphere(center=(3, 0, 0))))
    assert "2 connected components" in msg and "self-intersecting" not in msg


def test_overlapping_spheres_self_intersect():
    msg = defect(*two(sphere(), sphere(center=(1.0, 0.3, 0.2))))
    assert "self-intersecting" in msg
    assert "2 connected components" in msg  # every defect found is named


def test_folded_surface_self_intersects():
    V, F = sphere(642)
    V = V.copy()
    V[0] = [0.0, 0.0, -1.5]  # pull the north pole through the south pole
    msg = defect(V, F)
    assert "self-intersecting" in msg and "component" not in msg


def test_degenerate_face():
    V, F = sphere()
    V = V.copy()
    a, b = F[0, 0], F[0, 1]
    V[a] = V[b]  # collapse an edge: its two faces have zero area
    assert "degenerate faces: 2 faces" in defect(V, F)


def test_repeated_corner_is_degenerate():
    V, F = sphere()
    F = F.copy()
    F[3, 1] = F[3, 0]
    assert "degenerate" in defect(V, F)


def test_non_manifold_edge():
    # two tetrahedra sharing an edge: that edge belongs to four faces
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, -1.0]])
    tet1 = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    tet2 = [[0, 1, 4], [0, 5, 1], [0, 4, 5], [1, 5, 4]]
    assert "non-manifold: 1 edges" in defect(V, np.array(tet1 + tet2))


def test_non_manifold_vertex():
    # two tetrahedra sharing only vertex 0 (a bow tie)
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1.0]])
    tet1 = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    tet2 = [[0, 4, 5], [0, 6, 4], [0, 5, 6], [4, 6, 5]]
    assert "non-manifold vertices: 1" in defect(V, np.array(tet1 + tet2))


def test_unused_vertex_and_bad_arrays():
    V, F = sphere()
    msg = defect(np.concatenate([V, [[5.0, 5, 5]]]), F)
    assert "belong to no face" in msg and "remove_unreferenced_vertices" in msg
    assert "face indices" in defect(V, F + 1)
    bad = V.copy()
    bad[4] = np.nan
    assert "non-finite" in defect(bad, F)
    assert "shape" in defect(V[:, :2], F)


def test_duplicate_vertices_suggest_merge():
    V, F = sphere()
    V2 = np.concatenate([V, V[:1]])  # a copy of vertex 0 ...
    F2 = F.copy()
    f = np.nonzero((F == 0).any(axis=1))[0][0]
    F2[f, F2[f] == 0] = len(V)  # ... used by one of its faces: the surface is torn there
    msg = defect(V2, F2)
    assert "not closed" in msg and "merge_vertices" in msg


def test_self_intersection_check_on_a_large_mesh():
    """20,480 faces: none cross on the sphere; pulling the north pole vertex out through the
    south pole makes its faces pierce the far side, and the pair reported does cross (a
    brute-force edge-triangle test, tests/naive_adhesion.py). Its speed is for benchmarks:
    the suite's per-test timeout only guards against a hang."""
    import naive_adhesion as naive

    V, F = sphere(10242)
    assert self_intersections(V, F) == (0, None)
    spiked = V.copy()
    spiked[0] = -1.2 * V[0]
    count, pair = self_intersections(spiked, F)
    assert count > 0 and pair is not None
    a, b = (F[i] for i in pair)
    assert (0 in a or 0 in b) and set(a).isdisjoint(b)  # a moved face, and no shared corner
    assert (naive.segments_cross_triangles(spiked, a[None], spiked, b[None])
            or naive.segments_cross_triangles(spiked, b[None], spiked, a[None]))


def test_triangle_predicates():
    t = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    assert segment_crosses_triangle(np.array([0.2, 0.2, -1]), np.array([0.2, 0.2, 1.0]), t, 0.0)
    assert not segment_crosses_triangle(np.array([0.8, 0.8, -1]), np.array([0.8, 0.8, 1.0]), t, 0.0)
    assert not segment_crosses_triangle(np.array([0.2, 0.2, 0.5]), np.array([0.2, 0.2, 1.0]), t, 0.0)
    up = t + [0, 0, 0.25]
    assert triangle_triangle_distance(t, up) == pytest.approx(0.25)
    crossing = np.array([[0.2, 0.2, -1], [0.3, 0.2, 1], [0.2, 0.3, 1.0]])
    assert triangle_triangle_distance(t, crossing) == -1.0
    # edge-edge closest pair (no corner is nearest to the other face)
    e1 = np.array([[-1, 0, 0], [1, 0, 0], [0, -5, -5.0]])
    e2 = np.array([[0, -1, 1], [0, 1, 1], [5, 0, 6.0]])
    assert triangle_triangle_distance(e1, e2) == pytest.approx(1.0)


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply", ".off"])
def test_load_mesh_round_trip(tmp_path, suffix):
    import trimesh

    V, F = sphere(162)
    path = tmp_path / f"s{suffix}"
    trimesh.Trimesh(V, F, process=False).export(path)
    V2, F2 = load_mesh(path)
    assert len(V2) == 162 and len(F2) == 320
    assert V2.dtype == np.float64 and F2.dtype == np.int64
    check_mesh(V2, F2, str(path))


def test_load_mesh_via_meshio(tmp_path):
    import meshio

    V, F = sphere(162)
    path = tmp_path / "s.vtu"
    meshio.write(path, meshio.Mesh(V, [("triangle", F)]))
    V2, F2 = load_mesh(path)
    assert np.allclose(V2, V) and np.array_equal(F2, F)


def test_load_mesh_errors(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "missing.stl")
    junk = tmp_path / "junk.stl"
    junk.write_text("this is not a mesh\n")
    with pytest.raises(MeshError, match="cannot read a triangle mesh") as info:
        load_mesh(junk)
    assert info.value.source == str(junk)
