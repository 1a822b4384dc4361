"""Case files: defaults, round trip through TOML, and one clear exit-2 line for every bad input."""
import math
import sys

import pytest
from click.testing import CliRunner

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from vwsim.cli import main
from vwsim.config import case_from_dict, is_icosphere_count, load_case
from vwsim.errors import ConfigError


def run_validate(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return CliRunner().invoke(main, ["validate", str(path)])


def test_defaults_are_filled_and_match_the_contract():
    case = case_from_dict({}, default_name="x")
    assert case.run.name == "x"
    assert case.run.dt == 0.001 and case.run.steps == 100000
    assert case.vesicle.vertices == 2562
    assert case.vesicle.area == pytest.approx(4 * math.pi)
    assert case.vesicle.kappa_b == 0.01 and case.vesicle.kappa_a == 1.0 and case.vesicle.kappa_v == 0.0
    assert case.particle.shape == "cube" and case.particle.mass_ratio == 1e-4
    assert case.particle.params["R_p"] == pytest.approx(0.2)
    assert case.adhesion.scheme == "vertex_to_surface" and case.adhesion.rho == 0.01
    assert case.units.length_um == 10.0


def test_volume_target_from_reduced_volume():
    case = case_from_dict({"vesicle": {"reduced_volume": 0.65}})
    assert case.vesicle.volume_target == pytest.approx(0.65 * 4 * math.pi / 3)


def test_t_end_sets_steps():
    case = case_from_dict({"run": {"t_end": 2.5, "dt": 0.005}})
    assert case.run.steps == 500


def test_config_is_immutable():
    case = case_from_dict({})
    with pytest.raises(Exception):
        case.vesicle.kappa_b = 1.0


def test_validate_prints_resolved_toml_that_round_trips(tmp_path):
    res = run_validate(tmp_path, '[particle]\nshape = "rod"\norientation = "side"\n[adhesion]\nu_mod = 6\n')
    assert res.exit_code == 0, res.output
    data = tomllib.loads(res.output)
    assert data["particle"]["a"] == pytest.approx(0.15) and data["particle"]["n"] == 6
    assert data["adhesion"]["u_mod"] == 6.0
    assert data["run"]["name"] == "case"
    again = case_from_dict(data, default_name="case")
    assert again.to_dict() == data


def test_icosphere_counts():
    assert [n for n in range(2, 50000) if is_icosphere_count(n)] == [12, 42, 162, 642, 2562, 10242, 40962]


BAD = [
    ("[vesicle]\nkappa_bb = 0.01\n", "vesicle.kappa_bb", "did you mean 'kappa_b'"),
    ("[vesicel]\n", "vesicel", "did you mean 'vesicle'"),
    ("[vesicle]\nkappa_b = -1.0\n", "vesicle.kappa_b", ">= 0"),
    ("[vesicle]\nkappa_b = \"soft\"\n", "vesicle.kappa_b", "expected a number"),
    ("[run]\ndt = 0\n", "run.dt", "> 0"),
    ("[run]\ndt = -0.001\n", "run.dt", "> 0"),
    ("[run]\nsteps = 1.5\n", "run.steps", "expected an integer"),
    ("[run]\nsteps = 10\nt_end = 1.0\n", "run.t_end", "not both"),
    ("[particle]\nmass_ratio = 0\n", "particle.mass_ratio", "> 0"),
    ("[particle]\nmass_ratio = -1e-4\n", "particle.mass_ratio", "> 0"),
    ("[vesicle]\nvertices = 1000\n", "vesicle.vertices", "icosphere count"),
    ("[vesicle]\nreduced_volume = 1.2\n", "vesicle.reduced_volume", "(0, 1]"),
    ("[vesicle]\nreduced_volume = 0.0\n", "vesicle.reduced_volume", "> 0"),
    ("[particle]\nshape = \"pyramid\"\n", "particle.shape", "expected one of"),
    ("[vesicle]\nshape = \"spere\"\n", "vesicle.shape", "did you mean 'sphere'"),
    ("[adhesion]\nscheme = \"vertex_to_face\"\n", "adhesion.scheme", "did you mean 'vertex_to_surface'"),
    ("[particle]\nshape = \"missing.stl\"\n", "particle.shape", "mesh file not found"),
    ("[vesicle]\nshape = \"nothere.ply\"\n", "vesicle.shape", "mesh file not found"),
    ("[particle]\norientation = \"upside\"\n", "particle.orientation", "expected one of"),
    ("[particle]\nvelocity = [1.0, 2.0]\n", "particle.velocity", "array of 3"),
    ("[particle]\nquaternion = [0, 0, 0, 0]\n", "particle.quaternion", "nonzero"),
    ("[particle]\nshape = \"cube\"\nradius = 0.3\n", "particle.radius", "unknown key"),
    ("[adhesion]\nscheme = \"analytic_sphere\"\n", "adhesion.scheme", "particle.shape = 'sphere'"),
    ("[adhesion]\ncutoff = \"large\"\n", "adhesion.cutoff", "expected one of auto"),
    ("[adhesion]\nbond_sign = \"normal\"\n", "adhesion.bond_sign", "expected one of one_ring"),
    ("[umbrella]\nk = -1\n", "umbrella.k", ">= 0"),
    ("[run]\nstop_at_chi = -0.5\n", "run.stop_at_chi", ">= 0"),
    ("[thermal]\nkT = -0.1\n", "thermal.kT", ">= 0"),
    ("[vesicle]\nrelax = 1\n", "vesicle.relax", "true or false"),
    ("[run]\nname = \"a/b\"\n", "run.name", "plain name"),
    ("vesicle = 3\n", "vesicle", "expected a table"),
    ("[run\n", "case.toml", "not valid TOML"),
]


@pytest.mark.parametrize("text,key,fragment", BAD)
def test_bad_input_exits_2_with_one_line_naming_the_key(tmp_path, text, key, fragment):
    res = run_validate(tmp_path, text)
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1, res.output
    assert key in lines[0] and fragment in lines[0], lines[0]
    assert "Traceback" not in res.output


def test_missing_case_file_exits_2(tmp_path):
    res = CliRunner().invoke(main, ["validate", str(tmp_path / "nope.toml")])
    assert res.exit_code == 2 and "nope.toml" in res.output and "file not found" in res.output


def test_unreadable_mesh_file_exits_2(tmp_path):
    (tmp_path / "broken.stl").write_text("solid nothing\nthis is not an stl\n")
    (tmp_path / "case.toml").write_text('[particle]\nshape = "broken.stl"\n')
    res = CliRunner().invoke(main, ["mesh", str(tmp_path / "case.toml"), "-o", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    assert "broken.stl" in res.output and "Traceback" not in res.output


def test_relative_mesh_path_resolves_against_case_file(tmp_path):
    import trimesh

    sub = tmp_path / "meshes"
    sub.mkdir()
    trimesh.creation.icosphere(2, radius=0.3).export(sub / "ball.stl")
    (tmp_path / "case.toml").write_text('[particle]\nshape = "meshes/ball.stl"\n')
    case = load_case(tmp_path / "case.toml")
    assert case.resolve_path(case.particle.shape).is_file()


def test_config_error_names_key():
    with pytest.raises(ConfigError) as info:
        case_from_dict({"vesicle": {"gamma": -1}})
    assert info.value.key == "vesicle.gamma"


def test_the_case_vocabulary_matches_the_adhesion_model():
    """vwsim.config keeps its own copies of the choice lists (importing the numba kernels would
    slow `vwsim validate`); they must stay those the AdhesionModel accepts."""
    import vwsim.config as config
    import vwsim.physics.adhesion as adhesion

    assert config.SCHEMES == adhesion.SCHEMES
    assert config.VERTEX_AREAS == adhesion.VERTEX_AREAS
    assert config.QUADRATURES == adhesion.QUADRATURES
    assert config.BOND_SIGNS == adhesion.BOND_SIGNS


@pytest.mark.parametrize("shape, expected", [("cube", "corner"), ("rounded_cube", "corner"),
                                             ("tetrahedron", "corner"), ("sphere", "corner"),
                                             ("rod", "side"), ("bowl", "concave")])
def test_each_particle_shape_gets_a_default_orientation_it_defines(shape, expected):
    from vwsim.config import load_case
    from vwsim.geometry.placement import orientation_names

    case = load_case({"particle": {"shape": shape}})
    assert case.particle.orientation == expected and expected in orientation_names(shape)


def test_a_mesh_file_particle_defaults_to_identity(tmp_path):
    import meshio
    import numpy as np

    from vwsim.config import load_case

    V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float) * 0.2
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    meshio.write(tmp_path / "p.stl", meshio.Mesh(V, [("triangle", F)]))
    assert load_case({"particle": {"shape": str(tmp_path / "p.stl")}}).particle.orientation == "identity"


@pytest.mark.parametrize("shape, orientation", [("rod", "corner"), ("cube", "tip"), ("bowl", "edge")])
def test_validate_refuses_an_orientation_the_shape_does_not_define(tmp_path, shape, orientation):
    res = run_validate(tmp_path, f'[particle]\nshape = "{shape}"\norientation = "{orientation}"\n')
    assert res.exit_code == 2
    line = res.output.strip()
    assert "\n" not in line and line.startswith("error: particle.orientation:")
    assert f"'{orientation}'" in line and f"'{shape}'" in line


def test_an_orientation_beside_a_quaternion_is_not_checked():
    from vwsim.config import load_case

    case = load_case({"particle": {"shape": "rod", "orientation": "corner", "quaternion": [1, 0, 0, 0]}})
    assert case.particle.quaternion == (1.0, 0.0, 0.0, 0.0)
