"""Uniform cell grids of axis-aligned boxes: the one binning every spatial search uses.

A grid has an origin, a cubic cell of edge h and a shape (nx, ny, nz); cell (i, j, k) has
the flat index (i ny + j) nz + k. A point's cell along one axis is floor((x - origin) / h),
clamped to [0, n - 1], so points and boxes beyond the grid's box fall into its border cells.
A box [lo, hi] is listed in every cell it overlaps; the lists are stored as CSR arrays
(``start`` (cells + 1,), ``items``), each cell's boxes in box order.

Users: the particle's signed-distance query (:mod:`vwsim.geometry.closest_point`: a grid of
triangle boxes and one of candidate lists), the particle-vertex grid of the adhesion schemes,
and :class:`FaceGrid`, the grid of a mesh's triangles that the mesh checks (self-intersections)
and the particle placement (mesh-mesh distances) query.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vwsim._numba import jit


@dataclass(frozen=True)
class CellGrid:
    """Cells of size ``cell_size`` from ``origin``, ``shape`` = (nx, ny, nz); cell (i, j, k) has
    flat index (i ny + j) nz + k and lists ``items[start[cell]:start[cell + 1]]``."""

    origin: np.ndarray
    cell_size: float
    shape: np.ndarray
    start: np.ndarray
    items: np.ndarray


def grid_geometry(lo, hi, cell_size, max_cells=1 << 18):
    """Origin, cell size and shape of a grid covering the box [lo, hi]; the cell size grows
    beyond ``cell_size`` if more than ``max_cells`` cells would be needed."""
    lo = np.asarray(lo, dtype=np.float64)
    extent = np.maximum(np.asarray(hi, dtype=np.float64) - lo, 1e-12)
    h = float(cell_size)
    while True:
        shape = np.maximum(np.ceil(extent / h).astype(np.int64), 1)
        if np.prod(shape) <= max_cells:
            return lo.copy(), h, shape
        h *= 1.25


@jit
def cell_index(x, origin, h, n):
    """Index of the cell slab containing coordinate x, clamped to [0, n - 1]."""
    i = int(math.floor((x - origin) / h)) if abs(x - origin) < 1e15 * h else (n if x > origin else -1)
    return min(max(i, 0), n - 1)


@jit
def box_cells(lo, hi, b, origin, h, shape):
    """Index ranges (i0, i1, j0, j1, k0, k1), inclusive, of the cells box b overlaps."""
    return (cell_index(lo[b, 0], origin[0], h, shape[0]), cell_index(hi[b, 0], origin[0], h, shape[0]),
            cell_index(lo[b, 1], origin[1], h, shape[1]), cell_index(hi[b, 1], origin[1], h, shape[1]),
            cell_index(lo[b, 2], origin[2], h, shape[2]), cell_index(hi[b, 2], origin[2], h, shape[2]))


@jit
def cell_range(lo, hi, origin, h, shape):
    """The cells the box [lo, hi] (two (3,) arrays) overlaps: arrays (i0, i1) of the first and
    last cell index along each axis, inclusive."""
    i0 = np.empty(3, np.int64)
    i1 = np.empty(3, np.int64)
    for k in range(3):
        i0[k] = cell_index(lo[k], origin[k], h, shape[k])
        i1[k] = cell_index(hi[k], origin[k], h, shape[k])
    return i0, i1


@jit
def count_box_cells(lo, hi, origin, h, shape, start):
    """start[cell + 1] = number of boxes overlapping the cell, then the running sum (start[0]
    must be 0); returns the total."""
    ny, nz = shape[1], shape[2]
    for b in range(lo.shape[0]):
        i0, i1, j0, j1, k0, k1 = box_cells(lo, hi, b, origin, h, shape)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    start[(i * ny + j) * nz + k + 1] += 1
    for cell in range(len(start) - 1):
        start[cell + 1] += start[cell]
    return start[-1]


@jit
def fill_box_cells(lo, hi, origin, h, shape, start, items):
    """items[start[cell]:start[cell + 1]] = the boxes overlapping the cell, in box order."""
    ny, nz = shape[1], shape[2]
    fill = start[:-1].copy()
    for b in range(lo.shape[0]):
        i0, i1, j0, j1, k0, k1 = box_cells(lo, hi, b, origin, h, shape)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    cell = (i * ny + j) * nz + k
                    items[fill[cell]] = b
                    fill[cell] += 1


def bin_boxes(lo, hi, origin, h, shape) -> CellGrid:
    """A :class:`CellGrid` listing, in each cell, the boxes [lo[b], hi[b]] (rows) overlapping it."""
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    shape = np.ascontiguousarray(shape, dtype=np.int64)
    start = np.zeros(int(np.prod(shape)) + 1, dtype=np.int64)
    items = np.empty(count_box_cells(lo, hi, origin, h, shape, start), dtype=np.int64)
    fill_box_cells(lo, hi, origin, h, shape, start, items)
    return CellGrid(origin, h, shape, start, items)


class FaceGrid:
    """The cell grid of a mesh's triangle bounding boxes (``lo``, ``hi`` (F, 3)).

    Each face is listed in every cell its bounding box overlaps, so a query box only has
    to visit the cells it overlaps. The cell edge is about twice the mean edge length,
    enlarged if needed to keep the number of cells near 4 x the number of faces. ``origin``,
    ``cell``, ``dims``, ``ptr``, ``idx`` are the grid's origin, cell size, shape, start and
    items (:class:`CellGrid`'s fields).
    """

    def __init__(self, V: np.ndarray, F: np.ndarray):
        tri = V[F]
        self.lo = np.ascontiguousarray(tri.min(axis=1))
        self.hi = np.ascontiguousarray(tri.max(axis=1))
        mean_edge = float(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1).mean())
        self.origin = self.lo.min(axis=0)
        extent = np.maximum(self.hi.max(axis=0) - self.origin, 1e-300)
        cell = max(2.0 * mean_edge, float(np.prod(extent) / (4 * len(F))) ** (1 / 3), 1e-300)
        self.cell = cell
        self.dims = np.floor(extent / cell).astype(np.int64) + 1
        grid = bin_boxes(self.lo, self.hi, self.origin, self.cell, self.dims)
        self.ptr, self.idx = grid.start, grid.items
