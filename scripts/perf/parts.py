"""Each part of the step as a callable on a Simulation's own arrays (integrators, forces, output, flips)."""
from __future__ import annotations

import math
from pathlib import Path


def integration_fns(sim) -> dict:
    """One inner step's integrator kernels as Simulation.advance calls them, on copies of the
    state: 'integration' all of them, and 'kick_open' (the closing B of a step fused with the
    next step's B A O A, with the runaway guard's max |v|^2, two cores) alone."""
    import numpy as np

    from vwsim.dynamics.integrators import kick_open, particle_close, particle_open
    from vwsim.dynamics.simulation import NO_NOISE

    x, v, F = sim.x.copy(), sim.v.copy(), sim.forces.copy()
    c, vc, q, L = sim.c.copy(), sim.vc.copy(), sim.q.copy(), sim.Lb.copy()
    fp, tp, inertia = sim.force_p.copy(), sim.torque_p.copy(), sim.inertia
    h, inv_m, inv_mp = 0.5 * sim.dt, 1.0 / sim.m, 1.0 / sim.mp
    par = sim.case.particle
    tr, ro = par.translates, par.rotates
    # kT = 0 in the bench case: the noise arguments are not read (as in advance)
    noise, noise_p, noise_r = v, NO_NOISE, NO_NOISE[0]
    work2 = np.empty(2)  # kick_open's scratch for max |v|^2, as advance() keeps one

    def step():
        particle_open(c, vc, fp, inv_mp, q, L, tp, inertia, h, sim.decay_p, sim.sigma_p, noise_p, sim.decay_r,
                      sim.sigma_r, noise_r, tr, ro)
        math.isfinite(sim.e_potential)
        particle_close(vc, fp, inv_mp, q, L, tp, h, tr, ro)
        kick_open(x, v, F, inv_m, h, sim.decay_v, sim.sigma_v, noise, work2)
    return {"integration": step,
            "kick_open": lambda: kick_open(x, v, F, inv_m, h, sim.decay_v, sim.sigma_v, noise, work2)}


def surface_query_fn(sim):
    """The vertex_to_surface query alone: cull, lab -> body frame, cutoff closest points
    (None if adhesion.py's internals have changed shape)."""
    try:
        fn = _surface_query_fn(sim)
        fn()
        return fn
    except Exception as exc:  # noqa: BLE001 - a private API: report it missing, do not fail the bench
        print(f"  (surface query not timed separately: {type(exc).__name__}: {exc})")
        return None


def _surface_query_fn(sim):
    import numpy as np

    from vwsim.geometry.closest_point import cutoff_signed_distances
    from vwsim.geometry.rotation import quat_to_matrix
    from vwsim.physics.adhesion_schemes import cull, to_body, to_lab

    model = sim.adhesion
    x, c, q = sim.x, sim.c[0], sim.q
    dist, closest = np.empty(len(x)), np.empty_like(x)
    args = model.surface.kernel_args()

    def query():
        R = quat_to_matrix(q)
        lab_centre = to_lab(model.sphere_centre, c, R)
        near = np.empty(len(x), dtype=np.int64)
        n = cull(x, lab_centre, model.sphere_radius + model.cutoff, dist, closest, near)
        body = to_body(x, near, n, c, R)
        d, qb = np.empty(n), np.empty((n, 3))
        face, feat = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        cutoff_signed_distances(body, *args, model.cutoff, d, qb, face, feat)
    return query


def membrane_kernel_fn(sim, forces=None):
    """``membrane_kernel`` with every term on the Simulation's own arrays, as add_forces calls it."""
    import numpy as np

    from vwsim.physics.membrane_kernel import membrane_kernel

    M, t, x = sim.membrane, sim.topology, sim.x
    F = np.zeros_like(x) if forces is None else forces
    return lambda: membrane_kernel(x, t.faces, t.edges, t.edge_faces, t.face_edges, M.kappa_b, M.H0, M.kappa_a,
                                    M.area_target, M.kappa_v, M.volume_target, M.k_local_area, M.reference_areas,
                                    M.k_tether, M.tether_min, M.tether_max, False, F, *M._scratch_args)


def membrane_pass_fns(sim) -> dict:
    """The fused kernel's passes 1-4 (vwsim.physics.membrane_kernel), each over its full range on
    one thread, on copies of the scratch as the kernel leaves it (the Simulation's state is not
    touched). Pass 5 (chunk 1's forces added in), the zeroing of the accumulators and the prange
    overhead are the kernel's time less these four. The vertex pass divides vertex_H by the area
    in place; it is given unit areas and a zero chunk 1 so that repeated calls see the same
    numbers (same operations, no drift to inf or denormals)."""
    import numpy as np

    from vwsim.physics.area import constraint_penalty
    from vwsim.physics.membrane_kernel import MembraneScratch, edge_pass, face_pass, force_pass, vertex_pass

    M, t, x = sim.membrane, sim.topology, sim.x
    nv, nf, ne = len(x), len(t.faces), len(t.edges)
    membrane_kernel_fn(sim, np.zeros_like(x))()  # fills M.scratch for this state ...
    s = MembraneScratch(*(a.copy() for a in M.scratch.arrays()))  # ... copied here
    _, g_a = constraint_penalty(float(s.energies[3]), M.kappa_a, M.area_target)
    _, g_v = constraint_penalty(float(s.energies[4]), M.kappa_v, M.volume_target)
    bary, vor, curv, sums = np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(8)
    Fe, Ff = np.zeros_like(x), np.zeros_like(x)
    ones, zero_chunk, vh = np.ones(nv), np.zeros((3, nv)), s.vertex_H.copy()
    vvor, vwork = s.vertex_voronoi.copy(), s.vertex_work.copy()
    w = s.block[0]
    return {
        "mk_face": lambda: face_pass(x, t.faces, 0, nf, s.face_normal, bary, vor, sums, w),
        "mk_edge": lambda: edge_pass(x, t.edges, t.edge_faces, 0, ne, s.face_normal, s.edge_theta_over_l,
                                     s.edge_length, curv, M.k_tether, M.tether_min, M.tether_max, Fe, sums, w),
        "mk_vertex": lambda: vertex_pass(0, nv, M.kappa_b, M.H0, M.k_local_area, M.reference_areas, ones, vh, vvor,
                                         zero_chunk, vwork, sums),
        "mk_force": lambda: force_pass(x, t.faces, t.face_edges, 0, nf, s.face_normal, s.edge_theta_over_l,
                                       s.vertex_work, g_a, g_v, Ff, w),
    }


def adhesion_fn(sim):
    """The adhesion pass as Simulation.compute_forces calls it (the unchecked entry, its CSR arguments)."""
    import numpy as np

    from vwsim.physics.adhesion import NO_CSR

    a, t = sim.adhesion, sim.topology
    F, d, cl = np.zeros_like(sim.x), np.empty(len(sim.x)), np.empty_like(sim.x)
    nb = (t.vn_ptr, t.vn_idx) if a.quadrature == "edge_midpoints" else (NO_CSR, NO_CSR)
    return lambda: a.energy_forces_unchecked(sim.x, t.faces, NO_CSR, NO_CSR, *nb, sim.c[0], sim.q, F, d, cl)


def adhesion_cap_fn():
    """Issue 4's adhesion configuration (scripts/bench_adhesion.py): a 10,242-vertex icosphere whose
    1,507-vertex polar cap lies on the 728-vertex superellipsoid cube, the reference vertex area and
    the edge-midpoint quadrature (a run's defaults); the pass exactly as Simulation.compute_forces
    calls it. Returns (fn, contacts)."""
    import numpy as np
    import trimesh

    import bench_adhesion as ba
    from vwsim.dynamics.simulation import NO_CSR
    from vwsim.geometry.topology import build_topology
    from vwsim.physics.adhesion import AdhesionModel, default_cutoff

    pv, pf = ba.superellipsoid_cube(ba.CUBE_RADIUS)
    cutoff = default_cutoff(float(np.mean(trimesh.creation.icosphere(subdivisions=5).edges_unique_length)))
    x, faces, centre = ba.wrapped_vesicle("cube", cutoff, np.random.default_rng(0))
    t = build_topology(faces, len(x))
    model = AdhesionModel("vertex_to_surface", U=1.0, rho=0.01, cutoff=cutoff, body_vertices=pv, faces=pf,
                          area="reference", reference_areas=np.full(len(x), 4 * np.pi / len(x)))
    q = np.array([1.0, 0.0, 0.0, 0.0])
    F, dist, closest = np.zeros_like(x), np.empty(len(x)), np.empty((len(x), 3))

    def call():
        return model.energy_forces_unchecked(x, t.faces, NO_CSR, NO_CSR, t.vn_ptr, t.vn_idx, centre, q, F, dist,
                                             closest)
    return call, call().contact_vertices


def output_fns(sim, outdir: Path):
    from vwsim.io.checkpoint import write_checkpoint
    from vwsim.io.frames import FrameWriter
    from vwsim.io.observables import ObservablesWriter

    obs = ObservablesWriter(outdir / "observables.csv")
    frames = FrameWriter(outdir)

    def row():
        obs.write(sim.observables())

    def frame():
        frames.write(sim.step_count, sim.time, *sim.frame_data())

    def checkpoint():
        write_checkpoint(outdir / "checkpoint.h5", *sim.checkpoint_state())
    return {"observables": row, "frame": frame, "checkpoint": checkpoint}, obs


def raw_frame_fn(sim, outdir: Path):
    """The vesicle + particle VTU frame written by meshio without compression (for comparison)."""
    import meshio
    import numpy as np

    def frame():
        V, F, data, PV, PF = sim.frame_data()
        meshio.write(outdir / "raw_vesicle.vtu", meshio.Mesh(np.asarray(V), [("triangle", np.asarray(F))],
                                                              point_data=data), binary=True, compression=None)
        meshio.write(outdir / "raw_particle.vtu", meshio.Mesh(np.asarray(PV), [("triangle", np.asarray(PF))]),
                     binary=True, compression=None)
    return frame


def working_set_mb(sim) -> float:
    """Bytes the step streams through: state, forces, topology, the membrane kernel's scratch."""
    t = sim.topology
    arrays = [sim.x, sim.v, sim.forces, sim.distance, sim.closest, sim.reference_areas, t.faces, t.edges,
              t.edge_faces, t.face_edges, *sim.membrane._scratch_args]
    return sum(a.nbytes for a in arrays) / 2**20


def flip_fn(sim):
    from vwsim.geometry.flips import flip_topology

    return lambda: flip_topology(sim.x, sim.topology)
