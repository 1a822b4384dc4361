"""scripts/figure4.py's starting meshes (configs/paper/fig4/meshes): each window's mesh is what
the docs say it is. The neck windows' engulfment frames start at their chi0 under the window's
own physics, on a sound mesh, placed on the axis below the particle."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vwsim.validation import figure4 as f4

ROOT = Path(__file__).resolve().parents[1]




@pytest.mark.parametrize("side,chi0", [(side, c) for side, cs in f4.NECK_WINDOWS.items() for c in cs])
def test_neck_window_meshes_start_at_their_chi0_on_a_sound_mesh(side, chi0):
    from vwsim.dynamics.simulation import Simulation
    from vwsim.assemble import build_case_meshes

    case = f4.window_case(side, f4.mesh_path(side, chi0))
    sim = Simulation.from_case(case, build_case_meshes(case))
    obs = sim.observables()
    assert sim.n_vertices == 2562
    assert abs(sim.chi - chi0) < 0.01
    assert obs["min_angle_deg"] > 20.0 and obs["inverted_faces"] == 0
    assert abs(obs["area"] / (4.0 * math.pi) - 1.0) < 0.01
    # the particle sits on the axis above the vesicle's centroid, as the construction puts it
    centroid = sim.x.mean(axis=0)
    np.testing.assert_allclose(centroid[:2], 0.0, atol=1e-9)
    assert centroid[2] < f4.CENTRES[side][2]
