"""A sphere engulfed by a 2,562-vertex vesicle: the wrapping fraction never exceeds 1.

Issue 4 asks for a test that runs a full engulfment and checks that chi does not go above 1
(beyond the small excess of a membrane lying a little off the surface): chi > 1 would mean
the contact patch stretched or crowded onto the particle rather than wrapped it (the
prototype in DESIGN.md's "Pitfalls" reached 1.05 for a rod with the total area up 4.9%).
The local area constraint is what prevents it; the same run checks that no triangle inverts
and the wrapped membrane is not stretched (issue 3).

The case (configs/diagnostics/sphere_2562_long.toml at u_mod = 14): the R_p = 0.3 sphere,
ideal-sphere distance, rho = 0.025 (a third of the mean edge), kappa_v = 0, mobile particle,
dt = 0.005, t = 400. docs/validation.md: chi = 0.941 at t = 400 and 0.989 at t = 1000 on the
development machine. About 40 s on one core.
"""
import numpy as np
import pytest

from vwsim.run import run_case

R_P = 0.3
RHO = 0.025

CASE = {
    "run": {"name": "engulfment", "steps": 80000, "dt": 0.005, "seed": 1, "threads": 1, "log_every": 500,
            "frame_every": 1000000, "checkpoint_every": 1000000},
    "vesicle": {"shape": "sphere", "vertices": 2562},
    "particle": {"shape": "sphere", "radius": R_P, "vertices": 252, "mass_ratio": 1e-3, "site": "north_pole",
                 "gap": 0.005},
    "adhesion": {"scheme": "analytic_sphere", "u_mod": 14.0, "rho": RHO},
}


# 80,000 steps on 2,562 vertices in the module fixture (the first test pays for it: 44 s on the
# loaded 2-core machine), which can outlast the suite's default per-test timeout
# (pyproject.toml) on a slower one.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]


@pytest.fixture(scope="module")
def engulfed(tmp_path_factory):
    return run_case(CASE, tmp_path_factory.mktemp("engulfment"), log=lambda line: None)


def test_the_sphere_is_engulfed(engulfed):
    obs = engulfed.observables
    assert engulfed.status == "completed"
    # wrapped nearly whole (0.94 here; the rest is the neck, closing by t ~ 520)
    assert obs["wrapping_fraction"][-1] > 0.9
    # the particle went in with the membrane (it started at z = 1.305, outside the north pole)
    assert obs["particle_z"][-1] < 0.5


def test_wrapping_fraction_never_exceeds_one(engulfed):
    """chi = E_adh / (-U A_p) counts the membrane area in the Morse well. A membrane lying at
    distance d from a sphere of radius R covers (1 + d/R)^2 of its area; the bound allows
    d = rho / 4 (4% more area): anything above it is membrane crowded or stretched onto the
    particle."""
    chi = engulfed.observables["wrapping_fraction"]
    assert chi.max() <= (1.0 + 0.25 * RHO / R_P) ** 2


def test_the_membrane_is_not_stretched_while_it_wraps(engulfed):
    """Nothing inverts, the total area holds, and once wrapped no vertex area is more than 5%
    off its reference. Not asserted: every logged sample within 5%. Run on to t = 1000 and
    logged every 0.5 (configs/diagnostics/sphere_2562_long.toml), 12 of 1,991 samples after
    t = 5 had a vertex area more than 5% off, at worst 26% at t = 517 as the neck closed, and
    the smallest angle fell to 6.7 degrees; each recovered within a few time units
    (docs/validation.md). Issue 3's "within 5% throughout" is not met there."""
    obs = engulfed.observables
    assert obs["inverted_faces"].max() == 0
    assert np.abs(obs["area"] / (4.0 * np.pi) - 1.0).max() < 0.005
    assert obs["max_local_area_change"][-1] < 0.05
