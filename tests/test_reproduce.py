"""configs/paper and scripts/reproduce.py (issue 9).

Fast tests (make test): every file in configs/paper expands and validates (no runs), carries
the paper's Table 1 parameters, and its --quick variant validates too.

The `validate` test (make validate only) runs a quick subset for real: a 252-vertex side-wise
rod on a 2,562-vertex spherical vesicle (kappa_v = 0, the quick set's rho = 0.02, dt = 0.001)
at u_mod = 2 and u_mod = 8, VWSIM_VALIDATE_STEPS steps each (default 60,000 = t 60), two jobs
on two cores: about 5 minutes on a loaded 2-core machine, plus numba compilation. It asserts
the outcome this size reaches, not the paper's full wrapping (which no quick run reaches:
docs/validation.md, Figure 6): the u_mod = 8 rod wrapped past chi = 0.4 (0.485 measured at
t = 60, configs/diagnostics/rod_side_2562.toml with rho 0.02) and at least 1.5 times as far
as the u_mod = 2 rod, which stays below 0.3 (0.229 measured at t = 50 in the quick set).
"""
from __future__ import annotations

import csv
import io
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from vwsim.cli import main
from vwsim.config import read_toml
from vwsim.sweep import load_sweep
from vwsim.validation import reproduce as rp

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs" / "paper"
FILES = sorted(CONFIGS.rglob("*.toml"))


def _is_sweep(path: Path) -> bool:
    raw = read_toml(path)
    return any(k in raw for k in ("base", "grid", "zip"))


def _cases(path: Path) -> list[dict]:
    if _is_sweep(path):
        return [job.case for job in load_sweep(path).jobs]
    return [read_toml(path)]


def test_configs_exist():
    names = {p.stem for p in FILES}
    for fig in ("fig5_s2", "fig6", "fig7_s6", "fig8", "figS1", "figS3", "figS4_S5"):
        assert fig in names, f"configs/paper/{fig}.toml missing"


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(CONFIGS)) for p in FILES])
def test_paper_config_validates(path, tmp_path):
    """`vwsim validate` (case) or `vwsim sweep --dry-run` (sweep) accepts every file; it has a header."""
    assert path.read_text().lstrip().startswith("#"), f"{path.name}: no comment header"
    runner = CliRunner()
    if _is_sweep(path):
        res = runner.invoke(main, ["sweep", str(path), "--dry-run", "-o", str(tmp_path / "x")])
    else:
        res = runner.invoke(main, ["validate", str(path)])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("path", [p for p in FILES if p.parent == CONFIGS], ids=lambda p: p.name)
def test_table1_parameters(path):
    """Table 1 of the paper in every job of the figure files (configs/paper/fig4 is checked by its own tests)."""
    for case in _cases(path):
        run, ves, par, adh = case["run"], case["vesicle"], case["particle"], case["adhesion"]
        # the full-size runs' measured step (docs/paper_choices.md, "Table 1"; Table 1 has 0.001)
        assert run["dt"] == 0.004
        assert run["settle_window"] == 200.0 and run["settle_tol"] == 0.01 and run["stop_when_engulfed"]
        assert ves["kappa_b"] == 0.01 and ves["kappa_a"] == 1.0
        assert math.isclose(ves["area"], 4 * math.pi)
        assert ves["kappa_v"] == (2.0 if ves["reduced_volume"] < 1 else 0.0)
        assert adh["rho"] == 0.01 and adh["scheme"] == "vertex_to_surface"
        assert ves["vertices"] in (2562, 10242, 40962)
        assert 2 <= adh["u_mod"] <= 10
        if "mass_ratio" not in path.stem and path.stem != "fig5_s2":
            assert par["mass_ratio"] == 1e-4


def test_figure_specifics():
    fig5 = load_sweep(CONFIGS / "fig5_s2.toml")
    assert sorted(j.case["particle"]["mass_ratio"] for j in fig5.jobs) == [1e-4, 1e-4, 5e-4, 5e-4, 1e-3, 1e-3]
    assert {j.case["particle"]["rotation"] for j in fig5.jobs} == {"newton", "paper_eq12"}
    assert {j.case["vesicle"]["reduced_volume"] for j in fig5.jobs} == {0.65}
    assert all(j.case["run"]["steps"] * j.case["run"]["dt"] >= 999 for j in fig5.jobs)
    fig6 = load_sweep(CONFIGS / "fig6.toml")
    assert len(fig6.jobs) == 15
    assert {(j.case["particle"]["shape"], j.case["particle"]["orientation"]) for j in fig6.jobs} == \
        {("cube", "corner"), ("rod", "side"), ("rod", "tip")}
    # Figures S4/S5 are the rod jobs of Figure 6: the same job ids, so reproduce.py reuses them
    s45 = load_sweep(CONFIGS / "figS4_S5.toml")
    assert {j.job_id for j in s45.jobs} <= {j.job_id for j in fig6.jobs}
    paper = load_sweep(CONFIGS / "fig6_paper_model.toml")
    assert {j.case["membrane"]["model"] for j in paper.jobs} == {"paper"}
    assert {(j.case["adhesion"]["u_mod"], j.case["particle"]["orientation"]) for j in paper.jobs} == \
        {(u, o) for u in (2.0, 6.0, 10.0) for o in ("side", "tip")}
    assert all(j.case["membrane"]["k_local_area"] == 0.0 and j.case["adhesion"]["vertex_area"] == "voronoi"
               for j in paper.jobs)
    fig7 = load_sweep(CONFIGS / "fig7_s6.toml")
    assert {(j.case["particle"]["site"], j.case["adhesion"]["u_mod"]) for j in fig7.jobs} == \
        {(s, u) for s in ("waist", "north_pole") for u in (2.0, 4.0, 6.0, 8.0, 10.0)}
    assert {j.case["vesicle"]["reduced_volume"] for j in fig7.jobs} == {0.7}
    s1 = load_sweep(CONFIGS / "figS1.toml")
    assert [j.case["vesicle"]["H0"] for j in s1.jobs] == pytest.approx([0.032 / 0.2] * 2)
    assert {str(j.case["particle"]["mobile"]).lower() for j in s1.jobs} in ({"none", "all"}, {"false", "true"})
    s3 = load_sweep(CONFIGS / "figS3.toml")
    assert {(j.case["vesicle"]["vertices"], j.case["particle"]["vertices"]) for j in s3.jobs} == \
        {(10242, 252), (10242, 702), (10242, 2802), (2562, 702), (40962, 702)}


def test_quick_variants_validate(tmp_path):
    """Every figure's --quick sweep (derived into the run folder) validates, on coarse meshes."""
    entries = rp.figure_entries()
    for name, e in entries.items():
        if "reuse" in e:
            assert e["reuse"][0] in entries
            continue
        for f in e["files"]:
            q = rp.quick_sweep(f, e, tmp_path / name)
            assert q.parent == tmp_path / name
            sw = load_sweep(q)
            assert sw.jobs
            for j in sw.jobs:
                assert j.case["vesicle"]["vertices"] <= 2562
                assert j.case["particle"]["vertices"] <= 702
                assert j.case["run"]["steps"] <= 100000
                assert j.case["run"]["dt"] == 0.001 and j.case["run"]["settle_window"] == 0.0
    # the configs themselves are untouched by the derivation
    assert all(p.suffix == ".toml" and ".quick" not in p.name for p in FILES)


def test_quick_cost_estimate():
    """The quick set fits in about two hours on 2 cores at a 2,562-vertex rate of 250 steps/s."""
    entries = rp.figure_entries()
    text = rp.estimate(entries, list(entries), ROOT / "runs" / "paper", True, 250.0, 2)
    wall = float(text.rsplit(":", 1)[1].split("h")[0])
    assert wall <= 2.0, text


def test_cli_list_and_bad_only():
    py = sys.executable
    res = subprocess.run([py, "scripts/reproduce.py", "--list"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0 and "fig6" in res.stdout and "figS4_S5" in res.stdout
    res = subprocess.run([py, "scripts/reproduce.py", "--only", "fig99"], cwd=ROOT, capture_output=True,
                         text=True)
    assert res.returncode == 2 and "fig99" in res.stderr


@pytest.mark.validate
@pytest.mark.timeout(3600)  # about 5 minutes on two idle cores (docs/reproduce.md); far longer when shared
def test_quick_rod_outcome(tmp_path):
    """Figure 6b at quick size: the side-wise rod at u_mod = 8 wraps far further than at u_mod = 2."""
    steps = int(os.environ.get("VWSIM_VALIDATE_STEPS", "60000"))
    spec = {"quick": {"base": {"run.steps": steps},
                      "grid": {"adhesion.u_mod": [2.0, 8.0], "particle.orientation": ["side"]}}}
    sweep = rp.quick_sweep(CONFIGS / "figS4_S5.toml", spec, tmp_path / "rod")
    env = dict(os.environ)
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    py = sys.executable
    subprocess.run([py, "-m", "vwsim.cli", "sweep", str(sweep), "-o", str(tmp_path / "rod"), "--jobs", "2"],
                   cwd=ROOT, env=env, check=False)
    res = subprocess.run([py, "-m", "vwsim.cli", "analyze", str(tmp_path / "rod"), "--format", "csv"],
                         cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    rows = {float(r["adhesion.u_mod"]): r for r in csv.DictReader(io.StringIO(res.stdout))}
    assert set(rows) == {2.0, 8.0}, res.stdout
    for r in rows.values():
        assert r["status"] == "completed", r
    chi = {u: float(r["chi_final"]) for u, r in rows.items()}
    print(f"quick rod (2562/252, {steps} steps): chi_final {chi}")
    if steps < 60000 and os.environ.get("VWSIM_VALIDATE_SMOKE"):
        # the plumbing (both jobs completed, the table read back) is checked above; the
        # outcome is not, so this reports as a skip rather than a pass
        pytest.skip(f"VWSIM_VALIDATE_SMOKE with {steps} < 60000 steps: plumbing only, the rod's "
                    f"chi_final {chi} is not checked against figure 6b")
    assert chi[8.0] >= 0.4, chi
    assert chi[2.0] < 0.3, chi
    assert chi[8.0] > 1.5 * chi[2.0], chi
