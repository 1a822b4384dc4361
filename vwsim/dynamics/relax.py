"""Relax a vesicle to its equilibrium shape at the case's target area and reduced volume.

Minimises the membrane energy of the case (vwsim.physics.membrane: bending, area and
volume penalties, local area, tethers) with FIRE (Bitzek et al. 2006), with Delaunay edge
flips every ``flip_every`` iterations, until the largest vertex force falls below
``force_tol``, the energy stalls (relative change below 1e-9 over 1,000 iterations: flips
keep a few vertices from settling exactly) or ``max_iterations`` is reached. The result is cached on disk by a hash of
the starting mesh and every parameter the energy depends on, so a sweep relaxes each
distinct vesicle once.

Rest volume. The volume penalty E_v = kappa_v (V - V_t)^2 / V is soft: at the paper's
kappa_v = 2 the bending pressure of a discocyte holds V a few percent above V_t (a
642-vertex biconcave vesicle rests at v = 0.676 for V_t at v = 0.65). vwsim reads
``reduced_volume`` as the vesicle's rest state, as the paper does ("reduced volume
constrained at 0.65"): the relaxer calibrates the penalty's target V_t, by a few outer
iterations V_t <- V_t (V_wanted / V_rest), until the relaxed shape has the requested
reduced volume to 1e-3 relative, and the run then uses that V_t.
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
    volume_target: float


def relax_vesicle(case, V, F, *, force_tol: float = 1e-5, max_iterations: int = 20000,
                  dt_max: float = 0.05, flip_every: int = 50, volume_tol: float = 1e-3,
                  max_volume_rounds: int = 8) -> RelaxResult:
    """FIRE minimisation of the case's membrane energy from the mesh (V, F), with the
    volume penalty's rest target calibrated so the result has the case's reduced volume."""
    x = np.ascontiguousarray(V, dtype=np.float64).copy()
    topology = build_topology(F, len(x), source="vesicle")
    mem = case.membrane
    ref = uniform_reference_areas(case.vesicle.area, len(x))
    l_ref = mean_edge_length(x, topology.edges)
    model = membrane_model_for_case(case, topology, ref, (mem.tether_min * l_ref, mem.tether_max * l_ref))
    wanted = case.vesicle.volume_target
    total_iterations = 0
    for _ in range(max_volume_rounds if case.vesicle.kappa_v > 0 else 1):
        x, topology, it, fmax, energy, volume = _fire(model, x, topology, force_tol, max_iterations, dt_max,
                                                      flip_every)
        total_iterations += it
        if case.vesicle.kappa_v == 0 or abs(volume / wanted - 1) < volume_tol:
            break
        model.volume_target *= wanted / volume
    return RelaxResult(x, topology.faces.copy(), total_iterations, fmax, energy, fmax <= force_tol,
                       model.volume_target)


def _fire(model, x, topology, force_tol, max_iterations, dt_max, flip_every):
    """FIRE (Bitzek et al. 2006) with unit masses; returns (x, topology, iterations, max force, E, V)."""
    forces = np.zeros_like(x)
    v = np.zeros_like(x)
    n_min, f_inc, f_dec, alpha0, f_alpha = 5, 1.1, 0.5, 0.1, 0.99
    dt, alpha, since_negative = 0.1 * dt_max, alpha0, 0
    e = model.add_forces(x, topology, forces)
    it = 0
    fmax = float(np.sqrt((forces**2).sum(axis=1).max()))
    window_energy = e.total
    while it < max_iterations and fmax > force_tol:
        it += 1
        if it % 1000 == 0:
            # flips keep a few vertices from settling exactly: stop once the energy has stalled
            if abs(window_energy - e.total) < 1e-9 * max(1.0, abs(e.total)):
                break
            window_energy = e.total
        # mix the velocity towards the force direction while the power is positive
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
        e = model.add_forces(x, topology, forces)
        v += 0.5 * dt * forces
        fmax = float(np.sqrt((forces**2).sum(axis=1).max()))
        if not math.isfinite(e.total):
            break
    return x, topology, it, fmax, e.total, e.total_volume


def relax_vesicle_cached(case, V, F) -> tuple[np.ndarray, np.ndarray, float]:
    """relax_vesicle through the mesh cache (vwsim.cache)."""
    from vwsim import __version__
    from vwsim.cache import cached_arrays

    ves, mem = case.vesicle, case.membrane
    digest = hashlib.sha256(np.ascontiguousarray(V).tobytes() + np.ascontiguousarray(F).tobytes()).hexdigest()
    payload = {"v": __version__, "format": 2, "mesh": digest, "area": ves.area, "reduced_volume": ves.reduced_volume,
               "kappa_b": ves.kappa_b, "kappa_a": ves.kappa_a, "kappa_v": ves.kappa_v, "H0": ves.H0,
               "membrane": [mem.k_local_area, mem.k_tether, mem.tether_min, mem.tether_max]}

    def build():
        res = relax_vesicle(case, V, F)
        return {"vertices": res.vertices, "faces": res.faces, "volume_target": np.array(res.volume_target)}

    m = cached_arrays("relaxed", payload, build)
    return m["vertices"], m["faces"], float(m["volume_target"])
