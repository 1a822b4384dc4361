"""Red-green refinement (vwsim.geometry.refine) and the refined contact zone of a case."""
import numpy as np
import pytest
import trimesh

from vwsim.geometry.refine import refine_faces, refine_near


def _sphere(subdivisions=3):
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _edges(F):
    e = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


@pytest.mark.parametrize("radius,levels", [(0.3, 1), (0.5, 1), (0.5, 2), (3.0, 1)])
def test_refinement_is_a_conforming_closed_oriented_mesh(radius, levels):
    V, F = _sphere()
    V2, F2 = refine_near(V, F, np.array([0.0, 0.0, 1.0]), radius, levels)
    edges, count = _edges(F2)
    assert (count == 2).all()  # closed, no T-junction
    assert len(V2) - len(edges) + len(F2) == 2  # a sphere's Euler characteristic
    m = trimesh.Trimesh(V2, F2, process=False)
    assert m.is_winding_consistent and m.volume > 0
    assert np.array_equal(V2[: len(V)], V)  # old vertices stay put
    assert len(V2) > len(V)


def test_one_level_halves_the_edges_inside_the_zone_and_keeps_the_sphere():
    V, F = _sphere(3)
    V2, F2 = refine_near(V, F, np.array([0.0, 0.0, 1.0]), 0.4, 1)
    edges, _ = _edges(F2)
    length = np.linalg.norm(V2[edges[:, 0]] - V2[edges[:, 1]], axis=1)
    mid = 0.5 * (V2[edges[:, 0]] + V2[edges[:, 1]])
    coarse = np.median(np.linalg.norm(V[_edges(F)[0][:, 0]] - V[_edges(F)[0][:, 1]], axis=1))
    inside = np.linalg.norm(mid - [0, 0, 1], axis=1) < 0.25
    assert np.median(length[inside]) == pytest.approx(coarse / 2, rel=0.1)
    # new vertices on the arc the normals describe: near the unit sphere (a midpoint dents it by l^2/8)
    r = np.linalg.norm(V2[len(V):], axis=1)
    assert np.abs(r - 1).max() < 0.25 * coarse**2 / 8
    # a green bisection halves a corner of a near-equilateral face: no angle below 25 degrees
    # (the run's Delaunay flips then mend the ring between fine and coarse)
    ang = trimesh.Trimesh(V2, F2, process=False).face_angles.min()
    assert np.degrees(ang) > 25.0


def test_nothing_marked_changes_nothing_and_bad_marks_are_refused():
    V, F = _sphere(1)
    V2, F2 = refine_faces(V, F, np.zeros(len(F), bool))
    assert np.array_equal(V2, V) and np.array_equal(F2, F)
    with pytest.raises(ValueError):
        refine_faces(V, F, np.zeros(3, bool))


def test_a_refined_case_carries_reference_areas_that_sum_to_the_area_target():
    from vwsim.config import case_from_dict
    from vwsim.assemble import build_case_meshes
    from vwsim.physics.local_area import vertex_areas

    case = case_from_dict({"vesicle": {"vertices": 642}, "particle": {"shape": "sphere", "radius": 0.2,
                                                                       "vertices": 162},
                           "membrane": {"refine_radius": 0.4, "tether_min": 0.3}})
    m = build_case_meshes(case)
    a = m.reference_areas
    assert len(m.vesicle_vertices) > 642 and a.shape == (len(m.vesicle_vertices),)
    assert a.sum() == pytest.approx(case.vesicle.area, rel=1e-12)
    vor = vertex_areas(m.vesicle_vertices, m.vesicle_faces, "voronoi")
    assert np.allclose(a / vor, a.sum() / vor.sum(), rtol=1e-12)  # each cell's own area, scaled
    near = np.linalg.norm(m.vesicle_vertices - m.center, axis=1) < 0.3
    assert np.median(a[near]) < 0.4 * np.median(a[~near])


def _drag_case(drag, dt, steps, refine=0.45, gamma=0.0):
    return {"run": {"dt": dt, "steps": steps, "log_every": steps // 8, "frame_every": 0, "checkpoint_every": 0},
            "vesicle": {"vertices": 642, "gamma": gamma},
            "particle": {"shape": "sphere", "radius": 0.25, "vertices": 162, "mobile": False, "gap": 0.005},
            "adhesion": {"u_mod": 6.0, "rho": 0.05},
            "membrane": {"refine_radius": refine, "tether_min": 0.3, "drag": drag, "flip_every": 0}}


def test_per_area_drag_is_the_per_vertex_step_on_an_unrefined_mesh(tmp_path):
    from vwsim.run import run_case

    a = run_case(_drag_case("per_vertex", 0.002, 200, refine=0.0, gamma=1.0), tmp_path / "a")
    b = run_case(_drag_case("per_area", 0.002, 200, refine=0.0, gamma=1.0), tmp_path / "b")
    assert a.summary["final"] == b.summary["final"]


def test_per_area_masses_conserve_energy_to_second_order(tmp_path):
    """Undamped (gamma = 0), no flips, a held particle: with vertex masses m s_i the logged
    total energy (kinetic energy weighted by s_i) drifts as dt^2, a refined zone included."""
    from vwsim.io.observables import read_observables
    from vwsim.run import run_case

    drift = {}
    for dt, steps in ((0.004, 200), (0.002, 400)):
        run_case(_drag_case("per_area", dt, steps), tmp_path / f"dt{dt}")
        e = read_observables(tmp_path / f"dt{dt}" / "observables.csv")["energy_total"]
        drift[dt] = np.abs(e - e[0]).max()
    assert drift[0.002] > 0
    assert 3.0 < drift[0.004] / drift[0.002] < 5.5  # 4 for a second-order scheme


def test_per_area_refuses_noise():
    from vwsim.config import case_from_dict
    from vwsim.errors import ConfigError

    with pytest.raises(ConfigError, match="membrane.drag"):
        case_from_dict({"membrane": {"drag": "per_area"}, "thermal": {"kT": 5e-4}})
