"""Mass properties of a uniform solid bounded by a closed, outward-oriented triangle mesh.

Exact for the polyhedron (no sampling): the solid is the signed sum of the tetrahedra
(o, a, b, c) joining a reference point o to each face. With A = [a-o, b-o, c-o] as columns
and d = det A (six times the signed volume), a tetrahedron contributes

    volume        d / 6
    first moment  d / 24 (a + b + c - 3 o)                     (integral of x - o)
    covariance    d / 120 (sum_i x_i x_i^T + (sum_i x_i)(sum_i x_i)^T),  x_i = corners - o
                                                               (integral of (x-o)(x-o)^T)

(Tonon 2004; Eberly, "Polyhedral mass properties"). With density rho = m / V, the
covariance about the centre of mass c is C_c = C - V (c-o)(c-o)^T and the inertia tensor
I = rho (tr(C_c) 1 - C_c). The reference point o is the vertex mean, which keeps the sums
free of cancellation for meshes far from the origin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vwsim.errors import MeshError


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a uniform solid (lengths and masses in simulation units).

    inertia_tensor is about the centre of mass in the mesh's frame; principal_moments are
    its eigenvalues in ascending order and principal_axes the matching unit eigenvectors
    as columns, a right-handed frame (det = +1) with each axis's largest component
    positive (then the last column flipped if needed for det = +1).
    r_eff = sqrt(area / 4 pi) is the paper's effective radius (Sec. 2.3).
    """

    mass: float
    volume: float
    area: float
    r_eff: float
    center_of_mass: np.ndarray
    inertia_tensor: np.ndarray
    principal_moments: np.ndarray
    principal_axes: np.ndarray


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def mass_properties(V: np.ndarray, F: np.ndarray, mass: float) -> MassProperties:
    """Volume, area, centre of mass and inertia of the uniform solid of total ``mass``
    bounded by (V, F). Raises ValueError for mass <= 0 and MeshError if the enclosed
    volume is not positive (open or inward-oriented mesh)."""
    if not (math.isfinite(mass) and mass > 0):
        raise ValueError(f"mass must be positive, got {mass}")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    o = V.mean(axis=0)
    a, b, c = V[F[:, 0]] - o, V[F[:, 1]] - o, V[F[:, 2]] - o
    d = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = float(d.sum() / 6.0)
    if not volume > 0:
        raise MeshError("mass properties", f"enclosed volume {volume:.6g} is not positive "
                                           "(the mesh must be closed with outward normals)")
    s = a + b + c
    first = (d[:, None] * s).sum(axis=0) / 24.0
    com = first / volume
    corners = np.einsum("fi,fj->ij", d[:, None] * a, a) + np.einsum("fi,fj->ij", d[:, None] * b, b) \
        + np.einsum("fi,fj->ij", d[:, None] * c, c) + np.einsum("fi,fj->ij", d[:, None] * s, s)
    C = corners / 120.0 - volume * np.outer(com, com)
    rho = mass / volume
    inertia = rho * (np.trace(C) * np.eye(3) - C)
    inertia = 0.5 * (inertia + inertia.T)
    moments, axes = np.linalg.eigh(inertia)
    biggest = np.argmax(np.abs(axes), axis=0)
    axes = axes * np.sign(axes[biggest, np.arange(3)])
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    area = float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())
    return MassProperties(
        mass=float(mass),
        volume=volume,
        area=area,
        r_eff=math.sqrt(area / (4.0 * math.pi)),
        center_of_mass=_frozen(com + o),
        inertia_tensor=_frozen(inertia),
        principal_moments=_frozen(moments),
        principal_axes=_frozen(axes),
    )
