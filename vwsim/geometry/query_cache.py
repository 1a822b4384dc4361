"""The particle's closest-point query (vwsim.geometry.closest_point), cached on disk."""
from __future__ import annotations

import hashlib

import numpy as np

from vwsim import __version__
from vwsim.cache import cached_arrays

QUERY_FORMAT = 1  # bump when TriangleMeshQuery's arrays change meaning


def cached_mesh_query(vertices: np.ndarray, faces: np.ndarray, cutoff: float, cell_size: float | None = None):
    """vwsim.geometry.closest_point.build_mesh_query, cached on disk like the meshes.

    The near lists of a 702-vertex particle take ~5 s to build at the default cutoff (more at
    a larger one), in every process that starts a run; the cache makes a sweep pay it once
    per particle mesh and cutoff. The key is the mesh's exact bytes, the cutoff, the cell
    size, the format and the vwsim version.
    """
    from vwsim.geometry.cell_grid import CellGrid
    from vwsim.geometry.closest_point import TriangleMeshQuery, build_mesh_query

    V = np.ascontiguousarray(vertices, dtype=np.float64)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    payload = {"format": QUERY_FORMAT, "version": __version__, "cutoff": repr(float(cutoff)),
               "cell_size": None if cell_size is None else repr(float(cell_size)),
               "mesh": hashlib.sha256(V.tobytes() + F.tobytes() + repr((V.shape, F.shape)).encode()).hexdigest()}

    def build():
        q = build_mesh_query(V, F, cutoff, cell_size)
        arrays = {name: getattr(q, name) for name in ("tri", "tri_centre", "tri_radius", "normals", "planes",
                                                      "near_side", "sphere_centre")}
        for name in ("near", "grid"):
            g = getattr(q, name)
            arrays.update({f"{name}_origin": g.origin, f"{name}_cell_size": np.float64(g.cell_size),
                           f"{name}_shape": g.shape, f"{name}_start": g.start, f"{name}_items": g.items})
        arrays.update(cutoff=np.float64(q.cutoff), sphere_radius=np.float64(q.sphere_radius),
                      area=np.float64(q.area))
        return arrays

    a = cached_arrays("query", payload, build)
    grids = {name: CellGrid(a[f"{name}_origin"], float(a[f"{name}_cell_size"]), a[f"{name}_shape"],
                            a[f"{name}_start"], a[f"{name}_items"]) for name in ("near", "grid")}
    return TriangleMeshQuery(a["tri"], a["tri_centre"], a["tri_radius"], a["normals"], a["planes"], grids["near"],
                             a["near_side"], grids["grid"], float(a["cutoff"]), a["sphere_centre"],
                             float(a["sphere_radius"]), float(a["area"]))


