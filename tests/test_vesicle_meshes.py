"""Vesicle meshes: icosphere counts, exact target area, shapes and reduced volumes."""
import math
from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import quad

from vwsim.errors import MeshError
from vwsim.geometry.checks import check_mesh, signed_volume
from vwsim.geometry.vesicle import (build_vesicle, icosphere, icosphere_counts, is_icosphere_count,
                                    reduced_volume, surface_area)


@lru_cache(maxsize=None)
def vesicle(shape, n, area=4 * math.pi):
    return build_vesicle(shape, n, area)


def min_angle_and_spread(V, F):
    e = np.stack([V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 1]], V[F[:, 0]] - V[F[:, 2]]], axis=1)
    L = np.linalg.norm(e, axis=2)
    cos = [np.einsum("ij,ij->i", -e[:, k - 1], e[:, k]) / (L[:, k - 1] * L[:, k]) for k in range(3)]
    return math.degrees(np.arccos(np.clip(np.max(cos), -1, 1))), L.std() / L.mean()


def spheroid_reduced_volume(c):
    """Reduced volume of the spheroid (1, 1, c) from its closed-form area."""
    if c > 1:
        e = math.sqrt(1 - 1 / c**2)
        A = 2 * math.pi * (1 + c * math.asin(e) / e)
    else:
        e = math.sqrt(1 - c**2)
        A = 2 * math.pi * (1 + (1 - e**2) / e * math.atanh(e))
    return 6 * math.sqrt(math.pi) * (4 / 3 * math.pi * c) / A**1.5


def evans_fung_reduced_volume():
    c0, c1, c2 = 0.207, 2.003, -1.123

    def z(r):
        return 0.5 * math.sqrt(1 - r * r) * (c0 + c1 * r * r + c2 * r**4)

    def dz(r):
        return (-0.5 * r / math.sqrt(1 - r * r) * (c0 + c1 * r * r + c2 * r**4)
                + 0.5 * math.sqrt(1 - r * r) * (2 * c1 * r + 4 * c2 * r**3))
    V = 2 * quad(lambda r: 2 * math.pi * r * z(r), 0, 1)[0]
    # area in the polar parametrisation near the rim, where dz/dr diverges
    A = 2 * quad(lambda r: 2 * math.pi * r * math.sqrt(1 + dz(r) ** 2), 0, 1, limit=200)[0]
    return 6 * math.sqrt(math.pi) * V / A**1.5


def test_icosphere_counts():
    assert icosphere_counts(6) == (12, 42, 162, 642, 2562, 10242, 40962)
    assert all(is_icosphere_count(n) for n in icosphere_counts())
    assert not any(is_icosphere_count(n) for n in (10, 100, 641, 643, 2802))
    for n in (42, 162, 642):
        V, F = icosphere(n)
        assert len(V) == n and len(F) == 2 * n - 4
        assert np.allclose(np.linalg.norm(V, axis=1), 1.0)
        assert np.allclose(V[0], [0, 0, 1]) and np.allclose(V[11], [0, 0, -1])
        check_mesh(V, F, "icosphere")


@pytest.mark.parametrize("shape", ["sphere", "prolate", "oblate", "biconcave"])
def test_rejects_non_icosphere_counts(shape):
    with pytest.raises(ValueError, match="10\\*4\\^k\\+2"):
        build_vesicle(shape, 1000, 4 * math.pi)


@pytest.mark.parametrize("shape", ["sphere", "prolate", "oblate", "biconcave"])
@pytest.mark.parametrize("n", [162, 642])
def test_shapes_are_closed_with_exact_area_and_count(shape, n):
    V, F = vesicle(shape, n)
    assert V.dtype == np.float64 and F.dtype == np.int64
    assert V.flags.c_contiguous and F.flags.c_contiguous
    assert len(V) == n
    check_mesh(V, F, shape)
    assert surface_area(V, F) == pytest.approx(4 * math.pi, rel=1e-12)
    assert signed_volume(V, F) > 0
    assert np.allclose(V.mean(axis=0), 0, atol=1e-2)


@pytest.mark.parametrize("area", [1.0, 4 * math.pi, 50.0])
def test_sphere_area_is_the_target_exactly(area):
    V, F = vesicle("sphere", 642, area)
    assert surface_area(V, F) == pytest.approx(area, rel=1e-13)
    r = np.linalg.norm(V, axis=1)
    assert np.ptp(r) < 1e-12 * r.mean()


@pytest.mark.parametrize("shape, reference", [
    ("sphere", 1.0),
    ("prolate", spheroid_reduced_volume(3.89)),
    ("oblate", spheroid_reduced_volume(0.29)),
    ("biconcave", evans_fung_reduced_volume()),
])
def test_reduced_volume_matches_the_smooth_shape(shape, reference):
    V, F = vesicle(shape, 2562)
    assert reduced_volume(V, F) == pytest.approx(reference, rel=2e-3)


def test_default_reduced_volumes_are_the_papers():
    assert spheroid_reduced_volume(3.89) == pytest.approx(0.70, abs=1e-3)
    assert spheroid_reduced_volume(0.29) == pytest.approx(0.65, abs=1e-3)
    assert evans_fung_reduced_volume() == pytest.approx(0.644, abs=1e-3)


def test_vertices_lie_on_the_smooth_surfaces():
    for shape, c in (("prolate", 3.89), ("oblate", 0.29)):
        V, F = vesicle(shape, 642)
        a = np.sqrt(V[:, 0] ** 2 + V[:, 1] ** 2 + (V[:, 2] / c) ** 2)  # x^2 + y^2 + z^2/c^2 = a^2
        assert np.ptp(a) < 1e-9 * a.mean()
        assert np.ptp(V[:, 2]) / np.ptp(V[:, 0]) == pytest.approx(c, rel=2e-3)
    # biconcave: |z| = (R/2) sqrt(1 - rho^2)(c0 + c1 rho^2 + c2 rho^4), rho = r / R, with R the
    # largest r (checked away from the rim, where a small error in R is magnified)
    V, F = vesicle("biconcave", 2562)
    r = np.hypot(V[:, 0], V[:, 1])
    rho = r / r.max()
    z = 0.5 * r.max() * np.sqrt(1 - rho**2) * (0.207 + 2.003 * rho**2 - 1.123 * rho**4)
    inner = rho < 0.9
    assert np.abs(np.abs(V[inner, 2]) - z[inner]).max() < 1e-5


@pytest.mark.parametrize("shape", ["prolate", "oblate", "biconcave"])
def test_mapped_shapes_have_near_uniform_triangles(shape):
    V, F = vesicle(shape, 2562)
    angle, spread = min_angle_and_spread(V, F)
    assert angle > 30 and spread < 0.15


def test_aspect_is_checked():
    with pytest.raises(ValueError, match="aspect"):
        build_vesicle("prolate", 162, 4 * math.pi, aspect=0.5)
    with pytest.raises(ValueError, match="aspect"):
        build_vesicle("oblate", 162, 4 * math.pi, aspect=2.0)
    V, F = build_vesicle("prolate", 162, 4 * math.pi, aspect=2.0)
    assert reduced_volume(V, F) == pytest.approx(spheroid_reduced_volume(2.0), rel=2e-2)


def test_unknown_shape():
    with pytest.raises(ValueError, match="unknown vesicle shape"):
        build_vesicle("torus", 642, 4 * math.pi)


def test_file_vesicle_is_checked_and_scaled(tmp_path):
    import meshio

    V, F = icosphere(642)
    path = tmp_path / "ves.ply"
    meshio.write(path, meshio.Mesh(V * 2 + [1.0, 0, 0], [("triangle", F)]))
    V2, F2 = build_vesicle("file", None, 4 * math.pi, path=path)
    assert surface_area(V2, F2) == pytest.approx(4 * math.pi, rel=1e-12)
    assert np.allclose(V2.mean(axis=0), [1.0, 0, 0], atol=1e-9)  # scaled about its centroid
    V3, _ = build_vesicle("file", 642, None, path=path)
    assert np.allclose(V3, V * 2 + [1.0, 0, 0])
    with pytest.raises(ValueError, match="642 vertices"):
        build_vesicle("file", 2562, None, path=path)
    bad = tmp_path / "open.ply"
    meshio.write(bad, meshio.Mesh(V, [("triangle", F[1:])]))
    with pytest.raises(MeshError, match="not closed"):
        build_vesicle("file", None, None, path=bad)
