"""docs/validation.md, "Mechanics": the relaxed 2,562-vertex vesicles against the axisymmetric
reference (make validate; about 2 minutes).

The doc states, for the upkeep defaults: discocyte v = 0.6505, E_bend / 8 pi kappa_b = 1.8212,
smallest angle 23.7 deg; prolate v = 0.7003, 1.6451, 24.2 deg; both within 0.25 % of the
continuum minimum at the same v (scripts/axisymmetric_reference.py, which does not use vwsim).
"""
import math

import numpy as np
import pytest

from vwsim.assemble import build_case_meshes
from vwsim.config import case_from_dict
from vwsim.geometry.kernels import enclosed_volume, total_area
from vwsim.geometry.quality import mesh_quality
from vwsim.geometry.topology import build_topology
from vwsim.physics.bending import bending_energy_forces
from vwsim.validation.axisymmetric_reference import minimise

pytestmark = [pytest.mark.validate, pytest.mark.timeout(1200)]

# shape, target v, doc's v, doc's E / 8 pi kappa_b, doc's smallest angle (deg), mirror-symmetric branch
CASES = [("biconcave", 0.65, 0.6505, 1.8212, 23.7, True), ("prolate", 0.7, 0.7003, 1.6451, 24.2, False)]


@pytest.mark.parametrize("shape,v_target,v_doc,e_doc,angle_doc,mirror", CASES)
def test_relaxed_vesicle_energy_within_a_quarter_percent_of_the_axisymmetric_minimum(
        tmp_path, monkeypatch, shape, v_target, v_doc, e_doc, angle_doc, mirror):
    monkeypatch.setenv("VWSIM_CACHE", str(tmp_path / "cache"))  # relax here, not from a cached mesh
    case = case_from_dict({"vesicle": {"shape": shape, "vertices": 2562, "reduced_volume": v_target,
                                       "kappa_v": 2.0}, "particle": {"shape": "sphere", "vertices": 42}})
    m = build_case_meshes(case)
    V, F = m.vesicle_vertices, m.vesicle_faces
    v = 6 * math.sqrt(math.pi) * enclosed_volume(V, F) / total_area(V, F) ** 1.5
    kappa = case.vesicle.kappa_b
    e_bend, _ = bending_energy_forces(np.ascontiguousarray(V), build_topology(F, len(V)), kappa)
    e = e_bend / (8 * math.pi * kappa)
    ref = minimise(v, 16, mirror, start="oblate" if mirror else "prolate")
    assert ref.success
    assert abs(e / ref.energy - 1) < 0.0025, (e, ref.energy)
    # the numbers the doc states, to their printed digits
    assert v == pytest.approx(v_doc, abs=5e-5)
    assert e == pytest.approx(e_doc, abs=5e-5)
    assert mesh_quality(V, F).min_angle_deg == pytest.approx(angle_doc, abs=0.05)
