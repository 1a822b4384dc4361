"""Metropolis edge flips at kT > 0 (vwsim.dynamics.mc_flips): the local energy change is the
exact change of the logged energy, the move samples the Boltzmann distribution over
triangulations, the guard is a property of states, and the topology stays valid."""
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from vwsim.config import case_from_dict
from vwsim.dynamics.simulation import Simulation
from vwsim.errors import MeshError
from vwsim.assemble import build_case_meshes
from vwsim.geometry.checks import check_mesh
from vwsim.dynamics.mc_flips import adhesion_flip_terms, flip_energy_change, mc_flip_topology
from vwsim.geometry.topology import build_topology
from vwsim.physics.adhesion import AdhesionModel
from vwsim.physics.local_area import uniform_reference_areas, vertex_areas
from vwsim.physics.membrane import MembraneModel, membrane_model_for_case
from vwsim.physics.tethers import mean_edge_length

OPEN = {"min_degree": 3, "min_angle_deg": 0.0, "max_fold_deg": 180.0}
"""Guard rules off (only the manifold rules left): every flip of a jittered sphere is valid."""


def jittered_sphere(subdivisions, noise, seed):
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(sphere.vertices, dtype=np.float64).copy()
    topo = build_topology(sphere.faces, len(v))
    l_ref = mean_edge_length(v, topo.edges)
    v += np.random.default_rng(seed).normal(scale=noise * l_ref, size=v.shape)
    return v, topo


def stiff_model(x, topo, kappa_v=3.0):
    """Every membrane term on and far from its rest state: bending with H0, area and volume
    penalties off target, local area, tethers whose flat bottom most diagonals leave."""
    area = 4.0 * math.pi
    l_ref = mean_edge_length(x, topo.edges)
    return MembraneModel(topo, kappa_b=0.7, H0=0.3, kappa_a=2.0, area_target=1.02 * area, kappa_v=kappa_v,
                         volume_target=4.0, k_local_area=50.0,
                         reference_areas=uniform_reference_areas(area, len(x)), k_tether=5.0,
                         tether_min=0.9 * l_ref, tether_max=1.05 * l_ref)


def flipped_faces(topo, e):
    """The faces after flipping edge e, by the convention of vwsim.geometry.flips."""
    f = topo.faces.copy()
    i, j = topo.edges[e]
    o0, o1 = topo.edge_opposite[e]
    f0, f1 = topo.edge_faces[e]
    f[f0] = (o0, i, o1)
    f[f1] = (o1, j, o0)
    return f


def membrane_energy(model, x, topo):
    return model.add_forces(x, topo, np.zeros_like(x)).total


def relaxed_biconcave():
    """The relaxed 162-vertex discocyte (reduced volume 0.65, kappa_v = 2) and its case's model."""
    case = case_from_dict({"vesicle": {"shape": "biconcave", "vertices": 162, "reduced_volume": 0.65,
                                       "kappa_v": 2.0}, "particle": {"shape": "sphere", "vertices": 42}})
    m = build_case_meshes(case)
    assert m.relaxed
    x = np.ascontiguousarray(m.vesicle_vertices, dtype=np.float64)
    topo = build_topology(m.vesicle_faces, len(x))
    l_ref = mean_edge_length(x, topo.edges)
    mem = case.membrane
    model = membrane_model_for_case(case, topo, uniform_reference_areas(case.vesicle.area, len(x)),
                                    (mem.tether_min * l_ref, mem.tether_max * l_ref), m.volume_target)
    return x, topo, model


def check_local_against_full(x, topo, model, edges, **adhesion):
    """dE of the kernel against the full energy difference for each edge; returns
    (number checked, worst error, largest |dE|)."""
    full_energy = adhesion.pop("full_energy", lambda t: membrane_energy(model, x, t))
    adhesion_energy_of = adhesion.pop("adhesion_energy_of", None)
    e0 = full_energy(topo)
    worst, largest, n = 0.0, 0.0, 0
    for e in edges:
        outcome, dE = flip_energy_change(x, topo, model, int(e), **OPEN, **adhesion)
        if outcome != "ok":
            continue
        new = build_topology(flipped_faces(topo, e), len(x))
        full = full_energy(new) - e0
        err = abs(dE - full)
        assert err <= max(1e-10 * abs(full), 2e-13), (e, dE, full)
        # the reverse flip (the same slot in the flipped mesh) undoes it exactly
        back = int(np.nonzero((new.edges == np.sort(topo.edge_opposite[e])).all(axis=1))[0][0])
        reverse = dict(adhesion)
        if adhesion_energy_of is not None:  # the umbrella depends on the current E_adh
            reverse["adhesion_energy"] = adhesion_energy_of(new)
        outcome, dE_back = flip_energy_change(x, new, model, back, **OPEN, **reverse)
        assert outcome == "ok" and abs(dE_back + dE) <= max(1e-11 * abs(dE), 2e-13)
        worst, largest, n = max(worst, err), max(largest, abs(full)), n + 1
    return n, worst, largest


# --------------------------------------------------------------------------- dE is exact


@pytest.mark.parametrize("mesh", ["icosphere-162", "icosphere-642", "relaxed-biconcave-162"])
def test_local_energy_change_is_the_full_energy_difference(mesh):
    """Hundreds of flips: the kernel's dE against MembraneModel.add_forces(...).total after
    minus before (bending, area and volume penalties with kappa_v > 0, local area, tethers),
    to 1e-10 relative or 2e-13 absolute; and the reverse flip gives -dE."""
    if mesh == "relaxed-biconcave-162":
        x, topo, model = relaxed_biconcave()
        assert model.kappa_v > 0 and model.k_local_area > 0 and model.k_tether > 0
        edges = np.arange(topo.n_edges)
    else:
        subdivisions = 2 if mesh.endswith("162") else 3
        x, topo = jittered_sphere(subdivisions, 0.15, seed=subdivisions)
        model = stiff_model(x, topo)
        edges = np.random.default_rng(1).permutation(topo.n_edges)[:300]
    n, worst, largest = check_local_against_full(x, topo, model, edges)
    assert n >= 0.95 * len(edges) and n >= 300
    assert largest > 1e-3  # the flips really change the energy


@pytest.mark.parametrize("area", ["voronoi", "barycentric"])
def test_energy_change_includes_adhesion_and_umbrella(area):
    """A 162-vertex jittered sphere under an adhering ideal sphere (analytic_sphere), with
    the umbrella bias on: dE includes sum_i W(d_i) dA_i and the umbrella's exact change."""
    x, topo = jittered_sphere(2, 0.1, seed=4)
    model = stiff_model(x, topo)
    centre = np.array([0.0, 0.0, 1.0 + 0.3 - 0.02])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    adh = AdhesionModel("analytic_sphere", U=2.0, rho=0.1, cutoff=0.5, radius=0.3, umbrella_k=40.0,
                        umbrella_chi0=0.1, area=area)

    def total(t):
        res = adh.energy_forces(x, t.faces, centre, q, np.zeros_like(x))
        return membrane_energy(model, x, t) + res.energy + res.energy_umbrella

    terms = adhesion_flip_terms(adh, x, topo, centre, q)
    w = terms["adhesion_weight"]
    assert terms["adhesion_area"] == area and terms["umbrella_k"] == 40.0
    assert np.count_nonzero(w) >= 10 and terms["adhesion_energy"] < 0
    assert terms["adhesion_energy"] == pytest.approx(np.sum(w * vertex_areas(x, topo.faces, area)), rel=1e-12)
    # every edge with a contact corner, and as many others
    touching = np.nonzero((w[topo.edges] != 0).any(axis=1))[0]
    others = np.setdiff1d(np.arange(topo.n_edges), touching)[:len(touching)]
    edges = np.concatenate([touching, others])
    n, _, _ = check_local_against_full(x, topo, model, edges, full_energy=total, **terms,
                                       adhesion_energy_of=lambda t: adh.energy_forces(
                                           x, t.faces, centre, q, np.zeros_like(x)).energy)
    assert n >= 0.95 * len(edges)
    # the adhesion part is really in it: without it the same flips disagree with the full change
    off = {k: v for k, v in terms.items() if k != "adhesion_weight"}
    e = touching[0]
    with_adh = flip_energy_change(x, topo, model, int(e), **OPEN, **terms)[1]
    without = flip_energy_change(x, topo, model, int(e), **OPEN, **off)[1]
    assert abs(with_adh - without) > 1e-6


def test_energy_change_with_the_vertex_to_vertex_surface_wall():
    """vertex_to_vertex with the surface wall, Voronoi weights and the umbrella, the vesicle's
    pole 0.06 inside a meshed particle: a flip leaves the wall unchanged (fixed weights, the
    positions stay), and the umbrella acts on chi of the bonds alone, so the flip terms carry
    E_adh less the wall; dE against the full energy difference, wall included."""
    x, topo = jittered_sphere(2, 0.1, seed=4)
    model = stiff_model(x, topo)
    centre, q = np.array([0.0, 0.0, 1.0 + 0.3 - 0.06]), np.array([1.0, 0.0, 0.0, 0.0])
    m = trimesh.creation.icosphere(2, 0.3)
    adh = AdhesionModel("vertex_to_vertex", U=2.0, rho=0.1, cutoff=0.5, body_vertices=np.asarray(m.vertices),
                        faces=np.asarray(m.faces, np.int64), umbrella_k=40.0, umbrella_chi0=0.1, area="voronoi",
                        wall_area=0.5)

    def adhesion(t):
        return adh.energy_forces(x, t.faces, centre, q, np.zeros_like(x))

    res = adhesion(topo)
    assert res.energy_wall > 0.005 * abs(res.energy) and res.energy_umbrella > 0.0
    terms = adhesion_flip_terms(adh, x, topo, centre, q)
    assert terms["adhesion_energy"] == pytest.approx(res.energy - res.energy_wall, rel=1e-12)
    w = terms["adhesion_weight"]
    touching = np.nonzero((w[topo.edges] != 0).any(axis=1))[0]
    assert len(touching) >= 10
    n, _, largest = check_local_against_full(
        x, topo, model, touching, full_energy=lambda t: membrane_energy(model, x, t) + adhesion(t).energy
        + adhesion(t).energy_umbrella, adhesion_energy_of=lambda t: adhesion(t).energy - adhesion(t).energy_wall,
        **terms)
    assert n >= 0.95 * len(touching) and largest > 1e-6
    # with the wall counted in chi the umbrella's change would be another
    e = int(touching[0])
    wrong = dict(terms, adhesion_energy=res.energy)
    assert abs(flip_energy_change(x, topo, model, e, **OPEN, **terms)[1]
               - flip_energy_change(x, topo, model, e, **OPEN, **wrong)[1]) > 1e-6


def test_reference_areas_at_the_vertices_change_nothing():
    """Fixed per-vertex adhesion areas ("reference") with the vertex quadrature: a flip
    changes no distance and no area, so no adhesion terms. No model: none either. A model
    without the ``area`` attribute counts as "voronoi" (the model's default)."""
    x, topo = jittered_sphere(2, 0.1, seed=4)
    centre, q = np.array([0.0, 0.0, 1.28]), np.array([1.0, 0.0, 0.0, 0.0])
    ref = uniform_reference_areas(4 * np.pi, len(x))
    adh = AdhesionModel("analytic_sphere", U=2.0, rho=0.1, cutoff=0.5, radius=0.3, area="reference",
                        reference_areas=ref, quadrature="vertices")
    assert adhesion_flip_terms(adh, x, topo, centre, q) == {}
    assert adhesion_flip_terms(None, x, topo, centre, q) == {}
    adh = AdhesionModel("analytic_sphere", U=2.0, rho=0.1, cutoff=0.5, radius=0.3)
    del adh.area
    assert adhesion_flip_terms(adh, x, topo, centre, q)["adhesion_area"] == "voronoi"


def test_energy_change_follows_the_edge_midpoint_adhesion_quadrature():
    """Fixed areas with the edge-midpoint quadrature (the "reference" default): each edge
    with both ends in contact carries a term, so a flip changes E_adh by the new diagonal's
    term minus the old one's; dE (with the umbrella) against the full energy difference."""
    x, topo = jittered_sphere(2, 0.1, seed=4)
    model = stiff_model(x, topo)
    centre, q = np.array([0.0, 0.0, 1.0 + 0.3 - 0.02]), np.array([1.0, 0.0, 0.0, 0.0])
    ref = uniform_reference_areas(4 * np.pi, len(x))
    adh = AdhesionModel("analytic_sphere", U=2.0, rho=0.1, cutoff=0.5, radius=0.3, umbrella_k=40.0,
                        umbrella_chi0=0.1, area="reference", reference_areas=ref)
    assert adh.quadrature == "edge_midpoints"

    def adhesion(t):
        return adh.energy_forces(x, t.faces, centre, q, np.zeros_like(x), edges=t.edges)

    terms = adhesion_flip_terms(adh, x, topo, centre, q)
    assert terms["adhesion_area"] == "reference" and "adhesion_weight" not in terms
    d = terms["adhesion_midpoints"][0]
    both = np.nonzero(np.isfinite(d[topo.edges]).all(axis=1))[0]  # edges with two contact ends
    assert len(both) >= 10
    # the flips of those edges, of the edges whose new diagonal joins two contacts, and others
    joins = np.nonzero(np.isfinite(d[topo.edge_opposite]).all(axis=1))[0]
    edges = np.unique(np.concatenate([both, joins, np.arange(0, topo.n_edges, 7)]))
    n, _, largest = check_local_against_full(
        x, topo, model, edges, full_energy=lambda t: membrane_energy(model, x, t) + adhesion(t).energy
        + adhesion(t).energy_umbrella, adhesion_energy_of=lambda t: adhesion(t).energy, **terms)
    assert n >= 0.95 * len(edges)
    # the edge terms are really in it
    e = int(both[0])
    off = {k: v for k, v in terms.items() if k != "adhesion_midpoints"}
    assert abs(flip_energy_change(x, topo, model, e, **OPEN, **terms)[1]
               - flip_energy_change(x, topo, model, e, **OPEN, **off)[1]) > 1e-6


# --------------------------------------------------------------------------- the sweep


def allowed_state(x, faces, min_degree, min_angle_deg, max_fold_deg):
    """The Topology of ``faces`` if it is in the allowed set (a manifold, every degree >=
    min_degree, every corner angle >= min_angle_deg, every edge folded <= max_fold_deg),
    else None. Written from the definition, independently of the kernel's local tests."""
    try:
        t = build_topology(np.asarray(faces), len(x))
    except MeshError:
        return None
    if np.diff(t.vn_ptr).min() < min_degree:
        return None
    p = x[t.faces]
    for k in range(3):
        u = p[:, (k + 1) % 3] - p[:, k]
        w = p[:, (k + 2) % 3] - p[:, k]
        angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.sum(u * w, axis=1)))
        if angle.min() < min_angle_deg:
            return None
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    cos = np.sum(n[t.edge_faces[:, 0]] * n[t.edge_faces[:, 1]], axis=1)
    if np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() > max_fold_deg:
        return None
    return t


def assert_valid(x, t, **guard):
    fresh = build_topology(t.faces, len(x))
    for name in fresh.__dataclass_fields__:
        assert np.array_equal(getattr(t, name), getattr(fresh, name)), name
    assert len(x) - t.n_edges + t.n_faces == 2
    assert len(np.unique(t.edges, axis=0)) == t.n_edges
    assert allowed_state(x, t.faces, **guard) is not None


def test_many_sweeps_keep_a_valid_topology_and_exact_running_totals():
    """100 passes at a temperature that accepts about a fifth of the proposals: after
    each, the Topology is build_topology's, closed, manifold, without duplicate edges, in
    the allowed set (degree >= 4, angles >= 10 deg, folds <= 90 deg: the guard is a state
    property), a valid mesh (check_mesh) at the end, and the summed dE of the accepted
    flips is the full energy change (the running per-vertex sums and totals stay exact)."""
    x, topo = jittered_sphere(2, 0.1, seed=8)
    model = stiff_model(x, topo)
    guard = {"min_degree": 4, "min_angle_deg": 10.0, "max_fold_deg": 90.0}
    assert_valid(x, topo, **guard)
    rng = np.random.default_rng(2)
    t, e_now = topo, membrane_energy(model, x, topo)
    accepted = proposed = 0
    for _ in range(100):
        new, stats = mc_flip_topology(x, t, model, 0.3, rng, **guard)
        assert (new is t) == (stats.n_accepted == 0)
        assert stats.n_proposed == t.n_edges == (stats.n_accepted + stats.rejected_energy + stats.refused_angle
                                                 + stats.refused_fold + stats.refused_degree
                                                 + stats.refused_duplicate)
        e_new = membrane_energy(model, x, new)
        assert e_new - e_now == pytest.approx(stats.energy_change, abs=1e-12 * max(1.0, abs(e_now)))
        assert_valid(x, new, **guard)
        t, e_now = new, e_new
        accepted += stats.n_accepted
        proposed += stats.n_proposed
    assert 0.1 < accepted / proposed < 0.6, accepted / proposed
    check_mesh(x, t.faces, "after MC flips")


def test_same_generator_state_gives_the_same_flips():
    x, topo = jittered_sphere(2, 0.1, seed=8)
    model = stiff_model(x, topo)
    a, sa = mc_flip_topology(x, topo, model, 0.3, np.random.default_rng(5))
    b, sb = mc_flip_topology(x, topo, model, 0.3, np.random.default_rng(5))
    assert sa == sb and np.array_equal(a.faces, b.faces)
    c, sc = mc_flip_topology(x, topo, model, 0.3, np.random.default_rng(6))
    assert not np.array_equal(a.faces, c.faces)
    # a fraction of the edges per call proposes that many distinct edge slots
    _, sf = mc_flip_topology(x, topo, model, 0.3, np.random.default_rng(5), fraction=0.25)
    assert sf.n_proposed == round(0.25 * topo.n_edges)


# --------------------------------------------------------------------------- Boltzmann


def _key(faces):
    """The triangulation as a set of oriented faces (each rotated to start at its smallest index)."""
    out = []
    for f in faces:
        k = int(np.argmin(f))
        out.append((int(f[k]), int(f[(k + 1) % 3]), int(f[(k + 2) % 3])))
    return frozenset(out)


def _hull(x):
    faces = ConvexHull(x).simplices.copy()
    c = x.mean(axis=0)
    for f in faces:
        if np.cross(x[f[1]] - x[f[0]], x[f[2]] - x[f[0]]) @ (x[f[0]] - c) < 0:
            f[[1, 2]] = f[[2, 1]]
    return faces


def reachable_states(x, start, **guard):
    """Every triangulation of the fixed points x reachable from ``start`` by single flips
    through allowed states (breadth-first, with :func:`allowed_state`)."""
    seen = {_key(start.faces): start}
    todo = [start]
    while todo:
        t = todo.pop()
        for e in range(t.n_edges):
            faces = flipped_faces(t, e)
            k = _key(faces)
            if k in seen:
                continue
            s = allowed_state(x, faces, **guard)
            if s is not None:
                seen[k] = s
                todo.append(s)
    return seen


def test_flips_alone_sample_triangulations_with_boltzmann_weights():
    """A jittered octahedron, vertices fixed: of its 390 triangulations 13 are in the allowed
    set (angles >= 5 deg, folds <= 150 deg, degree >= 3) reachable from the start. 10,000
    MC passes must visit only those, with frequencies exp(-E/kT)/Z (E the full membrane
    energy of each): total variation distance below 0.02 and chi^2 below 3 x its degrees
    of freedom. Measured: distance 0.008, chi^2 19 (12 degrees of freedom). Accepting with
    exp(-dE/(2 kT)) or exp(-2 dE/kT) instead gives 0.41 and 0.18 (chi^2 13,853 and 2,175),
    a proposal biased by anything else moves the frequencies off exp(-E/kT), and a guard
    that were not a state property would visit states outside the enumerated set."""
    rng = np.random.default_rng(3)
    x = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)
    x = np.ascontiguousarray(x + rng.normal(scale=0.1, size=x.shape))
    start = build_topology(_hull(x), len(x))
    guard = {"min_degree": 3, "min_angle_deg": 5.0, "max_fold_deg": 150.0}
    states = reachable_states(x, start, **guard)
    assert len(states) == 13
    area = float(np.sum(np.linalg.norm(np.cross(x[start.faces[:, 1]] - x[start.faces[:, 0]],
                                                 x[start.faces[:, 2]] - x[start.faces[:, 0]]), axis=1)) / 2)
    model = MembraneModel(start, kappa_b=1.0, H0=0.0, kappa_a=1.0, area_target=area, kappa_v=1.0,
                          volume_target=1.0, k_local_area=1.0, reference_areas=np.full(len(x), area / len(x)),
                          k_tether=1.0, tether_min=0.5, tether_max=1.2)
    model.volume_target = model.add_forces(x, start, np.zeros_like(x)).total_volume
    keys = list(states)
    energy = np.array([membrane_energy(model, x, states[k]) for k in keys])
    kT = 1.0
    p = np.exp(-(energy - energy.min()) / kT)
    p /= p.sum()
    assert 0.5 < p.max() < 0.9 and np.sum(p > 0.01) >= 4  # several states matter
    index = {k: n for n, k in enumerate(keys)}
    counts = np.zeros(len(keys))
    gen = np.random.default_rng(1)
    t = start
    calls = 10000
    for _ in range(calls):
        t, _ = mc_flip_topology(x, t, model, kT, gen, **guard)
        counts[index[_key(t.faces)]] += 1  # KeyError: a state outside the allowed set
    freq = counts / calls
    tv = 0.5 * np.abs(freq - p).sum()
    chi2 = np.sum((counts - calls * p) ** 2 / (calls * p))
    assert tv < 0.02, (tv, freq, p)
    assert chi2 < 3 * (len(p) - 1), chi2


# --------------------------------------------------------------------------- in the run loop


def test_thermal_simulation_flips_by_metropolis_reproducibly(monkeypatch):
    """At kT > 0 Simulation.flip_edges makes MC flips (never the Delaunay sweep), counts the
    accepted ones, keeps a valid topology, and draws from the seeded generator only: two
    runs of the same case agree bit for bit."""
    import vwsim.dynamics.simulation as simulation

    def no_delaunay(*args, **kw):
        raise AssertionError("the Delaunay sweep ran at kT > 0")

    monkeypatch.setattr(simulation, "flip_topology", no_delaunay)
    raw = {"run": {"name": "mc", "steps": 1, "dt": 0.002, "seed": 4}, "vesicle": {"vertices": 162},
           "particle": {"shape": "sphere", "vertices": 42, "gap": 0.3}, "adhesion": {"u_mod": 0.0},
           "membrane": {"flip_every": 10, "flip_fraction": 1.0}, "thermal": {"kT": 2e-3}}
    # 23 flips in 1,200 steps: the icosphere's regular cells have none to make at first
    case = case_from_dict(raw)
    meshes = build_case_meshes(case)
    a, b = Simulation.from_case(case, meshes), Simulation.from_case(case, meshes)
    a.advance(1200)
    b.advance(1200)
    assert a.flips_total > 0
    assert a.flips_total == b.flips_total and a.observables()["edge_flips"] == a.flips_total
    assert np.array_equal(a.topology.faces, b.topology.faces) and np.array_equal(a.x, b.x)
    # (the vertices moved since the last pass, so only the topological rules must still hold)
    assert_valid(a.x, a.topology, min_degree=4, min_angle_deg=0.0, max_fold_deg=180.0)


@pytest.mark.parametrize("vertex_area", ["reference", "voronoi"])
def test_energy_change_is_the_change_of_the_logged_potential_energy(vertex_area):
    """A Simulation with an adhered ideal sphere and the umbrella bias: for the flips around
    the contact (and others), dE from the terms flip_edges uses equals the change of
    Simulation.e_potential (membrane + adhesion + umbrella, recomputed by compute_forces
    with the flipped topology). "reference" is the default fixed-area, edge-midpoint
    adhesion; "voronoi" the mesh-area one."""
    raw = {"run": {"name": "mc", "steps": 1, "dt": 0.002, "seed": 4}, "vesicle": {"vertices": 162},
           "particle": {"shape": "sphere", "vertices": 42, "gap": 0.005},
           "adhesion": {"scheme": "analytic_sphere", "u_mod": 6.0, "rho": 0.05, "vertex_area": vertex_area},
           "umbrella": {"k": 50.0, "chi0": 0.2}, "thermal": {"kT": 5e-4}}
    case = case_from_dict(raw)
    sim = Simulation.from_case(case, build_case_meshes(case))
    sim.x += np.random.default_rng(0).normal(scale=0.01, size=sim.x.shape)  # off the symmetric start
    sim.compute_forces()
    assert sim.contacts >= 5 and sim.e_umb > 0
    e0, topo = sim.e_potential, sim.topology
    terms = adhesion_flip_terms(sim.adhesion, sim.x, topo, sim.c[0], sim.q)
    assert terms["adhesion_energy"] == pytest.approx(sim.e_adh, rel=1e-12)
    near = np.isfinite(sim.distance)
    edges = np.nonzero(near[topo.edges].any(axis=1) | near[topo.edge_opposite].any(axis=1))[0]
    edges = np.concatenate([edges, np.arange(0, topo.n_edges, 11)])
    checked = 0
    for e in edges:
        outcome, dE = flip_energy_change(sim.x, topo, sim.membrane, int(e), **OPEN, **terms)
        if outcome != "ok":
            continue
        sim.topology = build_topology(flipped_faces(topo, e), len(sim.x))
        sim.compute_forces()
        full = sim.e_potential - e0
        assert abs(dE - full) <= max(1e-10 * abs(full), 2e-13), (e, dE, full)
        checked += 1
    assert checked >= 0.95 * len(edges)
