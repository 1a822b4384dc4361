"""The simulation state and one time step.

State (simulation units of Table 1):
    x, v        (Nv, 3) membrane vertex positions and velocities
    topology    the vesicle's connectivity (changes only at edge-flip sweeps)
    c, vc       (1, 3) particle centre of mass and its velocity
    q           (4,)   unit quaternion, body -> lab
    Lb          (3,)   angular momentum in the body (principal) frame
Parameters fixed for the run: vertex mass m and drag gamma; particle mass m_p, drag
gamma_p, rotational damping gamma_rot, principal moments I; the adhesion model.

One step (BAOAB, vwsim.dynamics.integrators):

    B   v += h/2 F/m;  vc += h/2 F_p/m_p;  Lb += h/2 R^T tau
    A   x += h/2 v;    c += h/2 vc;        free rotor h/2
    O   v, vc, Lb decay by exp(-gamma h/m), exp(-gamma_p h/m_p), exp(-gamma_rot h)
        (+ thermal noise at kT > 0)
    A   as above
        every flip_every steps: edge flips, the membrane's fluidity (Delaunay at kT = 0,
                                Metropolis at kT > 0: Simulation.flip_edges)
        F, F_p, tau = -grad E at the new positions (one pass per energy term)
        guard: non-finite energy or runaway velocity -> UnstableSimulationError
    B   as above

Forces are computed by the terms (each its own module) into one preallocated array;
only this step changes the state.
"""
from __future__ import annotations

import math

import numpy as np

from vwsim._numba import jit
from vwsim.config import Case
from vwsim.dynamics.integrators import (body_angular_momentum, closing_kick, kick_open, lab_angular_velocity,
                                        paper_eq12_rotation, particle_close, particle_open,
                                        rotational_kinetic_energy, vertex_open)
from vwsim.errors import CheckpointError, UnstableSimulationError
from vwsim.geometry.query_cache import cached_mesh_query
from vwsim.geometry.coverage import COVERAGE_EDGES, coverage, is_engulfed, particle_vertex_areas
from vwsim.geometry.flips import flip_topology
from vwsim.dynamics.mc_flips import adhesion_flip_terms, mc_flip_topology
from vwsim.geometry.quality import mesh_quality
from vwsim.geometry.rotation import euler_vector_angles, quat_mul, quat_to_matrix
from vwsim.geometry.topology import Topology, build_topology
from vwsim.physics.adhesion import NO_CSR, AdhesionModel, default_cutoff
from vwsim.physics.local_area import uniform_reference_areas
from vwsim.physics.membrane import membrane_model_for_case
from vwsim.physics.tethers import mean_edge_length

NO_NOISE = np.zeros((1, 3))  # the noise argument of the integrator kernels at kT = 0 (not read)

MAX_STEP_FRACTION = 0.25
"""A vertex moving more than this fraction of the mean edge length in one step is runaway."""


@jit
def _kinetic(v, m):
    e = 0.0
    for i in range(v.shape[0]):
        e += v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
    return 0.5 * m * e


@jit
def _kinetic_weighted(v, m, scale):
    """sum_i m s_i |v_i|^2 / 2: the kinetic energy with vertex masses m s_i (membrane.drag = "per_area")."""
    e = 0.0
    for i in range(v.shape[0]):
        e += scale[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    return 0.5 * m * e


@jit
def _divide_rows(F, scale):
    for i in range(F.shape[0]):
        for k in range(3):
            F[i, k] /= scale[i]


def _physics_signature(case: Case) -> dict:
    """The parts of the case a checkpoint must agree with to be resumed (all but run length/cadence)."""
    d = case.to_dict()
    d["run"] = {k: v for k, v in d["run"].items() if k in ("dt", "seed")}
    return d


class Simulation:
    """A vesicle-particle system and its integrator (see module docstring)."""

    def __init__(self, case: Case, x, faces, particle_body, particle_faces, inertia, particle_mass,
                 center, quaternion, *, v=None, vc=None, Lb=None, q_initial=None, step=0,
                 tether_bounds=None, cutoff=None, reference_areas=None, rng_state=None, flips_total=0,
                 volume_target=None):
        self.case = case
        ves, par, mem = case.vesicle, case.particle, case.membrane
        self.dt = case.run.dt
        self.x = np.ascontiguousarray(x, dtype=np.float64).copy()
        self.v = np.zeros_like(self.x) if v is None else np.ascontiguousarray(v, dtype=np.float64).copy()
        self.topology: Topology = build_topology(np.asarray(faces, dtype=np.int64), len(self.x), source="vesicle")
        self.forces = np.zeros_like(self.x)
        self.distance = np.empty(len(self.x))
        self.closest = np.empty_like(self.x)

        self.m = ves.vertex_mass
        self.gamma = ves.gamma
        self.area_target = ves.area
        # a relaxed vesicle brings the rest-volume target its relaxation calibrated (vwsim.dynamics.relax)
        self.volume_target = ves.volume_target if volume_target is None else float(volume_target)
        self.reference_areas = (uniform_reference_areas(ves.area, len(self.x)) if reference_areas is None
                                else np.ascontiguousarray(reference_areas, dtype=np.float64))
        if tether_bounds is None:
            l_ref = mean_edge_length(self.x, self.topology.edges)
            tether_bounds = (mem.tether_min * l_ref, mem.tether_max * l_ref)
        self.tether_min, self.tether_max = map(float, tether_bounds)
        self.mean_edge0 = 0.5 * (self.tether_min / mem.tether_min + self.tether_max / mem.tether_max)
        self.membrane = membrane_model_for_case(case, self.topology, self.reference_areas,
                                                (self.tether_min, self.tether_max), self.volume_target)

        # the rigid particle
        self.particle_body = np.ascontiguousarray(particle_body, dtype=np.float64)
        self.particle_faces = np.ascontiguousarray(particle_faces, dtype=np.int64)
        self.inertia = np.ascontiguousarray(inertia, dtype=np.float64)
        self.mp = float(particle_mass)
        self.gamma_p = self.mp if par.gamma == "auto" else float(par.gamma)
        self.gamma_rot = par.gamma_rot
        self.c = np.asarray(center, dtype=np.float64).reshape(1, 3).copy()
        self.q = np.asarray(quaternion, dtype=np.float64).copy()
        if q_initial is None:  # a fresh start; a restored q is kept to the bit (renormalising it is not idempotent)
            self.q /= np.linalg.norm(self.q)
            self.q_initial = self.q.copy()
        else:
            self.q_initial = np.asarray(q_initial, dtype=np.float64)
        if vc is None:
            vc = np.asarray(par.velocity, dtype=np.float64) if par.translates else np.zeros(3)
        self.vc = np.asarray(vc, dtype=np.float64).reshape(1, 3).copy()
        if Lb is None:
            Lb = body_angular_momentum(self.q, par.angular_velocity, self.inertia) if par.rotates else np.zeros(3)
        self.Lb = np.asarray(Lb, dtype=np.float64).copy()

        # adhesion: U = u_mod kappa_b / R_eff^2, R_eff = sqrt(A_p / 4 pi)
        adh = case.adhesion
        if cutoff is None:
            cutoff = default_cutoff(self.mean_edge0, adh.cutoff if adh.cutoff != "auto" else 0.05) \
                if adh.cutoff == "auto" else float(adh.cutoff)
        self.cutoff = float(cutoff)
        if adh.scheme == "analytic_sphere":
            radius = float(par.params["radius"])
            area_p = 4 * math.pi * radius**2
        else:
            from vwsim.geometry.kernels import total_area

            radius = None
            area_p = total_area(self.particle_body, self.particle_faces)
        self.r_eff = math.sqrt(area_p / (4 * math.pi))
        self.U = adh.u_mod * ves.kappa_b / self.r_eff**2
        self.adhesion = None
        if self.U > 0:
            self.adhesion = AdhesionModel(adh.scheme, U=self.U, rho=adh.rho, cutoff=self.cutoff,
                                          body_vertices=self.particle_body, faces=self.particle_faces,
                                          radius=radius, umbrella_k=case.umbrella.k,
                                          umbrella_chi0=case.umbrella.chi0, area=adh.vertex_area,
                                          reference_areas=self.reference_areas, quadrature=adh.quadrature,
                                          bond_sign=adh.bond_sign, wall_area=self.reference_areas.mean(),
                                          surface=cached_mesh_query(self.particle_body, self.particle_faces,
                                                                    self.cutoff)
                                          if adh.scheme == "vertex_to_surface" or (
                                              adh.scheme == "vertex_to_vertex" and adh.bond_sign == "surface_wall")
                                          else None)
        self.particle_area = area_p
        # membrane.drag = "per_area": vertex i has mass m s_i and drag gamma s_i, s_i = a_i0 / (A_t / N_case),
        # so a refined zone keeps the mass and drag per area of the mesh it refines; integrated as
        # the scalar-m step with F_i / s_i (the same equations of motion)
        self.mass_scale = None
        if mem.drag == "per_area":
            n_case = len(self.x) if ves.is_file else ves.vertices  # the unrefined count
            self.mass_scale = np.ascontiguousarray(self.reference_areas / (ves.area / n_case))
        self.particle_vertex_areas = particle_vertex_areas(self.particle_body, self.particle_faces)
        self.coverage_distance = COVERAGE_EDGES * self.mean_edge0

        self.kT = case.thermal.kT
        self.rng = np.random.default_rng(case.run.seed)
        if rng_state is not None:
            self.rng.bit_generator.state = rng_state
        self.step_count = int(step)
        self.flips_total = int(flips_total)
        self._flips_since_log = 0
        self._set_friction()
        self.compute_forces()

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_case(cls, case: Case, meshes) -> "Simulation":
        """A fresh simulation from the case's built meshes (vwsim.assemble.CaseMeshes)."""
        return cls(case, meshes.vesicle_vertices, meshes.vesicle_faces, meshes.particle_body_vertices,
                   meshes.particle_faces, meshes.mass.principal_moments, meshes.mass.mass,
                   meshes.center, meshes.quaternion, volume_target=meshes.volume_target,
                   reference_areas=meshes.reference_areas)

    def checkpoint_state(self) -> tuple[dict, dict]:
        """Everything needed to continue bit for bit: (arrays, attrs) for vwsim.io.checkpoint."""
        arrays = {"x": self.x, "v": self.v, "faces": self.topology.faces, "particle_body": self.particle_body,
                  "particle_faces": self.particle_faces, "inertia": self.inertia, "c": self.c[0],
                  "vc": self.vc[0], "q": self.q, "Lb": self.Lb, "q_initial": self.q_initial,
                  "reference_areas": self.reference_areas}
        attrs = {"step": self.step_count, "particle_mass": self.mp, "tether_bounds": [self.tether_min, self.tether_max],
                 "cutoff": self.cutoff, "volume_target": self.volume_target,
                 "rng_state": self.rng.bit_generator.state, "flips_total": self.flips_total,
                 "physics": _physics_signature(self.case)}
        return arrays, attrs

    @classmethod
    def from_checkpoint(cls, case: Case, arrays: dict, attrs: dict) -> "Simulation":
        theirs, ours = attrs.get("physics") or {}, _physics_signature(case)
        if theirs != ours:
            keys = sorted({f"{s}.{k}" for s in set(theirs) | set(ours)
                           for k in set(theirs.get(s, {})) | set(ours.get(s, {}))
                           if theirs.get(s, {}).get(k, "<unset>") != ours.get(s, {}).get(k, "<unset>")})
            raise CheckpointError("checkpoint.h5 was written by a different case (" + ", ".join(keys[:6])
                                  + (", ..." if len(keys) > 6 else "") + " differ; only run.steps, the stops "
                                  "and the output cadence may change on --resume); start a new run folder")
        return cls(case, arrays["x"], arrays["faces"], arrays["particle_body"], arrays["particle_faces"],
                   arrays["inertia"], attrs["particle_mass"], arrays["c"], arrays["q"], v=arrays["v"],
                   vc=arrays["vc"], Lb=arrays["Lb"], q_initial=arrays["q_initial"], step=attrs["step"],
                   tether_bounds=attrs["tether_bounds"], cutoff=attrs["cutoff"],
                   reference_areas=arrays["reference_areas"], rng_state=attrs["rng_state"],
                   flips_total=attrs["flips_total"], volume_target=attrs["volume_target"])

    # ------------------------------------------------------------------ properties

    @property
    def n_vertices(self) -> int:
        return len(self.x)

    @property
    def n_particle_vertices(self) -> int:
        return len(self.particle_body)

    @property
    def time(self) -> float:
        return self.step_count * self.dt

    def particle_lab_vertices(self) -> np.ndarray:
        return self.c[0] + self.particle_body @ quat_to_matrix(self.q).T

    # ------------------------------------------------------------------ forces

    def _set_friction(self):
        h = self.dt
        kT = self.kT
        self.decay_v = math.exp(-self.gamma * h / self.m)
        self.sigma_v = math.sqrt((1 - self.decay_v**2) * kT / self.m) if kT > 0 else 0.0
        self.decay_p = math.exp(-self.gamma_p * h / self.mp)
        self.sigma_p = math.sqrt((1 - self.decay_p**2) * kT / self.mp) if kT > 0 else 0.0
        self.decay_r = math.exp(-self.gamma_rot * h)
        self.sigma_r = np.sqrt((1 - self.decay_r**2) * kT * self.inertia) if kT > 0 else np.zeros(3)

    def compute_forces(self) -> None:
        """Every term's force into self.forces (vertices), self.force_p and self.torque_p (particle)."""
        F = self.forces
        t = self.topology
        # the kernel clears F itself, each core its own half (a serial F[:] = 0 here moved
        # every line of F between the cores each step)
        self.e_membrane = self.membrane.add_forces(self.x, t, F, overwrite=True)
        if self.adhesion is not None:
            # the unchecked entry: these are the Simulation's own arrays, of the shapes it made
            a = self.adhesion
            nb = (t.vn_ptr, t.vn_idx) if a.quadrature == "edge_midpoints" else (NO_CSR, NO_CSR)
            res = a.energy_forces_unchecked(self.x, t.faces, NO_CSR, NO_CSR, *nb, self.c[0], self.q, F,
                                            self.distance, self.closest)
            self.e_adh, self.e_umb = res.energy, res.energy_umbrella
            self.chi, self.contacts = res.wrapping_fraction, res.contact_vertices
            self.force_p = np.asarray(res.force_on_particle, dtype=np.float64).reshape(1, 3)
            self.torque_p = np.asarray(res.torque_on_particle, dtype=np.float64)
        else:
            self.e_adh = self.e_umb = self.chi = 0.0
            self.contacts = 0
            self.distance[:] = np.inf
            self.force_p = np.zeros((1, 3))
            self.torque_p = np.zeros(3)
        self.e_potential = self.e_membrane.total + self.e_adh + self.e_umb
        if self.mass_scale is not None:
            _divide_rows(F, self.mass_scale)  # after the reaction on the particle took the true forces

    # ------------------------------------------------------------------ stepping

    def advance(self, n_steps: int) -> None:
        """Integrate n_steps steps (see the module docstring for one step)."""
        par = self.case.particle
        h = 0.5 * self.dt
        inv_m, inv_mp = 1.0 / self.m, 1.0 / self.mp
        translates = par.translates
        # the paper's literal Eq. 12 replaces the Newtonian rotation (particle_open/close) by its own update
        eq12 = par.rotates and par.rotation == "paper_eq12"
        rotates = par.rotates and not eq12
        flip_every = self.case.membrane.flip_every
        max_v2 = (MAX_STEP_FRACTION * self.mean_edge0 / self.dt) ** 2
        x, v = self.x, self.v
        thermal = self.kT > 0
        rng = self.rng
        speed_work = np.empty(2)  # the opening passes' scratch for max |v|^2, once per advance() call

        def draw():  # in this order: vertices, particle translation, rotation
            if not thermal:
                return v, NO_NOISE, NO_NOISE[0]
            return (rng.standard_normal(x.shape), rng.standard_normal((1, 3)) if translates else NO_NOISE,
                    rng.standard_normal(3) if rotates else NO_NOISE[0])

        if n_steps <= 0:
            return
        noise, noise_p, noise_r = draw()
        # the runaway guard's max |v|^2 comes from the pass that wrote v (no pass of its own)
        v_max2 = vertex_open(x, v, self.forces, inv_m, h, self.decay_v, self.sigma_v, noise, speed_work)
        for k in range(n_steps):
            if eq12:
                paper_eq12_rotation(self.q, self.Lb, self.torque_p, self.inertia, self.gamma_rot, self.dt,
                                    par.eq12_dt)
            particle_open(self.c, self.vc, self.force_p, inv_mp, self.q, self.Lb, self.torque_p, self.inertia, h,
                          self.decay_p, self.sigma_p, noise_p, self.decay_r, self.sigma_r, noise_r, translates,
                          rotates)
            self.step_count += 1
            if flip_every and self.step_count % flip_every == 0:
                self.flip_edges()
            self.compute_forces()
            if not math.isfinite(self.e_potential):
                raise UnstableSimulationError(self.step_count, "the energy became non-finite")
            if v_max2 > max_v2:
                raise UnstableSimulationError(
                    self.step_count, f"runaway displacement: a vertex moved more than {MAX_STEP_FRACTION:g} "
                                     "mean edge lengths in one step")
            particle_close(self.vc, self.force_p, inv_mp, self.q, self.Lb, self.torque_p, h, translates, rotates)
            if k + 1 < n_steps:  # this step's closing B and the next one's B A O A in one pass
                noise, noise_p, noise_r = draw()
                v_max2 = kick_open(x, v, self.forces, inv_m, h, self.decay_v, self.sigma_v, noise, speed_work)
            else:
                closing_kick(v, self.forces, inv_m, h)

    def flip_edges(self) -> int:
        """One flip call between steps; returns the number of edges flipped.

        kT == 0: the Delaunay sweep of vwsim.geometry.flips (the deterministic model).
        kT > 0: a Metropolis pass of vwsim.dynamics.mc_flips over ``membrane.flip_fraction``
        of the edges (drawn at random), accepting each flip with
        min(1, exp(-dE / kT)), dE the exact change of e_potential (membrane terms, and the
        adhesion and umbrella terms when E_adh depends on the triangulation), so the flips
        keep the Boltzmann distribution; its random numbers come from self.rng.
        """
        if self.kT > 0:
            adhesion = adhesion_flip_terms(self.adhesion, self.x, self.topology, self.c[0], self.q)
            new, stats = mc_flip_topology(self.x, self.topology, self.membrane, self.kT, self.rng,
                                          fraction=self.case.membrane.flip_fraction, **adhesion)
        else:
            new, stats = flip_topology(self.x, self.topology)
        if stats.n_flipped:
            self.topology = new
        self.flips_total += stats.n_flipped
        self._flips_since_log += stats.n_flipped
        return stats.n_flipped

    # ------------------------------------------------------------------ observables

    def max_dihedral_deg(self) -> float:
        """The largest |theta_e| of the last force evaluation, in degrees: the bending kernel's
        signed dihedral angle between the two faces of each edge. Near 180 degrees a face lies
        folded onto its neighbour, where theta_e wraps through +-pi and the bending energy
        jumps (docs/dynamics.md, defect 2); vwsim run stops there (FOLD_LIMIT_DEG)."""
        s = self.membrane.scratch
        return float(np.degrees(np.max(np.abs(s.edge_theta_over_l * s.edge_length))))

    def kinetic_energy(self) -> float:
        if self.mass_scale is None:
            e = _kinetic(self.v, self.m)
        else:
            e = _kinetic_weighted(self.v, self.m, self.mass_scale)
        e += 0.5 * self.mp * float(self.vc[0] @ self.vc[0])
        return e + rotational_kinetic_energy(self.Lb, self.inertia)

    def observables(self, finite_only: bool = False) -> dict:
        """One row of observables.csv (column names of vwsim.io.observables.COLUMNS)."""
        e = self.e_membrane
        area, volume = e.total_area, e.total_volume
        quality = mesh_quality(self.x, self.topology.faces, self.reference_areas)
        w = lab_angular_velocity(self.q, self.Lb, self.inertia)
        # rotation relative to the initial orientation, in the lab frame
        q0_inv = self.q_initial * np.array([1.0, -1.0, -1.0, -1.0])
        angle, azimuth, polar = euler_vector_angles(quat_mul(self.q, q0_inv))
        kinetic = self.kinetic_energy()
        cov = coverage(self.particle_lab_vertices(), self.particle_vertex_areas, self.x, self.coverage_distance)
        row = {
            "step": self.step_count, "time": self.time, "wrapping_fraction": self.chi,
            "energy_bending": e.bending, "energy_adhesion": self.e_adh, "energy_area": e.area,
            "energy_volume": e.volume, "energy_umbrella": self.e_umb, "energy_kinetic": kinetic,
            "energy_total": self.e_potential + kinetic, "area": area, "volume": volume,
            "reduced_volume": 6 * math.sqrt(math.pi) * volume / area**1.5 if area > 0 else float("nan"),
            "particle_x": self.c[0, 0], "particle_y": self.c[0, 1], "particle_z": self.c[0, 2],
            "particle_vx": self.vc[0, 0], "particle_vy": self.vc[0, 1], "particle_vz": self.vc[0, 2],
            "particle_qw": self.q[0], "particle_qx": self.q[1], "particle_qy": self.q[2], "particle_qz": self.q[3],
            "particle_wx": w[0], "particle_wy": w[1], "particle_wz": w[2],
            "rotation_angle": angle, "axis_azimuth": azimuth, "axis_polar": polar,
            "contact_vertices": self.contacts,
            "energy_local_area": e.local_area, "energy_tether": e.tether,
            "min_angle_deg": quality.min_angle_deg, "edge_spread": quality.edge_length_spread,
            "max_local_area_change": quality.max_area_change, "inverted_faces": quality.n_inverted,
            "max_dihedral_deg": self.max_dihedral_deg(),
            "edge_flips": self._flips_since_log,
            "coverage": cov, "engulfed": int(is_engulfed(cov)), "local_area_rms": quality.rms_area_change,
        }
        self._flips_since_log = 0
        if finite_only:
            row = {k: (val if isinstance(val, (int, np.integer)) or math.isfinite(val) else float("nan"))
                   for k, val in row.items()}
        return row

    def frame_data(self):
        """(vesicle V, F, per-vertex data, particle V, F) for a trajectory frame."""
        dist = np.where(np.isfinite(self.distance), self.distance, np.nan)
        data = {"mean_curvature": self.membrane.vertex_H.copy(), "adhesion_distance": dist,
                "force": self.forces.copy()}
        return self.x, self.topology.faces, data, self.particle_lab_vertices(), self.particle_faces
