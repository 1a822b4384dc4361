"""Adhesion: signed distances against brute force, exact forces by finite differences,
momentum and angular momentum balance, refinement towards the ideal sphere, smooth cutoff."""
import functools
import math

import numpy as np
import pytest
import trimesh

import naive_adhesion as naive
from vwsim.errors import ConfigError, MeshError
from vwsim.geometry.closest_point import build_mesh_query
from vwsim.geometry.flips import flip_edges
from vwsim.geometry.rotation import quat_from_axis_angle, quat_mul, quat_to_matrix
from vwsim.geometry.topology import build_topology
from vwsim.physics.adhesion import AdhesionModel, adhesion_potential, default_cutoff
from vwsim.physics.local_area import vertex_areas

U, RHO, CUTOFF = 1.0, 0.01, 0.05
R_SWITCH = 0.5 * CUTOFF  # the default
DELTA = 1e-4             # stability margin around each finite-difference point
H = 1e-6                 # finite-difference step (length, and radians for rotations)


# --- particle meshes -----------------------------------------------------------------------


def box():
    """A 0.4 x 0.3 x 0.5 box, subdivided once (vertices on faces, edges and corners)."""
    m = trimesh.creation.box((0.4, 0.3, 0.5)).subdivide()
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def icosphere(subdivisions=2, radius=0.3):
    m = trimesh.creation.icosphere(subdivisions, radius)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def l_prism(a=0.4, b=0.15, t=0.1):
    """An L-shaped prism: a concave (reflex) edge along z, subdivided once."""
    poly = np.array([(0, 0), (a, 0), (a, b), (b, b), (b, a), (0, a)]) - a / 3
    n = len(poly)
    V = np.vstack([np.c_[poly, np.full(n, -t)], np.c_[poly, np.full(n, t)]])
    cap = [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)]  # fan from the reflex corner 3
    F = [(n + i, n + j, n + k) for i, j, k in cap] + [(k, j, i) for i, j, k in cap]
    for i in range(n):
        j = (i + 1) % n
        F += [(i, j, n + j), (i, n + j, n + i)]
    m = trimesh.Trimesh(V, np.array(F), process=False).subdivide()
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def dimpled_sphere(radius=0.3, depth=0.2):
    """An icosphere whose upper half is pushed in: a smooth concave dimple."""
    V, F = icosphere(2, radius)
    top = V[:, 2] > 0
    V[top, 2] -= depth * np.cos(np.pi * np.hypot(V[top, 0], V[top, 1]) / (2 * radius))
    return V, F


AREAS = ("voronoi", "barycentric")
VERTEX_AREAS = ("reference", "reference_vertices") + AREAS
"""The adhesion weights under test: "reference" (fixed areas, edge-midpoint quadrature, the
default), "reference_vertices" (fixed areas, the paper's vertex sum) and the mesh areas."""


def model_options(area, n_vertices):
    """AdhesionModel keyword arguments for one of VERTEX_AREAS."""
    if area.startswith("reference"):
        return {"area": "reference", "reference_areas": reference_areas(n_vertices),
                "quadrature": "vertices" if area == "reference_vertices" else "edge_midpoints"}
    return {"area": area}

PARTICLES = {"box": box, "icosphere": icosphere, "l_prism": l_prism, "dimpled": dimpled_sphere}


def pose():
    return np.array([0.03, -0.02, 0.05]), quat_from_axis_angle([1.0, 2.0, -0.5], 0.7)


def to_lab(points, c, q):
    return c + points @ quat_to_matrix(q).T


# --- vesicle meshes laid onto a particle ------------------------------------------------------


def feature_keys(query, faces, points):
    """Canonical closest feature of each body-frame point: ('f', face), ('e', i, j) or ('v', i)."""
    d, _, face, feat = query.signed_distance(points, exact=True)
    keys = []
    for f, ft in zip(face, feat):
        if ft == 0:
            keys.append(("f", f))
        elif ft <= 3:
            keys.append(("v", faces[f, ft - 1]))
        else:
            a, b = faces[f, ft - 4], faces[f, (ft - 3) % 3]
            keys.append(("e", min(a, b), max(a, b)))
    return d, keys


def unstable_for_surface(query, faces, x_body):
    """Points whose closest feature changes within DELTA, or that sit within DELTA of the
    surface at an edge or vertex (where d has a kink)."""
    d, keys = feature_keys(query, faces, x_body)
    bad = np.array([k[0] != "f" for k in keys]) & (np.abs(d) < DELTA)
    for axis in range(3):
        for sign in (-1.0, 1.0):
            _, moved = feature_keys(query, faces, x_body + sign * DELTA * np.eye(3)[axis])
            bad |= np.array([a != b for a, b in zip(keys, moved)])
    return bad


def unstable_for_vertices(x_body, pverts, pnormals, reach):
    """Vertices whose mutual-nearest bond or its sign could change within DELTA."""
    dist = np.linalg.norm(x_body[:, None] - pverts[None], axis=2)
    rows = np.sort(dist, axis=1)
    near = rows[:, 0] < reach
    bad = near & (rows[:, 1] - rows[:, 0] < 3 * DELTA)
    nearest = np.argmin(dist, axis=1)
    side = np.einsum("ij,ij->i", x_body - pverts[nearest], pnormals[nearest])
    bad |= near & (np.abs(side) < 2 * DELTA)
    cols = np.argsort(dist, axis=0)[:2]
    for j in range(len(pverts)):
        first, second = cols[0, j], cols[1, j]
        if dist[first, j] < reach and dist[second, j] - dist[first, j] < 3 * DELTA:
            bad[first] = bad[second] = True
    return bad


def wrapped_vesicle(pverts, pfaces, rng, lo=-0.4 * CUTOFF, hi=1.2 * CUTOFF, scheme="surface"):
    """A vesicle-like closed mesh wrapped onto the particle (body frame): the particle mesh
    subdivided to 250-1000 vertices, each moved by a random tangential jitter and a random
    offset in [lo, hi] along its pseudonormal (so faces, edges, corners and concave regions
    are all covered), re-drawn until no vertex sits near a switch of its closest feature
    (vertex_to_surface) or of its bond (vertex_to_vertex)."""
    mesh = trimesh.Trimesh(pverts, pfaces, process=False)
    while 4 * len(mesh.vertices) < 1000:
        mesh = mesh.subdivide()
    base = np.asarray(mesh.vertices, float)
    normals = naive.vertex_pseudonormals(base, np.asarray(mesh.faces))
    jitter = rng.normal(0.0, 0.004, base.shape)
    offset = rng.uniform(lo, hi, len(base))
    query = build_mesh_query(pverts, pfaces, CUTOFF)
    pnormals = naive.vertex_pseudonormals(pverts, pfaces)
    for _ in range(50):
        x = base + jitter + offset[:, None] * normals
        if scheme == "surface":
            bad = unstable_for_surface(query, pfaces, x)
        else:  # ... the one-ring sign flips where the surface is crossed, and the surface wall
            # has a kink inside where the closest feature switches
            s = query.signed_distance(x, exact=True)[0]
            bad = (unstable_for_vertices(x, pverts, pnormals, CUTOFF + 0.01) | (np.abs(s) < 2 * DELTA)
                   | ((s < 0) & unstable_for_surface(query, pfaces, x)))
        if not bad.any():
            return x, np.asarray(mesh.faces, np.int64)
        offset[bad] = rng.uniform(lo, hi, bad.sum())
        jitter[bad] = rng.normal(0.0, 0.004, (bad.sum(), 3))
    raise AssertionError("could not place the vesicle away from feature switches")


def csr(faces, n):
    """The vertex-face CSR the Simulation passes (vwsim.geometry.topology)."""
    t = build_topology(faces, n)
    return t.vf_ptr, t.vf_idx


@functools.lru_cache(maxsize=64)
def _edges_of(face_bytes, n_faces):
    faces = np.frombuffer(face_bytes, dtype=np.int64).reshape(n_faces, 3)
    pairs = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.ascontiguousarray(np.unique(pairs, axis=0))


def edges_of(faces):
    """The edges (i < j, sorted) of a mesh or an open patch, as Topology.edges lists them."""
    return _edges_of(np.ascontiguousarray(faces, dtype=np.int64).tobytes(), len(faces))


def evaluate(model, x, faces, c, q, vertex_faces=None):
    forces = np.zeros_like(x)
    dist, closest = np.empty(len(x)), np.empty((len(x), 3))
    result = model.energy_forces(x, faces, c, q, forces, dist, closest, vertex_faces=vertex_faces,
                                 edges=edges_of(faces))
    return result, forces, dist, closest


def total_energy(model, x, faces, c, q, vertex_faces=None):
    result = model.energy_forces(x, faces, c, q, np.zeros_like(x), vertex_faces=vertex_faces, edges=edges_of(faces))
    return result.energy + result.energy_umbrella


# --- signed distances ---------------------------------------------------------------------


@pytest.mark.parametrize("name", list(PARTICLES))
def test_signed_distance_matches_brute_force(name):
    V, F = PARTICLES[name]()
    query = build_mesh_query(V, F, CUTOFF)
    rng = np.random.default_rng(1)
    lo, hi = V.min(axis=0) - 0.08, V.max(axis=0) + 0.08
    # uniform points in the box around the mesh (deep inside too), and points near its
    # vertices and edge midpoints, where the sign needs the pseudonormals
    edge_mid = 0.5 * (V[F[:, 0]] + V[F[:, 1]])
    near = np.vstack([V, edge_mid])[rng.integers(0, len(V) + len(F), 1500)]
    points = np.vstack([rng.uniform(lo, hi, (1500, 3)), near + rng.normal(0.0, 0.02, near.shape)])
    d_ref, closest_ref, _, _ = naive.signed_distances(points, V, F)
    assert (d_ref < -CUTOFF).sum() > 20 and (np.abs(d_ref) < CUTOFF).sum() > 1000
    d, closest, _, _ = query.signed_distance(points, exact=True)
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(closest, closest_ref, rtol=0, atol=1e-12)
    # the cutoff query: exact within the cutoff and everywhere inside, +inf beyond outside
    d_cut, closest_cut, _, _ = query.signed_distance(points)
    needed = (d_ref < CUTOFF)
    np.testing.assert_allclose(d_cut[needed], d_ref[needed], rtol=0, atol=1e-12)
    np.testing.assert_allclose(closest_cut[needed], closest_ref[needed], rtol=0, atol=1e-12)
    assert np.all(np.isinf(d_cut[~needed]) & (d_cut[~needed] > 0))


def test_mesh_validation():
    V, F = icosphere(1)
    with pytest.raises(MeshError, match="inward"):
        build_mesh_query(V, F[:, ::-1], CUTOFF)
    with pytest.raises(MeshError):
        build_mesh_query(V, F[1:], CUTOFF)  # a hole


# --- energy against the plain references -------------------------------------------------------


@pytest.mark.parametrize("area", VERTEX_AREAS)
def test_energy_matches_naive_for_all_schemes_including_deep_inside_vertices(area):
    rng = np.random.default_rng(2)
    V, F = box()
    x_body, faces = wrapped_vesicle(V, F, rng, lo=-0.6 * CUTOFF, hi=1.3 * CUTOFF)
    c, q = pose()
    V_lab = to_lab(V, c, q)
    options = model_options(area, len(x_body))
    models = {scheme: AdhesionModel(scheme, U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F, radius=0.25,
                                    **options)
              for scheme in ("vertex_to_surface", "vertex_to_vertex", "analytic_sphere")}
    for sign in ("unsigned", "one_ring"):
        models[f"vertex_to_vertex_{sign}"] = AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF,
                                                           body_vertices=V, faces=F, bond_sign=sign, **options)
    args = (U, RHO, R_SWITCH, CUTOFF, options.get("reference_areas", area))
    midpoints = edges_of(faces) if options.get("quadrature") == "edge_midpoints" else None
    references = {
        "vertex_to_surface": lambda x: naive.energy_vertex_to_surface(x, faces, V_lab, F, *args, edges=midpoints),
        "vertex_to_vertex": lambda x: naive.energy_vertex_to_vertex(x, faces, V_lab, F, *args, edges=midpoints),
        "analytic_sphere": lambda x: naive.energy_analytic_sphere(x, faces, c, 0.25, *args, edges=midpoints),
    }
    for sign in ("unsigned", "one_ring"):
        references[f"vertex_to_vertex_{sign}"] = functools.partial(
            lambda x, sign: naive.energy_vertex_to_vertex(x, faces, V_lab, F, *args, edges=midpoints,
                                                          bond_sign=sign), sign=sign)
    # deep inside (|d| > r_c), checked after the plain wrap (their huge repulsion would hide
    # the rest): the centre, and a vertex 0.07 below the particle vertex at the centre of the
    # x = +0.2 face with no other vesicle vertex nearer to that particle vertex, so that
    # vertex_to_vertex with a signed bond bonds it and widens its candidate set beyond r_c; the
    # surface wall pushes both out
    deep = x_body.copy()
    face_centre = np.array([0.2, 0.0, 0.0])
    deep[np.linalg.norm(deep - face_centre, axis=1) < 0.08] += [0.1, 0.0, 0.0]
    deep[:2] = [[0.0, 0.0, 0.0], face_centre - [0.07, 0.0, 0.0]]
    for points in (x_body, deep):
        x = to_lab(points, c, q)
        for scheme, model in models.items():
            result, _, dist, _ = evaluate(model, x, faces, c, q)
            assert result.energy == pytest.approx(references[scheme](x), rel=1e-12), scheme
            assert result.contact_vertices == int(np.sum(dist < CUTOFF)) > 20
            with_csr = evaluate(model, x, faces, c, q, csr(faces, len(x)))[0]
            assert with_csr.energy == pytest.approx(result.energy, rel=1e-12), scheme
    dist = {scheme: evaluate(model, x, faces, c, q)[2] for scheme, model in models.items()}
    assert dist["vertex_to_surface"][0] < -CUTOFF
    assert dist["vertex_to_surface"][1] == pytest.approx(-0.07, abs=1e-12)
    assert dist["vertex_to_vertex_one_ring"][1] == pytest.approx(-0.07, abs=1e-12)  # bonded
    assert np.isinf(dist["vertex_to_vertex_one_ring"][0])  # not a mutual nearest pair: no bond, no force
    assert np.all(np.isinf(dist["vertex_to_vertex"][:2]))  # bonds at their length: 0.07 > r_c
    wall = {points is deep: evaluate(models["vertex_to_vertex"], to_lab(points, c, q), faces, c, q)[0].energy_wall
            for points in (x_body, deep)}
    # the centre alone, 0.15 deep (t = 15): a_w U ((e^15 - 1)^2 - 225) > 1e13 a_w U
    assert wall[True] > 1e13 * U * models["vertex_to_vertex"].wall_area > 1e3 * wall[False] > 0.0
    assert dist["analytic_sphere"][0] == pytest.approx(-0.25)


def test_vertex_normal_bond_sign_is_the_literal_reading():
    rng = np.random.default_rng(2)
    V, F = icosphere()  # curved: on the flat faces of a box the two readings agree
    x_body, faces = wrapped_vesicle(V, F, rng, lo=-0.2 * CUTOFF, hi=1.0 * CUTOFF)
    c, q = pose()
    x = to_lab(x_body, c, q)
    args = (U, RHO, R_SWITCH, CUTOFF, "voronoi")
    energies = {}
    for sign in ("one_ring", "vertex_normal"):
        model = AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                              bond_sign=sign)
        energies[sign] = evaluate(model, x, faces, c, q)[0].energy
        reference = naive.energy_vertex_to_vertex(x, faces, to_lab(V, c, q), F, *args, bond_sign=sign)
        assert energies[sign] == pytest.approx(reference, rel=1e-12), sign
    assert energies["one_ring"] != pytest.approx(energies["vertex_normal"], rel=1e-3)  # the two differ here


def test_one_ring_sign_keeps_a_membrane_lying_on_the_particle_outside():
    """A membrane laid 0.001 outside a 642-vertex sphere particle (R = 0.3), coarser than the
    particle as in Figure 4 (162 vertices, edge 0.07 against 0.047) and laid out differently:
    every bond is outside by the one-ring sign, as by the winding number, while the
    particle-vertex normal calls many of them inside."""
    V, F = icosphere(3, 0.3)
    rot = quat_to_matrix(quat_from_axis_angle([0.3, -1.0, 0.4], 0.9))
    m = trimesh.creation.icosphere(2, 1.0)
    keep = np.asarray(m.vertices) @ rot.T
    x_body = 0.301 * keep
    faces = np.asarray(m.faces, np.int64)
    c, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    assert np.all(naive.winding_numbers(x_body, V, F) < 0.5)
    d, chi = {}, {}
    for sign in ("one_ring", "vertex_normal"):
        model = AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                              bond_sign=sign)
        result, _, d[sign], _ = evaluate(model, x_body, faces, c, q)
        chi[sign] = result.wrapping_fraction
    bonded = np.isfinite(d["one_ring"])
    assert bonded.sum() > 150
    assert np.all(d["one_ring"][bonded] > 0) and chi["one_ring"] > 0.3
    # the literal reading: bonds longer than sqrt(2 R gap) = 0.024 are "inside" and repelled
    assert np.any(d["vertex_normal"][bonded] < 0) and chi["vertex_normal"] < 0
    # a membrane 0.006 inside the sphere's faces is inside
    inner = 0.98 * 0.3 * keep
    assert np.all(naive.winding_numbers(inner, V, F) > 0.5)
    model = AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                          bond_sign="one_ring")
    d_in = evaluate(model, inner, faces, c, q)[2]
    assert np.isfinite(d_in).sum() > 150 and np.all(d_in[np.isfinite(d_in)] < 0)


# --- exact forces: finite differences -------------------------------------------------------


CASES = {
    "surface_box": ("vertex_to_surface", box, {}),
    "surface_l_prism": ("vertex_to_surface", l_prism, {}),
    "surface_dimpled": ("vertex_to_surface", dimpled_sphere, {}),
    "surface_box_umbrella": ("vertex_to_surface", box, {"umbrella_k": 0.3, "umbrella_chi0": 0.6}),
    "vertex_icosphere": ("vertex_to_vertex", icosphere, {}),
    "vertex_box_umbrella": ("vertex_to_vertex", box, {"umbrella_k": 0.3, "umbrella_chi0": 0.1}),
    "vertex_icosphere_unsigned": ("vertex_to_vertex", icosphere, {"bond_sign": "unsigned"}),
    "vertex_icosphere_one_ring": ("vertex_to_vertex", icosphere, {"bond_sign": "one_ring"}),
    "sphere": ("analytic_sphere", icosphere, {}),
    "sphere_umbrella": ("analytic_sphere", icosphere, {"umbrella_k": 0.2, "umbrella_chi0": 0.4}),
}


def reference_areas(n, seed=7):
    """Fixed per-vertex areas for area="reference", unequal so that a wrong index would show."""
    return np.random.default_rng(seed).uniform(0.5, 1.5, n) * (4 * math.pi * 0.3**2 / 700)


def case(name, seed=3, area="voronoi"):
    scheme, particle, options = CASES[name]
    V, F = particle()
    rng = np.random.default_rng(seed)
    x_body, faces = wrapped_vesicle(V, F, rng, scheme="vertex" if scheme == "vertex_to_vertex" else "surface")
    options = dict(options, **model_options(area, len(x_body)))
    if scheme == "analytic_sphere":
        model = AdhesionModel(scheme, U=U, rho=RHO, cutoff=CUTOFF, radius=0.3, **options)
        r = np.linalg.norm(x_body, axis=1, keepdims=True)  # moved radially to new offsets from the ideal sphere
        x_body = x_body / r * (0.3 + rng.uniform(-0.4 * CUTOFF, 1.2 * CUTOFF, r.shape))
    else:
        model = AdhesionModel(scheme, U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F, **options)
    c, q = pose()
    return model, to_lab(x_body, c, q), faces, c, q


@pytest.mark.parametrize("area", VERTEX_AREAS)
@pytest.mark.parametrize("name", list(CASES))
def test_forces_are_the_exact_gradient(name, area):
    model, x, faces, c, q = case(name, area=area)
    vf = csr(faces, len(x))  # as the Simulation calls it (the full face scan: test_face_csr_...)
    result, forces, dist, _ = evaluate(model, x, faces, c, q, vf)
    assert result.contact_vertices > 20
    if "umbrella_k" in CASES[name][2]:
        assert result.energy_umbrella > 0.0
    if getattr(model, "bond_sign", None) == "surface_wall" and model.scheme == "vertex_to_vertex":
        assert result.energy_wall > 1e-3 * abs(result.energy)  # vertices inside: the wall is tested too
    # vertices: every component of 250 vertices, contacts, their neighbours and far ones
    chosen = np.random.default_rng(0).choice(len(x), 250, replace=False)
    fd = np.zeros((len(chosen), 3))
    for n, i in enumerate(chosen):
        for k in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, k] += H
            xm[i, k] -= H
            fd[n, k] = -(total_energy(model, xp, faces, c, q, vf) - total_energy(model, xm, faces, c, q, vf)) / (2 * H)
    assert np.sum(dist[chosen] < CUTOFF) > 10
    assert np.abs(fd - forces[chosen]).max() < 1e-6 * np.abs(forces).max()
    # particle position: F_p = -dE/dc
    fd_c = np.array([-(total_energy(model, x, faces, c + H * e, q, vf)
                       - total_energy(model, x, faces, c - H * e, q, vf)) / (2 * H) for e in np.eye(3)])
    assert np.linalg.norm(fd_c - result.force_on_particle) < 1e-6 * np.linalg.norm(result.force_on_particle)
    # particle rotation by eps about each lab axis: tau = -dE/d(eps)
    fd_t = np.array([-(total_energy(model, x, faces, c, quat_mul(quat_from_axis_angle(e, H), q), vf)
                       - total_energy(model, x, faces, c, quat_mul(quat_from_axis_angle(e, -H), q), vf)) / (2 * H)
                     for e in np.eye(3)])
    if CASES[name][0] == "analytic_sphere":  # the reactions pass through c
        assert np.linalg.norm(result.torque_on_particle) < 1e-12 * np.linalg.norm(result.force_on_particle)
        assert np.abs(fd_t).max() == 0.0
    else:
        assert np.linalg.norm(fd_t - result.torque_on_particle) < 1e-6 * np.linalg.norm(result.torque_on_particle)


def test_features_covered_by_the_finite_difference_cases():
    """The box and L-prism cases have contacts at faces, edges and vertices, and the L-prism
    ones in its concave corner."""
    for name in ("surface_box", "surface_l_prism"):
        model, x, faces, c, q = case(name)
        x_body = (x - c) @ quat_to_matrix(q)
        d, keys = feature_keys(model.surface, CASES[name][1]()[1], x_body)
        kinds = {k[0] for k, di in zip(keys, d) if di < CUTOFF}
        assert kinds == {"f", "e", "v"}, name
    # L-prism: contacts whose closest points lie on both faces meeting at the reflex edge
    model, x, faces, c, q = case("surface_l_prism")
    _, _, dist, closest = evaluate(model, x, faces, c, q)
    corner = 0.15 - 0.4 / 3  # x = y of the reflex edge
    closest_body = (closest[dist < CUTOFF] - c) @ quat_to_matrix(q)
    in_corner = np.all(np.abs(closest_body[:, :2] - corner) < 0.05, axis=1)
    assert np.sum(in_corner & np.isclose(closest_body[:, 0], corner)) > 3
    assert np.sum(in_corner & np.isclose(closest_body[:, 1], corner)) > 3


@pytest.mark.parametrize("area", VERTEX_AREAS)
@pytest.mark.parametrize("name", ["surface_box_umbrella", "vertex_box_umbrella", "sphere_umbrella"])
def test_umbrella_rescales_every_adhesion_force(name, area):
    model, x, faces, c, q = case(name, area=area)
    V, F = CASES[name][1]()
    plain = AdhesionModel(model.scheme, U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F, radius=0.3,
                          **dict(model_options(area, len(x)), **({"reference_areas": model._fixed_area}
                                                                  if area.startswith("reference") else {})))
    biased, f_biased, _, _ = evaluate(model, x, faces, c, q)
    base, f_base, _, _ = evaluate(plain, x, faces, c, q)
    # vertex_to_vertex's surface wall is outside chi and the bias: its forces are those of the
    # plain model less those of the same bonds without the wall
    f_wall, p_wall = np.zeros_like(x), np.zeros(3)
    if model.scheme == "vertex_to_vertex":
        assert model.bond_sign == "surface_wall" and base.energy_wall > 0.0
        bonds = AdhesionModel(model.scheme, U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                              bond_sign="unsigned", **dict(model_options(area, len(x)), **(
                                  {"reference_areas": model._fixed_area} if area.startswith("reference") else {})))
        unsigned, f_unsigned, _, _ = evaluate(bonds, x, faces, c, q)
        assert base.energy - base.energy_wall == pytest.approx(unsigned.energy, rel=1e-13)
        f_wall, p_wall = f_base - f_unsigned, base.force_on_particle - unsigned.force_on_particle
        assert np.abs(f_wall).max() > 1e-3 * np.abs(f_base).max()
    chi = (base.energy - base.energy_wall) / (-U * plain.particle_area)
    assert biased.wrapping_fraction == pytest.approx(chi, rel=1e-14)
    assert biased.energy_umbrella == pytest.approx(0.5 * model.umbrella_k * (chi - model.umbrella_chi0) ** 2)
    factor = 1.0 - model.umbrella_k * (chi - model.umbrella_chi0) / (U * plain.particle_area)
    np.testing.assert_allclose(f_biased, factor * (f_base - f_wall) + f_wall, rtol=1e-12,
                               atol=1e-12 * np.abs(f_base).max())
    np.testing.assert_allclose(biased.force_on_particle, factor * (base.force_on_particle - p_wall) + p_wall,
                               rtol=1e-12, atol=1e-12 * np.abs(base.force_on_particle).max())


# --- conservation laws ------------------------------------------------------------------------


@pytest.mark.parametrize("area", VERTEX_AREAS)
@pytest.mark.parametrize("name", ["surface_box", "surface_l_prism", "vertex_icosphere", "sphere"])
def test_momentum_and_angular_momentum_balance(name, area):
    model, x, faces, c, q = case(name, seed=4, area=area)
    result, forces, _, _ = evaluate(model, x, faces, c, q, csr(faces, len(x)))
    scale = np.abs(forces).sum()
    total = forces.sum(axis=0) + result.force_on_particle
    assert np.abs(total).max() < 1e-12 * scale
    angular = np.cross(x, forces).sum(axis=0) + np.cross(c, result.force_on_particle) + result.torque_on_particle
    assert np.abs(angular).max() < 1e-12 * scale * np.abs(x).max()


def test_torque_acts_at_the_closest_points():
    """Eq. 9: tau = sum (C_i - c) x F_p,i with F_p,i = W'(d_i) A_i grad d_i the reaction to the
    distance force on vertex i; since x_i - C_i is parallel to F_p,i, the same as with x_i."""
    model, x, faces, c, q = case("surface_box")
    result, _, dist, closest = evaluate(model, x, faces, c, q)
    contact = dist < CUTOFF
    np.testing.assert_allclose(np.linalg.norm(x[contact] - closest[contact], axis=1), np.abs(dist[contact]),
                               rtol=1e-9, atol=1e-15)
    grad = (x[contact] - closest[contact]) / dist[contact, None]
    slope = adhesion_potential(dist[contact], U, RHO, R_SWITCH, CUTOFF)[1]
    reaction = (slope * naive.voronoi_areas(x, faces)[contact])[:, None] * grad
    np.testing.assert_allclose(reaction.sum(axis=0), result.force_on_particle, rtol=1e-9)
    for lever in (closest[contact] - c, x[contact] - c):
        np.testing.assert_allclose(np.cross(lever, reaction).sum(axis=0), result.torque_on_particle, rtol=1e-9)


# --- the vertex area ------------------------------------------------------------------------


@pytest.mark.parametrize("area", AREAS)
def test_adhesion_weights_the_local_constraints_vertex_area(area):
    """E_adh = sum_i W(d_i) A_i with A_i exactly vwsim.physics.local_area.vertex_areas (the
    area the local constraint holds), for the chosen definition."""
    model, x, faces, c, q = case("surface_box", area=area)
    result, _, dist, _ = evaluate(model, x, faces, c, q)
    contact = dist < CUTOFF
    w = adhesion_potential(dist[contact], U, RHO, R_SWITCH, CUTOFF)[0]
    assert result.energy == pytest.approx(float(w @ vertex_areas(x, faces, area)[contact]), rel=1e-12)
    other = vertex_areas(x, faces, "barycentric" if area == "voronoi" else "voronoi")[contact]
    assert abs(float(w @ other) / result.energy - 1.0) > 1e-3  # the two definitions differ here


@pytest.mark.parametrize("name", ["surface_box", "vertex_icosphere_unsigned", "sphere"])
def test_reference_areas_weigh_each_vertex_by_its_fixed_area_and_move_only_contacts(name):
    """area="reference" with the vertex sum: E_adh = sum_i W(d_i) a_i with the given a_i,
    whatever the mesh does: the forces act on the contacts only (no dA_i/dx term pulling on
    their neighbours), and an edge flip leaves E_adh unchanged."""
    model, x, faces, c, q = case(name, area="reference_vertices")
    result, forces, dist, _ = evaluate(model, x, faces, c, q)
    contact = dist < CUTOFF
    w = adhesion_potential(dist[contact], U, RHO, R_SWITCH, CUTOFF)[0]
    assert result.energy == pytest.approx(float(w @ model._fixed_area[contact]), rel=1e-12)
    assert 20 < contact.sum() < len(x)
    assert np.all(forces[~contact] == 0.0) and np.abs(forces[contact]).max() > 0.0
    voronoi = case(name, area="voronoi")[0]
    moved = evaluate(voronoi, x, faces, c, q)[1]
    assert np.abs(moved[~contact]).max() > 1e-3 * np.abs(moved).max()  # the Voronoi weights do pull them
    # another triangulation of the same points: the Delaunay flips of the jittered mesh
    flipped, n_flipped = flip_edges(x, faces)
    assert n_flipped > 0
    assert evaluate(model, x, flipped, c, q)[0].energy == result.energy
    assert evaluate(voronoi, x, flipped, c, q)[0].energy != evaluate(voronoi, x, faces, c, q)[0].energy


def test_voronoi_adhesion_energy_is_continuous_through_an_edge_flip():
    """A cocircular quad over the box's top face, tilted so its vertices sit at different
    distances: both diagonals give the same Voronoi cells, hence the same E_adh; with the
    barycentric area the energy jumps when the edge flips."""
    V, F = box()
    angles = np.radians([10.0, 80.0, 190.0, 250.0])
    r = 0.1
    quad = np.stack([r * np.cos(angles), r * np.sin(angles), np.zeros(4)], axis=1)
    tilt = quat_to_matrix(quat_from_axis_angle([1.0, 0.3, 0.0], 0.15))
    x = np.ascontiguousarray(quad @ tilt.T + [0.0, 0.0, 0.25 + 0.02])  # the top face is z = 0.25
    diagonals = (np.array([[0, 1, 2], [0, 2, 3]]), np.array([[0, 1, 3], [1, 2, 3]]))
    c, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    energies = {}
    for area in AREAS:
        model = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                              area=area)
        results = [evaluate(model, x, f, c, q)[0] for f in diagonals]
        assert all(res.contact_vertices == 4 for res in results)
        energies[area] = [res.energy for res in results]
    d = evaluate(model, x, diagonals[0], c, q)[2]
    assert np.ptp(d) > 0.01  # the weights differ from vertex to vertex
    assert energies["voronoi"][0] == pytest.approx(energies["voronoi"][1], rel=1e-12)
    assert abs(energies["barycentric"][0] / energies["barycentric"][1] - 1.0) > 0.05


@pytest.mark.parametrize("area", VERTEX_AREAS)
@pytest.mark.parametrize("name", ["surface_box_umbrella", "vertex_icosphere", "sphere"])
def test_face_csr_and_full_face_scan_agree(name, area):
    """vertex_faces (the Topology CSR) only restricts which faces the area pass visits."""
    model, x, faces, c, q = case(name, area=area)
    scan, f_scan, d_scan, _ = evaluate(model, x, faces, c, q)
    fast, f_fast, d_fast, _ = evaluate(model, x, faces, c, q, csr(faces, len(x)))
    assert fast.energy == pytest.approx(scan.energy, rel=1e-13)
    assert fast.energy_umbrella == pytest.approx(scan.energy_umbrella, rel=1e-10, abs=1e-15)
    np.testing.assert_array_equal(d_fast, d_scan)
    np.testing.assert_allclose(f_fast, f_scan, rtol=0, atol=1e-12 * np.abs(f_scan).max())
    np.testing.assert_allclose(fast.force_on_particle, scan.force_on_particle, rtol=1e-12)


def test_face_csr_is_checked():
    model, x, faces, c, q = case("sphere")
    ptr, idx = csr(faces, len(x))
    with pytest.raises(ValueError, match="vertex_faces"):
        evaluate(model, x, faces, c, q, (ptr[:-1], idx))
    with pytest.raises(ValueError, match="CSR"):
        evaluate(model, x, faces, c, q, (ptr, idx[:-1]))
    with pytest.raises(ValueError, match="does not touch"):
        evaluate(model, x, faces, c, q, (ptr, np.roll(idx, 1)))


# --- accuracy: refinement towards the ideal sphere -------------------------------------------------


def test_vertex_to_surface_approaches_the_analytic_sphere_as_the_particle_is_refined():
    rng = np.random.default_rng(5)
    ves = trimesh.creation.icosphere(3, 1.0)
    # turned, so that no vesicle vertex lies along a particle vertex (where the distances agree)
    direction = np.asarray(ves.vertices) @ quat_to_matrix(quat_from_axis_angle([0.3, -1.0, 0.6], 0.9)).T
    x = direction * (0.3 + rng.uniform(0.0, CUTOFF, (len(direction), 1)))
    faces = np.asarray(ves.faces, np.int64)
    c, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    ideal = evaluate(AdhesionModel("analytic_sphere", U=U, rho=RHO, cutoff=CUTOFF, radius=0.3), x, faces, c, q)[0]
    gaps = []
    for subdivisions in (1, 2, 3, 4):
        V, F = icosphere(subdivisions, 0.3)
        model = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                              cell_size=0.025)
        gaps.append(abs(evaluate(model, x, faces, c, q)[0].energy - ideal.energy) / abs(ideal.energy))
    assert all(b < 0.4 * a for a, b in zip(gaps, gaps[1:])), gaps  # 0.65, 0.22, 0.058, 0.014: O(h^2)
    assert gaps[-1] < 0.02, gaps


def test_full_contact_gives_wrapping_fraction_one():
    V, F = icosphere(3, 0.3)
    c, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    model = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F)
    result = evaluate(model, V.copy(), F, c, q)[0]  # the vesicle lies on the particle: d = 0
    assert result.wrapping_fraction == pytest.approx(1.0, abs=1e-12)
    sphere = AdhesionModel("analytic_sphere", U=U, rho=RHO, cutoff=CUTOFF, radius=0.3)
    assert evaluate(sphere, V.copy(), F, c, q)[0].wrapping_fraction == pytest.approx(
        model.particle_area / (4 * math.pi * 0.3**2), abs=1e-12)


# --- the smooth cutoff ------------------------------------------------------------------------


def test_switched_potential_is_continuous_with_its_derivative():
    w, dw = adhesion_potential([0.0], U, RHO, R_SWITCH, CUTOFF)
    assert w[0] == -U and dw[0] == 0.0  # the well keeps its depth and place
    for knot in (R_SWITCH, CUTOFF):
        eps = np.array([1e-6, 1e-7])
        below = adhesion_potential(knot - eps, U, RHO, R_SWITCH, CUTOFF)
        above = adhesion_potential(knot + eps, U, RHO, R_SWITCH, CUTOFF)
        jump_w = np.abs(below[0] - above[0])
        jump_dw = np.abs(below[1] - above[1])
        assert np.all(jump_w < 10 * U / RHO * eps) and jump_w[1] < 0.2 * jump_w[0]
        assert np.all(jump_dw < 100 * U / RHO**2 * eps) and jump_dw[1] < 0.2 * jump_dw[0]
    w, dw = adhesion_potential([CUTOFF, 1.0], U, RHO, R_SWITCH, CUTOFF)
    assert np.all(w == 0.0) and np.all(dw == 0.0)
    d = np.linspace(-0.01, 0.06, 301)
    np.testing.assert_allclose(adhesion_potential(d, U, RHO, R_SWITCH, CUTOFF)[0],
                               naive.switched_morse(d, U, RHO, R_SWITCH, CUTOFF), rtol=1e-13, atol=1e-16)
    dfd = (naive.switched_morse(d + 1e-7, U, RHO, R_SWITCH, CUTOFF)
           - naive.switched_morse(d - 1e-7, U, RHO, R_SWITCH, CUTOFF)) / 2e-7
    np.testing.assert_allclose(adhesion_potential(d, U, RHO, R_SWITCH, CUTOFF)[1], dfd, rtol=1e-6, atol=1e-6)


def test_velocity_verlet_conserves_energy_across_the_cutoff():
    """A free triangle leaves a fixed sphere through the switch and r_c: the energy error is
    second order in dt and far below the 0.0134 U A jump a plain cutoff would make."""
    model = AdhesionModel("analytic_sphere", U=U, rho=RHO, cutoff=CUTOFF, radius=0.3)
    faces = np.array([[0, 1, 2]])
    c, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    start = np.array([[0.0, 0.0, 0.328], [0.04, 0.0, 0.330], [0.0, 0.04, 0.332]])  # d in [r_s, r_c]
    plain_jump = abs(U * (math.exp(-2 * CUTOFF / RHO) - 2 * math.exp(-CUTOFF / RHO)))  # |V(r_c)|
    area = 0.5 * np.linalg.norm(np.cross(start[1] - start[0], start[2] - start[0]))

    def worst_error(dt):
        x, v = start.copy(), np.tile([0.0, 0.0, 0.05], (3, 1))
        forces = np.zeros_like(x)
        e0 = model.energy_forces(x, faces, c, q, forces).energy + 0.5 * np.sum(v * v)
        worst = 0.0
        for _ in range(int(round(1.0 / dt))):
            v += 0.5 * dt * forces
            x += dt * v
            forces[:] = 0.0
            result = model.energy_forces(x, faces, c, q, forces)
            v += 0.5 * dt * forces
            worst = max(worst, abs(result.energy + 0.5 * np.sum(v * v) - e0))
        assert result.contact_vertices == 0  # it left
        return worst

    coarse, fine = worst_error(0.004), worst_error(0.002)
    assert fine < 0.3 * coarse  # second order: about a quarter
    assert fine < 1e-3 * plain_jump * area


# --- parameters ------------------------------------------------------------------------------


def test_default_cutoff_follows_the_mesh():
    assert default_cutoff(0.02) == 0.05
    assert default_cutoff(0.07) == pytest.approx(0.105)
    assert default_cutoff(0.07, paper_cutoff=0.2) == 0.2


@pytest.mark.parametrize("kwargs, key", [
    ({"scheme": "nearest"}, "adhesion.scheme"),
    ({"rho": -1.0}, "adhesion.rho"),
    ({"cutoff": 0.0}, "adhesion.cutoff"),
    ({"r_switch": 0.06}, "adhesion.r_switch"),
    ({"umbrella_k": -1.0}, "umbrella.k"),
    ({"scheme": "analytic_sphere", "radius": None}, "particle.radius"),
    ({"body_vertices": None}, "particle.shape"),
    ({"area": "mixed"}, "adhesion.vertex_area"),
    ({"area": "reference"}, "adhesion.vertex_area"),  # without reference_areas
    ({"area": "voronoi", "quadrature": "edge_midpoints"}, "adhesion.quadrature"),
    ({"quadrature": "simpson"}, "adhesion.quadrature"),
])
def test_bad_parameters_name_their_key(kwargs, key):
    V, F = icosphere(1)
    args = dict(scheme="vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F, radius=0.3)
    args.update(kwargs)
    with pytest.raises(ConfigError) as err:
        AdhesionModel(args.pop("scheme"), **args)
    assert err.value.key == key


def test_bad_arrays_are_refused():
    V, F = icosphere(1)
    model = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F)
    c, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        model.energy_forces(V.astype(np.float32), F, c, q, np.zeros_like(V))
    with pytest.raises(ValueError):
        model.energy_forces(V, F, c, 2 * q, np.zeros_like(V))
    with pytest.raises(ValueError, match="out of range"):
        model.energy_forces(V, F + 1, c, q, np.zeros_like(V))


# --- the edge-midpoint quadrature -------------------------------------------------------------


def test_edge_midpoints_weigh_a_bound_patch_by_its_area_and_reach_twice_as_far():
    """A flat membrane patch lying on the box's top face (d = 0 everywhere) weighs
    sum_i a_i/2 + sum_edges (a_i + a_j)/12 = -E/U: the vertex areas plus the degree excess
    of the patch's boundary; and a vertex lifted to d = 4 rho next to bound ones is pulled
    in much harder than by its own Morse tail (the midpoint sits at 2 rho)."""
    V, F = box()
    side = np.linspace(-0.15, 0.15, 7)
    gx, gy = np.meshgrid(side, side)
    x = np.ascontiguousarray(np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.25)], axis=1))
    idx = np.arange(49).reshape(7, 7)
    quads = [(idx[r, k], idx[r, k + 1], idx[r + 1, k + 1], idx[r + 1, k]) for r in range(6) for k in range(6)]
    faces = np.array([f for a, b, cc, d in quads for f in ((a, b, cc), (a, cc, d))], dtype=np.int64)
    areas = np.full(49, 0.05**2)
    c, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    mid = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                        area="reference", reference_areas=areas, quadrature="edge_midpoints")
    plain = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                          area="reference", reference_areas=areas, quadrature="vertices")
    edges = edges_of(faces)
    res = mid.energy_forces(x, faces, c, q, np.zeros_like(x), edges=edges)
    expected = 0.5 * areas.sum() + sum((areas[i] + areas[j]) / 12 for i, j in edges)
    assert res.energy == pytest.approx(-U * expected, rel=1e-12)
    assert plain.energy_forces(x, faces, c, q, np.zeros_like(x), edges=edges).energy == pytest.approx(-U * areas.sum())
    lifted = x.copy()
    lifted[24, 2] += 4 * RHO  # the centre vertex, all its neighbours bound
    pulls = []
    for model in (mid, plain):
        f = np.zeros_like(x)
        model.energy_forces(lifted, faces, c, q, f, edges=edges)
        pulls.append(-f[24, 2])
    assert pulls[0] > 5 * pulls[1] > 0.0


def test_edge_midpoints_derive_the_edges_from_the_faces_when_not_given():
    model, x, faces, c, q = case("surface_box", area="reference")
    given, f_given, _, _ = evaluate(model, x, faces, c, q)
    derived_forces = np.zeros_like(x)
    derived = model.energy_forces(x, faces, c, q, derived_forces)
    assert derived.energy == given.energy
    np.testing.assert_array_equal(derived_forces, f_given)
    with pytest.raises(ValueError, match="edges"):
        model.energy_forces(x, faces, c, q, np.zeros_like(x), edges=np.array([[0, len(x)]], dtype=np.int64))


def test_the_disk_cached_surface_query_is_the_built_one_and_is_reused(monkeypatch):
    """vwsim.geometry.query_cache.cached_mesh_query: every array equal to build_mesh_query's, the
    second call reads the cache (no rebuild), and an AdhesionModel given it gives the same
    energy and forces bit for bit."""
    import vwsim.geometry.closest_point as cp
    from vwsim.geometry.query_cache import cached_mesh_query

    V, F = box()
    fresh = build_mesh_query(V, F, CUTOFF)
    first = cached_mesh_query(V, F, CUTOFF)
    calls = []
    real = cp.build_mesh_query
    monkeypatch.setattr(cp, "build_mesh_query", lambda *a, **k: calls.append(a) or real(*a, **k))
    second = cached_mesh_query(V, F, CUTOFF)
    assert not calls  # read from the cache
    cached_mesh_query(V, F, 1.5 * CUTOFF)
    assert len(calls) == 1  # another cutoff is another entry
    for q in (first, second):
        for name in ("tri", "tri_centre", "tri_radius", "normals", "planes", "near_side", "sphere_centre"):
            np.testing.assert_array_equal(getattr(q, name), getattr(fresh, name))
        for grid in ("near", "grid"):
            for part in ("origin", "shape", "start", "items"):
                np.testing.assert_array_equal(getattr(getattr(q, grid), part), getattr(getattr(fresh, grid), part))
            assert getattr(q, grid).cell_size == getattr(fresh, grid).cell_size
        assert (q.cutoff, q.sphere_radius, q.area) == (fresh.cutoff, fresh.sphere_radius, fresh.area)
    model, x, faces, c, q = case("surface_box", area="reference")
    given = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=V, faces=F,
                          area="reference", reference_areas=model._fixed_area, surface=second)
    a, fa, _, _ = evaluate(model, x, faces, c, q)
    b, fb, _, _ = evaluate(given, x, faces, c, q)
    assert a.energy == b.energy and np.array_equal(fa, fb)
    with pytest.raises(ValueError, match="another mesh or cutoff"):
        AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=2 * CUTOFF, body_vertices=V, faces=F, surface=second)


def test_the_one_ring_csr_gives_what_the_edges_give():
    """energy_forces with the Topology's one-ring CSR (vertex_neighbours) equals the call
    that derives it from the edges, to the bit, and a bad CSR is refused."""
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    x = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    topo = build_topology(faces, len(x))
    model = AdhesionModel("analytic_sphere", U=1.0, rho=0.05, cutoff=0.2, radius=0.4, area="reference",
                          reference_areas=np.full(len(x), 4 * np.pi / len(x)))
    assert model.quadrature == "edge_midpoints"
    c, q = np.array([0.0, 0.0, 1.35]), np.array([1.0, 0.0, 0.0, 0.0])
    fa, fb = np.zeros_like(x), np.zeros_like(x)
    a = model.energy_forces(x, faces, c, q, fa, edges=topo.edges)
    b = model.energy_forces(x, faces, c, q, fb, vertex_neighbours=(topo.vn_ptr, topo.vn_idx))
    assert a.contact_vertices > 10 and a.energy == b.energy and np.array_equal(fa, fb)
    with pytest.raises(ValueError):
        model.energy_forces(x, faces, c, q, fb, vertex_neighbours=(topo.vn_ptr[:-1], topo.vn_idx))
    bad = topo.vn_idx.copy()
    bad[0] = len(x)
    with pytest.raises(ValueError):
        model.energy_forces(x, faces, c, q, fb, vertex_neighbours=(topo.vn_ptr, bad))
