"""`vwsim analyze`: tables against each run's own files, formats, filters, phase table, plots, bad paths.

Most tests build synthetic run folders (case.toml from load_case, observables.csv with the
contract's columns, summary.json, VTU frames) so they do not depend on the physics;
test_real_sweep analyzes the output of a real tiny sweep.
"""
import csv
import io
import json
import math

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from vwsim.analysis import filter_rows, format_table, make_plots, phase_table, sort_rows, summarize_runs
from vwsim.analysis.tables import FULL_AT, UNWRAPPED_BELOW, crossing_time, state_of
from vwsim.cli import main
from vwsim.config import load_case
from vwsim.io.frames import FrameWriter
from vwsim.io.observables import COLUMNS

PLOTS = ("wrapping_fraction.png", "membrane.png", "orientation.png", "energy_vs_chi.png")


def observables(chi_end: float, n: int = 41, dt: float = 0.001, log_every: int = 100, seed: int = 0) -> dict:
    """A plausible time series: chi rising along a logistic curve to chi_end, everything else smooth."""
    rng = np.random.default_rng(seed)
    step = np.arange(n) * log_every
    t = step * dt
    s = 1.0 / (1.0 + np.exp(-(t - t[-1] / 2) / (t[-1] / 10)))
    chi = chi_end * (s - s[0]) / (s[-1] - s[0])
    cols = {c: rng.normal(0.0, 1e-3, n) for c in COLUMNS}
    cols.update(step=step, time=t, wrapping_fraction=chi, energy_bending=0.01 * 8 * np.pi * (1 + 2 * chi),
                energy_adhesion=-0.3 * chi, energy_umbrella=0.01 * chi, energy_kinetic=np.full(n, 1e-4),
                reduced_volume=1.0 - 0.1 * chi, rotation_angle=np.linspace(0.0, 0.8, n),
                axis_azimuth=np.linspace(-1.0, 1.0, n), axis_polar=np.linspace(0.2, 1.4, n),
                contact_vertices=np.round(100 * chi), inverted_faces=np.zeros(n), edge_flips=np.zeros(n),
                coverage=np.minimum(1.0, 1.05 * chi), engulfed=(1.05 * chi >= 0.95).astype(float))
    cols["energy_total"] = sum(cols[c] for c in COLUMNS if c.startswith("energy_") and c != "energy_total")
    return cols


def write_observables(path, cols, partial_line: bool = False) -> None:
    n = len(cols["step"])
    lines = [",".join(COLUMNS)] + [",".join(repr(float(cols[c][i])) for c in COLUMNS) for i in range(n)]
    text = "\n".join(lines) + "\n"
    if partial_line:  # a row being written as the file is read
        text += "4100,4.1,0.3"
    path.write_text(text)


def write_frames(outdir, chi_values) -> None:
    """VTU frames: a coarse sphere and a small cube sinking into it, curvature on the vesicle."""
    sphere = trimesh.creation.icosphere(subdivisions=2)
    cube = trimesh.creation.box(extents=(0.4, 0.4, 0.4))
    writer = FrameWriter(outdir)
    for k, chi in enumerate(chi_values):
        v = sphere.vertices.copy()
        v[:, 2] -= 0.3 * chi * np.exp(-((v[:, 0] ** 2 + v[:, 1] ** 2) / 0.1)) * (v[:, 2] > 0)
        h = 1.0 - 3.0 * chi * np.exp(-((v[:, 0] ** 2 + v[:, 1] ** 2) / 0.1)) * (v[:, 2] > 0)
        data = {"mean_curvature": h, "adhesion_distance": np.abs(v[:, 2] - 1), "force": np.zeros_like(v)}
        writer.write(1000 * k, 1.0 * k, v, sphere.faces, data, cube.vertices + [0, 0, 1.2 - 0.4 * chi], cube.faces)


def make_run(folder, *, status="completed", chi_end=0.8, case=None, summary=True, frames=False,
             partial_line=False, seed=0):
    """A synthetic run folder; returns its observables."""
    folder.mkdir(parents=True, exist_ok=True)
    raw = {"run": {"name": folder.name, "steps": 4000, "seed": seed}, "vesicle": {"vertices": 162}}
    for dotted, value in (case or {}).items():
        section, key = dotted.split(".")
        raw.setdefault(section, {})[key] = value
    (folder / "case.toml").write_text(load_case(raw).to_toml())
    cols = observables(chi_end, seed=seed)
    write_observables(folder / "observables.csv", cols, partial_line)
    if summary:
        final = {c: float(cols[c][-1]) for c in COLUMNS}
        (folder / "summary.json").write_text(json.dumps({
            "status": status, "steps": 4000, "wall_seconds": 8.0, "steps_per_second": 500.0,
            "n_vesicle_vertices": 162, "n_particle_vertices": 8, "final": final}))
    if frames:
        write_frames(folder, cols["wrapping_fraction"][::10])
    return cols


def write_manifest(sweep, jobs, keys):
    with open(sweep / "manifest.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["index", "job_id", "folder", *keys, "seed", "status", "steps", "slurm_job"])
        for i, (folder, params, status) in enumerate(jobs):
            w.writerow([i, f"{i:032x}", folder, *[params[k] if isinstance(params[k], str) else json.dumps(params[k])
                                                  for k in keys], 100 + i, status, "", ""])


@pytest.fixture
def grid(tmp_path):
    """A completed 3 x 2 sweep over u_mod and orientation, with a manifest; chi_end rises with u_mod."""
    sweep = tmp_path / "sweep"
    jobs = []
    for i, u in enumerate((2.0, 6.0, 10.0)):
        for j, o in enumerate(("side", "tip")):
            chi_end = {2.0: 0.05, 6.0: 0.6, 10.0: 0.95}[u] if o == "side" or u != 6.0 else 0.3
            folder = f"u_mod={u:g}_orientation={o}-{i}{j}"
            make_run(sweep / folder, chi_end=chi_end, seed=10 * i + j,
                     case={"adhesion.u_mod": u, "particle.shape": "rod", "particle.orientation": o})
            jobs.append((folder, {"adhesion.u_mod": u, "particle.orientation": o}, "completed"))
    write_manifest(sweep, jobs, ["adhesion.u_mod", "particle.orientation"])
    return sweep


def invoke(*args):
    return CliRunner().invoke(main, ["analyze", *map(str, args)])


# ---------------------------------------------------------------------------


def test_row_matches_summary_and_observables(tmp_path):
    cols = make_run(tmp_path / "a", chi_end=0.95, case={"adhesion.u_mod": 8.0})
    make_run(tmp_path / "b", chi_end=0.4, case={"adhesion.u_mod": 4.0})
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    row = summarize_runs([tmp_path / "a", tmp_path / "b"])[0]
    final = summary["final"]
    assert row["run"] == "a" and row["status"] == "completed" and row["steps"] == 4000
    assert row["chi_final"] == final["wrapping_fraction"]
    assert row["chi_max"] == cols["wrapping_fraction"].max()
    assert row["rotation_angle [rad]"] == final["rotation_angle"]
    assert row["axis_azimuth [rad]"] == final["axis_azimuth"]
    assert row["axis_polar [rad]"] == final["axis_polar"]
    assert row["reduced_volume"] == final["reduced_volume"]
    assert row["E_bend_norm"] == pytest.approx(final["energy_bending"] / (8 * math.pi * 0.01))
    assert row["E_bend [sim]"] == final["energy_bending"] and row["E_total [sim]"] == final["energy_total"]
    assert row["steps/s"] == summary["steps_per_second"]
    assert row["t_end [tau]"] == final["time"]
    assert row["state"] == "full"
    t, chi = cols["time"], cols["wrapping_fraction"]
    for level, key in ((0.5, "t_chi50 [tau]"), (0.9, "t_chi90 [tau]")):
        i = int(np.argmax(chi >= level))
        assert t[i - 1] < row[key] <= t[i]
        assert np.interp(row[key], t[i - 1:i + 1], chi[i - 1:i + 1]) == pytest.approx(level)


def test_table_crossing_times_by_hand(tmp_path):
    """t_chi50 and t_chi90 in the table, on a series that crosses both levels (and dips back
    below 0.5 before it reaches 0.9): the first crossing, linearly interpolated between the
    two log rows around it, worked out here by hand."""
    make_run(tmp_path / "a", chi_end=0.97)
    cols = observables(0.97, n=7)  # log rows at t = 0, 0.1, ..., 0.6 (step 100 x dt 0.001)
    chi = np.array([0.0, 0.2, 0.4, 0.7, 0.45, 0.92, 0.97])
    cols["wrapping_fraction"] = chi
    write_observables(tmp_path / "a" / "observables.csv", cols)
    np.testing.assert_allclose(cols["time"], [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6], rtol=0, atol=1e-15)
    # 0.5 is first reached between t = 0.2 (chi 0.4) and t = 0.3 (chi 0.7):
    #   t50 = 0.2 + (0.5 - 0.4) / (0.7 - 0.4) * 0.1 = 0.2 + 0.1 / 3 = 0.23333...
    # 0.9 between t = 0.4 (chi 0.45) and t = 0.5 (chi 0.92):
    #   t90 = 0.4 + (0.9 - 0.45) / (0.92 - 0.45) * 0.1 = 0.4 + 0.045 / 0.47 = 0.495744680851...
    t50, t90 = 0.2 + 0.1 / 3, 0.4 + 0.045 / 0.47
    assert t50 == pytest.approx(0.233333333333, abs=1e-12) and t90 == pytest.approx(0.495744680851, abs=1e-12)
    row = summarize_runs([tmp_path / "a"])[0]
    assert row["t_chi50 [tau]"] == pytest.approx(t50, rel=1e-12)
    assert row["t_chi90 [tau]"] == pytest.approx(t90, rel=1e-12)
    shown = json.loads(invoke(tmp_path / "a", "--format", "json").stdout)[0]
    assert shown["t_chi50 [tau]"] == pytest.approx(t50, rel=1e-12)
    assert shown["t_chi90 [tau]"] == pytest.approx(t90, rel=1e-12)


def test_crossing_time_and_states():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert crossing_time(t, np.array([0.0, 0.2, 0.6, 1.0]), 0.5) == pytest.approx(1.75)
    assert crossing_time(t, np.array([0.6, 0.7, 0.8, 0.9]), 0.5) == 0.0
    assert crossing_time(t, np.array([0.0, 0.2, 0.3, 0.4]), 0.5) is None
    assert state_of(UNWRAPPED_BELOW - 1e-9) == "unwrapped" and state_of(UNWRAPPED_BELOW) == "partial"
    assert state_of(FULL_AT - 1e-9) == "partial" and state_of(FULL_AT) == "full" and state_of(None) is None


def test_varied_parameters_found_by_diffing_cases(tmp_path):
    make_run(tmp_path / "r1", case={"adhesion.u_mod": 2.0, "particle.mass_ratio": 1e-4}, seed=1)
    make_run(tmp_path / "r2", case={"adhesion.u_mod": 6.0, "particle.mass_ratio": 1e-3}, seed=2)
    rows = summarize_runs([tmp_path / "r1", tmp_path / "r2"])
    params = [k for k in rows[0] if "." in k]
    assert params == ["particle.mass_ratio", "adhesion.u_mod"]  # case order; seed ignored without noise
    assert [r["adhesion.u_mod"] for r in rows] == [2.0, 6.0]
    one = summarize_runs([tmp_path / "r1"])
    assert not [k for k in one[0] if "." in k]


def test_sweep_manifest_gives_grid_order_and_every_job(grid):
    rows = summarize_runs([grid])
    assert len(rows) == 6
    assert [k for k in rows[0] if "." in k] == ["adhesion.u_mod", "particle.orientation"]
    for row in rows:
        summary = json.loads((grid / row["run"] / "summary.json").read_text())
        assert row["chi_final"] == summary["final"]["wrapping_fraction"]
    assert [r["state"] for r in rows] == ["unwrapped", "unwrapped", "partial", "partial", "full", "full"]


def test_formats_parse(grid):
    rows = summarize_runs([grid])
    parsed = list(csv.DictReader(io.StringIO(format_table(rows, "csv"))))
    assert len(parsed) == 6 and list(parsed[0]) == list(rows[0])
    assert float(parsed[0]["chi_final"]) == rows[0]["chi_final"]  # full precision
    assert json.loads(format_table(rows, "json")) == json.loads(json.dumps(rows))
    md = format_table(rows, "markdown").splitlines()
    assert len(md) == 8 and all(line.startswith("|") and line.endswith("|") for line in md)
    assert set(md[1]) <= set("|-:") and md[0].count("|") == md[2].count("|")
    table = format_table(rows, "table").splitlines()
    assert len(table) == 8 and set(table[1]) <= {"-", " "}
    start = table[0].index("chi_final")
    assert all(line[start - 1] == " " for line in table[2:])  # columns line up
    assert "path" not in table[0] and "path" in parsed[0]


def test_cli_formats(grid):
    for fmt in ("table", "csv", "json", "markdown"):
        res = invoke(grid, "--format", fmt)
        assert res.exit_code == 0, res.output
    assert len(json.loads(invoke(grid, "--format", "json").stdout)) == 6


def test_physical_units(tmp_path):
    make_run(tmp_path / "a", chi_end=0.95, case={"adhesion.u_mod": 8.0})
    make_run(tmp_path / "b", chi_end=0.95, case={"adhesion.u_mod": 9.0, "units.time_s": 1.0,
                                                  "units.energy_kBT": 40.0})
    sim = summarize_runs([tmp_path / "a", tmp_path / "b"])
    phys = summarize_runs([tmp_path / "a", tmp_path / "b"], units="physical")
    assert {"t_chi50 [s]", "t_chi90 [s]", "t_end [s]", "E_bend [kBT]", "E_total [kBT]"} <= set(phys[0])
    assert phys[0]["t_chi50 [s]"] == pytest.approx(sim[0]["t_chi50 [tau]"] * 0.05)
    assert phys[0]["E_bend [kBT]"] == pytest.approx(sim[0]["E_bend [sim]"] * 2000.0)  # 0.01 sim = 20 kBT
    assert phys[1]["t_chi50 [s]"] == pytest.approx(sim[1]["t_chi50 [tau]"] * 1.0)
    assert phys[1]["E_bend [kBT]"] == pytest.approx(sim[1]["E_bend [sim]"] * 4000.0)
    assert phys[0]["E_bend_norm"] == sim[0]["E_bend_norm"] and phys[0]["chi_final"] == sim[0]["chi_final"]
    header = invoke(tmp_path / "a", "--units", "physical", "--format", "csv").stdout.splitlines()[0]
    assert "t_chi50 [s]" in header and "E_bend [kBT]" in header


def test_a_non_default_bending_modulus(tmp_path):
    """vesicle.kappa_b = 0.02 (a 40 kBT membrane in the shared energy unit, docs/analyze.md):
    E_bend_norm divides by the run's own 8 pi kappa_b, while the physical energy unit stays
    20 kBT per 0.01 simulation units (KAPPA_B_REF), so E_bend [kBT] is 2000 E_bend [sim]."""
    make_run(tmp_path / "stiff", chi_end=0.9, case={"vesicle.kappa_b": 0.02})
    final = json.loads((tmp_path / "stiff" / "summary.json").read_text())["final"]
    (sim,), (phys,) = summarize_runs([tmp_path / "stiff"]), summarize_runs([tmp_path / "stiff"], units="physical")
    e = final["energy_bending"]
    assert sim["E_bend_norm"] == pytest.approx(e / (8 * math.pi * 0.02))
    assert sim["E_bend_norm"] == pytest.approx(0.5 * e / (8 * math.pi * 0.01))  # not the default's
    assert phys["E_bend [kBT]"] == pytest.approx(e * 2000.0) and phys["E_bend_norm"] == sim["E_bend_norm"]


def test_where_and_sort(grid):
    rows = summarize_runs([grid])
    assert {r["adhesion.u_mod"] for r in filter_rows(rows, ["adhesion.u_mod>=6"])} == {6.0, 10.0}
    assert [r["run"] for r in filter_rows(rows, ["state=full"])] == [r["run"] for r in rows[4:]]
    both = filter_rows(rows, ["adhesion.u_mod>=6", "particle.orientation=tip", "chi_final<0.5"])
    assert [(r["adhesion.u_mod"], r["particle.orientation"]) for r in both] == [(6.0, "tip")]
    assert len(filter_rows(rows, ["state!=full"])) == 4
    ordered = sort_rows(rows, "chi_final", descending=True)
    assert [r["chi_final"] for r in ordered] == sorted((r["chi_final"] for r in rows), reverse=True)
    assert [r["state"] for r in sort_rows(rows, "state")] == ["unwrapped"] * 2 + ["partial"] * 2 + ["full"] * 2
    assert sort_rows(rows, "t_chi50")[-1]["t_chi50 [tau]"] is None  # blanks last

    res = invoke(grid, "--where", "adhesion.u_mod>=6", "--where", "state=full", "--sort", "chi_final",
                 "--format", "json")
    assert res.exit_code == 0, res.output
    assert [r["adhesion.u_mod"] for r in json.loads(res.stdout)] == [10.0, 10.0]
    # a key that does not vary still filters
    res = invoke(grid, "--where", "vesicle.vertices=162", "--format", "json")
    assert res.exit_code == 0 and len(json.loads(res.stdout)) == 6
    for bad in (["--where", "nonsense>1"], ["--where", "chi_final~1"], ["--sort", "nope"]):
        res = invoke(grid, *bad)
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.output


def test_phase_table(grid):
    rows = summarize_runs([grid])
    table = phase_table(rows, "adhesion.u_mod", "particle.orientation")
    assert table == [
        {"adhesion.u_mod": 2.0, "particle.orientation=side": "unwrapped", "particle.orientation=tip": "unwrapped"},
        {"adhesion.u_mod": 6.0, "particle.orientation=side": "partial", "particle.orientation=tip": "partial"},
        {"adhesion.u_mod": 10.0, "particle.orientation=side": "full", "particle.orientation=tip": "full"},
    ]
    res = invoke(grid, "--phase", "adhesion.u_mod", "particle.orientation", "--format", "csv")
    assert res.exit_code == 0, res.output
    parsed = list(csv.DictReader(io.StringIO(res.stdout)))
    assert [r["particle.orientation=side"] for r in parsed] == ["unwrapped", "partial", "full"]
    res = invoke(grid, "--phase", "adhesion.u_mod", "particle.orientation")
    assert res.exit_code == 0 and "full" in res.stdout.splitlines()[-1]


def test_sweep_with_unfinished_jobs(tmp_path):
    sweep = tmp_path / "sweep"
    make_run(sweep / "done", chi_end=0.95, case={"adhesion.u_mod": 8.0})
    make_run(sweep / "live", summary=False, partial_line=True, case={"adhesion.u_mod": 6.0})
    make_run(sweep / "stopped", status="interrupted", chi_end=0.3, case={"adhesion.u_mod": 4.0})
    make_run(sweep / "blown", status="unstable", case={"adhesion.u_mod": 10.0})
    summary = json.loads((sweep / "blown" / "summary.json").read_text())
    summary["final"]["wrapping_fraction"] = float("nan")
    (sweep / "blown" / "summary.json").write_text(json.dumps(summary))
    make_run(sweep / "crashed", summary=False, case={"adhesion.u_mod": 12.0})
    (sweep / "queued").mkdir()  # prepared by the sweep, never started
    jobs = [("done", {"adhesion.u_mod": 8.0}, "completed"), ("live", {"adhesion.u_mod": 6.0}, "running"),
            ("stopped", {"adhesion.u_mod": 4.0}, "interrupted"), ("blown", {"adhesion.u_mod": 10.0}, "unstable"),
            ("crashed", {"adhesion.u_mod": 12.0}, "failed"), ("queued", {"adhesion.u_mod": 2.0}, "pending"),
            ("absent", {"adhesion.u_mod": 1.0}, "pending")]
    write_manifest(sweep, jobs, ["adhesion.u_mod"])
    res = invoke(sweep, "--format", "json")
    assert res.exit_code == 0, res.output
    rows = {r["run"]: r for r in json.loads(res.stdout)}
    assert {k: r["status"] for k, r in rows.items()} == {
        "done": "completed", "live": "running", "stopped": "interrupted", "blown": "unstable",
        "crashed": "failed", "queued": "pending", "absent": "pending"}
    assert rows["queued"]["adhesion.u_mod"] == 2.0 and rows["queued"]["chi_final"] is None
    assert rows["live"]["chi_final"] is not None and rows["live"]["steps"] == 4000  # half line skipped
    assert rows["blown"]["chi_final"] is None and rows["blown"]["state"] is None
    res = invoke(sweep)
    assert res.exit_code == 0 and "running" in res.stdout and "pending" in res.stdout
    res = invoke(sweep, "--phase", "adhesion.u_mod", "run", "--format", "json")
    assert res.exit_code == 0, res.output
    res = invoke(sweep, "--plot", tmp_path / "figs")
    assert res.exit_code == 0, res.output
    # without summary.json and outside a sweep, a run that has logged rows is "running"
    assert summarize_runs([sweep / "live"])[0]["status"] == "running"
    # a folder of runs and sweeps (runs/): its runs, then each sweep's jobs
    make_run(tmp_path / "single", case={"adhesion.u_mod": 3.0})
    assert [r["run"] for r in summarize_runs([tmp_path])] == ["single"] + [j[0] for j in jobs]


def test_bad_paths_exit_2(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "file.txt").write_text("hello")
    for bad in (tmp_path / "missing", tmp_path / "empty", tmp_path / "file.txt"):
        res = invoke(bad)
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and str(bad) in lines[0] and "not a vwsim run or sweep folder" in lines[0]


def test_every_plot_kind_from_synthetic_runs(tmp_path):
    paths = []
    for scheme in ("vertex_to_surface", "vertex_to_vertex"):
        for i, chi0 in enumerate((0.3, 0.6, 0.9)):
            path = tmp_path / f"{scheme}-{i}"
            make_run(path, chi_end=chi0, frames=(i == 2 and scheme == "vertex_to_surface"),
                     case={"adhesion.scheme": scheme, "umbrella.k": 10.0, "umbrella.chi0": chi0,
                           "particle.shape": "sphere"})
            paths.append(path)
    files = make_plots(paths, tmp_path / "figs", units="physical", snapshot_times=[0.0, 0.1])
    names = sorted(p.name for p in files)
    assert names == sorted(PLOTS + ("snapshot_vertex_to_surface-2.png",))
    for p in files:
        assert p.stat().st_size > 20_000, p


# ---------------------------------------------------------------------------
# real simulations: not skipped; if run_case cannot run yet, this fails and says why

REAL = """
base = "case.toml"
[grid]
"adhesion.u_mod" = [4.0, 8.0]
"""

REAL_CASE = """
[run]
steps = 200
dt = 0.002
log_every = 20
frame_every = 100
checkpoint_every = 0
[vesicle]
vertices = 162
[particle]
shape = "sphere"
vertices = 162
gap = 0.005
mass_ratio = 1e-3
[adhesion]
rho = 0.05
[umbrella]
k = 1.0
chi0 = 0.3
"""


def test_real_sweep(tmp_path):
    """A real two-job sweep (vwsim sweep): the table matches each job's files and every plot is drawn."""
    from vwsim.io.observables import read_observables

    (tmp_path / "case.toml").write_text(REAL_CASE)
    (tmp_path / "grid.toml").write_text(REAL)
    sweep = tmp_path / "sweep"
    res = CliRunner().invoke(main, ["sweep", str(tmp_path / "grid.toml"), "-o", str(sweep)])
    assert res.exit_code == 0, res.output
    res = invoke(sweep, "--format", "json", "--plot", tmp_path / "figs")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["adhesion.u_mod"] for r in rows] == [4.0, 8.0]
    for row in rows:
        summary = json.loads((sweep / row["run"] / "summary.json").read_text())
        obs = read_observables(sweep / row["run"] / "observables.csv")
        assert row["status"] == summary["status"] == "completed" and row["steps"] == summary["steps"]
        assert row["chi_final"] == summary["final"]["wrapping_fraction"]
        assert row["chi_max"] == obs["wrapping_fraction"].max()
        assert row["rotation_angle [rad]"] == summary["final"]["rotation_angle"]
        assert row["reduced_volume"] == summary["final"]["reduced_volume"]
        assert row["E_bend_norm"] == pytest.approx(summary["final"]["energy_bending"] / (8 * math.pi * 0.01))
        assert row["steps/s"] == summary["steps_per_second"]
        t, chi = obs["time"], obs["wrapping_fraction"]
        if chi.max() < 0.5:  # these short runs stay below 0.5 (the crossing: test_table_crossing_times_by_hand)
            assert row["t_chi50 [tau]"] is None
        else:
            i = int(np.argmax(chi >= 0.5))
            assert t[i - 1] < row["t_chi50 [tau]"] <= t[i]
            assert np.interp(row["t_chi50 [tau]"], t[i - 1:i + 1], chi[i - 1:i + 1]) == pytest.approx(0.5)
    for name in PLOTS + tuple(f"snapshot_{r['run']}.png" for r in rows):
        assert (tmp_path / "figs" / name).stat().st_size > 20_000, name


def test_state_reads_engulfed_and_flags_chi_beyond_the_shell_as_suspect():
    from vwsim.analysis.tables import chi_limit, state_of

    # (1 + rho / R_eff)^2 with R_eff = sqrt(A_p / 4 pi): a sphere of radius 0.2 and rho 0.01
    assert chi_limit(0.01, 4 * math.pi * 0.04) == pytest.approx(1.05**2, rel=1e-12)
    assert chi_limit(None, 1.0) == 1.0
    lim = 1.05**2
    assert state_of(0.8, engulfed=1.0, limit=lim) == "full"  # a bridged cube: engulfed below chi 0.9
    assert state_of(0.93, engulfed=0.0, limit=lim) == "partial"  # chi high, neck still open
    assert state_of(0.93) == "full"  # a run without the coverage columns: chi decides
    assert state_of(2.14, engulfed=1.0, limit=lim) == "suspect"  # vertices crowding onto the particle
    assert state_of(0.05, engulfed=0.0, limit=lim) == "unwrapped"


def test_rows_carry_coverage_and_the_suspect_state(tmp_path):
    make_run(tmp_path / "a", chi_end=0.95, case={"adhesion.rho": 0.01})
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    summary["final"]["wrapping_fraction"] = 1.5  # beyond any shell around a particle of area 0.5
    summary["particle_area"] = 0.5
    (tmp_path / "a" / "summary.json").write_text(json.dumps(summary))
    row = summarize_runs([tmp_path / "a"])[0]
    assert row["coverage"] == summary["final"]["coverage"] and row["engulfed"] == 1.0
    assert row["state"] == "suspect"
