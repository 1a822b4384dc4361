"""Relaxed vesicle shapes: the requested reduced volume is reached, the result is cached."""
import numpy as np
import pytest
from click.testing import CliRunner

from vwsim.cli import main
from vwsim.config import case_from_dict
from vwsim.assemble import build_case_meshes, needs_relaxation
from vwsim.geometry.kernels import enclosed_volume, total_area


def reduced_volume(V, F):
    return 6 * np.sqrt(np.pi) * enclosed_volume(V, F) / total_area(V, F) ** 1.5


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VWSIM_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.mark.parametrize("shape,v", [("biconcave", 0.65), ("prolate", 0.7)])
def test_relaxed_shape_has_the_target_reduced_volume(cache, shape, v):
    case = case_from_dict({"vesicle": {"shape": shape, "vertices": 162, "reduced_volume": v, "kappa_v": 2.0},
                           "particle": {"shape": "sphere", "vertices": 42}})
    assert needs_relaxation(case)
    m = build_case_meshes(case)
    assert m.relaxed
    assert reduced_volume(m.vesicle_vertices, m.vesicle_faces) == pytest.approx(v, rel=5e-3)
    assert total_area(m.vesicle_vertices, m.vesicle_faces) == pytest.approx(case.vesicle.area, rel=1e-2)
    # the soft penalty needs a calibrated rest target below the nominal V_t to hold the shape there
    assert m.volume_target < case.vesicle.volume_target
    again = build_case_meshes(case)  # from the cache: identical
    assert np.array_equal(again.vesicle_vertices, m.vesicle_vertices)
    assert len(list(cache.glob("relaxed-*.npz"))) == 1


def test_relax_false_keeps_the_starting_shape(cache):
    case = case_from_dict({"vesicle": {"shape": "biconcave", "vertices": 162, "reduced_volume": 0.65,
                                       "kappa_v": 2.0, "relax": False}, "particle": {"shape": "sphere",
                                                                                     "vertices": 42}})
    assert not needs_relaxation(case)
    assert not build_case_meshes(case).relaxed


def test_sphere_without_volume_constraint_is_not_relaxed():
    assert not needs_relaxation(case_from_dict({}))


def test_mesh_command_reports_relaxed_shape(cache, tmp_path):
    path = tmp_path / "bic.toml"
    path.write_text('[vesicle]\nshape = "biconcave"\nvertices = 162\nreduced_volume = 0.65\nkappa_v = 2.0\n'
                    '[particle]\nshape = "cube"\nvertices = 252\n')
    res = CliRunner().invoke(main, ["mesh", str(path), "-o", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert "relaxed" in res.output and "0.65" in res.output
    assert (tmp_path / "m" / "vesicle.ply").is_file() and (tmp_path / "m" / "particle.ply").is_file()
    row = next(line for line in res.output.splitlines() if line.startswith("vesicle "))
    assert float(row.split()[5]) == pytest.approx(0.65, rel=5e-3)


def test_a_change_to_the_mesh_code_is_a_cache_miss(cache, monkeypatch):
    """The cache key holds a digest of the mesh-building code: a mesh cached by other code
    (an older builder with the same version number) is not served."""
    import vwsim.assemble as build

    case = case_from_dict({"vesicle": {"vertices": 162}})
    build.build_vesicle_mesh(case)
    before = sorted(p.name for p in cache.glob("vesicle-*.npz"))
    build.build_vesicle_mesh(case)
    assert sorted(p.name for p in cache.glob("vesicle-*.npz")) == before  # a hit: nothing new
    import vwsim.cache

    monkeypatch.setattr(vwsim.cache, "code_digest", lambda: "other code")
    build.build_vesicle_mesh(case)
    after = sorted(p.name for p in cache.glob("vesicle-*.npz"))
    assert len(after) == len(before) + 1
