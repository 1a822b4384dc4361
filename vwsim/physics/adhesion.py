"""Particle-membrane adhesion (paper Eqs. 4-6): Morse energy with exact forces, three schemes.

Units: lengths in simulation units L, energies in E; U is an adhesion energy per area (E/L^2).

Energy
------
    E_adh = sum_i W(d_i) A_i                                            [E]
    W(d)  = V(d) S(d),  V(d) = U (exp(-2 d/rho) - 2 exp(-d/rho))        [E/L^2]

d_i is the signed distance of vesicle vertex i from the particle surface (negative inside),
A_i the vertex area: with area="reference" (the default of a run, adhesion.vertex_area) a
fixed area a_i per vertex, and then by default the edge-midpoint quadrature of
_assemble_midpoints (adhesion.quadrature; docs/adhesion.md); by default of this class
(area="voronoi") the circumcentric dual area
A_i = 1/8 sum_j (cot alpha_ij + cot beta_ij) |x_i - x_j|^2, the area the local area
constraint holds (vwsim.physics.local_area), continuous through Delaunay edge flips; or
(area="barycentric") 1/3 of the areas of the faces around i. V has its minimum -U
at d = 0, so a bound vertex lowers the energy: E_adh = +sum V A is negative when adhered.
(The paper's Eq. 5 prints a minus sign, which with this V would make adhesion repulsive.)
S is a C2 quintic switch: S = 1 for d <= r_s, S = 1 - 10 t^3 + 15 t^4 - 6 t^5 with
t = (d - r_s) / (r_c - r_s) on [r_s, r_c], S = 0 for d >= r_c, so W, W' and W'' are
continuous and the energy is conserved by velocity Verlet (a plain cutoff at r_c = 5 rho
jumps by |V(r_c)| = 0.0134 U per unit vertex area). Default r_s = r_c / 2; W(0) = -U and W'(0) = 0 stay.

Forces (exact gradient, the dA_i/dx term included):

    dE/dx_k = sum_i W'(d_i) A_i grad_k d_i + sum_i W(d_i) grad_k A_i

The second term is local_area's add_weighted_area_forces with the weights W(d_i) (the same
kernel that differentiates E_loc), over the faces with a contact corner only: A_i of a
contact needs exactly its own faces, and a face with no contact corner has zero weight.
grad_x d = (x - C)/d with C the closest particle point (vertex_to_surface), the bonded
particle vertex X_j (vertex_to_vertex) or c + R (x - c)/|x - c| (analytic_sphere); at d = 0
it is the feature's pseudonormal (the sphere's radial direction).
The particle feels F_p = -dE/dc = sum_i W'(d_i) A_i grad d_i, the sum of the reactions
F_p,i = -f_i to the distance forces f_i = -W'(d_i) A_i grad d_i, each applied at C_i, and the
torque about its centre tau = sum_i (C_i - c) x F_p,i (Eq. 9); since x_i - C_i is parallel to
F_p,i this equals sum_i (x_i - c) x F_p,i = -dE/d(theta) for a rotation by theta about each
lab axis. The area terms sum to zero force and zero torque (areas are invariant under rigid
motions), so sum_i F_i + F_p = 0 and sum_i x_i x F_i + c x F_p + tau = 0.

vertex_to_vertex reads d_i as the length |x_i - X_j| of its bond (adhesion.bond_sign =
"surface_wall", the default, and "unsigned"), so E_adh is continuous in x between bond
reassignments; with "surface_wall" a vertex inside the particle (signed surface distance
s_i < 0, the vertex_to_surface query) also feels the wall E_wall = a_w U sum_i phi(-s_i / rho),
phi(t) = (e^t - 1)^2 - t^2 (C2 at the surface, the Morse wall inside), a_w a fixed area per
vertex; E_wall is part of E_adh but not of chi nor of the umbrella. The signed readings
("one_ring", "vertex_normal") give a bond d = -|x_i - X_j| inside, which jumps where a bonded
vertex crosses the surface (docs/adhesion.md).

Umbrella bias on the wrapping fraction chi = E_adh / (-U A_p) (A_p the particle area):
E_umb = k/2 (chi - chi0)^2, whose gradient is k (chi - chi0) (-1/(U A_p)) grad E_adh: every
adhesion force (vertex and particle, and the torque) is scaled by 1 - k (chi - chi0)/(U A_p).
E_adh, and hence the factor, is known after the area pass and before any force is written, so
one pass computes both.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from vwsim.errors import ConfigError
from vwsim.geometry.closest_point import (bin_boxes, bounding_sphere, build_mesh_query, closed_mesh_areas,
                                          feature_pseudonormals, grid_geometry, vertex_pseudonormals)
from vwsim.geometry.rotation import quat_to_matrix
from vwsim.geometry.topology import build_topology
from vwsim.config import BOND_SIGNS, QUADRATURES, SCHEMES, VERTEX_AREAS
from vwsim.physics.adhesion_potential import adhesion_potential, default_cutoff  # noqa: F401 (re-exported)
from vwsim.physics.adhesion_schemes import analytic_sphere_pass, vertex_to_surface_pass, vertex_to_vertex_pass

NO_CSR = np.empty(0, dtype=np.int64)  # vertex_faces not given: the area pass scans every face
_NO_AREA = np.empty(0, dtype=np.float64)  # area != "reference": A_i from the mesh


# --- public model -----------------------------------------------------------------------------


@dataclass(frozen=True)
class AdhesionResult:
    """One adhesion pass. Energies in E, force in E/L, torque (about the particle centre) in E."""

    energy: float               # E_adh
    energy_umbrella: float      # k/2 (chi - chi0)^2 (0 without a bias)
    wrapping_fraction: float    # chi = E_adh / (-U A_p)
    contact_vertices: int       # vertices with d_i < r_c
    force_on_particle: np.ndarray   # (3,) F_p = -dE/dc (umbrella included)
    torque_on_particle: np.ndarray  # (3,) tau = sum (C_i - c) x F_p,i (umbrella included)
    energy_wall: float = 0.0        # the part of E_adh that is the surface wall (vertex_to_vertex,
    #                                 bond_sign="surface_wall"); chi counts the rest


def _no_wall_query():
    """Empty stand-ins, of the kernel's types, for TriangleMeshQuery.kernel_args (no wall)."""
    f, i = np.float64, np.int64
    grid = (np.zeros(3), 1.0, np.ones(3, dtype=i), np.zeros(2, dtype=i), np.empty(0, dtype=i))
    return (np.empty((0, 3, 3)), np.empty((0, 3)), np.empty(0, dtype=f), np.empty((0, 7, 3)), np.empty((0, 4, 4)),
            *grid, np.empty(0, dtype=np.int8), *grid)


def neighbour_csr(edges: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """The one-ring CSR (ptr, idx) of each vertex from an (E, 2) edge list, each edge listed
    under both ends, neighbours in edge order (as Topology.vn_ptr, vn_idx)."""
    keys = np.concatenate([edges[:, 0], edges[:, 1]])
    vals = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.argsort(keys, kind="stable")
    ptr = np.zeros(n_vertices + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys, minlength=n_vertices), out=ptr[1:])
    return ptr, np.ascontiguousarray(vals[order], dtype=np.int64)


def _positive(key, value):
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ConfigError(key, f"must be a positive number, got {value!r}")
    return value


def _require(name, arr, shape, dtype):
    if (not isinstance(arr, np.ndarray) or arr.shape != shape or arr.dtype != dtype
            or not arr.flags.c_contiguous):
        raise ValueError(f"{name} must be a C-contiguous {np.dtype(dtype).name} array of shape "
                         f"{shape} (N: the vesicle vertex count)")


class AdhesionModel:
    """Adhesion between a vesicle mesh and one rigid particle, built once per particle.

    Parameters
    ----------
    scheme : "vertex_to_surface" | "vertex_to_vertex" | "analytic_sphere"
    U : adhesion strength (E/L^2), > 0.   rho : Morse range (L), > 0.
    cutoff : r_c (L), > 0 (see :func:`default_cutoff`).
    body_vertices, faces : the particle mesh in its body frame (closed, outward faces);
        required by the mesh schemes, unused by ``analytic_sphere``.
    radius : sphere radius (L), required by ``analytic_sphere`` (A_p = 4 pi R^2 there).
    r_switch : where the switch starts, 0 <= r_s < r_c; default r_c / 2.
    umbrella_k (E, >= 0), umbrella_chi0 : the optional bias k/2 (chi - chi0)^2 (plain
        attributes: a sweep over chi0 may change them between calls).
    cell_size : near-grid cell of the surface query (L); default see build_mesh_query.
    area : the vertex area A_i: "reference" (the fixed lipid area a_i of each vertex, given
        as ``reference_areas``, the areas the local area constraint holds; no dA_i/dx force),
        "voronoi" (the current circumcentric dual area, continuous through edge flips) or
        "barycentric" (1/3 of the incident face areas). See docs/adhesion.md, "Vertex area".
    reference_areas : (N,) float64 > 0, required with area="reference".
    surface : optional prebuilt build_mesh_query(body_vertices, faces, cutoff) of this particle
        (vertex_to_surface; e.g. from the disk cache, vwsim.geometry.query_cache.cached_mesh_query).
    quadrature : "edge_midpoints" (with area="reference" only: a_i/2 at each vertex and
        (a_i + a_j)/12 at each edge midpoint, at the interpolated distance; see
        _assemble_midpoints), "vertices" (the paper's sum_i W(d_i) A_i) or "auto" (default:
        edge_midpoints with area="reference", vertices otherwise). With edge_midpoints,
        energy_forces needs the vesicle's ``edges``.
    bond_sign : vertex_to_vertex only: how a bond's distance is read (docs/adhesion.md,
        "vertex_to_vertex"). "surface_wall" (default): d = |x - X_j|, the bond's length, and a
        vertex inside the particle (signed surface distance s < 0, the vertex_to_surface query)
        is pushed out by the smooth wall wall_area U phi(-s / rho) (see surface_wall), part of E_adh
        but not of chi nor of the umbrella; "unsigned": the length alone, nothing inside;
        "one_ring" and "vertex_normal": -|x - X_j| for a vertex judged inside, by the closest
        point on the faces around X_j or by n_j . (x - X_j) < 0: E jumps where a bonded vertex
        crosses the surface.
    wall_area : the wall's weight per vertex (L^2, > 0; bond_sign="surface_wall"); default the
        particle's area per particle vertex (the Simulation passes the vesicle's A_t / N_v).
    """

    def __init__(self, scheme, *, U, rho, cutoff, body_vertices=None, faces=None, radius=None,
                 r_switch=None, umbrella_k=0.0, umbrella_chi0=0.5, cell_size=None, area="voronoi",
                 reference_areas=None, quadrature="auto", surface=None, bond_sign="surface_wall", wall_area=None):
        if scheme not in SCHEMES:
            raise ConfigError("adhesion.scheme", f"must be one of {', '.join(SCHEMES)}, got {scheme!r}")
        # the mesh kernels call the parallel surface query: loaded from numba's disk cache before
        # numba's thread pool had started, they segfaulted (set_num_threads starts it)
        numba.set_num_threads(numba.get_num_threads())
        if bond_sign not in BOND_SIGNS:
            raise ConfigError("adhesion.bond_sign", f"must be one of {', '.join(BOND_SIGNS)}, got {bond_sign!r}")
        self.bond_sign = bond_sign
        if area not in VERTEX_AREAS:
            raise ConfigError("adhesion.vertex_area", f"must be one of {', '.join(VERTEX_AREAS)}, got {area!r}")
        self.scheme = scheme
        self.area = area
        self._voronoi = area == "voronoi"
        self._fixed_area = _NO_AREA
        if area == "reference":
            ref = np.ascontiguousarray(reference_areas, dtype=np.float64) if reference_areas is not None else None
            if ref is None or ref.ndim != 1 or not np.all(np.isfinite(ref)) or not np.all(ref > 0):
                raise ConfigError("adhesion.vertex_area", "'reference' needs positive per-vertex reference_areas")
            self._fixed_area = ref
        if quadrature not in QUADRATURES:
            raise ConfigError("adhesion.quadrature", f"must be one of {', '.join(QUADRATURES)}, got {quadrature!r}")
        if quadrature == "auto":
            quadrature = "edge_midpoints" if area == "reference" else "vertices"
        if quadrature == "edge_midpoints" and area != "reference":
            raise ConfigError("adhesion.quadrature", f"'edge_midpoints' needs vertex_area = 'reference', got {area!r}")
        self.quadrature = quadrature
        self.U = _positive("adhesion.U", U)
        self.rho = _positive("adhesion.rho", rho)
        self.cutoff = _positive("adhesion.cutoff", cutoff)
        self.r_switch = 0.5 * self.cutoff if r_switch is None else float(r_switch)
        if not 0.0 <= self.r_switch < self.cutoff:
            raise ConfigError("adhesion.r_switch", f"must lie in [0, cutoff = {self.cutoff}), got {r_switch!r}")
        self.umbrella_k = float(umbrella_k)
        if not np.isfinite(self.umbrella_k) or self.umbrella_k < 0.0:
            raise ConfigError("umbrella.k", f"must be a non-negative number, got {umbrella_k!r}")
        self.umbrella_chi0 = float(umbrella_chi0)
        if not np.isfinite(self.umbrella_chi0):
            raise ConfigError("umbrella.chi0", f"must be a number, got {umbrella_chi0!r}")
        if cell_size is not None:
            cell_size = _positive("adhesion.cell_size", cell_size)
        if scheme == "analytic_sphere":
            if radius is None:
                raise ConfigError("particle.radius", "analytic_sphere needs the sphere radius")
            self.radius = _positive("particle.radius", radius)
            self.particle_area = 4.0 * math.pi * self.radius ** 2
            return
        if body_vertices is None or faces is None:
            raise ConfigError("particle.shape", f"{scheme} needs the particle mesh (body_vertices, faces)")
        pverts = np.ascontiguousarray(body_vertices, dtype=np.float64)
        pfaces = np.ascontiguousarray(faces, dtype=np.int64)
        if pverts.ndim != 2 or pverts.shape[1] != 3 or pfaces.ndim != 2 or pfaces.shape[1] != 3:
            raise ConfigError("particle.shape", "body_vertices must be (N, 3) and faces (F, 3)")
        if scheme == "vertex_to_surface":
            # build_mesh_query validates the mesh (closed, manifold, outward, no zero-area face);
            # a prebuilt ``surface`` (vwsim.geometry.query_cache.cached_mesh_query) must be of this mesh
            if surface is None:
                surface = build_mesh_query(pverts, pfaces, self.cutoff, cell_size)
            elif surface.cutoff != self.cutoff or surface.tri.shape != (len(pfaces), 3, 3):
                raise ValueError("surface was built for another mesh or cutoff")
            self.surface = surface
            self.particle_area = self.surface.area
            self.sphere_centre, self.sphere_radius = self.surface.sphere_centre, self.surface.sphere_radius
        else:
            self.particle_area = float(closed_mesh_areas(pverts, pfaces).sum())
            self.sphere_centre, self.sphere_radius = bounding_sphere(pverts)
            self.wall_area = self.particle_area / len(pverts) if wall_area is None else _positive(
                "adhesion.wall_area", wall_area)
            if bond_sign == "surface_wall":  # the wall needs the surface's signed distance
                if surface is None:
                    surface = build_mesh_query(pverts, pfaces, self.cutoff, cell_size)
                elif surface.cutoff != self.cutoff or surface.tri.shape != (len(pfaces), 3, 3):
                    raise ValueError("surface was built for another mesh or cutoff")
                self._wall_query = surface.kernel_args()
            else:  # unused: empty arrays of the kernel's types
                self._wall_query = _no_wall_query()
            self.body_vertices = pverts
            self.vertex_normals = vertex_pseudonormals(pverts, pfaces)
            topo = build_topology(pfaces, len(pverts), source="particle mesh")  # faces around each vertex
            self._one_ring = (np.ascontiguousarray(pverts[pfaces]), feature_pseudonormals(pverts, pfaces),
                              topo.vf_ptr, topo.vf_idx)
            origin, h, shape = grid_geometry(pverts.min(axis=0), pverts.max(axis=0), self.cutoff)
            self.vertex_grid = bin_boxes(pverts, pverts, origin, h, shape)

    def energy_forces(self, vertices, faces, centre, quaternion, forces_out, distance_out=None,
                      closest_out=None, vertex_faces=None, edges=None,
                      vertex_neighbours=None) -> AdhesionResult:
        """E_adh (+ umbrella) and its exact forces, added into ``forces_out``.

        vertices (Nv, 3) float64 and forces_out (Nv, 3) float64, C-contiguous (lab frame);
        faces (F, 3) int64 of the vesicle; centre (3,) and unit quaternion [w, x, y, z] of the
        particle. Optional per-vertex outputs: ``distance_out`` (Nv,) gets d_i for contacts
        (d_i < r_c) and +inf elsewhere; ``closest_out`` (Nv, 3) the lab point where the
        reaction acts (C_i, X_j or the sphere point), NaN for non-contacts.

        ``vertex_faces`` = (vf_ptr, vf_idx), the CSR of the faces around each vertex of
        ``faces`` (int64, as in vwsim.geometry.topology.Topology), lets the area pass visit
        only the faces around the contacts instead of scanning all F faces; it must belong to
        ``faces`` (a face listed under a vertex it does not touch raises ValueError; a face
        left out of the CSR would go unnoticed).

        ``edges`` (E, 2) int64, the vesicle's edges (Topology.edges), is used by the
        edge-midpoint quadrature (derived from ``faces`` when not given) and ignored otherwise;
        that quadrature walks the one-ring of each contact, built from the edges on every call
        (about 1 ms at 10,242 vertices) unless ``vertex_neighbours`` = (vn_ptr, vn_idx), the
        Topology's CSR, is given (then ``edges`` is not needed).
        """
        x = vertices
        nv = x.shape[0] if isinstance(x, np.ndarray) and x.ndim == 2 else -1
        _require("vertices", x, (nv, 3), np.float64)
        _require("forces_out", forces_out, (nv, 3), np.float64)
        _require("faces", faces, (faces.shape[0] if isinstance(faces, np.ndarray) else -1, 3), np.int64)
        dist = np.empty(nv) if distance_out is None else distance_out
        closest = np.empty((nv, 3)) if closest_out is None else closest_out
        _require("distance_out", dist, (nv,), np.float64)
        _require("closest_out", closest, (nv, 3), np.float64)
        c = np.ascontiguousarray(centre, dtype=np.float64)
        q = np.ascontiguousarray(quaternion, dtype=np.float64)
        if c.shape != (3,) or q.shape != (4,) or abs(float(q @ q) - 1.0) > 1e-6:
            raise ValueError("centre must be (3,) and quaternion a unit (4,) [w, x, y, z]")
        if vertex_faces is None:
            vf_ptr = vf_idx = NO_CSR
        else:
            vf_ptr, vf_idx = vertex_faces
            _require("vertex_faces[0]", vf_ptr, (nv + 1,), np.int64)
            _require("vertex_faces[1]", vf_idx, (vf_idx.shape[0] if isinstance(vf_idx, np.ndarray) else -1,),
                     np.int64)
            if vf_ptr[0] != 0 or vf_ptr[nv] != vf_idx.shape[0]:
                raise ValueError("vertex_faces is not a CSR: vf_ptr must run from 0 to len(vf_idx)")
        if self._fixed_area.shape[0] not in (0, nv):
            raise ValueError(f"reference_areas has {self._fixed_area.shape[0]} entries for {nv} vertices")
        nb_ptr = nb_idx = NO_CSR
        if self.quadrature == "edge_midpoints" and vertex_neighbours is not None:
            nb_ptr, nb_idx = vertex_neighbours
            _require("vertex_neighbours[0]", nb_ptr, (nv + 1,), np.int64)
            _require("vertex_neighbours[1]", nb_idx, (nb_idx.shape[0] if isinstance(nb_idx, np.ndarray) else -1,),
                     np.int64)
            if nb_ptr[0] != 0 or nb_ptr[nv] != nb_idx.shape[0] or (nb_idx.shape[0] and (
                    nb_idx.min() < 0 or nb_idx.max() >= nv)):
                raise ValueError("vertex_neighbours is not a CSR of vertex indices (vn_ptr from 0 to len(vn_idx))")
        elif self.quadrature == "edge_midpoints":
            if edges is None:  # derived from the faces
                pairs = np.sort(np.asarray(faces)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
                edges = np.ascontiguousarray(np.unique(pairs, axis=0), dtype=np.int64)
            _require("edges", edges, (edges.shape[0] if isinstance(edges, np.ndarray) else -1, 2), np.int64)
            if edges.shape[0] and (edges.min() < 0 or edges.max() >= nv):
                raise ValueError("edges index vertices out of range")
            nb_ptr, nb_idx = neighbour_csr(edges, nv)
        return self.energy_forces_unchecked(x, faces, vf_ptr, vf_idx, nb_ptr, nb_idx, c, q, forces_out, dist, closest)

    @property
    def fixed_area(self) -> np.ndarray:
        """The fixed vertex areas a_i (area="reference"), or an empty array (areas from the mesh)."""
        return self._fixed_area

    def energy_forces_unchecked(self, x, faces, vf_ptr, vf_idx, nb_ptr, nb_idx, c, q, forces_out, dist,
                       closest) -> AdhesionResult:
        """``energy_forces`` on arguments already checked (the Simulation's own arrays, every
        step): the kernels only. (nb_ptr, nb_idx): the one-ring CSR of every vertex
        (Topology.vn_ptr, vn_idx) for the edge-midpoint quadrature, else empty."""
        mesh = (x, faces, vf_ptr, vf_idx, self._voronoi, self._fixed_area, nb_ptr, nb_idx)
        args = (self.U, self.rho, self.r_switch, self.cutoff, self.umbrella_k, self.umbrella_chi0,
                self.particle_area, forces_out, dist, closest)
        if self.scheme == "vertex_to_surface":
            out = vertex_to_surface_pass(*mesh, c, quat_to_matrix(q), self.sphere_centre, self.sphere_radius,
                                     *self.surface.kernel_args(), *args)
        elif self.scheme == "vertex_to_vertex":
            g = self.vertex_grid
            energy, energy_umb, n_contact, force_p, torque, energy_wall = vertex_to_vertex_pass(
                *mesh, c, quat_to_matrix(q), self.sphere_centre, self.sphere_radius, self.body_vertices,
                self.vertex_normals, BOND_SIGNS.index(self.bond_sign), *self._one_ring, g.origin, g.cell_size,
                g.shape, g.start, g.items, *self._wall_query, self.wall_area, *args)
            return AdhesionResult(energy + energy_wall, energy_umb, energy / (-self.U * self.particle_area),
                                  int(n_contact), force_p, torque, energy_wall)
        else:
            out = analytic_sphere_pass(*mesh, c, self.radius, *args)
        energy, energy_umb, n_contact, force_p, torque = out
        return AdhesionResult(energy, energy_umb, energy / (-self.U * self.particle_area), int(n_contact),
                              force_p, torque)

