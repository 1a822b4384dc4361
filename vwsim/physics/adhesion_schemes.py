"""The adhesion scheme kernels: vertex_to_surface, vertex_to_vertex and analytic_sphere passes.

Each pass computes E_adh, the exact forces on the vesicle vertices and the force and torque on
the particle in one call (formulas: vwsim.physics.adhesion's module docstring). Private njit
kernels that take arrays; vwsim.physics.adhesion.AdhesionModel validates and calls them.
"""
from __future__ import annotations

import math

import numpy as np

from vwsim._numba import jit
from vwsim.geometry.cell_grid import count_box_cells, fill_box_cells
from vwsim.geometry.closest_point import cutoff_signed_distances, nearest_point, triangle_test
from vwsim.config import BOND_SIGNS
from vwsim.physics.adhesion_potential import morse_of_exp, smooth_switch, surface_wall, switched_morse
from vwsim.physics.local_area import add_weighted_area_forces, vertex_area_kernel


# --- pipeline shared by the schemes ------------------------------------------------------------
#
# Each scheme kernel (1) culls the vesicle vertices that cannot be within r_c of the particle
# (cheaply, in the lab frame), (2) finds, for the others, the signed distance d, the body-frame
# point q the reaction acts at and a unit normal (the gradient at d = 0), (3) hands these to
# _lab_contacts and _assemble. Loops call no helper that takes arrays: numba does not always
# inline, and an out-of-line call costs reference counting on each array argument.


@jit
def cull(x, centre, radius, dist, closest, near):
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
def to_lab(p, c, R):
    """c + R p for one body-frame point."""
    out = np.empty(3)
    for k in range(3):
        out[k] = c[k] + R[k, 0] * p[0] + R[k, 1] * p[1] + R[k, 2] * p[2]
    return out


@jit
def to_body(x, near, n_near, c, R):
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
        v, dv = morse_of_exp(h * h, U, rho)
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
            v, dv = morse_of_exp(hi * half_exp[j], U, rho)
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
        w[contacts[n]], dw[n] = switched_morse(dist[contacts[n]], U, rho, r_s, r_c)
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
def vertex_to_surface_pass(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, c, R, sphere_centre,
                       sphere_radius, tri, tri_centre,
                       tri_radius, normals, planes, near_origin, near_h, near_shape, near_start, near_items,
                       near_side, origin, h, shape, start, items, U, rho, r_s, r_c, umb_k, umb_chi0, area_p, forces,
                       dist, closest):
    """Signed closest-point distances to the particle mesh (queried in the body frame)."""
    nv = x.shape[0]
    lab_centre = to_lab(sphere_centre, c, R)
    near = np.empty(nv, dtype=np.int64)
    n_near = cull(x, lab_centre, sphere_radius + r_c, dist, closest, near)
    body = to_body(x, near, n_near, c, R)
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
def vertex_to_vertex_pass(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, c, R, sphere_centre,
                      sphere_radius, pverts, pnormals,
                      mode, ptri, pfeat, pvf_ptr, pvf_idx, origin, h, shape, start, items, tri, tri_centre, tri_radius,
                      normals, planes, near_origin, near_h, near_shape, near_start, near_items, near_side, w_origin,
                      w_h, w_shape, w_start, w_items, wall_area, U, rho, r_s, r_c, umb_k,
                      umb_chi0, area_p, forces, dist, closest):
    """Mutual-nearest vertex bonds (paper's Appendix), re-identified at every call, read by
    ``mode`` (BOND_*): at their length d = |x - X_j| (BOND_SURFACE_WALL, BOND_UNSIGNED), or
    signed by _bond_inside (BOND_ONE_RING, BOND_VERTEX_NORMAL). BOND_SURFACE_WALL adds the wall
    E_wall = wall_area U sum_i phi(-s_i / rho) (surface_wall) over the vertices at a signed distance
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
    lab_centre = to_lab(sphere_centre, c, R)
    near = np.empty(nv, dtype=np.int64)
    n_near = cull(x, lab_centre, sphere_radius + r_c, dist, closest, near)
    body = to_body(x, near, n_near, c, R)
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
        n_near = cull(x, lab_centre, sphere_radius + reach, dist, closest, near)
        body = to_body(x, near, n_near, c, R)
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
            phi, dphi = surface_wall(-sd / rho)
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
def analytic_sphere_pass(x, faces, vf_ptr, vf_idx, voronoi, fixed_area, nb_ptr, nb_idx, c, radius, U, rho, r_s, r_c,
                     umb_k, umb_chi0, area_p,
                     forces, dist, closest):
    """d = |x - c| - R for the ideal sphere; the reactions act on the sphere, along x - c, so
    they pass through c (no torque)."""
    nv = x.shape[0]
    R = np.eye(3)  # the orientation does not matter: work in the lab axes centred at c
    near = np.empty(nv, dtype=np.int64)
    n_near = cull(x, c, radius + r_c, dist, closest, near)
    body = to_body(x, near, n_near, c, R)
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


