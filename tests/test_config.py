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
    assert case.run.dt == 0.004 and case.run.steps == 100000  # Table 1's 0.001: docs/paper_choices.md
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
    ("[adhesion]\nbond_sign = \"normal\"\n", "adhesion.bond_sign", "expected one of surface_wall"),
    ("[umbrella]\nk = -1\n", "umbrella.k", ">= 0"),
    ("[run]\nstop_at_chi = -0.5\n", "run.stop_at_chi", ">= 0"),
    ("[thermal]\nkT = -0.1\n", "thermal.kT", ">= 0"),
    ("[run]\nsettle_window = -1\n", "run.settle_window", ">= 0"),
    ("[run]\nsettle_tol = 0\n", "run.settle_tol", "> 0"),
    ("[run]\nstop_when_engulfed = 1\n", "run.stop_when_engulfed", "true or false"),
    ("[particle]\nrotation = \"paper\"\n", "particle.rotation", "expected one of newton, paper_eq12"),
    ("[particle]\nrotation = \"paper_eq12\"\n[thermal]\nkT = 5e-4\n", "particle.rotation", "thermal.kT = 0"),
    ("[membrane]\nmodel = \"helfrich\"\n", "membrane.model", "expected one of vwsim, paper"),
    ("[membrane]\nmodel = \"paper\"\nk_local_area = 50\n", "membrane.k_local_area", "no local area"),
    ("[membrane]\nk_local_area = 0\n", "adhesion.vertex_area", "'voronoi'"),
    ("[membrane]\nmodel = \"paper\"\n[adhesion]\nvertex_area = \"reference\"\n", "adhesion.vertex_area",
     "k_local_area > 0"),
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


# Every [membrane] and [units] key, each rule its parser states (vwsim/config.py): the type,
# the bound, a non-finite value, a misspelt key; the tether cross-check both ways.
BAD_MEMBRANE_UNITS = [
    ("[membrane]\nflip_every = -1\n", "membrane.flip_every", "expected an integer >= 0"),
    ("[membrane]\nflip_every = 2.5\n", "membrane.flip_every", "expected an integer"),
    ("[membrane]\nflip_every = \"often\"\n", "membrane.flip_every", "expected an integer, got a string"),
    ("[membrane]\nk_local_area = -1.0\n", "membrane.k_local_area", ">= 0"),
    ("[membrane]\nk_local_area = \"stiff\"\n", "membrane.k_local_area", "expected a number, got a string"),
    ("[membrane]\nk_local_area = inf\n", "membrane.k_local_area", "finite"),
    ("[membrane]\nk_tether = -0.5\n", "membrane.k_tether", ">= 0"),
    ("[membrane]\nk_tether = nan\n", "membrane.k_tether", "finite"),
    ("[membrane]\ntether_min = 0.0\n", "membrane.tether_min", "> 0"),
    ("[membrane]\ntether_min = 1.2\n", "membrane.tether_min", "tether_min < 1 < tether_max, got 1.2 and 1.4"),
    ("[membrane]\ntether_min = [0.5]\n", "membrane.tether_min", "expected a number, got an array"),
    ("[membrane]\ntether_max = -1.0\n", "membrane.tether_max", "> 0"),
    # a tether_max below 1 is reported under tether_min's key, with both values
    ("[membrane]\ntether_max = 0.9\n", "tether_max", "got 0.6 and 0.9"),
    ("[membrane]\ntether_max = \"wide\"\n", "membrane.tether_max", "expected a number"),
    ("[membrane]\nflip_evry = 5\n", "membrane.flip_evry", "did you mean 'flip_every'"),
    ("membrane = 1\n", "membrane", "expected a table"),
    ("[units]\nlength_um = 0\n", "units.length_um", "> 0"),
    ("[units]\nlength_um = \"10um\"\n", "units.length_um", "expected a number, got a string"),
    ("[units]\ntime_s = -0.05\n", "units.time_s", "> 0"),
    ("[units]\ntime_s = inf\n", "units.time_s", "finite"),
    ("[units]\nenergy_kBT = 0.0\n", "units.energy_kBT", "> 0"),
    ("[units]\nenergy_kBT = [20]\n", "units.energy_kBT", "expected a number, got an array"),
    ("[units]\nenergy_kbt = 20\n", "units.energy_kbt", "did you mean 'energy_kBT'"),
    ("units = \"si\"\n", "units", "expected a table"),
]

# TOML booleans are not numbers (Python's bool is an int: a parser that checked isinstance(v,
# int) alone would read true as 1)
BOOLEANS_FOR_NUMBERS = [
    ("[vesicle]\nkappa_b = true\n", "vesicle.kappa_b", "expected a number, got a boolean"),
    ("[run]\ndt = true\n", "run.dt", "expected a number, got a boolean"),
    ("[run]\nsteps = true\n", "run.steps", "expected an integer, got a boolean"),
    ("[vesicle]\nvertices = true\n", "vesicle.vertices", "got a boolean"),
    ("[particle]\nmass_ratio = true\n", "particle.mass_ratio", "expected a number, got a boolean"),
    ("[particle]\nvelocity = [true, 0.0, 0.0]\n", "particle.velocity[0]", "expected a number, got a boolean"),
    ("[adhesion]\nu_mod = true\n", "adhesion.u_mod", "expected a number, got a boolean"),
    ("[umbrella]\nk = false\n", "umbrella.k", "expected a number, got a boolean"),
    ("[thermal]\nkT = false\n", "thermal.kT", "expected a number, got a boolean"),
    ("[membrane]\nflip_every = true\n", "membrane.flip_every", "expected an integer, got a boolean"),
    ("[membrane]\nk_local_area = true\n", "membrane.k_local_area", "expected a number, got a boolean"),
    ("[membrane]\nk_tether = false\n", "membrane.k_tether", "expected a number, got a boolean"),
    ("[membrane]\ntether_min = false\n", "membrane.tether_min", "expected a number, got a boolean"),
    ("[membrane]\ntether_max = true\n", "membrane.tether_max", "expected a number, got a boolean"),
    ("[units]\nlength_um = true\n", "units.length_um", "expected a number, got a boolean"),
    ("[units]\ntime_s = true\n", "units.time_s", "expected a number, got a boolean"),
    ("[units]\nenergy_kBT = true\n", "units.energy_kBT", "expected a number, got a boolean"),
]


@pytest.mark.parametrize("text,key,fragment", BAD_MEMBRANE_UNITS + BOOLEANS_FOR_NUMBERS)
def test_bad_membrane_units_and_boolean_input_exits_2_naming_the_key(tmp_path, text, key, fragment):
    test_bad_input_exits_2_with_one_line_naming_the_key(tmp_path, text, key, fragment)


def test_good_membrane_and_units_values_are_kept():
    """The other side of the bounds: values on them, and integers written as floats, pass."""
    case = case_from_dict({"membrane": {"flip_every": 0, "k_local_area": 0.0, "k_tether": 0, "tether_min": 0.999,
                                        "tether_max": 1.001},
                           "adhesion": {"vertex_area": "voronoi"},  # reference weights need k_local_area > 0
                           "units": {"length_um": 1e-3, "time_s": 2, "energy_kBT": 0.5}})
    m, u = case.membrane, case.units
    assert (m.flip_every, m.k_local_area, m.k_tether, m.tether_min, m.tether_max) == (0, 0.0, 0.0, 0.999, 1.001)
    assert (u.length_um, u.time_s, u.energy_kBT) == (1e-3, 2.0, 0.5)
    assert case_from_dict({"membrane": {"flip_every": 40.0}}).membrane.flip_every == 40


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


def test_paper_membrane_model_is_the_paper_as_printed():
    case = case_from_dict({"membrane": {"model": "paper"}})
    assert case.membrane.k_local_area == 0.0 and case.membrane.k_tether == 1.0
    assert case.adhesion.vertex_area == "voronoi" and case.membrane.flip_every > 0
    # the vwsim model keeps its own defaults, and the paper model accepts what it allows
    default = case_from_dict({})
    assert default.membrane.model == "vwsim" and default.membrane.k_local_area > 0
    assert default.adhesion.vertex_area == "reference"
    soft = case_from_dict({"membrane": {"model": "paper", "k_tether": 5.0}, "adhesion": {"vertex_area": "barycentric"}})
    assert soft.membrane.k_tether == 5.0 and soft.adhesion.vertex_area == "barycentric"
    # the resolved case round-trips (its vertex_area is written out)
    assert case_from_dict(case.to_dict()).to_dict() == case.to_dict()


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
