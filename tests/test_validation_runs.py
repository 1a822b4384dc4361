"""Numbers docs/validation.md and docs/figure4.md state, re-run (make validate).

- "Mechanics": mesh quality through a full engulfment at 2,562 vertices (u_mod 10 and 14,
  t = 1000, configs/diagnostics/sphere_2562_long.toml): smallest angle >= 18.0 deg, no
  inversion; after t = 10 local areas within 3.5 % at u_mod 10 and within 5 % at u_mod 14 but
  for one 20-step flip event (8.5 %); chi 0.952 and 0.962 at the end. About 2 minutes a run.
- Figure 4: windows of scripts/figure4.py at t = 50, each against the <chi> docs/figure4.md's
  table gives it and the verdict's bound (vertex_to_surface within 0.025 of chi0; vertex_to_vertex,
  at its umbrella k = 48, within 0.05).
  About 1-3 minutes a window.
"""
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from vwsim.run import run_case
from vwsim.validation import figure4

pytestmark = [pytest.mark.validate, pytest.mark.timeout(1800)]
ROOT = Path(__file__).resolve().parents[1]


def _long_sphere_case(u_mod: float) -> dict:
    spec = tomllib.loads((ROOT / "configs" / "diagnostics" / "sphere_2562_long.toml").read_text())
    case = {sec: dict(keys) for sec, keys in spec["base"].items()}
    case["adhesion"]["u_mod"] = u_mod
    case["run"].update(frame_every=0, checkpoint_every=0)
    return case


@pytest.mark.parametrize("u_mod,chi_end", [(10.0, 0.952), (14.0, 0.962)])
def test_mesh_quality_holds_through_an_engulfment_at_2562_vertices(tmp_path, u_mod, chi_end):
    res = run_case(_long_sphere_case(u_mod), tmp_path, log=lambda line: None)
    assert res.status == "completed"
    o = res.observables
    assert o["time"][-1] == pytest.approx(1000.0)
    late = o["time"] > 10.0
    assert o["inverted_faces"].max() == 0
    assert o["min_angle_deg"][late].min() >= 18.0
    change = o["max_local_area_change"][late]
    if u_mod == 10.0:
        assert change.max() <= 0.035
    else:  # the one exception the doc states: a single 20-step flip event (8.5 %)
        assert (change > 0.05).sum() == 1 and change.max() <= 0.086
    assert o["wrapping_fraction"][-1] == pytest.approx(chi_end, abs=5e-4)


def _doc_chi(side: str, scheme: str, chi0: float) -> float:
    """<chi> of a window as docs/figure4.md's results table states it."""
    pat = re.compile(rf"^\| {side} \| {scheme} \| {chi0:.2f} \| ([0-9.]+) \(")
    for line in (ROOT / "docs" / "figure4.md").read_text().splitlines():
        m = pat.match(line)
        if m:
            return float(m.group(1))
    raise AssertionError(f"docs/figure4.md has no row for {side} {scheme} {chi0}")


def test_figure4_vertex_to_surface_windows_settle_where_the_doc_says(tmp_path):
    chi0s = [0.4, 0.6]
    assert figure4.main(["--schemes", "vertex_to_surface", "--chi0", *map(str, chi0s), "--steps", "50000",
                         "--jobs", "2", "-o", str(tmp_path)]) == 0
    rows = figure4.collect(tmp_path)
    assert len(rows) == 2 * len(chi0s)
    for r in rows:
        assert r["status"] == "completed", r
        assert abs(r["chi"] - r["chi0"]) <= 0.025
        assert r["chi"] == pytest.approx(_doc_chi(r["side"], "vertex_to_surface", r["chi0"]), abs=0.0015)
        assert np.isfinite(r["E_total"])


def test_figure4_vertex_to_vertex_windows_hold_within_the_criterion(tmp_path):
    # the hardest window up to chi0 = 0.6 (outside 0.6 sits 0.046 low), at the scheme's umbrella k
    assert figure4.main(["--schemes", "vertex_to_vertex", "--chi0", "0.6", "--steps", "50000", "--set",
                         "umbrella.k=48", "--jobs", "2", "-o", str(tmp_path)]) == 0
    rows = figure4.collect(tmp_path)
    assert len(rows) == 2
    for r in rows:
        assert r["status"] == "completed", r
        assert abs(r["chi"] - r["chi0"]) <= figure4.SETTLE_TOL
        assert r["chi"] == pytest.approx(_doc_chi(r["side"], "vertex_to_vertex", r["chi0"]), abs=0.0015)
