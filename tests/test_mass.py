"""Mass properties against closed forms: boxes, spheres, moved and turned meshes."""
import dataclasses
import math

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from vwsim.errors import MeshError
from vwsim.geometry.mass import mass_properties
from vwsim.geometry.vesicle import icosphere


def box(a, b, c):
    m = trimesh.creation.box(extents=(a, b, c))
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def box_inertia(m, a, b, c):
    return m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def test_box():
    V, F = box(0.3, 0.2, 0.1)
    mp = mass_properties(V, F, 2.0)
    assert mp.mass == 2.0
    assert mp.volume == pytest.approx(0.006, rel=1e-12)
    assert mp.area == pytest.approx(2 * (0.06 + 0.03 + 0.02), rel=1e-12)
    assert mp.r_eff == pytest.approx(math.sqrt(mp.area / (4 * math.pi)))
    assert np.allclose(mp.center_of_mass, 0, atol=1e-15)
    assert np.allclose(mp.inertia_tensor, box_inertia(2.0, 0.3, 0.2, 0.1), rtol=1e-12, atol=1e-16)
    # ascending moments: the box's long axis (x) has the smallest moment
    assert np.allclose(mp.principal_moments, np.sort(np.diag(box_inertia(2.0, 0.3, 0.2, 0.1))))
    assert np.allclose(np.abs(mp.principal_axes), np.eye(3))
    assert np.linalg.det(mp.principal_axes) == pytest.approx(1.0)


def test_sphere():
    V, F = icosphere(40962)
    R = 0.3
    mp = mass_properties(V * R, F, 1.0)
    assert mp.volume == pytest.approx(4 / 3 * math.pi * R**3, rel=1e-3)
    assert np.allclose(mp.inertia_tensor, 0.4 * R**2 * np.eye(3), rtol=2e-3, atol=1e-6)
    # the polyhedron itself, exactly: trimesh's independent integration
    ref = trimesh.Trimesh(V * R, F, process=False)
    ref.density = 1.0 / ref.volume
    assert np.allclose(mp.inertia_tensor, ref.moment_inertia, rtol=1e-10, atol=1e-16)


def test_moved_and_turned_mesh():
    V, F = box(0.3, 0.2, 0.1)
    R = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    shift = np.array([10.0, -5.0, 3.0])
    mp = mass_properties(V @ R.T + shift, F, 2.0)
    assert np.allclose(mp.center_of_mass, shift, rtol=1e-13)
    I = R @ box_inertia(2.0, 0.3, 0.2, 0.1) @ R.T
    assert np.allclose(mp.inertia_tensor, I, rtol=1e-10, atol=1e-13)
    # principal axes are the turned box axes (up to sign), in ascending-moment order x, y, z
    assert np.allclose(np.abs(np.sum(mp.principal_axes * R, axis=0)), 1.0, atol=1e-10)
    assert np.linalg.det(mp.principal_axes) == pytest.approx(1.0)
    assert np.allclose(mp.principal_axes @ np.diag(mp.principal_moments) @ mp.principal_axes.T, I, atol=1e-13)


@settings(max_examples=20, deadline=None)
@given(angles=st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3),
       shift=st.lists(st.floats(-100, 100), min_size=3, max_size=3),
       mass=st.floats(1e-6, 1e6))
def test_invariants_under_rigid_motion(angles, shift, mass):
    V, F = box(0.4, 0.25, 0.15)
    R = Rotation.from_euler("xyz", angles).as_matrix()
    base = mass_properties(V, F, mass)
    moved = mass_properties(V @ R.T + shift, F, mass)
    assert moved.volume == pytest.approx(base.volume, rel=1e-9)
    assert np.allclose(moved.principal_moments, base.principal_moments, rtol=1e-8)
    assert np.allclose(moved.center_of_mass, shift, atol=1e-9 * (1 + np.abs(shift).max()))


def test_result_is_frozen():
    mp = mass_properties(*box(1, 1, 1), 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        mp.mass = 2.0
    with pytest.raises(ValueError):
        mp.inertia_tensor[0, 0] = 1.0


def test_bad_input():
    V, F = box(1, 1, 1)
    with pytest.raises(ValueError, match="mass"):
        mass_properties(V, F, 0.0)
    with pytest.raises(MeshError, match="not positive"):
        mass_properties(V, F[:, ::-1], 1.0)
