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

from vwsim._numba import jit
from vwsim.errors import ConfigError
from vwsim.geometry.cell_grid import count_box_cells, fill_box_cells
from vwsim.geometry.closest_point import (bin_boxes, bounding_sphere, build_mesh_query, closed_mesh_areas,
                                          cutoff_signed_distances, feature_pseudonormals, grid_geometry, nearest_point,
                                          triangle_test, vertex_pseudonormals)
from vwsim.geometry.rotation import quat_to_matrix
from vwsim.geometry.topology import build_topology
from vwsim.config import BOND_SIGNS, QUADRATURES, SCHEMES, VERTEX_AREAS
from vwsim.physics.local_area import add_weighted_area_forces, vertex_area_kernel

NO_CSR = np.empty(0, dtype=np.int64)  # vertex_faces not given: the area pass scans every face
_NO_AREA = np.empty(0, dtype=np.float64)  # area != "reference": A_i from the mesh


def default_cutoff(mean_edge_length: float, paper_cutoff: float = 0.05) -> float:
    """r_c = max(paper_cutoff, 1.5 x mean vesicle edge length) (length).

    A cutoff shorter than an edge leaves the next ring of vertices beyond reach and pins the
    contact line; the paper's 0.05 is below the edge of a 2,562-vertex unit sphere (~0.07).
    """
    return max(float(paper_cutoff), 1.5 * float(mean_edge_length))


# --- potential --------------------------------------------------------------------------------


@jit
def _morse_of_exp(e1, U, rho):
    """V and dV/dd of the Morse potential (Eq. 6) from e1 = exp(-d / rho)."""
    return U * (e1 * e1 - 2.0 * e1), U * (-2.0 * e1 * e1 + 2.0 * e1) / rho


@jit
def morse(d, U, rho):
    """V(d) and dV/dd, unswitched (Eq. 6)."""
    return _morse_of_exp(math.exp(-d / rho), U, rho)


@jit
def smooth_switch(d, r_s, r_c):
    """S(d) and dS/dd: 1 up to r_s, the C2 quintic on [r_s, r_c], 0 from r_c on."""
    if d <= r_s:
        return 1.0, 0.0
    if d >= r_c:
        return 0.0, 0.0
    width = r_c - r_s
    t = (d - r_s) / width
    return 1.0 - t * t * t * (10.0 - 15.0 * t + 6.0 * t * t), -30.0 * t * t * (1.0 - t) * (1.0 - t) / width


@jit
def _switched_morse(d, U, rho, r_s, r_c):
    """W(d) = V(d) S(d) and dW/dd (see the module docstring); (0, 0) for d >= r_c."""
    if d >= r_c:
        return 0.0, 0.0
    v, dv = morse(d, U, rho)
    if d <= r_s:
        return v, dv
    s, ds = smooth_switch(d, r_s, r_c)
    return v * s, dv * s + v * ds


@jit
def _switched_morse_many(d, U, rho, r_s, r_c, w, dw):
    for n in range(d.shape[0]):
        w[n], dw[n] = _switched_morse(d[n], U, rho, r_s, r_c)


def adhesion_potential(d, U, rho, r_switch, r_cut):
    """W(d) [E/L^2] and dW/dd [E/L^3] at the distances ``d`` (array), as used by the energy."""
    d = np.ascontiguousarray(d, dtype=np.float64).ravel()
    w, dw = np.empty_like(d), np.empty_like(d)
    _switched_morse_many(d, float(U), float(rho), float(r_switch), float(r_cut), w, dw)
    return w, dw


# --- pipeline shared by the schemes ------------------------------------------------------------
#
# Each scheme kernel (1) culls the vesicle vertices that cannot be within r_c of the particle
# (cheaply, in the lab frame), (2) finds, for the others, the signed distance d, the body-frame
# point q the reaction acts at and a unit normal (the gradient at d = 0), (3) hands these to
# _lab_contacts and _assemble. Loops call no helper that takes arrays: numba does not always
# inline, and an out-of-line call costs reference counting on each array argument.


@jit
def _cull(x, centre, radius, dist, closest, near):
    """near[:n] = vertices within ``radius`` of ``centre`` (lab); the others get dist = inf and
    closest = NaN. Returns n."""
    n = 0
    r2 = radius * radius
    for i in range(x.shape[0]):
        if (x[i, 0] - centre[0]) ** 2 + (x[i, 1] - centre[1]) ** 2 + (x[i, 2] - centre[2]) ** 2 > r2:
            dist[i] = np.inf
            closest[i, 0] = closest[i, 1] = closest[i, 2] = np.nan
        else:
            near[n] = i
            n += 1
    return n


@jit
def _to_lab(p, c, R):
    """c + R p for one body-frame point."""
    out = np.empty(3)
    for k in range(3):
        out[k] = c[k] + R[k, 0] * p[0] + R[k, 1] * p[1] + R[k, 2] * p[2]
    return out


@jit
def _to_body(x, near, n_near, c, R):
    """Body-frame positions x_b = R^T (x - c) of the vertices near[:n_near]."""
    body = np.empty((n_near, 3))
    for m in range(n_near):
        i = near[m]
        dx, dy, dz = x[i, 0] - c[0], x[i, 1] - c[1], x[i, 2] - c[2]
        body[m, 0] = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz
        body[m, 1] = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz
        body[m, 2] = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
    return body


@jit
def _lab_contacts(near, n_near, d_near, body, q_body, n_body, c, R, r_c, dist, closest):
    """Scatter the near vertices' distances into ``dist`` and, for contacts (d < r_c), the lab
    reaction point c + R q into ``closest`` (NaN otherwise). Returns (contacts, grad, n):
    the contact vertices and grad_x d = R (x_b - q)/d (R n at d = 0), compact."""
    contacts = np.empty(n_near, dtype=np.int64)
    grad = np.empty((n_near, 3))
    n = 0
    for m in range(n_near):
        i = near[m]
        d = d_near[m]
        dist[i] = d
        if not d < r_c:
            dist[i] = np.inf
            closest[i, 0] = closest[i, 1] = closest[i, 2] = np.nan
            continue
        if d != 0.0:
            gx = (body[m, 0] - q_body[m, 0]) / d
            gy = (body[m, 1] - q_body[m, 1]) / d
            gz = (body[m, 2] - q_body[m, 2]) / d
        else:
            gx, gy, gz = n_body[m, 0], n_body[m, 1], n_body[m, 2]
        for k in range(3):
            grad[n, k] = R[k, 0] * gx + R[k, 1] * gy + R[k, 2] * gz
            closest[i, k] = c[k] + R[k, 0] * q_body[m, 0] + R[k, 1] * q_body[m, 1] + R[k, 2] * q_body[m, 2]
        contacts[n] = i
        n += 1
    return contacts, grad, n


@jit
def _touched_faces(faces, dist, r_c, contacts, n_contact, vf_ptr, vf_idx):
    """The faces with a contact corner (dist < r_c), as a compact (n, 3) copy of their rows.

    With the vertex-face CSR (vf_ptr, vf_idx) only the faces around the contacts are visited
    (each taken once, by a mark per face; the vertex that first listed a face must be one of
    its corners); with an empty vf_ptr every face is scanned.
    """
    nv = dist.shape[0]
    nf = faces.shape[0]
    if vf_ptr.shape[0] == 0:
        picked = np.empty(nf, dtype=np.int64)
        n = 0
        for f in range(nf):
            a, b, cc = faces[f, 0], faces[f, 1], faces[f, 2]
            if not (0 <= a < nv and 0 <= b < nv and 0 <= cc < nv):
                raise ValueError("faces index vertices out of range")
            if dist[a] < r_c or dist[b] < r_c or dist[cc] < r_c:
                picked[n] = f
                n += 1
    else:
        bound = 0
        for m in range(n_contact):
            bound += vf_ptr[contacts[m] + 1] - vf_ptr[contacts[m]]
        picked = np.empty(bound, dtype=np.int64)
        mark = np.zeros(nf, dtype=np.uint8)
        n = 0
        for m in range(n_contact):
            i = contacts[m]
            for p in range(vf_ptr[i], vf_ptr[i + 1]):
                f = vf_idx[p]
                if not 0 <= f < nf:
                    raise ValueError("vertex_faces index faces out of range")
                if mark[f] == 0:
                    if faces[f, 0] != i and faces[f, 1] != i and faces[f, 2] != i:
                        raise ValueError("vertex_faces lists a face that does not touch the vertex")
                    mark[f] = 1
                    picked[n] = f
                    n += 1
    out = np.empty((n, 3), dtype=np.int64)
    for m in range(n):
        f = picked[m]
        a, b, cc = faces[f, 0], faces[f, 1], faces[f, 2]
        if not (0 <= a < nv and 0 <= b < nv and 0 <= cc < nv):
            raise ValueError("faces index vertices out of range")
        out[m, 0], out[m, 1], out[m, 2] = a, b, cc
    return out


@jit
def _apply_distance_forces(contacts, grad, n_contact, slope, closest, c, forces):
    """f_i = -slope_i grad d_i on each contact, the reaction -f_i at closest[i]; (F_p, tau)."""
    force_p = np.zeros(3)
    torque = np.zeros(3)
    for n in range(n_contact):
        i = contacts[n]
        g = -slope[i]
        fx, fy, fz = g * grad[n, 0], g * grad[n, 1], g * grad[n, 2]
        forces[i, 0] += fx
        forces[i, 1] += fy
        forces[i, 2] += fz
        force_p[0] -= fx
        force_p[1] -= fy
        force_p[2] -= fz
        rx, ry, rz = closest[i, 0] - c[0], closest[i, 1] - c[1], closest[i, 2] - c[2]
        torque[0] -= ry * fz - rz * fy
        torque[1] -= rz * fx - rx * fz
        torque[2] -= rx * fy - ry * fx
    return force_p, torque


@jit
def _assemble_midpoints(x, fixed_area, nb_ptr, nb_idx, dist, contacts, grad, n_contact, closest, c, U, rho, r_s, r_c,
                        umb_k, umb_chi0, area_p, forces):
    """The edge-midpoint quadrature with fixed vertex areas a_i (quadrature="edge_midpoints"):

        E_adh = sum_i (a_i / 2) W(d_i) + sum_(i,j) w_ij V((d_i + d_j)/2) S(d_i) S(d_j),
        w_ij = (a_i + a_j) / 12,

    the second sum over the edges whose two ends are contacts (d < r_c), found through the
    one-ring CSR (nb_ptr, nb_idx) of each contact (Topology.vn_ptr, vn_idx), each edge once
    from its smaller end: only the contact patch is visited. The distance along
    an edge is interpolated linearly (exact for a straight edge over a flat face), so an
    unbound vertex next to a bound one is pulled in from twice the Morse range; the end
    switches S make each edge term vanish smoothly as either end leaves the cutoff. On a
    regular mesh (degree 6) half of a_i stays at the vertex and the other half is spread over
    its six edge midpoints, so a patch lying on the particle weighs its area. The forces go
    through the distances only (grad d_i), so the reaction and torque are those of the
    vertex scheme with dE/dd_i in place of W'(d_i) a_i.
    """
    nv = x.shape[0]
    slope = np.empty(nv)  # dE_adh/dd_i, set at the contacts (the only entries read)
    # per contact, once: exp(-d_i / (2 rho)), so that an edge's Morse factor
    # exp(-(d_i + d_j) / (2 rho)) is a product instead of an exp, and the switch S(d_i), S'(d_i)
    half_exp = np.empty(nv)
    switch = np.empty(nv)
    dswitch = np.empty(nv)
    energy = 0.0
    for n in range(n_contact):
        i = contacts[n]
        h = math.exp(-0.5 * dist[i] / rho)
        si, dsi = smooth_switch(dist[i], r_s, r_c)
        half_exp[i] = h
        switch[i] = si
        dswitch[i] = dsi
        # the vertex's own term a_i / 2 W(d_i), W = V S, with exp(-d_i / rho) = h^2
        v, dv = _morse_of_exp(h * h, U, rho)
        energy += 0.5 * fixed_area[i] * v * si
        slope[i] = 0.5 * fixed_area[i] * (dv * si + v * dsi)
    for n in range(n_contact):
        i = contacts[n]
        hi = half_exp[i]
        si = switch[i]
        dsi = dswitch[i]
        for k in range(nb_ptr[i], nb_ptr[i + 1]):
            j = nb_idx[k]
            if j < i or not dist[j] < r_c:
                continue
            weight = (fixed_area[i] + fixed_area[j]) * (1.0 / 12.0)
            # V and dV/dd of the Morse potential at the midpoint distance (d_i + d_j) / 2
            v, dv = _morse_of_exp(hi * half_exp[j], U, rho)
            sj = switch[j]
            energy += weight * v * si * sj
            slope[i] += weight * (0.5 * dv * si * sj + v * dsi * sj)
            slope[j] += weight * (0.5 * dv * si * sj + v * si * dswitch[j])
    chi = energy / (-U * area_p)
    energy_umb = 0.5 * umb_k * (chi - umb_chi0) ** 2
    scale = 1.0 - umb_k * (chi - umb_chi0) / (U * area_p)
    if scale != 1.0:
        for n in range(n_contact):
            slope[contacts[n]] *= scale
    force_p, torque = _apply_distance_forces(contacts, grad, n_contact, slope, closest, c, forces)
    return energy, energy_umb, force_p, torque


@jit
def _assemble(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, dist, contacts, grad, n_contact,
              closest, c, U, rho, r_s, r_c,
              umb_k, umb_chi0, area_p, forces):
    """Energy and exact forces from the contacts (dist < r_c) and their grad_x d (compact).

    A_i is ``fixed_area[i]`` if that array is not empty (area="reference": no dA_i/dx term);
    else the circumcentric (Voronoi) vertex area if ``voronoi``, or the barycentric one,
    both computed, with their exact gradient, by vwsim.physics.local_area's kernels over the
    faces that touch a contact (A_i of a contact needs exactly those; a face with no contact
    corner carries zero weight). closest[i] is where the reaction to vertex i acts (lab). Adds
    the vertex forces into ``forces``; returns (E_adh, E_umb, F_p, tau).
    """
    nv = x.shape[0]
    if nb_ptr.shape[0] > 0:
        return _assemble_midpoints(x, fixed_area, nb_ptr, nb_idx, dist, contacts, grad, n_contact, closest, c, U, rho,
                                   r_s, r_c, umb_k, umb_chi0, area_p, forces)
    w = np.zeros(nv)  # W(d_i) at the contacts, 0 elsewhere: the weights of sum_i w_i A_i
    dw = np.empty(n_contact)
    for n in range(n_contact):
        w[contacts[n]], dw[n] = _switched_morse(dist[contacts[n]], U, rho, r_s, r_c)
    # pass 1: the areas A_i of the contacts (complete: all their faces are touched) and E_adh;
    # fixed areas (area="reference") need no mesh pass and carry no area gradient
    fixed = fixed_area.shape[0] > 0
    if fixed:
        area = fixed_area
        touched = np.empty((0, 3), dtype=np.int64)
    else:
        touched = _touched_faces(faces, dist, r_c, contacts, n_contact, vf_ptr, vf_idx)
        area = np.empty(nv)
    frames = np.empty((touched.shape[0], 7))
    if not fixed:
        vertex_area_kernel(x, touched, voronoi, area, frames)
    energy = 0.0
    for n in range(n_contact):
        energy += w[contacts[n]] * area[contacts[n]]
    chi = energy / (-U * area_p)
    energy_umb = 0.5 * umb_k * (chi - umb_chi0) ** 2
    scale = 1.0 - umb_k * (chi - umb_chi0) / (U * area_p)
    # pass 2: -scale sum_i W_i grad A_i (the area term); translations and rotations leave the
    # areas unchanged, so it adds no net force or torque
    if not fixed:
        if scale != 1.0:
            for n in range(n_contact):
                w[contacts[n]] *= scale
        add_weighted_area_forces(x, touched, frames, w, voronoi, forces)
    # distance term f_i = -scale W'(d_i) A_i grad d_i; the reaction -f_i acts at closest[i]
    slope = w  # reused: dE/dd_i at the contacts (w is not needed any more)
    for n in range(n_contact):
        slope[contacts[n]] = scale * dw[n] * area[contacts[n]]
    force_p, torque = _apply_distance_forces(contacts, grad, n_contact, slope, closest, c, forces)
    return energy, energy_umb, force_p, torque


@jit
def _finish(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, near, n_near, d_near, body, q_body,
            n_body, c, R, U, rho, r_s,
            r_c, umb_k, umb_chi0, area_p, forces, dist, closest):
    """_lab_contacts then _assemble; returns (E_adh, E_umb, n_contact, F_p, tau)."""
    contacts, grad, n_contact = _lab_contacts(near, n_near, d_near, body, q_body, n_body, c, R, r_c, dist,
                                              closest)
    energy, energy_umb, force_p, torque = _assemble(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx,
                                                    dist, contacts, grad,
                                                    n_contact, closest, c, U, rho, r_s, r_c, umb_k, umb_chi0,
                                                    area_p, forces)
    return energy, energy_umb, n_contact, force_p, torque


# --- the three schemes -------------------------------------------------------------------------


@jit
def _vertex_to_surface(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, c, R, sphere_centre,
                       sphere_radius, tri, tri_centre,
                       tri_radius, normals, planes, near_origin, near_h, near_shape, near_start, near_items,
                       near_side, origin, h, shape, start, items, U, rho, r_s, r_c, umb_k, umb_chi0, area_p, forces,
                       dist, closest):
    """Signed closest-point distances to the particle mesh (queried in the body frame)."""
    nv = x.shape[0]
    lab_centre = _to_lab(sphere_centre, c, R)
    near = np.empty(nv, dtype=np.int64)
    n_near = _cull(x, lab_centre, sphere_radius + r_c, dist, closest, near)
    body = _to_body(x, near, n_near, c, R)
    d_near = np.empty(n_near)
    q_body = np.empty((n_near, 3))
    face = np.empty(n_near, dtype=np.int64)
    feat = np.empty(n_near, dtype=np.int64)
    cutoff_signed_distances(body, tri, tri_centre, tri_radius, normals, planes, near_origin, near_h, near_shape,
                            near_start, near_items, near_side, origin, h, shape, start, items, r_c, d_near, q_body,
                            face, feat)
    n_body = np.zeros((n_near, 3))  # the feature pseudonormal, the gradient at d = 0
    for m in range(n_near):
        if d_near[m] == 0.0:
            n_body[m, 0], n_body[m, 1], n_body[m, 2] = (normals[face[m], feat[m], 0], normals[face[m], feat[m], 1],
                                                        normals[face[m], feat[m], 2])
    return _finish(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, near, n_near, d_near, body, q_body,
                   n_body, c, R, U, rho,
                   r_s, r_c, umb_k, umb_chi0, area_p, forces, dist, closest)


# vertex_to_vertex: how a bond's distance is read (adhesion.bond_sign, BOND_SIGNS' order)
BOND_SURFACE_WALL, BOND_UNSIGNED, BOND_ONE_RING, BOND_VERTEX_NORMAL = (
    BOND_SIGNS.index(name) for name in ("surface_wall", "unsigned", "one_ring", "vertex_normal"))


@jit
def _wall(t):
    """phi(t) = (e^t - 1)^2 - t^2 and dphi/dt, t = -d / rho >= 0 the depth inside the particle.

    (e^t - 1)^2 = (V(d) + U) / U is the Morse potential's own repulsive wall; the t^2 taken
    off makes phi start as t^3 (phi = phi' = phi'' = 0 at the surface), so that the wall is
    C2 in d and vanishes outside. phi = (e^t - 1 - t)(e^t - 1 + t) >= 0.
    """
    e = math.exp(t)
    return (e - 1.0) ** 2 - t * t, 2.0 * (e - 1.0) * e - 2.0 * t


@jit
def _bond_inside(px, py, pz, j, pverts, pnormals, one_ring, ptri, pfeat, pvf_ptr, pvf_idx):
    """Is body-frame point p inside the particle, judged from its bonded particle vertex j?

    one_ring: by the closest point of the faces around j and that feature's pseudonormal
    (exact wherever the surface's closest point lies in j's one-ring); otherwise by the
    vertex pseudonormal, n_j . (p - X_j) < 0, which classes a point lying on a face of a
    convex particle as inside once it is off X_j by more than about sqrt(2 R gap).
    """
    if not one_ring:
        return (pnormals[j, 0] * (px - pverts[j, 0]) + pnormals[j, 1] * (py - pverts[j, 1])
                + pnormals[j, 2] * (pz - pverts[j, 2])) < 0.0
    best = np.inf
    side = 0.0
    for k in range(pvf_ptr[j], pvf_ptr[j + 1]):
        f = pvf_idx[k]
        qx, qy, qz, feat, r2 = triangle_test(px, py, pz, ptri, f)
        if r2 < best:
            best = r2
            side = pfeat[f, feat, 0] * (px - qx) + pfeat[f, feat, 1] * (py - qy) + pfeat[f, feat, 2] * (pz - qz)
    return side < 0.0


@jit
def _vertex_to_vertex(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, c, R, sphere_centre,
                      sphere_radius, pverts, pnormals,
                      mode, ptri, pfeat, pvf_ptr, pvf_idx, origin, h, shape, start, items, tri, tri_centre, tri_radius,
                      normals, planes, near_origin, near_h, near_shape, near_start, near_items, near_side, w_origin,
                      w_h, w_shape, w_start, w_items, wall_area, U, rho, r_s, r_c, umb_k,
                      umb_chi0, area_p, forces, dist, closest):
    """Mutual-nearest vertex bonds (paper's Appendix), re-identified at every call, read by
    ``mode`` (BOND_*): at their length d = |x - X_j| (BOND_SURFACE_WALL, BOND_UNSIGNED), or
    signed by _bond_inside (BOND_ONE_RING, BOND_VERTEX_NORMAL). BOND_SURFACE_WALL adds the wall
    E_wall = wall_area U sum_i phi(-s_i / rho) (_wall) over the vertices at a signed distance
    s_i < 0 from the particle surface (the mesh query tri ... w_items, as vertex_to_surface's),
    outside E_adh's wrapping fraction and the umbrella. Returns (E_adh of the bonds, E_umb,
    contacts, F_p, tau, E_wall), F_p and tau with the wall's reactions.

    Candidates are the vesicle vertices whose nearest particle vertex is within
    D = max(r_c, the longest bond of a vertex inside) (signed; D = r_c unsigned); every bond
    with d < r_c is then the same as over all vertices (see docs/adhesion.md).
    """
    nv = x.shape[0]
    signed = mode == BOND_ONE_RING or mode == BOND_VERTEX_NORMAL
    one_ring = mode == BOND_ONE_RING
    lab_centre = _to_lab(sphere_centre, c, R)
    near = np.empty(nv, dtype=np.int64)
    n_near = _cull(x, lab_centre, sphere_radius + r_c, dist, closest, near)
    body = _to_body(x, near, n_near, c, R)
    nearest = np.empty(n_near, dtype=np.int64)   # nearest particle vertex
    bond = np.empty(n_near)                      # its distance
    # the side of a candidate is needed for the reach only if its bond is longer than r_c, and
    # for the sign of the bonds formed: it is judged then (1 inside, 0 outside, -1 not yet)
    inside = np.full(n_near, -1, dtype=np.int8)
    reach = r_c
    for m in range(n_near):
        r, j = nearest_point(body[m, 0], body[m, 1], body[m, 2], r_c, pverts, origin, h, shape, start, items)
        if j < 0 and not signed:  # unsigned: a bond longer than r_c adds nothing
            nearest[m], bond[m] = -1, np.inf
            continue
        if j < 0:  # nothing within r_c: only a vertex inside can still matter
            if ((body[m, 0] - sphere_centre[0]) ** 2 + (body[m, 1] - sphere_centre[1]) ** 2
                    + (body[m, 2] - sphere_centre[2]) ** 2) > sphere_radius * sphere_radius:
                inside[m] = 0  # outside the bounding sphere, so outside the particle: no bond within reach
                nearest[m], bond[m] = -1, np.inf
                continue
            r, j = nearest_point(body[m, 0], body[m, 1], body[m, 2], np.inf, pverts, origin, h, shape, start,
                                 items)
            inside[m] = _bond_inside(body[m, 0], body[m, 1], body[m, 2], j, pverts, pnormals, one_ring, ptri,
                                     pfeat, pvf_ptr, pvf_idx)
            if inside[m] == 1:
                reach = max(reach, r)
        nearest[m], bond[m] = j, r
    if reach > r_c:  # a vertex deeper inside than r_c: widen the candidates to its bond length
        near = np.empty(nv, dtype=np.int64)
        n_near = _cull(x, lab_centre, sphere_radius + reach, dist, closest, near)
        body = _to_body(x, near, n_near, c, R)
        nearest = np.empty(n_near, dtype=np.int64)
        bond = np.empty(n_near)
        inside = np.full(n_near, -1, dtype=np.int8)
        for m in range(n_near):
            r, j = nearest_point(body[m, 0], body[m, 1], body[m, 2], np.inf, pverts, origin, h, shape, start,
                                 items)
            nearest[m], bond[m] = j, r
    # reverse nearest (particle vertex -> candidate), among the candidates with bond <= reach,
    # kept in increasing vesicle index so that ties go to the smaller index as in argmin
    members = np.empty(n_near, dtype=np.int64)
    n_s = 0
    for m in range(n_near):
        if bond[m] <= reach:
            members[n_s] = m
            n_s += 1
    pts = np.empty((n_s, 3))
    for n in range(n_s):
        pts[n, 0], pts[n, 1], pts[n, 2] = body[members[n], 0], body[members[n], 1], body[members[n], 2]
    s_start = np.zeros(start.shape[0], dtype=np.int64)
    s_items = np.empty(count_box_cells(pts, pts, origin, h, shape, s_start), dtype=np.int64)
    fill_box_cells(pts, pts, origin, h, shape, s_start, s_items)
    reverse = np.full(pverts.shape[0], -2, dtype=np.int64)  # -2: not computed yet
    d_near = np.full(n_near, np.inf)
    q_body = np.empty((n_near, 3))
    n_body = np.empty((n_near, 3))
    for n in range(n_s):
        m = members[n]
        j = nearest[m]
        if reverse[j] == -2:
            reverse[j] = members[nearest_point(pverts[j, 0], pverts[j, 1], pverts[j, 2], np.inf, pts, origin, h,
                                               shape, s_start, s_items)[1]]
        if reverse[j] == m:  # a bond: d = |x - X_j|, signed: -|x - X_j| inside
            if signed and inside[m] < 0:
                inside[m] = _bond_inside(body[m, 0], body[m, 1], body[m, 2], j, pverts, pnormals, one_ring, ptri,
                                         pfeat, pvf_ptr, pvf_idx)
            d_near[m] = -bond[m] if inside[m] == 1 else bond[m]
            q_body[m, 0], q_body[m, 1], q_body[m, 2] = pverts[j, 0], pverts[j, 1], pverts[j, 2]
            n_body[m, 0], n_body[m, 1], n_body[m, 2] = pnormals[j, 0], pnormals[j, 1], pnormals[j, 2]
    energy, energy_umb, n_contact, force_p, torque = _finish(
        x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, near, n_near, d_near, body, q_body, n_body, c,
        R, U, rho, r_s, r_c, umb_k, umb_chi0, area_p, forces, dist, closest)
    energy_wall = 0.0
    if mode == BOND_SURFACE_WALL:
        # the surface's signed distance s of every near vertex (exact inside, however deep)
        s_near = np.empty(n_near)
        c_body = np.empty((n_near, 3))
        face = np.empty(n_near, dtype=np.int64)
        feat = np.empty(n_near, dtype=np.int64)
        cutoff_signed_distances(body, tri, tri_centre, tri_radius, normals, planes, near_origin, near_h, near_shape,
                                near_start, near_items, near_side, w_origin, w_h, w_shape, w_start, w_items, r_c,
                                s_near, c_body, face, feat)
        # E_wall = wall_area U phi(-s / rho): dE/ds = -wall_area U phi' / rho, so the force is
        # f = -(dE/ds) grad s with grad s = R (x_b - C) / s, the reaction -f at C; as
        # _apply_distance_forces takes them: slope = -dE/ds / s per unit of R (x_b - C)
        walled = np.empty(n_near, dtype=np.int64)
        direction = np.empty((n_near, 3))
        slope = np.empty(nv)
        reaction = np.empty((nv, 3))
        n_in = 0
        for m in range(n_near):
            sd = s_near[m]
            if not sd < 0.0:
                continue
            phi, dphi = _wall(-sd / rho)
            energy_wall += wall_area * U * phi
            i = near[m]
            slope[i] = -wall_area * U * dphi / (rho * sd)
            bx, by, bz = body[m, 0] - c_body[m, 0], body[m, 1] - c_body[m, 1], body[m, 2] - c_body[m, 2]
            for k in range(3):
                direction[n_in, k] = R[k, 0] * bx + R[k, 1] * by + R[k, 2] * bz
                reaction[i, k] = c[k] + R[k, 0] * c_body[m, 0] + R[k, 1] * c_body[m, 1] + R[k, 2] * c_body[m, 2]
            walled[n_in] = i
            n_in += 1
        wall_p, wall_torque = _apply_distance_forces(walled, direction, n_in, slope, reaction, c, forces)
        for k in range(3):
            force_p[k] += wall_p[k]
            torque[k] += wall_torque[k]
    return energy, energy_umb, n_contact, force_p, torque, energy_wall


@jit
def _analytic_sphere(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, c, radius, U, rho, r_s, r_c,
                     umb_k, umb_chi0, area_p,
                     forces, dist, closest):
    """d = |x - c| - R for the ideal sphere; the reactions act on the sphere, along x - c, so
    they pass through c (no torque)."""
    nv = x.shape[0]
    R = np.eye(3)  # the orientation does not matter: work in the lab axes centred at c
    near = np.empty(nv, dtype=np.int64)
    n_near = _cull(x, c, radius + r_c, dist, closest, near)
    body = _to_body(x, near, n_near, c, R)
    d_near = np.empty(n_near)
    q_body = np.zeros((n_near, 3))
    n_body = np.zeros((n_near, 3))
    for m in range(n_near):
        r = math.sqrt(body[m, 0] ** 2 + body[m, 1] ** 2 + body[m, 2] ** 2)
        d_near[m] = r - radius
        if r > 0.0:  # at the centre itself q = x, so grad d = (x - q)/d = 0 there
            for k in range(3):
                n_body[m, k] = body[m, k] / r
                q_body[m, k] = radius * n_body[m, k]
    return _finish(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, near, n_near, d_near, body, q_body,
                   n_body, c, R, U, rho,
                   r_s, r_c, umb_k, umb_chi0, area_p, forces, dist, closest)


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
        is pushed out by the smooth wall wall_area U phi(-s / rho) (see _wall), part of E_adh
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
        return self._energy_forces(x, faces, vf_ptr, vf_idx, nb_ptr, nb_idx, c, q, forces_out, dist, closest)

    def _energy_forces(self, x, faces, vf_ptr, vf_idx, nb_ptr, nb_idx, c, q, forces_out, dist,
                       closest) -> AdhesionResult:
        """``energy_forces`` on arguments already checked (the Simulation's own arrays, every
        step): the kernels only. (nb_ptr, nb_idx): the one-ring CSR of every vertex
        (Topology.vn_ptr, vn_idx) for the edge-midpoint quadrature, else empty."""
        mesh = (x, faces, vf_ptr, vf_idx, self._voronoi, self._fixed_area, nb_ptr, nb_idx)
        args = (self.U, self.rho, self.r_switch, self.cutoff, self.umbrella_k, self.umbrella_chi0,
                self.particle_area, forces_out, dist, closest)
        if self.scheme == "vertex_to_surface":
            out = _vertex_to_surface(*mesh, c, quat_to_matrix(q), self.sphere_centre, self.sphere_radius,
                                     *self.surface.kernel_args(), *args)
        elif self.scheme == "vertex_to_vertex":
            g = self.vertex_grid
            energy, energy_umb, n_contact, force_p, torque, energy_wall = _vertex_to_vertex(
                *mesh, c, quat_to_matrix(q), self.sphere_centre, self.sphere_radius, self.body_vertices,
                self.vertex_normals, BOND_SIGNS.index(self.bond_sign), *self._one_ring, g.origin, g.cell_size,
                g.shape, g.start, g.items, *self._wall_query, self.wall_area, *args)
            return AdhesionResult(energy + energy_wall, energy_umb, energy / (-self.U * self.particle_area),
                                  int(n_contact), force_p, torque, energy_wall)
        else:
            out = _analytic_sphere(*mesh, c, self.radius, *args)
        energy, energy_umb, n_contact, force_p, torque = out
        return AdhesionResult(energy, energy_umb, energy / (-self.U * self.particle_area), int(n_contact),
                              force_p, torque)
