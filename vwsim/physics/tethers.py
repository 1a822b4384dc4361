"""Tethers: a flat-bottomed edge-length potential that keeps triangles from degenerating.

Energy per edge of length l (units: energy; k in energy / length^2)::

    V(l) = k (l - l_max)^2    for l > l_max
         = 0                  for l_min <= l <= l_max
         = k (l_min - l)^2    for l < l_min

    E_tether = sum over edges V(l_e)

V is C1 (V and V' are continuous, V' = 0 at both walls), so velocity Verlet conserves
energy across a wall crossing to O(dt^2) like anywhere else; V'' jumps from 0 to 2k
there. The walls are harmonic rather than Noguchi's singular exp(.)/(l - l_c) form so the
stiffness is bounded by 2k per edge: a unit-mass vertex pair has omega^2 = 4k, and
k = 50 gives omega dt = 0.014 at dt = 0.001, far inside Verlet's limit of 2.

Inside [l_min, l_max] the tethers exert no force, so at small deformation they change
neither the shape nor the mechanics; they act only as guard rails between edge-flip
sweeps. The walls are set from the reference mesh's mean edge length l_ref
(:func:`tether_bounds`): l_min = 0.6 l_ref, l_max = 1.4 l_ref by default. A trimesh
icosphere spans 0.92 to 1.09 l_ref, so it starts with zero tether energy.

Force on the endpoints i, j of an edge: F_i = -V'(l) (x_i - x_j) / l, F_j = -F_i (central,
so net force and net torque vanish edge by edge).
"""
import numpy as np

from vwsim._numba import jit

DEFAULT_K_TETHER = 50.0
"""Default wall stiffness k (energy / length^2)."""

DEFAULT_L_MIN_FACTOR = 0.6
"""Default l_min / l_ref."""

DEFAULT_L_MAX_FACTOR = 1.4
"""Default l_max / l_ref."""


@jit
def tether_stretch(length, l_min, l_max):
    """How far ``length`` lies outside [l_min, l_max]: l - l_max above, l - l_min below, else
    0; V = k stretch^2 and V'(l) = 2 k stretch."""
    if length > l_max:
        return length - l_max
    if length < l_min:
        return length - l_min
    return 0.0


@jit
def tether_potential(length, k, l_min, l_max):
    """One edge's V(l) = k stretch^2 [energy] and V'(l) = 2 k stretch [energy / length]."""
    stretch = tether_stretch(length, l_min, l_max)
    return k * stretch * stretch, 2.0 * k * stretch


@jit
def tether_kernel(vertices, edges, k, l_min, l_max, forces):
    """Add -grad E_tether into ``forces`` (N, 3) and return E_tether (see module docstring).

    vertices float64 (N, 3); edges int64 (E, 2). Zero-length edges get no force (the
    direction is undefined) but their energy k l_min^2 is counted.
    """
    energy = 0.0
    for e in range(edges.shape[0]):
        i, j = edges[e, 0], edges[e, 1]
        dx = vertices[i, 0] - vertices[j, 0]
        dy = vertices[i, 1] - vertices[j, 1]
        dz = vertices[i, 2] - vertices[j, 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        v, dv = tether_potential(length, k, l_min, l_max)
        if dv == 0.0:
            continue
        energy += v
        if length == 0.0:
            continue
        scale = -dv / length
        forces[i, 0] += scale * dx
        forces[i, 1] += scale * dy
        forces[i, 2] += scale * dz
        forces[j, 0] -= scale * dx
        forces[j, 1] -= scale * dy
        forces[j, 2] -= scale * dz
    return energy


def mean_edge_length(vertices: np.ndarray, edges: np.ndarray) -> float:
    """Mean length of the listed edges (each (i, j) listed once)."""
    v = np.asarray(vertices, dtype=np.float64)
    e = np.asarray(edges, dtype=np.int64)
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())


def tether_bounds(reference_vertices: np.ndarray, edges: np.ndarray,
                  low: float = DEFAULT_L_MIN_FACTOR, high: float = DEFAULT_L_MAX_FACTOR):
    """(l_min, l_max) = (low, high) times the reference mesh's mean edge length."""
    if not 0.0 <= low < 1.0 < high:
        raise ValueError(f"need 0 <= low < 1 < high, got low={low}, high={high}")
    l_ref = mean_edge_length(reference_vertices, edges)
    return low * l_ref, high * l_ref


def tether_energy_forces(vertices: np.ndarray, edges: np.ndarray, k: float, l_min: float,
                         l_max: float, forces: np.ndarray | None = None):
    """E_tether (flat-bottomed harmonic walls, see module docstring) and -grad E_tether.

    ``edges`` int (E, 2), each edge once (Topology.edges). The force is added into
    ``forces`` (float64 C-contiguous (N, 3)) when given, else into a new zero array.
    Returns (E_tether, forces).
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (N, 3), got {v.shape}")
    e = np.ascontiguousarray(edges, dtype=np.int64)
    if e.ndim != 2 or e.shape[1] != 2:
        raise ValueError(f"edges must have shape (E, 2), got {e.shape}")
    if e.size and (e.min() < 0 or e.max() >= len(v)):
        raise ValueError(f"edges index vertices outside [0, {len(v)})")
    if k < 0.0 or not 0.0 <= l_min <= l_max:
        raise ValueError(f"need k >= 0 and 0 <= l_min <= l_max, got {k}, {l_min}, {l_max}")
    if forces is None:
        forces = np.zeros_like(v)
    elif forces.shape != v.shape or forces.dtype != np.float64 or not forces.flags.c_contiguous:
        raise ValueError("forces must be a C-contiguous float64 array shaped like vertices")
    energy = tether_kernel(v, e, float(k), float(l_min), float(l_max), forces)
    return energy, forces
