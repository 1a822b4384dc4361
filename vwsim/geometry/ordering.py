"""Memory order of a membrane mesh: vertices along a Morton curve, faces after them.

The membrane kernel (vwsim.physics.membrane_kernel) passes over faces, then edges, then
faces again, gathering and scattering vertex data, and cuts each pass into two halves for
two cores. With vertices numbered along a space-filling curve, faces sorted by their
vertices and edges (Topology sorts them by vertex) following, neighbours on the surface
are neighbours in memory: each pass streams through nearby cache lines, and the two halves
of every pass cover the same half of the surface, so one core reads what it wrote itself.
Measured at 10,242 vertices (docs/performance_notes.md): the membrane kernel 1.96 -> 1.82 ms
on one thread and 1.66 -> 1.05 ms on two. Only the numbering changes; a renumbered mesh is
the same surface and gives the same energy to round-off.
"""
import numpy as np

_BITS = 10  # per axis: 1024^3 cells, far finer than any mesh's vertex spacing


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between each of the low 10 bits of v (uint64)."""
    v = v & np.uint64(0x3FF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x30000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x300F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x9249249)
    return v


def morton_codes(points: np.ndarray) -> np.ndarray:
    """Z-order codes of (N, 3) points on a 2^10 grid over their bounding cube, uint64 (N,)."""
    p = np.asarray(points, dtype=np.float64)
    lo = p.min(axis=0)
    span = float(np.ptp(p, axis=0).max()) or 1.0
    q = np.clip(((p - lo) / span * ((1 << _BITS) - 1)).astype(np.int64), 0, (1 << _BITS) - 1).astype(np.uint64)
    return _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << np.uint64(1)) | (_spread_bits(q[:, 2]) << np.uint64(2))


def locality_order(vertices: np.ndarray, faces: np.ndarray):
    """Renumber a mesh for memory locality; returns (vertices, faces, order).

    New vertex k is old vertex order[k] (Morton order of the positions, ties by index);
    faces keep their corners' cyclic order (so their orientation) and are sorted by their
    smallest, then largest new vertex index. Deterministic: the same mesh gives the same
    numbering.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    order = np.argsort(morton_codes(V), kind="stable")
    new_index = np.empty_like(order)
    new_index[order] = np.arange(len(order))
    F2 = new_index[F]
    F2 = F2[np.lexsort((F2.max(axis=1), F2.min(axis=1)))]
    return np.ascontiguousarray(V[order]), np.ascontiguousarray(F2), order
