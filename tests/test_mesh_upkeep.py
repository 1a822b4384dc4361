"""Mesh upkeep: tethers, local area constraint, Delaunay edge flips, mesh-quality measures."""
import numpy as np
import pytest
import trimesh

from vwsim.geometry.flips import delaunay_cot_sums, flip_edges, flip_topology
from vwsim.geometry.quality import mesh_quality
from vwsim.geometry.topology import build_topology
from vwsim.physics.local_area import (add_weighted_area_forces, vertex_area_kernel,
                                      local_area_energy_forces, uniform_reference_areas,
                                      vertex_areas)
from vwsim.physics.tethers import tether_bounds, tether_energy_forces


def jittered_sphere(subdivisions: int, noise: float, seed: int, tangential: bool = False):
    """Unit icosphere with Gaussian noise of ``noise`` times the mean edge length."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = sphere.vertices.copy()
    topo = build_topology(sphere.faces, len(v))
    l_ref = np.linalg.norm(v[topo.edges[:, 0]] - v[topo.edges[:, 1]], axis=1).mean()
    d = np.random.default_rng(seed).normal(scale=noise * l_ref, size=v.shape)
    if tangential:
        d -= np.sum(d * v, axis=1)[:, None] * v
    return v + d, topo


def fd_check(energy_forces, v, h=1e-6):
    """Max-norm error of the force against central differences of the energy, relative
    to the largest force component."""
    _, force = energy_forces(v)
    numeric = np.empty_like(v)
    for idx in range(v.size):
        vp = v.copy()
        vm = v.copy()
        vp.flat[idx] += h
        vm.flat[idx] -= h
        numeric.flat[idx] = -(energy_forces(vp)[0] - energy_forces(vm)[0]) / (2 * h)
    return np.abs(force - numeric).max() / np.abs(force).max()


def net_force_torque(v, force):
    return np.abs(force.sum(axis=0)).max(), np.abs(np.cross(v, force).sum(axis=0)).max()


# --------------------------------------------------------------------------- tethers

def test_tether_energy_by_hand():
    v = np.array([[0.0, 0, 0], [2.0, 0, 0], [2.0, 0.5, 0], [0.0, 1.0, 0]])
    edges = np.array([[0, 1], [1, 2], [0, 3]])
    # lengths 2 (above l_max 1.5), 0.5 (below l_min 0.8), 1 (inside)
    energy, force = tether_energy_forces(v, edges, 3.0, 0.8, 1.5)
    assert energy == pytest.approx(3.0 * 0.5**2 + 3.0 * 0.3**2)
    # the stretched edge pulls 0 and 1 together, the short one pushes 1 and 2 apart
    assert force[0] == pytest.approx([2 * 3.0 * 0.5, 0, 0])
    assert force[2] == pytest.approx([0, 2 * 3.0 * 0.3, 0])
    assert np.all(force[3] == 0.0)


def test_tether_forces_match_finite_differences():
    v, topo = jittered_sphere(2, 0.35, seed=1)
    l_min, l_max = tether_bounds(trimesh.creation.icosphere(subdivisions=2).vertices, topo.edges,
                                 low=0.85, high=1.15)
    lengths = np.linalg.norm(v[topo.edges[:, 0]] - v[topo.edges[:, 1]], axis=1)
    assert np.sum(lengths < l_min) > 20 and np.sum(lengths > l_max) > 20
    assert np.sum((lengths >= l_min) & (lengths <= l_max)) > 20

    def ef(x):
        return tether_energy_forces(x, topo.edges, 7.0, l_min, l_max)

    assert fd_check(ef, v) < 1e-6
    assert max(net_force_torque(v, ef(v)[1])) < 1e-12


def test_tether_adds_into_given_forces():
    v, topo = jittered_sphere(1, 0.3, seed=2)
    _, alone = tether_energy_forces(v, topo.edges, 5.0, 0.2, 0.3)
    base = np.ones_like(v)
    _, total = tether_energy_forces(v, topo.edges, 5.0, 0.2, 0.3, forces=base)
    assert total is base
    assert np.allclose(total, alone + 1.0)


# --------------------------------------------------------------------------- local area

@pytest.mark.parametrize("area", ["voronoi", "barycentric"])
def test_local_area_energy_by_hand(area):
    # regular tetrahedron of edge 1: every vertex owns a third of 3 faces, A_f
    tet = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(8)
    faces = trimesh.convex.convex_hull(tet).faces
    a_face = np.sqrt(3) / 4
    assert vertex_areas(tet, faces, area) == pytest.approx(np.full(4, a_face))
    ref = np.array([a_face, a_face, 0.5 * a_face, 2 * a_face])
    expected = 10.0 * ((0.5 * a_face) ** 2 / (0.5 * a_face) + a_face**2 / (2 * a_face))
    energy, force = local_area_energy_forces(tet, faces, 10.0, ref, area=area)
    assert energy == pytest.approx(expected)
    assert max(net_force_torque(tet, force)) < 1e-12


def test_voronoi_area_is_continuous_through_a_flip():
    """A cocircular quad: both diagonals give the same Voronoi cells, but not the same
    barycentric areas (the reason the Voronoi area is the default)."""
    angles = np.radians([10.0, 80.0, 190.0, 250.0])
    quad = np.stack([np.cos(angles), np.sin(angles), np.zeros(4)], axis=1)
    diagonal_02 = np.array([[0, 1, 2], [0, 2, 3]])
    diagonal_13 = np.array([[0, 1, 3], [1, 2, 3]])
    assert vertex_areas(quad, diagonal_02) == pytest.approx(vertex_areas(quad, diagonal_13))
    bary_02 = vertex_areas(quad, diagonal_02, "barycentric")
    bary_13 = vertex_areas(quad, diagonal_13, "barycentric")
    assert np.abs(bary_02 / bary_13 - 1).max() > 0.2
    assert bary_02.sum() == pytest.approx(vertex_areas(quad, diagonal_02).sum())


@pytest.mark.parametrize("area", ["voronoi", "barycentric"])
@pytest.mark.parametrize("uniform", [True, False])
def test_local_area_forces_match_finite_differences(area, uniform):
    v, topo = jittered_sphere(2, 0.3, seed=3)
    rng = np.random.default_rng(4)
    ref = 4 * np.pi / len(v)
    if not uniform:
        ref = ref * rng.uniform(0.5, 1.5, size=len(v))

    def ef(x):
        return local_area_energy_forces(x, topo.faces, 50.0, ref, area=area)

    assert fd_check(ef, v) < 1e-6
    assert max(net_force_torque(v, ef(v)[1])) < 1e-11
    # both areas partition the surface
    total = trimesh.Trimesh(v, topo.faces, process=False).area
    assert vertex_areas(v, topo.faces, area).sum() == pytest.approx(total)


@pytest.mark.parametrize("area", ["voronoi", "barycentric"])
def test_weighted_area_forces_match_finite_differences(area):
    """The building block for sum_i s_i A_i energies (E_loc, the area part of adhesion)."""
    v, topo = jittered_sphere(2, 0.3, seed=8)
    weights = np.random.default_rng(9).normal(size=len(v))
    voronoi = area == "voronoi"

    def ef(x):
        areas = np.empty(len(x))
        frames = np.empty((len(topo.faces), 7))
        vertex_area_kernel(x, topo.faces, voronoi, areas, frames)
        force = np.zeros_like(x)
        add_weighted_area_forces(x, topo.faces, frames, weights, voronoi, force)
        return float(weights @ areas), force

    assert fd_check(ef, v) < 1e-6


def _area_gradient(v, faces):
    """d(total area)/d(vertices), written out independently of vwsim: a face's area
    |N| / 2 (N = (p1 - p0) x (p2 - p0)) moves with corner k as n x e_k / 2, e_k the edge
    opposite k, taken counter-clockwise (e_0 = p2 - p1)."""
    grad = np.zeros_like(v)
    p = v[faces]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n = normal / np.linalg.norm(normal, axis=1)[:, None]
    for k in range(3):
        edge = p[:, (k + 2) % 3] - p[:, (k + 1) % 3]
        np.add.at(grad, faces[:, k], 0.5 * np.cross(n, edge))
    return grad


def _total_area(v, faces):
    p = v[faces]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()


def test_local_area_strain_under_tension():
    """A tension sigma on the membrane (E = -sigma A) is balanced by the real local-area
    term at eps = sigma / (2 k_loc) (K_A = 2 k_loc, the module docstring): the minimum of
    E_loc(lam x) - sigma A(lam x) over a uniform scale lam, and the force balance there,
    vertex by vertex, with the tension's force from an area gradient written out here."""
    from scipy.optimize import brentq, minimize_scalar

    k_loc, sigma = 50.0, 2.0
    x, topo = jittered_sphere(2, 0.1, seed=4)
    faces = topo.faces
    ref = vertex_areas(x, faces)  # unstrained at lam = 1, an irregular reference
    assert ref.max() / ref.min() > 1.3
    a0 = _total_area(x, faces)
    assert a0 == pytest.approx(ref.sum(), rel=1e-12)
    expected = sigma / (2 * k_loc)  # 2 %

    def energy(lam):
        e_loc, _ = local_area_energy_forces(lam * x, faces, k_loc, ref)
        return e_loc - sigma * _total_area(lam * x, faces)

    best = minimize_scalar(energy, bracket=(1.0, 1.02), tol=1e-10)
    assert best.x ** 2 - 1 == pytest.approx(expected, rel=1e-6)

    def radial_force(lam):  # -dE/dlam = sum_i F_i . x_i
        _, f_loc = local_area_energy_forces(lam * x, faces, k_loc, ref)
        return np.sum((f_loc + sigma * _area_gradient(lam * x, faces)) * x)

    assert radial_force(1.0) > 0 and radial_force(1.05) < 0  # pulled out, then pushed back
    lam = brentq(radial_force, 1.0, 1.05, xtol=1e-14)
    assert lam ** 2 - 1 == pytest.approx(expected, rel=1e-9)
    # at that scale every vertex is in balance: the local-area force cancels the tension's
    y = np.sqrt(1 + expected) * x
    _, f_loc = local_area_energy_forces(y, faces, k_loc, ref)
    f_tension = sigma * _area_gradient(y, faces)
    assert np.abs(f_tension).max() > 1e-3
    np.testing.assert_allclose(f_loc, -f_tension, rtol=0, atol=1e-10 * np.abs(f_tension).max())
    strain = vertex_areas(y, faces) / ref - 1
    np.testing.assert_allclose(strain, expected, rtol=1e-10)


def test_uniform_reference_sums_to_target():
    ref = uniform_reference_areas(4 * np.pi, 2562)
    assert ref.shape == (2562,) and ref.sum() == pytest.approx(4 * np.pi)


# --------------------------------------------------------------------------- flips

def test_flips_make_jittered_sphere_delaunay():
    v, topo = jittered_sphere(3, 0.2, seed=6, tangential=True)
    before = delaunay_cot_sums(v, topo)
    assert np.sum(before < 0) > 50
    q0 = mesh_quality(v, topo.faces)
    assert q0.n_inverted == 0
    new, stats = flip_topology(v, topo)
    assert stats.n_flipped > 50 and stats.converged
    # identical to a fresh build: closed, manifold, consistently oriented, sorted edges
    fresh = build_topology(new.faces, len(v))
    for name in fresh.__dataclass_fields__:
        assert np.array_equal(getattr(new, name), getattr(fresh, name)), name
    assert len(v) - new.n_edges + new.n_faces == 2
    assert len(np.unique(new.edges, axis=0)) == new.n_edges
    degree = np.diff(new.vn_ptr)
    assert degree.min() >= 4
    # every remaining violation is one the guard rules refused
    left = np.sum(delaunay_cot_sums(v, new) < -1e-9)
    refused = (stats.refused_crease + stats.refused_degree + stats.refused_duplicate
               + stats.refused_degenerate)
    assert left == refused
    assert left <= 0.05 * np.sum(before < 0)
    q1 = mesh_quality(v, new.faces)
    assert q1.min_angle_deg > q0.min_angle_deg and q1.n_inverted == 0
    # a converged mesh has nothing left to flip: the same Topology object comes back
    again, stats2 = flip_topology(v, new)
    assert again is new and stats2.n_flipped == 0


def test_flips_without_guards_leave_no_violation():
    v, topo = jittered_sphere(3, 0.3, seed=6, tangential=True)
    new, stats = flip_topology(v, topo, max_dihedral_deg=180.0, min_degree=3)
    left = np.sum(delaunay_cot_sums(v, new) < -1e-9)
    assert left == stats.refused_degree + stats.refused_duplicate + stats.refused_degenerate
    assert stats.refused_crease == 0
    assert np.diff(new.vn_ptr).min() >= 3


def test_flips_keep_volume_of_flat_faces():
    """On a box whose faces are jittered in their own planes, every allowed flip is planar:
    the volume is unchanged, and the box edges (90 degree creases) are never flipped."""
    box = trimesh.creation.box(extents=(1, 1, 1)).subdivide().subdivide().subdivide()
    v = box.vertices.copy()
    on_face = np.isclose(np.abs(v), 0.5)
    interior = on_face.sum(axis=1) == 1
    noise = np.random.default_rng(7).uniform(-0.04, 0.04, size=v.shape)
    noise[~interior] = 0.0
    noise[on_face] = 0.0
    v += noise
    faces, n_flipped = flip_edges(v, box.faces)
    assert n_flipped > 20
    volume = trimesh.Trimesh(v, faces, process=False).volume
    assert volume == pytest.approx(1.0, abs=1e-12)
    # no face spans two sides of the box
    assert np.all(np.any(np.all(np.isclose(np.abs(v[faces]), 0.5), axis=1), axis=1))


def flattened_tetrahedron():
    """Apex just above the base, near edge (a, b): that edge's opposite angles sum past pi,
    but its flip would join the apex to c, which it already is."""
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0.5, 0.15, 0.05]])
    return pts, trimesh.convex.convex_hull(pts).faces


def test_flip_refuses_duplicate_edge_on_tetrahedron():
    v, faces = flattened_tetrahedron()
    topo = build_topology(faces, 4)
    assert np.sum(delaunay_cot_sums(v, topo) < 0) >= 1
    new, stats = flip_topology(v, topo, max_dihedral_deg=180.0, min_degree=3)
    assert stats.n_flipped == 0 and stats.refused_duplicate >= 1
    assert new is topo


def flat_octahedron():
    """Octahedron squashed to height +-0.1 with a skewed equator: the equatorial edges
    (a, b) and (c, d) both want to flip to the pole-pole edge (P, Q)."""
    pts = np.array([[1.0, 0, 0], [-0.2, 1, 0], [-1, 0, 0], [0.2, -1, 0],
                    [0, 0, 0.1], [0, 0, -0.1]])
    return pts, trimesh.convex.convex_hull(pts).faces


def test_flip_respects_min_degree():
    v, faces = flat_octahedron()
    topo = build_topology(faces, 6)
    assert np.sum(delaunay_cot_sums(v, topo) < 0) == 2
    # every vertex has degree 4: the default min_degree 4 refuses both flips
    _, stats = flip_topology(v, topo, max_dihedral_deg=180.0)
    assert stats.n_flipped == 0 and stats.refused_degree == 2
    # min_degree 3 allows one; the second would duplicate the new pole-pole edge
    new, stats = flip_topology(v, topo, max_dihedral_deg=180.0, min_degree=3)
    assert stats.n_flipped == 1 and stats.refused_duplicate == 1
    assert [4, 5] in new.edges.tolist()
    assert sorted(np.diff(new.vn_ptr)) == [3, 3, 4, 4, 5, 5]
    # the crease rule alone (the equator is a fold between up and down faces) refuses too
    _, stats = flip_topology(v, topo, min_degree=3)
    assert stats.n_flipped == 0 and stats.refused_crease == 2


# --------------------------------------------------------------------------- quality

def test_quality_by_hand_on_stretched_octahedron():
    # vertices (+-1, 0, 0), (0, +-1, 0), (0, 0, +-2): faces with edges sqrt2, sqrt5, sqrt5
    pts = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 2], [0, 0, -2]])
    faces = trimesh.convex.convex_hull(pts).faces
    apex = np.degrees(np.arccos(4 / 5))
    lengths = np.array([np.sqrt(2)] * 4 + [np.sqrt(5)] * 8)
    # face area |(-1, 1, 0) x (-1, 0, 2)| / 2 = 3/2; barycentric: every vertex owns 4 / 3
    # of it = 2. Voronoi, with cot(apex) = 4/3 and cot(base) = 1/3: a pole owns
    # 4 * 2 * 5 * (1/3) / 8 = 5/3, an equator vertex 4 * (5 / 3 + 2 * 4 / 3) / 8 = 13/6
    ref = np.full(6, 2.0)
    ref[4] = 1.6
    q = mesh_quality(pts, faces, ref, area="barycentric")
    voronoi = np.array([13 / 6] * 4 + [5 / 3, 5 / 3])
    assert vertex_areas(pts, faces) == pytest.approx(voronoi)
    off = mesh_quality(pts, faces, voronoi * [1, 1, 1, 1.25, 1, 0.8])
    assert off.max_area_change == pytest.approx(0.25)
    # A / A0 - 1 = 0 (x3), 1/1.25 - 1 = -0.2, 0, 1/0.8 - 1 = 0.25
    assert off.rms_area_change == pytest.approx(np.sqrt((0.2**2 + 0.25**2) / 6))
    assert q.min_angle_deg == pytest.approx(apex)
    assert q.max_angle_deg == pytest.approx((180 - apex) / 2)
    assert q.edge_length_mean == pytest.approx(lengths.mean())
    assert q.edge_length_spread == pytest.approx(lengths.std() / lengths.mean())
    assert q.max_area_change == pytest.approx(0.25)
    # barycentric 2 against 2 (x5) and 1.6: 0 (x5), 0.25
    assert q.rms_area_change == pytest.approx(0.25 / np.sqrt(6))
    assert q.n_inverted == 0
    assert np.isnan(mesh_quality(pts, faces).max_area_change)
    assert np.isnan(mesh_quality(pts, faces).rms_area_change)


def test_quality_detects_folded_faces():
    """Drag a vertex along the sphere past a ring neighbour: the faces that fold over are
    those whose normal now points inward (an independent check on a sphere)."""
    sphere = trimesh.creation.icosphere(subdivisions=2)
    v = sphere.vertices.copy()
    topo = build_topology(sphere.faces, len(v))
    i = 20
    a = topo.vn_idx[topo.vn_ptr[i]]
    assert mesh_quality(v, sphere.faces).n_inverted == 0
    v[i] = v[a] + 0.5 * (v[a] - v[i])
    v[i] /= np.linalg.norm(v[i])
    mesh = trimesh.Trimesh(v, sphere.faces, process=False)
    inward = np.sum(np.sum(mesh.face_normals * mesh.triangles_center, axis=1) < 0)
    assert inward >= 2
    assert mesh_quality(v, sphere.faces).n_inverted == inward
