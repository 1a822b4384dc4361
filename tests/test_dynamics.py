"""Physics of the whole dynamics (the real Simulation, small meshes): what the integrators
must conserve, how the drag must decay, what the noise must sample, which way a torque must
turn the particle, and what a held particle must keep.

The pieces (kick, drift, free rotor, O step) are tested alone in tests/test_integrators.py;
here they run together with every force term. Measured numbers: docs/dynamics.md.
"""
import copy
import functools
import json
import math

import numpy as np
import pytest

from vwsim.config import case_from_dict
from vwsim.dynamics.simulation import Simulation
from vwsim.assemble import build_case_meshes, build_particle_mesh
from vwsim.geometry.mass import mass_properties
from vwsim.geometry.rotation import quat_from_axis_angle, quat_mul, quat_to_matrix

# ---------------------------------------------------------------------------------------------
# cases


@pytest.fixture(scope="module", autouse=True)
def _one_particle_query_per_mesh():
    """Build each particle's signed-distance grid once for this module.

    vwsim.geometry.closest_point.build_mesh_query takes seconds (14 s for the 252-vertex rod
    at the 162-vertex vesicle's auto cutoff of 0.45) and depends only on the rigid body mesh
    and the cutoff, so the Simulations here share one per (mesh, cutoff): the same object
    every Simulation would build, built once.
    """
    import vwsim.physics.adhesion as adhesion

    build = adhesion.build_mesh_query
    cache = {}

    def shared(vertices, faces, cutoff, cell_size=None, **kw):
        key = (np.asarray(vertices).tobytes(), np.asarray(faces).tobytes(), float(cutoff), cell_size)
        if key not in cache:
            cache[key] = build(vertices, faces, cutoff, cell_size, **kw)
        return cache[key]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(adhesion, "build_mesh_query", shared)
        yield


BASE = {
    "run": {"name": "dyn", "steps": 1, "dt": 0.002, "seed": 11},
    "vesicle": {"vertices": 162},
    "particle": {"shape": "sphere", "vertices": 162, "gap": 0.005, "mass_ratio": 0.02},
    "adhesion": {"scheme": "vertex_to_surface", "u_mod": 6.0, "rho": 0.05},
    # edge flips are discrete events: no energy to conserve through them. The upkeep moduli are
    # those these tests were written at (the run defaults before session 5: k_loc 50, k_tether
    # 1), so that a change of the production defaults does not change what they test
    "membrane": {"flip_every": 0, "k_local_area": 50.0, "k_tether": 1.0},
}

UNDAMPED = {"vesicle": {"gamma": 0.0}, "particle": {"gamma": 0.0, "gamma_rot": 0.0}}

TILT = math.radians(30.0)
TILTED = [math.cos(TILT / 2), 0.0, math.sin(TILT / 2), 0.0]
"""Body x (the rod's long axis, its smallest moment) turned by 30 degrees about lab y: the axis
points along (cos 30, 0, -sin 30), so the end at +x is the lower one."""

ROD = {"shape": "rod", "vertices": 252, "quaternion": TILTED, "mass_ratio": 0.01}
"""The default rod (a = 0.15, b = 0.3), tilted above the north pole with its lower end 0.005
from the membrane (placement along the pole's normal)."""

ROD_162 = {"particle": ROD, "adhesion": {"cutoff": 0.2}}
"""The rod on the 162-vertex vesicle, with r_c = 0.2 (the auto cutoff, 1.5 edges = 0.45,
would reach past half the rod)."""


def merged(*overrides) -> dict:
    raw = copy.deepcopy(BASE)
    for o in overrides:
        for section, values in o.items():
            raw.setdefault(section, {}).update(copy.deepcopy(values))
    return raw


@functools.lru_cache(maxsize=None)
def _meshes(key: str):
    return build_case_meshes(case_from_dict(json.loads(key)))


def simulation(*overrides) -> Simulation:
    """A fresh Simulation of BASE with the given section overrides (meshes built once per geometry)."""
    raw = merged(*overrides)
    geometry = {"vesicle": {k: raw["vesicle"].get(k) for k in ("vertices",)},
                "particle": {k: v for k, v in raw["particle"].items()
                             if k in ("shape", "vertices", "gap", "mass_ratio", "quaternion", "center")}}
    case = case_from_dict(raw)
    return Simulation.from_case(case, _meshes(json.dumps(merged(geometry), sort_keys=True)))


@pytest.mark.parametrize("kT", [0.0, 1e-4])
def test_split_advance_is_bit_identical(kT):
    """advance(a) then advance(b) is advance(a + b), bit for bit: a run's log, frame and
    checkpoint calls cut it into such pieces, and its trajectory must not depend on where.
    (The fused kick_open and the closing_kick + vertex_open pair at a cut must round alike.)"""
    over = {"thermal": {"kT": kT}}
    whole, split = simulation(over), simulation(over)
    whole.advance(60)
    for n in (1, 25, 34):
        split.advance(n)
    for name in ("x", "v", "c", "vc", "q", "Lb", "forces"):
        assert np.array_equal(getattr(whole, name), getattr(split, name)), name


def total_energy(sim) -> float:
    return sim.e_potential + sim.kinetic_energy()


def momenta(sim):
    """Total linear and angular momentum (lab, about the origin) of vertices and particle."""
    P = sim.m * sim.v.sum(axis=0) + sim.mp * sim.vc[0]
    L = (sim.m * np.cross(sim.x, sim.v).sum(axis=0) + sim.mp * np.cross(sim.c[0], sim.vc[0])
         + quat_to_matrix(sim.q) @ sim.Lb)
    return P, L


def lab_L(sim) -> np.ndarray:
    return quat_to_matrix(sim.q) @ sim.Lb


def energy_error(sim, t_end) -> float:
    """max_n |E_n - E_0| over every step up to t_end."""
    e0 = total_energy(sim)
    worst = 0.0
    for _ in range(int(round(t_end / sim.dt))):
        sim.advance(1)
        worst = max(worst, abs(total_energy(sim) - e0))
    return worst


# ---------------------------------------------------------------------------------------------
# 1. undamped: energy to O(dt^2), momentum and angular momentum to round-off

KICK = {"velocity": [0.05, 0.0, -0.1], "angular_velocity": [0.3, -0.2, 0.5]}


def test_undamped_energy_is_conserved_to_second_order_with_a_mobile_adhered_particle():
    """Analytic-sphere adhesion (a smooth distance): halving dt divides max |E - E0| by 4."""
    drift, runs = [], []
    for dt in (0.002, 0.001):
        sim = simulation(UNDAMPED, {"run": {"dt": dt}, "adhesion": {"scheme": "analytic_sphere"},
                                    "particle": KICK})
        row = sim.observables()
        assert row["energy_total"] == pytest.approx(total_energy(sim), rel=1e-14)
        c0, P0, L0 = sim.c[0].copy(), *momenta(sim)
        drift.append(energy_error(sim, 2.0))
        P, L = momenta(sim)
        assert np.abs(P - P0).max() < 1e-13 and np.abs(L - L0).max() < 1e-13
        assert sim.contacts >= 10 and sim.chi > 0.3  # adhered throughout ...
        assert np.linalg.norm(sim.c[0] - c0) > 0.05  # ... and moving
        runs.append(sim)
    assert drift[1] < 5e-4 * abs(runs[1].e_adh)
    assert 3.8 < drift[0] / drift[1] < 4.2, drift


def test_undamped_mesh_contact_conserves_momentum_and_angular_momentum():
    """vertex_to_surface on a tilted rod (off-centre contact, real torques): the adhesion
    reaction balances force and torque, so P and L of the whole system stay to round-off."""
    sim = simulation(UNDAMPED, ROD_162, {"particle": {**ROD, **KICK}})
    assert np.linalg.norm(sim.torque_p) > 0.05
    P0, L0 = momenta(sim)
    q0 = sim.q.copy()
    worst_P = worst_L = 0.0
    for _ in range(20):
        sim.advance(50)
        P, L = momenta(sim)
        worst_P = max(worst_P, np.abs(P - P0).max())
        worst_L = max(worst_L, np.abs(L - L0).max())
    assert abs(quat_to_matrix(sim.q)[:, 0] @ quat_to_matrix(q0)[:, 0]) < 0.9999  # it turned
    assert sim.contacts > 5
    assert worst_P < 1e-13 * max(1.0, np.abs(P0).max()), worst_P
    assert worst_L < 1e-13 * max(1.0, np.abs(L0).max()), worst_L


def test_undamped_mesh_contact_energy_error_is_small():
    """vertex_to_surface, sphere mesh, 2 time units: max |E - E0| is below 1e-3 |E_adh| at
    dt = 0.0005 and over 3x smaller than at dt = 0.002 (how fast it shrinks: see the xfail below)."""
    errs = []
    for dt in (0.002, 0.0005):
        sim = simulation(UNDAMPED, {"run": {"dt": dt}, "particle": KICK})
        errs.append(energy_error(sim, 2.0))
    assert errs[1] < errs[0] / 3
    assert errs[1] < 1e-3 * abs(sim.e_adh)


@pytest.mark.slow  # 14,000 steps, 15 s
@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "vertex_to_surface: inside the faceted particle the signed distance is min over face planes, "
    "whose gradient jumps where the closest face changes (the bisector planes meet the surface at "
    "every edge), so a penetrating vertex feels a discontinuous force and the energy error "
    "jumps by O(dt) per crossing instead of O(dt^2); see docs/dynamics.md"))
def test_undamped_mesh_contact_energy_error_is_second_order():
    errs = []
    for dt in (0.001, 0.0005, 0.00025):
        sim = simulation(UNDAMPED, {"run": {"dt": dt}, "particle": KICK})
        errs.append(energy_error(sim, 2.0))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(3.5 < r < 4.5 for r in ratios), ratios


# ---------------------------------------------------------------------------------------------
# 2. a free asymmetric particle: L conserved, the intermediate axis unstable

ELLIPSOID = (0.3, 0.2, 0.1)
"""Semi-axes along body x, y, z: moments I_x < I_y < I_z (m/5 (b^2+c^2), ...), all distinct."""


@functools.lru_cache(maxsize=None)
def _ellipsoid():
    V, F = build_particle_mesh(case_from_dict(merged()))  # the 162-vertex sphere, radius 0.3
    V = V / np.linalg.norm(V, axis=1).max() * np.array(ELLIPSOID)
    mp = mass_properties(V, F, 2.0)
    body = np.ascontiguousarray((V - mp.center_of_mass) @ mp.principal_axes)
    return body, np.ascontiguousarray(F), np.asarray(mass_properties(body, F, 2.0).principal_moments), 2.0


def free_particle(overrides, *, q=(1.0, 0.0, 0.0, 0.0), vc=(0.0, 0.0, 0.0), Lb=(0.0, 0.0, 0.0)):
    """No adhesion (u_mod = 0): the particle is a free rigid body beside an untouched vesicle."""
    case = case_from_dict(merged({"adhesion": {"u_mod": 0.0}}, *overrides))
    meshes = _meshes(json.dumps(merged(), sort_keys=True))
    body, faces, inertia, mass = _ellipsoid()
    return Simulation(case, meshes.vesicle_vertices, meshes.vesicle_faces, body, faces, inertia, mass,
                      np.array([0.0, 0.0, 3.0]), np.asarray(q, float), vc=np.asarray(vc, float),
                      Lb=np.asarray(Lb, float))


def test_free_asymmetric_particle_conserves_angular_momentum_and_energy():
    """The ellipsoid tumbling and flying free, undamped: lab L to round-off, kinetic energy to
    O(dt^2), the centre on a straight line."""
    I = _ellipsoid()[2]
    assert I[0] < 0.9 * I[1] < 0.9 * 0.9 * I[2]  # distinct moments
    q0 = quat_from_axis_angle([1.0, 2.0, -1.0], 0.8)
    sim = free_particle([UNDAMPED], q=q0, vc=(0.1, -0.2, 0.05), Lb=I * np.array([1.5, -2.0, 2.5]))

    def particle_energy():
        return 0.5 * sim.mp * float(sim.vc[0] @ sim.vc[0]) + 0.5 * float(np.sum(sim.Lb ** 2 / I))

    L0, E0, c0, v0 = lab_L(sim), particle_energy(), sim.c[0].copy(), sim.vc[0].copy()
    for _ in range(50):
        sim.advance(50)  # 5 time units in all
        assert np.allclose(lab_L(sim), L0, rtol=0, atol=1e-13 * np.linalg.norm(L0))
        assert particle_energy() == pytest.approx(E0, rel=1e-5)  # measured 6e-7
    assert abs(np.linalg.norm(sim.q) - 1.0) < 1e-14
    assert np.allclose(sim.c[0], c0 + v0 * sim.time, rtol=0, atol=1e-12)  # free flight, undamped
    assert not np.allclose(sim.q, q0, atol=0.1)  # it tumbled


@pytest.mark.parametrize("axis,unstable", [(0, False), (1, True), (2, False)])
def test_spin_about_the_intermediate_axis_is_unstable(axis, unstable):
    """omega = 2 pi about one principal axis plus a 1e-3 wobble: only the intermediate axis
    (growth rate omega sqrt((I2-I1)(I3-I2)/(I1 I3)) ~ 3 here) lets the body axis leave L."""
    I = _ellipsoid()[2]
    Lb = np.full(3, 1e-3) * I
    Lb[axis] = 2 * math.pi * I[axis]
    sim = free_particle([UNDAMPED], Lb=Lb)
    L = lab_L(sim)
    worst = 0.0
    for _ in range(50):
        sim.advance(50)  # 5 time units in all
        worst = max(worst, 1.0 - abs(quat_to_matrix(sim.q)[:, axis] @ L) / np.linalg.norm(L))
    assert np.allclose(lab_L(sim), L, rtol=0, atol=1e-13 * np.linalg.norm(L))
    if unstable:
        assert worst > 0.5, worst  # the axis swings far from L (it flips)
    else:
        assert worst < 1e-4, worst


# ---------------------------------------------------------------------------------------------
# 3. damped free particle: exact exponential decays

def test_damped_free_particle_decays_as_the_analytic_exponentials():
    """|L| ~ exp(-gamma_rot t) and v_c ~ exp(-gamma_p t / m_p) to round-off (the O step is exact
    and the free rotor keeps |L_b|), and the centre on the A-O-A discrete curve exactly."""
    gamma_p, gamma_rot = 3.0, 0.7
    I, mass = _ellipsoid()[2], _ellipsoid()[3]
    v0 = np.array([0.2, -0.1, 0.3])
    L0 = I * np.array([1.0, -2.0, 1.5])
    sim = free_particle([{"particle": {"gamma": gamma_p, "gamma_rot": gamma_rot}}], vc=v0, Lb=L0,
                        q=quat_from_axis_angle([0.0, 1.0, 1.0], 0.3))
    c0 = sim.c[0].copy()
    kappa = gamma_p / mass
    for _ in range(6):
        sim.advance(250)  # 0.5 time units
        t = sim.time
        assert np.linalg.norm(sim.Lb) == pytest.approx(np.linalg.norm(L0) * math.exp(-gamma_rot * t), rel=1e-12)
        assert np.allclose(sim.vc[0], v0 * math.exp(-kappa * t), rtol=1e-12, atol=0)
        # position: A O A gives c_n - c_0 = (h/2)(1 + a) v0 (1 - a^n) / (1 - a), a = exp(-kappa h),
        # the analytic v0 (1 - exp(-kappa t)) / kappa times (kappa h / 2) coth(kappa h / 2) = 1 + (kappa h)^2/12
        h, a, n = sim.dt, math.exp(-kappa * sim.dt), sim.step_count
        assert np.allclose(sim.c[0] - c0, h / 2 * (1 + a) * v0 * (1 - a ** n) / (1 - a), rtol=1e-11, atol=0)
        analytic = v0 * (1 - math.exp(-kappa * t)) / kappa
        assert np.allclose(sim.c[0] - c0, analytic, rtol=1.1 * (kappa * h) ** 2 / 12, atol=0)


def test_auto_particle_drag_gives_unit_relaxation_time():
    """particle.gamma = "auto" is gamma_p = m_p (the paper's m_p / gamma_p = 1): |v| ~ exp(-t)."""
    sim = simulation({"adhesion": {"u_mod": 0.0}, "particle": {"velocity": [0.0, 0.3, 0.0]}})
    assert sim.gamma_p == sim.mp
    sim.advance(500)
    assert np.linalg.norm(sim.vc) == pytest.approx(0.3 * math.exp(-1.0), rel=1e-12)


# ---------------------------------------------------------------------------------------------
# 4. thermal noise: equipartition, and kT = 0 is the deterministic model exactly

KT = 5e-4
"""kappa_b / 20: the paper's kappa_b = 20 k_B T in simulation units (kappa_b = 0.01)."""

THERMAL_PARTICLE = {"gamma": 50 * 0.01 * 162, "gamma_rot": 50.0, "mass_ratio": 0.01}
"""m_p = 1.62, m_p/gamma_p = 1/gamma_rot = 0.02: a short velocity memory, so the lone particle
gives many independent samples (the O step is exact at any friction)."""

MESH_CONTACT = [ROD_162, {"particle": {**ROD, **THERMAL_PARTICLE}}]
"""The tilted rod, vertex_to_surface: the contact force and off-centre torques take part."""


def thermal_run(t_end, setup, burn_in=5.0, every=5):
    """A particle adhered to a 162-vertex vesicle at kT, every degree of freedom free, the
    vertices at the paper's m/gamma = 1, edge flips off so that only the integrator is
    tested (at kT > 0 the flips are Metropolis moves that keep the Boltzmann distribution:
    see test_edge_flips_at_finite_temperature_do_not_pump_energy and tests/test_mc_flips.py).

    Returns the simulation and, as kinetic temperatures / kT, sample series (one row per
    sample, every ``every`` steps after ``burn_in``) of the vertex mean m v^2 / 3, of
    m_p v_k^2 and of L_k^2 / I_k (k = body principal axes).
    """
    sim = simulation(*setup, {"thermal": {"kT": KT}})
    assert sim.gamma_p / sim.mp == pytest.approx(50.0)
    sim.advance(int(round(burn_in / sim.dt)))
    n = int(round((t_end - burn_in) / sim.dt)) // every
    vert, trans, rot = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        sim.advance(every)
        vert[k] = sim.m * np.mean(np.sum(sim.v ** 2, axis=1)) / 3.0
        trans[k] = sim.mp * sim.vc[0] ** 2
        rot[k] = sim.Lb ** 2 / sim.inertia
    assert sim.contacts > 0  # still adhered: the contact forces took part throughout
    return sim, vert / KT, trans / KT, rot / KT


def mean_and_error(series, blocks=20):
    """Time average and its standard error from block averages (blocks >> correlation time)."""
    means = np.array([b.mean(axis=0) for b in np.array_split(series, blocks)])
    return series.mean(axis=0), means.std(axis=0, ddof=1) / math.sqrt(blocks)


def check_temperature(name, series, tol, within_errors=True):
    """The average within ``tol`` of kT and, if ``within_errors``, within 4 of its own
    standard errors; the standard error below tol / 2 (so a pass means something)."""
    mean, err = mean_and_error(series)
    assert np.all(np.abs(mean - 1.0) < tol), (name, mean, err)
    if within_errors:
        assert np.all(np.abs(mean - 1.0) < 4 * err + 1e-3), (name, mean, err)
    assert np.all(err < tol / 2), (name, err)


@pytest.mark.slow  # 60 time units, 10 s
def test_thermal_equipartition_short_run():
    """Mesh contact (the tilted rod), 55 time units after a burn-in of 5 (the starting mesh's
    relaxation heats the membrane to ~2.4 kT over the first 5). Measured (thermal upkeep
    defaults): vertices 0.999 +- 0.009. Standard errors (block averages): 0.9% for the
    vertex average (the slow collective membrane modes, not the 486 degrees of freedom, set
    it), ~3% for each particle axis (~2,750 velocity memories).
    Tolerances: 3% on the vertices, 12% on each of the six particle averages (~4 standard
    errors), each also within 4 of its own measured standard errors."""
    sim, vert, trans, rot = thermal_run(60.0, MESH_CONTACT)
    check_temperature("vertices", vert, 0.03)
    check_temperature("particle translation", trans, 0.12)
    check_temperature("particle rotation", rot, 0.12)


@pytest.mark.validate
@pytest.mark.timeout(7200)  # 1,000 time units
def test_thermal_equipartition_long_run():
    """1,000 time units: each particle axis within 4% of kT and within 4 standard errors
    (measured errors 0.5-0.7%); the vertices within 3% and within 4 standard errors (measured
    0.9995 +- 0.0015 with the thermal upkeep defaults, whose tether window keeps the sliver
    faces that can fold, docs/dynamics.md defect 2, from forming with the flips off)."""
    sim, vert, trans, rot = thermal_run(1000.0, MESH_CONTACT)
    check_temperature("vertices", vert, 0.03)
    check_temperature("particle translation", trans, 0.04)
    check_temperature("particle rotation", rot, 0.04)


@pytest.mark.slow  # 26 s
def test_edge_flips_at_finite_temperature_do_not_pump_energy():
    """A free vesicle (no adhesion) in equilibrium at kT with the default flips every 20 steps:
    a move that keeps the Boltzmann distribution changes the energy by zero on average, so the
    mean energy change of the flip sweeps must be within 3 standard errors of 0.

    At kT > 0 Simulation.flip_edges makes Metropolis flips (vwsim.dynamics.mc_flips). Measured
    with the thermal defaults (a fifth of the edges proposed per pass, tethers 0.75-1.35):
    +3.5e-5 +- 4.0e-5 per pass with a flip (0.07 +- 0.08 kT, 718 of 750 passes, 3.7 flips per
    pass). With every edge proposed and tethers 0.6-1.4: +4.7e-5 +- 8.8e-5 (23 flips). The Delaunay
    sweep it replaced there applied every flip whatever its energy change and pumped
    +3.4e-4 +- 0.6e-4 per sweep (~0.7 kT, 274 sweeps)."""
    sim = simulation({"adhesion": {"u_mod": 0.0}, "thermal": {"kT": KT}, "membrane": {"flip_every": 20}})
    sim.advance(2500)  # burn-in: 5 time units
    changes = []
    flip = Simulation.flip_edges

    def recorded(self):
        before = self.membrane.add_forces(self.x, self.topology, np.zeros_like(self.x)).total
        n = flip(self)
        if n:
            changes.append(self.membrane.add_forces(self.x, self.topology, np.zeros_like(self.x)).total - before)
        return n

    sim.flip_edges = recorded.__get__(sim)
    sim.advance(15000)  # 30 time units
    changes = np.array(changes)
    assert len(changes) > 100
    assert abs(changes.mean()) < 3 * changes.std(ddof=1) / math.sqrt(len(changes)), (changes.mean(), changes.std())


def test_zero_temperature_is_the_deterministic_run_bit_for_bit():
    """kT = 0 draws no random numbers: any seed, with or without [thermal], same bits. The
    default dynamics (damping, edge flips) and a mobile tilted rod in contact."""
    base = {"particle": {**ROD, "angular_velocity": [0.0, 0.2, 0.0]}, "membrane": {"flip_every": 20},
            "adhesion": {"cutoff": 0.2}}
    a = simulation(base)
    b = simulation(base, {"thermal": {"kT": 0.0}, "run": {"seed": 12345}})
    state = copy.deepcopy(b.rng.bit_generator.state)
    a.advance(300)
    b.advance(300)
    assert b.rng.bit_generator.state == state
    assert a.flips_total == b.flips_total
    for name in ("x", "v", "c", "vc", "q", "Lb", "forces"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.topology.faces, b.topology.faces)
    assert a.observables() == b.observables()
    # and the noise really is off: a thermal run departs from it
    c = simulation(base, {"thermal": {"kT": KT}})
    c.advance(300)
    assert not np.array_equal(a.x, c.x)


def test_a_restored_state_keeps_the_quaternion_to_the_bit():
    """Renormalising a unit quaternion is not idempotent in floating point (the rotor's
    q / sqrt(q.q) and q / np.linalg.norm(q) can differ in the last bit), so a checkpoint
    must give back q exactly as saved: a resumed run diverged from the uninterrupted one
    through this once."""
    rng = np.random.default_rng(0)
    for _ in range(1000):
        q = rng.normal(size=4)
        q /= math.sqrt(float(q @ q))
        if not np.array_equal(q / np.linalg.norm(q), q):
            break
    else:
        pytest.fail("no quaternion that renormalises to other bits was found")
    sim = simulation({"particle": ROD})
    sim.q[:] = q
    arrays, attrs = sim.checkpoint_state()
    restored = Simulation.from_checkpoint(sim.case, {k: np.array(a, copy=True) for k, a in arrays.items()}, attrs)
    assert np.array_equal(restored.q, q)


# ---------------------------------------------------------------------------------------------
# 5. force-torque coupling: an off-centre patch turns the particle the way its torque says

def _rotate_pose_energy(sim, axis, angle):
    """E_adh with the particle turned by ``angle`` about the lab ``axis`` through its centre."""
    q = quat_mul(quat_from_axis_angle(axis, angle), sim.q)
    return sim.adhesion.energy_forces(sim.x, sim.topology.faces, sim.c[0], q, np.zeros_like(sim.x)).energy


def tilt_deg(sim) -> float:
    u = quat_to_matrix(sim.q)[:, 0]
    return math.degrees(math.asin(abs(u[2])))


def test_off_centre_adhesion_turns_the_rod_the_way_its_torque_says():
    """A rod tilted 30 degrees, its lower (+x) end touching the top of a 642-vertex vesicle.

    The patch pulls that end toward the membrane: the torque about the centre,
    sum (C - c) x F_p = (+x) x (-z), points along +y, which turns the lower end further down
    (the tilt grows at first, the CoM sinking too). Checked: the torque is -dE_adh/dtheta
    (a turn along it lowers E_adh), the angular velocity follows it, and the rotation lowers
    E_adh against the same run with rotation held. Later the upper end comes down as well and
    the rod settles nearly flat (tilt 4 degrees at t = 6), lower in total energy than the rod
    held at its tilt."""
    dyn = {"vesicle": {"vertices": 642}, "particle": ROD}
    sim = simulation(dyn)
    tau = sim.torque_p
    # the patch is off centre: where the reactions act, along the rod's axis (its lower end at +b)
    contact = np.isfinite(sim.distance)
    s_axis = (sim.closest[contact] - sim.c[0]) @ quat_to_matrix(sim.q)[:, 0]
    bound = sim.distance[contact] < sim.adhesion.r_switch  # inside the full Morse well
    assert bound.sum() >= 3 and np.all(s_axis[bound] > 0.1) and s_axis.mean() > 0.1, s_axis
    assert tau[1] > 0 and abs(tau[1]) > 10 * max(abs(tau[0]), abs(tau[2])), tau
    # tau = -dE_adh/dtheta about each lab axis (central differences)
    h = 1e-5
    for k in range(3):
        e = np.eye(3)[k]
        dE = (_rotate_pose_energy(sim, e, h) - _rotate_pose_energy(sim, e, -h)) / (2 * h)
        assert -dE == pytest.approx(tau[k], rel=1e-5, abs=1e-7 * np.linalg.norm(tau))
    assert _rotate_pose_energy(sim, tau, 0.01) < sim.e_adh
    # dynamics: omega_y > 0 and the tilt grows at first
    tilt0 = tilt_deg(sim)
    sim.advance(50)
    w = quat_to_matrix(sim.q) @ (sim.Lb / sim.inertia)
    assert w[1] > 0 and abs(w[1]) > 10 * max(abs(w[0]), abs(w[2])), w
    assert tilt_deg(sim) > tilt0
    held = simulation(dyn, {"particle": {"mobile": "translation"}})
    held.advance(50)
    assert sim.e_adh < held.e_adh < 0  # turning lowered the adhesion energy further
    # later: the upper end comes down too and the rod settles nearly flat on the membrane,
    # deeper in energy than the same rod held at its 30 degrees
    sim.advance(2950)  # t = 6
    held.advance(2950)
    assert tilt_deg(sim) < 10.0
    # damped dynamics lowers the total energy; E_adh alone need not order the two (with the
    # edge-midpoint quadrature the free rod ends 0.2% above the held one in E_adh)
    assert sim.observables()["energy_total"] < held.observables()["energy_total"]


# ---------------------------------------------------------------------------------------------
# 6. held particles

@pytest.mark.parametrize("kT", [0.0, KT])
@pytest.mark.parametrize("mobile", [False, "translation", "rotation"])
def test_held_particle_keeps_what_is_held_exactly(mobile, kT):
    """A tilted rod in contact (nonzero force and torque), asked to move and spin initially."""
    sim = simulation(ROD_162, {"thermal": {"kT": kT},
                      "particle": {**ROD, "mobile": mobile, "velocity": [0.1, 0.0, -0.2],
                                   "angular_velocity": [0.0, 0.5, 0.3]}})
    assert np.linalg.norm(sim.force_p) > 0.1 and np.linalg.norm(sim.torque_p) > 0.05
    c0, q0 = sim.c.copy(), sim.q.copy()
    sim.advance(200)
    assert sim.contacts > 0
    keeps_centre = mobile in (False, "rotation")
    keeps_orientation = mobile in (False, "translation")
    assert np.array_equal(sim.c, c0) == keeps_centre
    assert np.array_equal(sim.q, q0) == keeps_orientation
    if keeps_centre:
        assert np.all(sim.vc == 0.0)
    else:
        assert np.linalg.norm(sim.c - c0) > 1e-3
    if keeps_orientation:
        assert np.all(sim.Lb == 0.0)
        assert sim.observables()["rotation_angle"] == pytest.approx(0.0, abs=1e-6)
    else:
        assert np.linalg.norm(sim.q - q0) > 1e-3
