"""Relax a vesicle to its equilibrium shape at the case's target area and reduced volume.

Minimises the membrane energy of the case (vwsim.physics.membrane: bending, area and
volume penalties, local area, tethers) with FIRE (Bitzek et al. 2006), with Delaunay edge
flips every ``flip_every`` iterations, until the largest vertex force falls below
``force_tol`` or ``max_iterations`` is reached. The result is cached on disk by a hash of
the starting mesh and every parameter the energy depends on, so a sweep relaxes each
distinct vesicle once.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from vwsim.geometry.flips import flip_topology
from vwsim.geometry.topology import build_topology
from vwsim.physics.local_area import uniform_reference_areas
from vwsim.physics.membrane import membrane_model_for_case
from vwsim.physics.tethers import mean_edge_length


@dataclass
class RelaxResult:
    vertices: np.ndarray
    faces: np.ndarray
    iterations: int
    max_force: float
    energy: float
    converged: bool


def relax_vesicle(case, V, F, *, force_tol: float = 1e-6, max_iterations: int = 60000,
                  dt_max: float = 0.05, flip_every: int = 50) -> RelaxResult:
    """FIRE minimisation of the case's membrane energy from the mesh (V, F)."""
    x = np.ascontiguousarray(V, dtype=np.float64).copy()
    topology = build_topology(F, len(x), source="vesicle")
    mem = case.membrane
    ref = uniform_reference_areas(case.vesicle.area, len(x))
    l_ref = math.sqrt(4.0 * case.vesicle.area / (math.sqrt(3.0) * 2 * len(x)))  # equilateral edge of A_t / F
    model = membrane_model_for_case(case, topology, ref, (mem.tether_min * l_ref, mem.tether_max * l_ref))
    forces = np.zeros_like(x)
    v = np.zeros_like(x)
    n_min, f_inc, f_dec, alpha0, f_alpha = 5, 1.1, 0.5, 0.1, 0.99
    dt, alpha, since_negative = 0.1 * dt_max, alpha0, 0
    energy = model.add_forces(x, topology, forces).total
    it = 0
    fmax = float(np.sqrt((forces**2).sum(axis=1).max()))
    while it < max_iterations and fmax > force_tol:
        it += 1
        # FIRE: mix the velocity towards the force direction, adapt the step
        power = float(np.sum(forces * v))
        if power > 0:
            vnorm = math.sqrt(float(np.sum(v * v)))
            fnorm = math.sqrt(float(np.sum(forces * forces)))
            v = (1 - alpha) * v + alpha * forces * (vnorm / max(fnorm, 1e-300))
            since_negative += 1
            if since_negative > n_min:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            v[:] = 0.0
            dt *= f_dec
            alpha = alpha0
            since_negative = 0
        v += 0.5 * dt * forces
        x += dt * v
        if flip_every and it % flip_every == 0:
            topology, _ = flip_topology(x, topology)
        forces[:] = 0.0
        energy = model.add_forces(x, topology, forces).total
        v += 0.5 * dt * forces
        fmax = float(np.sqrt((forces**2).sum(axis=1).max()))
        if not math.isfinite(energy):
            break
    return RelaxResult(x, topology.faces.copy(), it, fmax, energy, fmax <= force_tol)


def relax_vesicle_cached(case, V, F) -> tuple[np.ndarray, np.ndarray]:
    """relax_vesicle through the mesh cache of vwsim.geometry.build."""
    from vwsim import __version__
    from vwsim.geometry.build import _cached

    ves, mem = case.vesicle, case.membrane
    digest = hashlib.sha256(np.ascontiguousarray(V).tobytes() + np.ascontiguousarray(F).tobytes()).hexdigest()
    payload = {"v": __version__, "mesh": digest, "area": ves.area, "reduced_volume": ves.reduced_volume,
               "kappa_b": ves.kappa_b, "kappa_a": ves.kappa_a, "kappa_v": ves.kappa_v, "H0": ves.H0,
               "membrane": [mem.k_local_area, mem.k_tether, mem.tether_min, mem.tether_max]}

    def build():
        res = relax_vesicle(case, V, F)
        return res.vertices, res.faces

    return _cached("relaxed", payload, build)
