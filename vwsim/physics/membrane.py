"""All membrane terms of a case in one object: bending, global area and volume, local area, tethers.

E_membrane = E_bend + E_a + E_v + E_loc + E_tether (formulas in vwsim.physics.bending,
.area, .volume, .local_area with the Voronoi vertex area, .tethers), evaluated together by
vwsim.physics.membrane_kernel. The simulation and the shape relaxer both use this, so
they integrate exactly the same energy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vwsim.geometry.topology import Topology
from vwsim.physics.membrane_kernel import MembraneScratch, membrane_kernel


@dataclass
class MembraneEnergies:
    bending: float
    area: float
    volume: float
    local_area: float
    tether: float
    total_area: float
    total_volume: float

    @property
    def total(self) -> float:
        return self.bending + self.area + self.volume + self.local_area + self.tether


class MembraneModel:
    """Membrane moduli, targets and work arrays; ``add_forces`` adds -grad E into a force array."""

    def __init__(self, topology: Topology, *, kappa_b, H0, kappa_a, area_target, kappa_v, volume_target,
                 k_local_area, reference_areas, k_tether, tether_min, tether_max):
        self.kappa_b, self.H0 = float(kappa_b), float(H0)
        self.kappa_a, self.area_target = float(kappa_a), float(area_target)
        self.kappa_v, self.volume_target = float(kappa_v), float(volume_target)
        self.k_local_area = float(k_local_area)
        self.reference_areas = np.ascontiguousarray(reference_areas, dtype=np.float64)
        self.k_tether, self.tether_min, self.tether_max = float(k_tether), float(tether_min), float(tether_max)
        # E = 3V - 6 and F = 2V - 4 are fixed by the vertex count: flips never resize these
        self.scratch = MembraneScratch.for_topology(topology)
        self._scratch_args = self.scratch.arrays()

    @property
    def vertex_H(self) -> np.ndarray:
        """Mean curvature H_i of the last evaluation."""
        return self.scratch.vertex_H

    def add_forces(self, x: np.ndarray, topology: Topology, forces: np.ndarray, *,
                   overwrite: bool = False) -> MembraneEnergies:
        """Add -grad E_membrane into ``forces`` (Nv, 3), or write it there if ``overwrite``;
        return the terms' energies."""
        membrane_kernel(x, topology.faces, topology.edges, topology.edge_faces, topology.face_edges,
                         self.kappa_b, self.H0, self.kappa_a, self.area_target, self.kappa_v, self.volume_target,
                         self.k_local_area, self.reference_areas, self.k_tether, self.tether_min, self.tether_max,
                         overwrite, forces, *self._scratch_args)
        e = self.scratch.energies
        return MembraneEnergies(float(e[0]), float(e[1]), float(e[2]), float(e[5]), float(e[6]), float(e[3]),
                                float(e[4]))


def membrane_model_for_case(case, topology: Topology, reference_areas, tether_bounds,
                            volume_target: float | None = None) -> MembraneModel:
    """The case's membrane terms; ``volume_target`` overrides the case's V_t (a calibrated rest volume)."""
    ves, mem = case.vesicle, case.membrane
    return MembraneModel(topology, kappa_b=ves.kappa_b, H0=ves.H0, kappa_a=ves.kappa_a, area_target=ves.area,
                         kappa_v=ves.kappa_v,
                         volume_target=ves.volume_target if volume_target is None else volume_target,
                         k_local_area=mem.k_local_area,
                         reference_areas=reference_areas, k_tether=mem.k_tether, tether_min=tether_bounds[0],
                         tether_max=tether_bounds[1])
