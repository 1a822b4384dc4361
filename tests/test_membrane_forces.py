"""Membrane energies (bending, global area, global volume): exact forces and analytic values.

Forces are checked against central finite differences of the very energy the public
functions return (and the run loop logs), on jittered and hand-made meshes with obtuse
triangles and concave edges. Energies are checked against analytic values and against a
slow numpy re-implementation of the Juelicher scheme written from its definition.

``python tests/test_membrane_forces.py`` prints the discretisation-accuracy table of
docs/membrane.md (Juelicher vs the Meyer cotangent scheme, implemented here only).
"""
import math

import numpy as np
import pytest
import trimesh
from scipy.integrate import quad

from vwsim.errors import MeshError
from vwsim.geometry.topology import build_topology
from vwsim.physics.area import area_energy_forces
from vwsim.physics.bending import HALF_ANGLE_T_MAX, atan2_fast, atan_small, bending_energy_forces
from vwsim.physics.local_area import local_area_energy_forces
from vwsim.physics.membrane_kernel import MembraneScratch, membrane_kernel
from vwsim.physics.tethers import tether_energy_forces
from vwsim.physics.volume import target_volume, volume_energy_forces

KAPPA_B = 0.7


# ------------------------------------------------------------------ meshes

def icosphere(subdivisions, radius=1.0):
    mesh = trimesh.creation.icosphere(subdivisions, radius=radius)
    return np.array(mesh.vertices, dtype=np.float64), np.array(mesh.faces, dtype=np.int64)


def jittered_icosphere(seed=0, noise=0.05):
    """icosphere(2) (162 vertices, edges ~0.3) with strong isotropic noise (a sixth of an
    edge per coordinate): obtuse triangles up to 121-143 degrees and concave edges, no
    inverted faces."""
    x, f = icosphere(2)
    rng = np.random.default_rng(seed)
    return x + rng.normal(scale=noise, size=x.shape), f


def flat_bipyramid():
    """Triangular bipyramid, poles near +-0.3: pole angles of 112 to 115 degrees."""
    x = np.array([[1.0, 0.0, 0.0], [-0.5, math.sqrt(3) / 2, 0.0], [-0.5, -math.sqrt(3) / 2, 0.0],
                  [0.05, 0.02, 0.3], [-0.03, 0.04, -0.3]])
    f = np.array([[0, 1, 3], [1, 2, 3], [2, 0, 3], [1, 0, 4], [2, 1, 4], [0, 2, 4]])
    return x, f


def squashed_icosphere():
    """icosphere(1) flattened to a quarter of its height, slightly jittered: obtuse
    triangles near the rim, near-flat edges on the faces."""
    x, f = icosphere(1)
    rng = np.random.default_rng(3)
    return x * [1.0, 1.0, 0.25] + rng.normal(scale=0.01, size=x.shape), f


def dented_icosphere():
    """icosphere(1) with one vertex pushed in to half the radius: a concave pit."""
    x, f = icosphere(1)
    x[0] *= 0.5
    return x, f


MESHES = {"jittered": jittered_icosphere, "bipyramid": flat_bipyramid,
          "squashed": squashed_icosphere, "dented": dented_icosphere}


def max_angle_deg(x, f):
    a, b, c = x[f[:, 0]], x[f[:, 1]], x[f[:, 2]]
    worst = 0.0
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        u, v = q - p, r - p
        cos = (u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        worst = max(worst, float(np.degrees(np.arccos(cos.min()))))
    return worst


# ------------------------------------------------------------------ references

def finite_difference_gradient(energy, x, h=1e-6):
    g = np.zeros_like(x)
    for i in range(x.shape[0]):
        for k in range(3):
            xp = x.copy()
            xm = x.copy()
            xp[i, k] += h
            xm[i, k] -= h
            g[i, k] = (energy(xp) - energy(xm)) / (2.0 * h)
    return g


def naive_juelicher_energy(x, f, kappa_b, H0=0.0):
    """E = sum_i 2 kappa_b (M_i/A_i - H0)^2 A_i, written from the definition with numpy and
    its own edge bookkeeping (a dict of half-edges), independent of build_topology."""
    normal = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    vertex_area = np.zeros(len(x))
    for k in range(3):
        np.add.at(vertex_area, f[:, k], area / 3.0)
    face_of = {}
    for fi, (a, b, c) in enumerate(f):
        for u, v, o in ((a, b, c), (b, c, a), (c, a, b)):
            face_of[(u, v)] = fi
    M = np.zeros(len(x))
    for (u, v), f0 in face_of.items():
        if u > v:
            continue
        f1 = face_of[(v, u)]
        e = x[v] - x[u]
        n0, n1 = normal[f0], normal[f1]
        theta = np.arctan2(np.dot(np.cross(n0, n1), e) / np.linalg.norm(e), np.dot(n0, n1))
        M[[u, v]] += 0.25 * np.linalg.norm(e) * theta
    H = M / vertex_area
    return float(np.sum(2.0 * kappa_b * (H - H0) ** 2 * vertex_area)), H


def meyer_bending_energy(x, f, kappa_b=1.0):
    """Meyer et al. (2003) cotangent scheme at H0 = 0: H_i = |sum_j (cot a + cot b)(x_i - x_j)|
    / (4 A_i) with the mixed Voronoi area A_i; E = sum_i 2 kappa_b H_i^2 A_i. Test-only."""
    p = [x[f[:, k]] for k in range(3)]
    area = 0.5 * np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]), axis=1)
    cot, dot = [], []
    for k in range(3):
        u, v = p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]
        d = (u * v).sum(1)
        dot.append(d)
        cot.append(d / np.linalg.norm(np.cross(u, v), axis=1))
    laplace = np.zeros_like(x)
    mixed_area = np.zeros(len(x))
    obtuse = np.stack(dot, axis=1) < 0.0
    for k in range(3):
        i, j, m = k, (k + 1) % 3, (k + 2) % 3
        # edge (i, j) is opposite corner m, edge (i, m) opposite corner j
        w_ij, w_im = cot[m], cot[j]
        d_ij, d_im = p[i] - p[j], p[i] - p[m]
        np.add.at(laplace, f[:, i], w_ij[:, None] * d_ij + w_im[:, None] * d_im)
        voronoi = 0.125 * (w_ij * (d_ij ** 2).sum(1) + w_im * (d_im ** 2).sum(1))
        share = np.where(obtuse.any(axis=1),
                         np.where(obtuse[:, i], area / 2.0, area / 4.0), voronoi)
        np.add.at(mixed_area, f[:, i], share)
    H = np.linalg.norm(laplace, axis=1) / (4.0 * mixed_area)
    return float(np.sum(2.0 * kappa_b * H ** 2 * mixed_area))


def spheroid_bending_energy(a, c, kappa_b=1.0):
    """integral 2 kappa_b H^2 dA over the spheroid x^2/a^2 + y^2/a^2 + z^2/c^2 = 1 (scipy quad)."""
    def integrand(t):
        g = math.sqrt((a * math.cos(t)) ** 2 + (c * math.sin(t)) ** 2)
        k_meridian = a * c / g ** 3
        k_parallel = c / (a * g)
        H = 0.5 * (k_meridian + k_parallel)
        return 2.0 * kappa_b * H * H * 2.0 * math.pi * a * math.sin(t) * g
    return quad(integrand, 0.0, math.pi, epsabs=0.0, epsrel=1e-13, limit=200)[0]


def bending(x, f, H0=0.0, kappa_b=KAPPA_B):
    return bending_energy_forces(x, build_topology(f, len(x)), kappa_b, H0)[0]


def relative_error(force, gradient):
    return np.linalg.norm(force + gradient) / np.linalg.norm(force)


# ------------------------------------------------------------------ forces

def test_meshes_are_irregular():
    assert max_angle_deg(*jittered_icosphere()) > 110.0
    assert max_angle_deg(*flat_bipyramid()) > 110.0
    assert max_angle_deg(*squashed_icosphere()) > 110.0
    # the dented and jittered meshes have concave (negative-dihedral) edges
    for make in (jittered_icosphere, dented_icosphere):
        x, f = make()
        topo = build_topology(f, len(x))
        _, _, s = run_loop_call(x, topo, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0, np.zeros_like(x))
        assert (s.edge_theta_over_l < 0).any()


@pytest.mark.parametrize("H0", [0.0, 1.7, -2.3])
@pytest.mark.parametrize("name", sorted(MESHES))
def test_bending_force_is_minus_energy_gradient(name, H0):
    x, f = MESHES[name]()
    topo = build_topology(f, len(x))
    energy, force = bending_energy_forces(x, topo, KAPPA_B, H0)
    gradient = finite_difference_gradient(
        lambda y: bending_energy_forces(y, topo, KAPPA_B, H0)[0], x)
    assert relative_error(force, gradient) < 1e-6


@pytest.mark.parametrize("name", sorted(MESHES))
def test_area_force_is_minus_energy_gradient(name):
    x, f = MESHES[name]()
    a0 = trimesh.Trimesh(x, f, process=False).area
    for target in (0.8 * a0, 1.3 * a0):
        energy, force = area_energy_forces(x, f, 1.3, target)
        gradient = finite_difference_gradient(
            lambda y: area_energy_forces(y, f, 1.3, target)[0], x)
        assert relative_error(force, gradient) < 1e-6


@pytest.mark.parametrize("name", sorted(MESHES))
def test_volume_force_is_minus_energy_gradient(name):
    x, f = MESHES[name]()
    v0 = trimesh.Trimesh(x, f, process=False).volume
    for target in (0.7 * v0, 1.2 * v0):
        energy, force = volume_energy_forces(x, f, 2.0, target)
        gradient = finite_difference_gradient(
            lambda y: volume_energy_forces(y, f, 2.0, target)[0], x)
        assert relative_error(force, gradient) < 1e-6


def run_loop_call(x, topo, kappa_b, H0, kappa_a, area_t, kappa_v, volume_t, forces, k_loc=0.0, ref=None,
                  k_tether=0.0, l_min=0.0, l_max=np.inf):
    """The fused kernel exactly as the run loop calls it; returns (total, energies, scratch)."""
    s = MembraneScratch.for_topology(topo)
    ref = np.ones(len(x)) if ref is None else ref
    total = membrane_kernel(x, topo.faces, topo.edges, topo.edge_faces, topo.face_edges,
                             kappa_b, H0, kappa_a, area_t, kappa_v, volume_t, k_loc, ref, k_tether, l_min, l_max,
                             False, forces, *s.arrays())
    return total, s.energies.copy(), s


def all_terms(x, f, seed=0):
    """Moduli with every term switched on: targets off the mesh's values, tether walls
    inside its edge-length range (both walls active), reference areas scattered by 20%."""
    mesh = trimesh.Trimesh(x, f, process=False)
    lengths = np.sort(mesh.edges_unique_length)

    def wall(lo, hi):
        # in the widest gap between edge lengths in that part of their range: V is only C1
        # at a wall, so an edge within the finite-difference step of one would spoil the check
        gaps = np.diff(lengths)
        k = int(np.argmax(gaps[lo:hi])) + lo
        return 0.5 * float(lengths[k] + lengths[k + 1])

    n = len(lengths)
    ref = np.random.default_rng(seed).uniform(0.8, 1.2, len(x)) * mesh.area / len(x)
    return dict(kappa_b=KAPPA_B, H0=0.9, kappa_a=1.1, area_t=1.1 * mesh.area, kappa_v=2.0,
                volume_t=0.9 * mesh.volume, k_loc=37.0, ref=ref, k_tether=23.0,
                l_min=wall(0, n // 2), l_max=wall(n // 2, n - 1))


@pytest.mark.parametrize("name", sorted(MESHES))
def test_fused_kernel_is_the_sum_of_the_terms_and_its_gradient(name):
    x, f = MESHES[name]()
    topo = build_topology(f, len(x))
    p = all_terms(x, f)
    forces = np.zeros_like(x)
    total, energies, _ = run_loop_call(x, topo, forces=forces, **p)
    # each term from its own module (local area and tethers: independent kernels)
    terms = [bending_energy_forces(x, topo, p["kappa_b"], p["H0"]),
             area_energy_forces(x, f, p["kappa_a"], p["area_t"]),
             volume_energy_forces(x, f, p["kappa_v"], p["volume_t"]),
             local_area_energy_forces(x, f, p["k_loc"], p["ref"]),
             tether_energy_forces(x, topo.edges, p["k_tether"], p["l_min"], p["l_max"])]
    assert all(e > 0 for e, _ in terms)  # every term is on
    assert [energies[k] for k in (0, 1, 2, 5, 6)] == pytest.approx([e for e, _ in terms], rel=1e-12)
    assert total == pytest.approx(sum(e for e, _ in terms), rel=1e-13)
    expected = sum(fk for _, fk in terms)
    np.testing.assert_allclose(forces, expected, rtol=0, atol=1e-12 * np.abs(forces).max())
    gradient = finite_difference_gradient(
        lambda y: run_loop_call(y, topo, forces=np.zeros_like(y), **p)[0], x)
    assert relative_error(forces, gradient) < 1e-6


def test_fused_kernel_gives_the_same_bits_on_one_and_two_threads():
    """The chunks are fixed, not one per thread: the thread count cannot change a result.
    Always 1 against 2 (tests/conftest.py gives numba a pool of two even on one core)."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip(f"numba's pool has {numba.config.NUMBA_NUM_THREADS} thread "
                    "(NUMBA_NUM_THREADS set below 2 before pytest started): no 2 to compare with 1")
    x, f = jittered_icosphere(seed=11)
    topo = build_topology(f, len(x))
    p = all_terms(x, f, seed=2)
    before = numba.get_num_threads()
    out = []
    try:
        for n in (1, 2):
            numba.set_num_threads(n)
            assert numba.get_num_threads() == n
            forces = np.full_like(x, 0.25)  # added into, as the run does
            total, energies, _ = run_loop_call(x, topo, forces=forces, **p)
            out.append((total, energies, forces))
    finally:
        numba.set_num_threads(before)
    assert len(out) == 2
    (total1, energies1, forces1), (total2, energies2, forces2) = out
    assert total2 == total1
    assert np.array_equal(energies2, energies1)
    assert np.array_equal(forces2, forces1)


def test_renumbering_the_mesh_changes_nothing_but_round_off():
    from vwsim.geometry.ordering import locality_order

    x, f = jittered_icosphere(seed=3)
    y, g, order = locality_order(x, f)
    np.testing.assert_array_equal(y, x[order])
    assert sorted(map(tuple, np.sort(order[g], axis=1))) == sorted(map(tuple, np.sort(f, axis=1)))
    p = all_terms(x, f)
    fx = np.zeros_like(x)
    ex = run_loop_call(x, build_topology(f, len(x)), forces=fx, **p)[1]
    p["ref"] = p["ref"][order]
    fy = np.zeros_like(y)
    ey = run_loop_call(y, build_topology(g, len(y)), forces=fy, **p)[1]
    np.testing.assert_allclose(ey, ex, rtol=1e-12)  # volume > 0: the orientation is kept
    np.testing.assert_allclose(fy, fx[order], rtol=0, atol=1e-12 * np.abs(fx).max())


@pytest.mark.parametrize("term", ["bending", "area", "volume"])
def test_net_force_and_torque_vanish(term):
    x, f = jittered_icosphere(seed=7)
    x = x + [3.0, -2.0, 5.0]  # off the origin, where the volume's x_b x x_c form would round badly
    topo = build_topology(f, len(x))
    if term == "bending":
        _, force = bending_energy_forces(x, topo, KAPPA_B, 1.2)
    elif term == "area":
        _, force = area_energy_forces(x, f, 1.0, 5.0)
    else:
        _, force = volume_energy_forces(x, f, 1.0, 2.0)
    scale = np.abs(force).sum()
    assert np.abs(force.sum(axis=0)).max() < 1e-13 * scale
    centre = x.mean(axis=0)
    torque = np.cross(x - centre, force).sum(axis=0)
    assert np.abs(torque).max() < 1e-13 * scale * np.abs(x - centre).max()


def test_energies_invariant_under_rigid_motion():
    x, f = jittered_icosphere(seed=11)
    topo = build_topology(f, len(x))
    q, _ = np.linalg.qr(np.random.default_rng(2).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))  # a proper rotation
    y = x @ q.T + [10.0, -4.0, 7.0]
    e0 = run_loop_call(x, topo, KAPPA_B, 0.8, 1.0, 12.0, 2.0, 4.0, np.zeros_like(x))[1]
    e1 = run_loop_call(y, topo, KAPPA_B, 0.8, 1.0, 12.0, 2.0, 4.0, np.zeros_like(y))[1]
    np.testing.assert_allclose(e1, e0, rtol=1e-11)


def test_forces_are_added_into_the_given_array():
    x, f = jittered_icosphere()
    topo = build_topology(f, len(x))
    _, fresh = bending_energy_forces(x, topo, KAPPA_B, 0.5)
    start = np.random.default_rng(0).normal(size=x.shape)
    given = start.copy()
    _, out = bending_energy_forces(x, topo, KAPPA_B, 0.5, forces=given)
    assert out is given
    np.testing.assert_allclose(given, start + fresh, rtol=0, atol=1e-14)
    area_energy_forces(x, f, 1.0, 5.0, forces=given)
    volume_energy_forces(x, f, 1.0, 2.0, forces=given)
    expected = (start + fresh + area_energy_forces(x, f, 1.0, 5.0)[1]
                + volume_energy_forces(x, f, 1.0, 2.0)[1])
    np.testing.assert_allclose(given, expected, rtol=0, atol=1e-13)


# ------------------------------------------------------------------ bending energy values

@pytest.mark.parametrize("name", sorted(MESHES))
@pytest.mark.parametrize("H0", [0.0, 1.7])
def test_bending_energy_matches_naive_numpy(name, H0):
    x, f = MESHES[name]()
    topo = build_topology(f, len(x))
    forces = np.zeros_like(x)
    _, _, s = run_loop_call(x, topo, KAPPA_B, H0, 0.0, 1.0, 0.0, 1.0, forces)
    energy_ref, H_ref = naive_juelicher_energy(x, f, KAPPA_B, H0)
    assert bending_energy_forces(x, topo, KAPPA_B, H0)[0] == pytest.approx(energy_ref, rel=1e-12)
    np.testing.assert_allclose(s.vertex_H, H_ref, rtol=1e-12, atol=1e-12)


def test_sphere_bending_energy_converges_to_8_pi_kappa():
    errors = []
    for sub in (2, 3, 4):  # 162, 642, 2562 vertices
        x, f = icosphere(sub)
        errors.append(abs(bending(x, f) / (8 * math.pi * KAPPA_B) - 1.0))
    assert errors[0] > errors[1] > errors[2]
    # docs/validation.md: 2,562 vertices give E / 8 pi kappa_b = 1.000476, "0.05%"
    assert errors[2] < 0.0005


def test_sphere_bending_energy_is_independent_of_radius():
    x, f = icosphere(3)
    energies = [bending(radius * x, f) for radius in (0.05, 1.0, 7.5)]
    assert energies == pytest.approx([energies[1]] * 3, rel=1e-12)


@pytest.mark.parametrize("H0_R", [-1.0, 0.5, 2.0])
def test_sphere_with_spontaneous_curvature(H0_R):
    radius = 1.7
    x, f = icosphere(4, radius)
    expected = 8 * math.pi * KAPPA_B * (1.0 - H0_R) ** 2
    assert bending(x, f, H0=H0_R / radius) == pytest.approx(expected, rel=0.005)


def test_mean_curvature_sign_and_value_on_a_sphere():
    radius = 2.0
    x, f = icosphere(4, radius)
    topo = build_topology(f, len(x))
    _, _, s = run_loop_call(x, topo, KAPPA_B, 0.0, 0.0, 1.0, 0.0, 1.0, np.zeros_like(x))
    H = s.vertex_H * radius
    assert np.median(H) == pytest.approx(1.0, rel=1e-3)
    assert np.sum(H * s.vertex_area) / np.sum(s.vertex_area) == pytest.approx(1.0, rel=1e-3)
    # pointwise, M_i / A_i is not consistent at the 12 valence-5 vertices: +14.6% at every
    # resolution (docs/membrane.md); the energy converges because their share vanishes
    assert H.min() > 0.99 and H.max() < 1.15
    np.testing.assert_allclose(s.vertex_area.sum(), trimesh.Trimesh(x, f).area, rtol=1e-12)


def test_juelicher_beats_meyer_on_a_prolate_spheroid():
    x, f = icosphere(4)
    x = x * [1.0, 1.0, 2.0]
    exact = spheroid_bending_energy(1.0, 2.0)
    juelicher = bending(x, f, kappa_b=1.0)
    meyer = meyer_bending_energy(x, f)
    assert abs(juelicher / exact - 1.0) < 0.01
    assert abs(juelicher / exact - 1.0) < abs(meyer / exact - 1.0)


def test_reference_helpers_on_a_sphere():
    # the analytic spheroid integral at a = c and the Meyer helper both give 8 pi
    assert spheroid_bending_energy(1.3, 1.3) == pytest.approx(8 * math.pi, rel=1e-12)
    x, f = icosphere(4)
    assert meyer_bending_energy(x, f) == pytest.approx(8 * math.pi, rel=0.01)


def test_atan2_matches_libm():
    rng = np.random.default_rng(0)
    ys = np.concatenate([rng.normal(size=20000), 1e-3 * rng.normal(size=20000)])
    xs = np.concatenate([rng.normal(size=20000), np.abs(rng.normal(size=20000))])
    for y, x in zip(ys, xs):
        assert atan2_fast(y, x) == pytest.approx(math.atan2(y, x), rel=3e-16, abs=1e-300)
    for y, x in [(0.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (1.0, 1.0),
                 (-1.0, -1.0), (2.0, -1e-9), (1e-300, 1.0), (0.66, 1.0), (0.6600001, 1.0)]:
        assert atan2_fast(y, x) == pytest.approx(math.atan2(y, x), rel=3e-16, abs=1e-300)


def test_atan_small_matches_long_double_arctan():
    rng = np.random.default_rng(1)
    ts = np.concatenate([np.linspace(-HALF_ANGLE_T_MAX, HALF_ANGLE_T_MAX, 20001),
                         HALF_ANGLE_T_MAX * rng.uniform(-1, 1, 20000), 1e-3 * rng.normal(size=2000),
                         [0.0, 1e-300, -1e-300, 1e-8]])
    reference = np.arctan(ts.astype(np.longdouble))
    ours = np.array([atan_small(t) for t in ts], dtype=np.longdouble)
    scale = np.maximum(np.abs(reference), np.longdouble(1e-300))
    # a double result rounds to half an ulp (1.1e-16); the polynomial adds at most 1.1e-16
    assert float(np.max(np.abs(ours - reference) / scale)) < 2.5e-16


@pytest.mark.parametrize("name", ["jittered", "bipyramid", "dented", "icosphere0", "icosphere4"])
def test_kernel_dihedral_angles_match_atan2_on_both_branches(name):
    """The edge pass takes theta_e = 2 atan(tan(theta_e / 2)) by a polynomial for
    |tan(theta_e / 2)| <= 0.25 and atan2 above: both against numpy's atan2 of the normals."""
    makers = dict(MESHES, icosphere0=lambda: icosphere(0), icosphere4=lambda: icosphere(4))
    x, f = makers[name]()
    topo = build_topology(f, len(x))
    _, _, s = run_loop_call(x, topo, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0, np.zeros_like(x))
    theta = s.edge_theta_over_l * s.edge_length
    n = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    n0, n1 = n[topo.edge_faces[:, 0]], n[topo.edge_faces[:, 1]]
    e = x[topo.edges[:, 1]] - x[topo.edges[:, 0]]
    e /= np.linalg.norm(e, axis=1)[:, None]
    reference = np.arctan2(np.einsum("ij,ij->i", np.cross(n0, n1), e), np.einsum("ij,ij->i", n0, n1))
    assert np.max(np.abs(theta - reference)) < 1e-14
    polynomial = np.abs(np.tan(0.5 * reference)) <= HALF_ANGLE_T_MAX
    # (polynomial anywhere, atan2 anywhere): icosphere(0) has 41.8 degrees at every edge,
    # the bipyramid larger angles still, icosphere(4) small ones only
    expected = {"icosphere0": (False, True), "bipyramid": (False, True), "icosphere4": (True, False)}
    assert (polynomial.any(), (~polynomial).any()) == expected.get(name, (True, True))


# ------------------------------------------------------------------ area and volume values

def test_area_energy_values():
    x, f = icosphere(3, 1.3)
    area = trimesh.Trimesh(x, f).area
    energy, force = area_energy_forces(x, f, 2.0, area)
    assert energy == pytest.approx(0.0, abs=1e-24)
    assert np.abs(force).max() < 1e-13
    energy, _ = area_energy_forces(x, f, 2.0, 0.9 * area)
    assert energy == pytest.approx(2.0 * (0.1 * area) ** 2 / area, rel=1e-12)
    # scaling the mesh by s scales the area by s^2
    energy, _ = area_energy_forces(1.1 * x, f, 2.0, area)
    assert energy == pytest.approx(2.0 * (0.21 * area) ** 2 / (1.21 * area), rel=1e-12)


def test_volume_energy_values():
    x, f = icosphere(3, 1.3)
    volume = trimesh.Trimesh(x, f).volume
    energy, force = volume_energy_forces(x, f, 3.0, volume)
    assert energy == pytest.approx(0.0, abs=1e-24)
    assert np.abs(force).max() < 1e-13
    energy, _ = volume_energy_forces(x, f, 3.0, 1.25 * volume)
    assert energy == pytest.approx(3.0 * (0.25 * volume) ** 2 / volume, rel=1e-12)
    energy, _ = volume_energy_forces(0.9 * x + 4.0, f, 3.0, volume)
    expected = 3.0 * ((0.729 - 1.0) * volume) ** 2 / (0.729 * volume)
    assert energy == pytest.approx(expected, rel=1e-11)


def test_zero_modulus_means_no_energy_and_no_force():
    x, f = jittered_icosphere()
    for fn in (area_energy_forces, volume_energy_forces):
        energy, force = fn(x, f, 0.0, 1.0)
        assert energy == 0.0 and not force.any()


def test_target_volume():
    assert target_volume(4 * math.pi, 1.0) == pytest.approx(4 * math.pi / 3, rel=1e-15)
    area = 4 * math.pi * 2.5 ** 2
    assert target_volume(area, 0.65) == pytest.approx(0.65 * 4 * math.pi / 3 * 2.5 ** 3, rel=1e-15)


# ------------------------------------------------------------------ validation

def test_bad_arguments_are_rejected():
    x, f = jittered_icosphere()
    topo = build_topology(f, len(x))
    with pytest.raises(ValueError):
        bending_energy_forces(x[:, :2], topo, 1.0)
    with pytest.raises(ValueError):
        bending_energy_forces(x[:-1], topo, 1.0)
    with pytest.raises(ValueError):
        bending_energy_forces(x, topo, -1.0)
    with pytest.raises(ValueError):
        bending_energy_forces(x, topo, 1.0, H0=math.nan)
    with pytest.raises(TypeError):
        bending_energy_forces(x, f, 1.0)
    bad = x.copy()
    bad[3, 1] = math.inf
    with pytest.raises(ValueError):
        bending_energy_forces(bad, topo, 1.0)
    with pytest.raises(ValueError):
        bending_energy_forces(x, topo, 1.0, forces=np.zeros((len(x), 3), dtype=np.float32))
    with pytest.raises(ValueError):
        bending_energy_forces(x, topo, 1.0, forces=np.zeros((3, len(x))).T)
    with pytest.raises(ValueError):
        area_energy_forces(x, f, 1.0, 0.0)
    with pytest.raises(ValueError):
        volume_energy_forces(x, f, 1.0, -2.0)
    with pytest.raises(ValueError):
        target_volume(1.0, 0.0)
    with pytest.raises(MeshError):
        area_energy_forces(x, f[:-1], 1.0, 1.0)  # open mesh
    with pytest.raises(MeshError):
        volume_energy_forces(x, f + 1, 1.0, 1.0)  # index out of range


# ------------------------------------------------------------------ accuracy table

def tangentially_jittered_sphere(subdivisions, amplitude=0.1, seed=0):
    """Unit icosphere with every vertex moved by amplitude x the mean edge length and put
    back on the sphere: the same surface, an irregular mesh (no inverted faces at 0.1)."""
    x, f = icosphere(subdivisions)
    edge = np.linalg.norm(x[f[:, 0]] - x[f[:, 1]], axis=1).mean()
    y = x + np.random.default_rng(seed).normal(scale=amplitude * edge, size=x.shape)
    return y / np.linalg.norm(y, axis=1)[:, None], f


def accuracy_table():
    """Rows (vertices, then Juelicher and Meyer E / E_exact for the icosphere, the jittered
    sphere and the prolate spheroid a = 1, c = 2), and the spheroid's exact energy."""
    exact = spheroid_bending_energy(1.0, 2.0)
    rows = []
    for sub in (2, 3, 4, 5):
        x, f = icosphere(sub)
        j, _ = tangentially_jittered_sphere(sub)
        y = x * [1.0, 1.0, 2.0]
        sphere = 8 * math.pi
        rows.append((len(x),
                     bending(x, f, kappa_b=1.0) / sphere, meyer_bending_energy(x, f) / sphere,
                     bending(j, f, kappa_b=1.0) / sphere, meyer_bending_energy(j, f) / sphere,
                     bending(y, f, kappa_b=1.0) / exact, meyer_bending_energy(y, f) / exact))
    return exact, rows


if __name__ == "__main__":
    exact, rows = accuracy_table()
    print(f"prolate spheroid a = 1, c = 2: exact E / kappa_b = {exact:.10f}"
          f" (= {exact / (8 * math.pi):.8f} x 8 pi)")
    print("| vertices | icosphere, Juelicher | icosphere, Meyer | jittered sphere, Juelicher "
          "| jittered sphere, Meyer | spheroid, Juelicher | spheroid, Meyer |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print(f"| {row[0]} | " + " | ".join(f"{v:.6f}" for v in row[1:]) + " |")
