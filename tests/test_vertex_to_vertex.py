"""vertex_to_vertex's bond readings (adhesion.bond_sign) on Figure 4's mesh pair: the surface
wall conserves energy where a signed bond jumps, bonds on a face keep a residual length (the
paper's finding), and a damped wrapped start holds (slow)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

import naive_adhesion as naive
from vwsim.physics.adhesion import AdhesionModel

ROOT = Path(__file__).resolve().parents[1]
U = 2.0 * 0.01 / 0.3**2                     # u = 2 on the R = 0.3 sphere (configs/paper/fig4)
RHO, CUTOFF = 0.01, 0.11331637387037763
AREA = 4.0 * math.pi / 2562                 # A_t / N_v of the 2,562-vertex vesicle
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def particle():
    """Figure 4's particle: the 642-vertex icosphere of radius 0.3."""
    m = trimesh.creation.icosphere(3, 0.3)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def lone_vertex_model(bond_sign):
    V, F = particle()
    return AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                         bond_sign=bond_sign, area="reference", reference_areas=np.array([AREA]),
                         quadrature="vertices", wall_area=AREA)


def through_a_face(model, dt, duration=0.5):
    """One membrane vertex (mass 1) shot along the normal of face 0 through a point between its
    centroid and corner 0 (0.009 from the nearest edges, 0.015 from the corner), from 0.02 outside at
    speed 0.15, under velocity Verlet with no damping; the particle held still. Returns the
    worst |E - E_0|, the deepest and the last signed surface distance, and the particle
    vertices it was bonded to over the run."""
    V, F = particle()
    n = np.cross(V[F[0, 1]] - V[F[0, 0]], V[F[0, 2]] - V[F[0, 0]])
    n /= np.linalg.norm(n)
    point = (2.0 * V[F[0]].mean(axis=0) + V[F[0, 0]]) / 3.0
    x = np.ascontiguousarray((point + 0.02 * n)[None, :])
    v = -0.15 * n[None, :]
    no_faces = np.empty((0, 3), dtype=np.int64)
    c = np.zeros(3)
    forces, closest, dist = np.zeros_like(x), np.empty_like(x), np.empty(1)

    def energy():
        forces[:] = 0.0
        return model.energy_forces(x, no_faces, c, IDENTITY, forces, dist, closest).energy

    e0 = energy() + 0.5 * float(np.sum(v * v))
    worst, depths, bonded = 0.0, [], set()
    for _ in range(int(round(duration / dt))):
        v += 0.5 * dt * forces
        x += dt * v
        e = energy()
        v += 0.5 * dt * forces
        worst = max(worst, abs(e + 0.5 * float(np.sum(v * v)) - e0))
        depths.append(float(n @ (x[0] - point)))
        bonded.add(tuple(np.round(closest[0], 12)) if np.isfinite(dist[0]) else None)
    return worst, min(depths), depths[-1], bonded


def test_the_surface_wall_conserves_energy_through_a_face_where_a_signed_bond_jumps():
    """Into the particle 0.015 deep and back out, bonded to one particle vertex all the way: with
    the surface wall the energy error is second order in dt (a quarter at half the step; measured
    1.6e-5 and 4.0e-6 U A) and a small fraction of U A; the signed bond (one_ring) jumps from
    V(r) to V(-r) where the vertex crosses the face, by 11.3 U A at r = 0.015, and so does the
    energy."""
    wall = lone_vertex_model("surface_wall")
    coarse, deepest, last, bonded = through_a_face(wall, 2e-4)
    fine = through_a_face(wall, 1e-4)[0]
    V = particle()[0]
    assert deepest < -0.01 and last > 0.0  # it went in against the wall and came back out
    assert len(bonded) == 1 and None not in bonded  # no bond reassignment: one bond, the corner's
    np.testing.assert_allclose(next(iter(bonded)), V[particle()[1][0, 0]], atol=1e-12)
    assert fine < 0.3 * coarse
    assert coarse < 1e-3 * U * AREA
    signed, _, _, bonded_signed = through_a_face(lone_vertex_model("one_ring"), 1e-4)
    assert len(bonded_signed) == 1
    assert signed > 5.0 * U * AREA > 1e5 * fine


def test_bonds_on_the_faces_keep_a_residual_length():
    """The paper's finding (Sec. 3.1), a property of every bond reading: a membrane laid 0.001
    outside the particle over the wrapped cap of Figure 4's chi0 = 0.6 window keeps its bonds
    at a positive length, most of them 0.005 or more and half of them over 0.015 (a membrane
    vertex on a face is off the particle's vertices; only those laid onto a particle vertex,
    as at the pole, come down to the gap), so its wrapping fraction is less than half the
    vertex_to_surface one; the surface wall does not act on it."""
    V, F = particle()
    mesh = trimesh.load(ROOT / "configs/paper/fig4/meshes/outside_chi0.60.ply", process=False)
    x = np.ascontiguousarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, np.int64)
    c = np.array([0.0, 0.0, 1.3])
    surface = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F)
    chi_surface = surface.energy_forces(x, faces, c, IDENTITY, np.zeros_like(x)).wrapping_fraction
    assert chi_surface == pytest.approx(0.6, abs=0.02)
    near = np.abs(np.linalg.norm(x - c, axis=1) - 0.3) < 0.01
    on_particle = np.zeros(len(x), dtype=bool)
    on_particle[near] = np.abs(naive.signed_distances(x[near] - c, V, F)[0]) < 0.0025
    assert on_particle.sum() > 90
    for sign in ("surface_wall", "unsigned", "one_ring"):
        model = AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                              bond_sign=sign)
        d = np.empty(len(x))
        res = model.energy_forces(x, faces, c, IDENTITY, np.zeros_like(x), d)
        bonded = np.isfinite(d) & on_particle
        assert bonded.sum() > 0.8 * on_particle.sum(), sign
        assert d[bonded].min() > 0.0009 and np.mean(d[bonded] > 0.005) > 0.9, sign
        assert np.median(d[bonded]) > 0.015, sign
        assert 0.1 < res.wrapping_fraction < 0.5 * chi_surface, sign
        assert res.energy_wall == 0.0


@pytest.mark.slow  # 50,000 steps of a 2,562-vertex vesicle, 33 s
@pytest.mark.timeout(1800)
def test_a_damped_wrapped_start_holds_for_50_time_units(tmp_path):
    """Figure 4's outside chi0 = 0.4 window (its constructed wrapped start, k = 24) with
    vertex_to_vertex: the run completes t = 50 with no guard stop (runaway vertex, inverted or
    folded triangles; with the signed bond it inverted 54 triangles by step 200), and chi holds
    steady over the last quarter, below chi0 where the bias balances the pinned contact line
    (0.346, docs/figure4.md)."""
    from vwsim.run import run_case
    from vwsim.validation import figure4 as f4

    case = f4.window_case("outside", f4.mesh_path("outside", 0.4), "vertex_to_vertex", 0.4)
    result = run_case(case, tmp_path / "run", steps=50000)  # a guard stop raises UnstableSimulationError
    assert result.status == "completed"
    obs = result.observables
    assert obs["time"][-1] == pytest.approx(50.0)
    last = obs["time"] >= 37.5
    chi = obs["wrapping_fraction"][last]
    assert 0.3 < chi.mean() < 0.4 and np.ptp(chi) < 0.01
    assert obs["min_angle_deg"].min() > 10.0
