"""The meshes of a case, assembled: vesicle (relaxed where needed), particle, its mass
properties and pose, and a refined contact zone. Above dynamics in the layer order: it uses
the relaxation (vwsim.dynamics.relax) and the physics' vertex areas. Built meshes are cached
(vwsim.cache).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from vwsim import __version__
from vwsim.cache import cached_arrays
from vwsim.config import Case
from vwsim.errors import ConfigError


def _mesh(build: Callable[[], tuple[np.ndarray, np.ndarray]]) -> Callable[[], dict[str, np.ndarray]]:
    def wrapped():
        V, F = build()
        return {"vertices": V, "faces": F}
    return wrapped


def _file_fingerprint(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:20]


@dataclass
class CaseMeshes:
    """Vesicle and particle meshes of a case, with the particle's body frame and initial pose.

    particle_body_vertices are relative to the particle's centre of mass, in its principal
    frame; lab positions are center + R(quaternion) @ body.
    """

    vesicle_vertices: np.ndarray
    vesicle_faces: np.ndarray
    particle_body_vertices: np.ndarray
    particle_faces: np.ndarray
    mass: object  # vwsim.geometry.mass.MassProperties in the body frame
    center: np.ndarray
    quaternion: np.ndarray
    relaxed: bool
    volume_target: float | None = None  # the rest-volume target the relaxation calibrated (None: the case's)
    reference_areas: np.ndarray | None = None  # per-vertex reference areas of a refined vesicle (None: uniform)

    def particle_lab_vertices(self) -> np.ndarray:
        from vwsim.geometry.rotation import quat_to_matrix

        return self.center + self.particle_body_vertices @ quat_to_matrix(self.quaternion).T

    def write(self, outdir: Path) -> list[Path]:
        import meshio

        outdir = Path(outdir)
        outdir.mkdir(parents=True, exist_ok=True)
        out = []
        for name, V, F in (("vesicle", self.vesicle_vertices, self.vesicle_faces),
                           ("particle", self.particle_lab_vertices(), self.particle_faces)):
            path = outdir / f"{name}.ply"
            meshio.write(path, meshio.Mesh(V, [("triangle", F.astype(np.int32))]), binary=True)
            out.append(path)
        return out


def build_vesicle_mesh(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """The starting vesicle mesh (before relaxation), from a shape name or a file, its vertices
    renumbered for memory locality (vwsim.geometry.ordering)."""
    from vwsim.geometry.checks import check_mesh, load_mesh
    from vwsim.geometry.ordering import locality_order
    from vwsim.geometry.vesicle import build_vesicle

    ves = case.vesicle
    if ves.is_file:
        path = case.resolve_path(ves.shape)
        V, F = load_mesh(path)
        check_mesh(V, F, str(path))
        return locality_order(V, F)[:2]
    payload = {"v": __version__, "shape": ves.shape, "n": ves.vertices, "area": ves.area, "order": "morton"}
    m = cached_arrays("vesicle", payload,
                _mesh(lambda: locality_order(*build_vesicle(ves.shape, ves.vertices, ves.area))[:2]))
    return m["vertices"], m["faces"]


def build_particle_mesh(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """The particle mesh as built (its own frame), from a shape name or a checked file."""
    from vwsim.geometry.checks import check_mesh, load_mesh
    from vwsim.geometry.particle import build_particle

    par = case.particle
    if par.is_file:
        path = case.resolve_path(par.shape)
        V, F = load_mesh(path)
        check_mesh(V, F, str(path))
        return V, F
    payload = {"v": __version__, "shape": par.shape, "n": par.vertices, "params": dict(par.params)}
    try:
        m = cached_arrays("particle", payload, _mesh(lambda: build_particle(par.shape, par.vertices, **par.params)))
        return m["vertices"], m["faces"]
    except ValueError as exc:
        raise ConfigError("particle", str(exc)) from None


def needs_relaxation(case: Case) -> bool:
    """A vesicle relaxes when it is not already at its target: non-spherical start or v < 1 with kappa_v > 0."""
    ves = case.vesicle
    if not ves.relax:
        return False
    return ves.shape != "sphere" or (ves.reduced_volume < 1.0 and ves.kappa_v > 0)


def build_case_meshes(case: Case, progress: Callable[[str], None] | None = None) -> CaseMeshes:
    """Build every mesh of the case, relax the vesicle where needed, place the particle."""
    from vwsim.geometry.mass import mass_properties
    from vwsim.geometry.placement import place_particle

    V, F = build_vesicle_mesh(case)
    relaxed = False
    volume_target = None
    if needs_relaxation(case):
        from vwsim.dynamics.relax import relax_vesicle_cached

        if progress:
            progress(f"relaxing the vesicle to reduced volume {case.vesicle.reduced_volume:g} ...")
        V, F, volume_target = relax_vesicle_cached(case, V, F)
        relaxed = True

    PV, PF = build_particle_mesh(case)
    par = case.particle
    vesicle_mass = case.vesicle.vertex_mass * len(V)
    mp = mass_properties(PV, PF, par.mass_ratio * vesicle_mass)
    # body frame: centre of mass at the origin, principal axes along x, y, z
    body = np.ascontiguousarray((PV - mp.center_of_mass) @ mp.principal_axes)
    mp_body = mass_properties(body, PF, mp.mass)
    try:
        if par.center is not None:
            from vwsim.geometry.placement import orientation_quaternion

            center = np.asarray(par.center, dtype=np.float64)
            quaternion = (np.asarray(par.quaternion, dtype=np.float64) if par.quaternion is not None else
                          orientation_quaternion(par.shape, par.orientation, np.array([0.0, 0.0, 1.0]),
                                                 body_frame=mp.principal_axes))
        else:
            center, quaternion = place_particle(
                V, F, body, PF, site=par.site, gap=par.gap, orientation=par.orientation,
                quaternion=par.quaternion, shape=par.shape, body_frame=mp.principal_axes)
    except ValueError as exc:
        key = "particle.site" if "site" in str(exc) else "particle.orientation"
        raise ConfigError(key, str(exc)) from None
    reference_areas = None
    mem = case.membrane
    if mem.refine_radius > 0:
        V, F, reference_areas = refine_contact_zone(V, F, np.asarray(center, float), mem.refine_radius,
                                                    mem.refine_levels, case.vesicle.area)
    return CaseMeshes(V, F, body, np.ascontiguousarray(PF), mp_body, np.asarray(center, float),
                      np.asarray(quaternion, float), relaxed, volume_target, reference_areas)


def refine_contact_zone(V, F, center, radius: float, levels: int, area_target: float):
    """The vesicle refined ``levels`` times within ``radius`` of the particle's centre
    (membrane.refine_radius), with reference areas that carry the membrane's own area along:
    each vertex's Voronoi area on the refined mesh, scaled to sum to the area target, so the
    local area constraint starts unstressed and the refined zone keeps its finer cells."""
    from vwsim.geometry.refine import refine_near
    from vwsim.physics.local_area import vertex_areas

    V, F = refine_near(V, F, center, radius, levels)
    a = vertex_areas(V, F, "voronoi")
    return np.ascontiguousarray(V), np.ascontiguousarray(F), a * (area_target / a.sum())


def mesh_report(case: Case, m: CaseMeshes) -> str:
    """A table of the two meshes: counts, area, volume, shape measures and mesh quality."""
    from vwsim.geometry.kernels import edge_length_spread, enclosed_volume, min_angle, total_area
    from vwsim.geometry.topology import build_topology
    from vwsim.physics.bending import bending_energy_forces

    rows = []
    for name, V, F in (("vesicle", m.vesicle_vertices, m.vesicle_faces),
                       ("particle", m.particle_body_vertices, m.particle_faces)):
        topo = build_topology(F, len(V))
        A = total_area(V, F)
        vol = enclosed_volume(V, F)
        rv = 6 * math.sqrt(math.pi) * vol / A**1.5
        row = {"mesh": name, "vertices": len(V), "faces": len(F), "area": f"{A:.5f}",
               "volume": f"{vol:.5f}", "reduced_volume": f"{rv:.4f}",
               "min_angle_deg": f"{math.degrees(min_angle(V, F)):.2f}",
               "edge_spread": f"{edge_length_spread(V, topo.edges):.3f}"}
        if name == "vesicle":
            e, _ = bending_energy_forces(V, topo, case.vesicle.kappa_b or 1.0, case.vesicle.H0)
            row["E_bend/8pi_kb"] = f"{e / (8 * math.pi * (case.vesicle.kappa_b or 1.0)):.4f}"
            row["R_eff"] = "-"
            row["principal_moments"] = "-"
        else:
            row["E_bend/8pi_kb"] = "-"
            row["R_eff"] = f"{m.mass.r_eff:.5f}"
            row["principal_moments"] = " ".join(f"{x:.3e}" for x in m.mass.principal_moments)
        rows.append(row)
    keys = list(rows[0])
    widths = {k: max(len(k), *(len(str(r[k])) for r in rows)) for k in keys}
    lines = ["  ".join(k.ljust(widths[k]) for k in keys)]
    lines += ["  ".join(str(r[k]).ljust(widths[k]) for k in keys) for r in rows]
    if m.relaxed:
        lines.append(f"vesicle relaxed to its target reduced volume {case.vesicle.reduced_volume:g}"
                     + (f" (volume penalty's rest target calibrated to V_t = {m.volume_target:.6g})"
                        if m.volume_target is not None and case.vesicle.kappa_v > 0 else ""))
    return "\n".join(lines)
