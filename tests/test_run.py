"""`vwsim run`: outputs of the contract, bit-identical resume, atomic checkpoints, signals, guards."""
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import meshio
import numpy as np
import pytest
from click.testing import CliRunner

from vwsim.cli import main
from vwsim.io.frames import read_frames
from vwsim.io.observables import COLUMNS, read_observables
from vwsim.run import run_case

SMALL = """
[run]
name = "small"
steps = {steps}
dt = 0.002
log_every = 20
frame_every = 100
checkpoint_every = {ckpt}
seed = 7
[vesicle]
vertices = 162
[particle]
shape = "sphere"
vertices = 162
gap = 0.005
mass_ratio = 1e-3
[adhesion]
u_mod = 6.0
rho = 0.05
[thermal]
kT = {kT}
"""


def write_case(tmp_path, steps=300, ckpt=100, kT=0.0, name="case.toml"):
    path = tmp_path / name
    path.write_text(SMALL.format(steps=steps, ckpt=ckpt, kT=kT))
    return path


def test_run_writes_every_contract_output(tmp_path):
    case = write_case(tmp_path)
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(tmp_path / "out"), "--quiet"])
    assert res.exit_code == 0, res.output
    out = tmp_path / "out"
    assert "final wrapping fraction" in res.output and str(out) in res.output
    for name in ("case.toml", "observables.csv", "checkpoint.h5", "summary.json", "trajectory.pvd"):
        assert (out / name).is_file(), name
    obs = read_observables(out / "observables.csv")
    assert set(COLUMNS) <= set(obs)
    assert list(obs["step"]) == list(range(0, 301, 20))
    parts = [k for k in obs if k.startswith("energy_") and k not in ("energy_total",)]
    assert np.allclose(sum(obs[k] for k in parts), obs["energy_total"], rtol=1e-12, atol=1e-14)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 300
    assert summary["n_vesicle_vertices"] == 162
    assert summary["final"]["step"] == 300
    for key in ("wall_seconds", "steps_per_second", "n_particle_vertices"):
        assert key in summary


def test_frames_show_moving_vesicle_and_particle(tmp_path):
    case = write_case(tmp_path)
    run_case(case, tmp_path / "out")
    frames = read_frames(tmp_path / "out")
    vesicle = [f for t, part, f in frames if part == 0]
    particle = [f for t, part, f in frames if part == 1]
    assert len(vesicle) == len(particle) == 4  # steps 0, 100, 200, 300
    first, last = meshio.read(vesicle[0]), meshio.read(vesicle[-1])
    assert not np.allclose(first.points, last.points)
    for key in ("mean_curvature", "adhesion_distance", "force"):
        assert key in last.point_data
    # the frame's positions are the state's to the bit (its colour data are float32)
    with h5py.File(tmp_path / "out" / "checkpoint.h5") as ck:
        assert np.array_equal(last.points, ck["x"][()])
        assert np.array_equal(last.cells_dict["triangle"], ck["faces"][()])
    p0, p1 = meshio.read(particle[0]), meshio.read(particle[-1])
    assert p0.points.shape == p1.points.shape and not np.allclose(p0.points, p1.points)


@pytest.mark.parametrize("kT", [0.0, 1e-4])
def test_resume_is_bit_identical(tmp_path, kT):
    full = run_case(write_case(tmp_path, kT=kT, name="a.toml"), tmp_path / "full")
    part = run_case(write_case(tmp_path, kT=kT, name="a.toml"), tmp_path / "part", steps=200)
    assert part.steps == 200
    resumed = run_case(write_case(tmp_path, kT=kT, name="a.toml"), tmp_path / "part", resume=True, steps=300)
    a = (tmp_path / "full" / "observables.csv").read_bytes()
    b = (tmp_path / "part" / "observables.csv").read_bytes()
    assert a == b  # bytes: the rows kept on resume end as the new ones do ("\n", not csv's "\r\n")
    with h5py.File(tmp_path / "full" / "checkpoint.h5") as f, h5py.File(tmp_path / "part" / "checkpoint.h5") as g:
        for key in ("x", "v", "faces", "c", "q", "Lb"):
            assert np.array_equal(f[key][()], g[key][()]), key
    assert resumed.summary["final"] == full.summary["final"]


def test_resume_of_completed_run_changes_nothing(tmp_path):
    case = write_case(tmp_path, steps=100)
    run_case(case, tmp_path / "out")
    before = (tmp_path / "out" / "observables.csv").read_text()
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(tmp_path / "out"), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "observables.csv").read_text() == before


def test_resume_without_checkpoint_starts_from_the_beginning(tmp_path):
    res = run_case(write_case(tmp_path, steps=60), tmp_path / "fresh", resume=True)
    assert res.status == "completed" and res.steps == 60


def test_resume_refuses_a_changed_case(tmp_path):
    case = write_case(tmp_path, steps=60)
    run_case(case, tmp_path / "out")
    case.write_text(case.read_text().replace("u_mod = 6.0", "u_mod = 8.0"))
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(tmp_path / "out"), "--resume", "--steps", "100"])
    assert res.exit_code == 2 and "different case" in res.output
    assert "adhesion.u_mod differ" in res.output  # names the key that changed, and only it
    assert "vesicle." not in res.output


def _spawn_run(case, out, *extra):
    env = dict(os.environ)
    return subprocess.Popen([sys.executable, "-m", "vwsim.cli", "run", str(case), "-o", str(out), "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


def _wait_for(path, timeout=120):
    t0 = time.time()
    while not path.exists():
        if time.time() - t0 > timeout:
            raise TimeoutError(path)
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_sigterm_checkpoints_and_resume_finishes(tmp_path, sig):
    """SIGTERM (a scheduler's stop) and SIGINT (Ctrl-C) both end the run with exit 130, a
    checkpoint and an 'interrupted' summary, and a resume finishes it."""
    case = write_case(tmp_path, steps=200000, ckpt=0)
    out = tmp_path / "out"
    proc = _spawn_run(case, out)
    _wait_for(out / "observables.csv")
    time.sleep(1.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode(errors="replace")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    step = summary["steps"]
    assert 0 < step < 200000
    with h5py.File(out / "checkpoint.h5") as f:
        assert json.loads(f.attrs["step"]) == step
    res = run_case(case, out, resume=True, steps=step + 40)
    assert res.status == "completed" and res.steps == step + 40


def test_kill_9_leaves_a_readable_checkpoint(tmp_path):
    case = write_case(tmp_path, steps=10**7, ckpt=20)
    out = tmp_path / "out"
    proc = _spawn_run(case, out)
    _wait_for(out / "checkpoint.h5")
    for _ in range(5):  # kill at arbitrary moments, checkpoints being written every 20 steps
        time.sleep(0.37)
        with h5py.File(out / "checkpoint.h5") as f:
            assert f["x"].shape == (162, 3)
    proc.kill()
    proc.wait(timeout=30)
    with h5py.File(out / "checkpoint.h5") as f:
        step = json.loads(f.attrs["step"])
        assert f["x"].shape == (162, 3) and step > 0
    res = run_case(case, out, resume=True, steps=step + 20)
    assert res.status == "completed"


def test_divergence_exits_3_after_saving_state(tmp_path):
    case = write_case(tmp_path, steps=500)
    case.write_text(case.read_text().replace("dt = 0.002", "dt = 0.5"))
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(tmp_path / "out"), "--quiet"])
    assert res.exit_code == 3, res.output
    assert "step" in res.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "unstable" and "error" in summary
    assert (tmp_path / "out" / "checkpoint.h5").is_file()


def test_python_api_returns_observables(tmp_path):
    res = run_case(write_case(tmp_path, steps=40), tmp_path / "api")
    obs = res.observables
    assert obs["step"][-1] == 40 and 0.0 <= res.wrapping_fraction <= 1.05


def _naive_max_dihedral_deg(x, faces):
    """Largest angle between the unit normals of two faces sharing an edge, in degrees."""
    normals = np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    by_edge = {}
    for f, face in enumerate(faces):
        for k in range(3):
            by_edge.setdefault(tuple(sorted((face[k], face[(k + 1) % 3]))), []).append(f)
    cos = [normals[a] @ normals[b] for a, b in by_edge.values()]
    return float(np.degrees(np.arccos(np.clip(min(cos), -1.0, 1.0))))


def test_max_dihedral_is_the_largest_angle_between_neighbouring_faces_and_sees_a_fold(tmp_path):
    from vwsim.config import load_case
    from vwsim.dynamics.simulation import Simulation
    from vwsim.assemble import build_case_meshes

    case = load_case(write_case(tmp_path))
    sim = Simulation.from_case(case, build_case_meshes(case))
    faces = sim.topology.faces
    rng = np.random.default_rng(3)
    sim.x += rng.normal(0.0, 0.02, sim.x.shape)
    sim.compute_forces()
    assert 10.0 < sim.max_dihedral_deg() == pytest.approx(_naive_max_dihedral_deg(sim.x, faces), abs=1e-9)
    # fold face 0 onto its neighbour: turn its first corner about the opposite edge
    i, j, k = faces[0]
    axis = (sim.x[k] - sim.x[j]) / np.linalg.norm(sim.x[k] - sim.x[j])
    step = 0.01  # radians per turn, up to a full turn
    for _ in range(int(2 * np.pi / step)):
        r = sim.x[i] - sim.x[j]
        turned = r * np.cos(step) + np.cross(axis, r) * np.sin(step) + axis * (axis @ r) * (1 - np.cos(step))
        sim.x[i] = sim.x[j] + turned
        sim.compute_forces()
        if _naive_max_dihedral_deg(sim.x, faces) > 172.0:
            break
    assert sim.max_dihedral_deg() > 172.0
    assert sim.observables()["max_dihedral_deg"] == sim.max_dihedral_deg()


def test_a_fold_stops_the_run_with_exit_3(tmp_path, monkeypatch):
    """The guard at each log row (the limit lowered so that the plain sphere trips it)."""
    import vwsim.run

    monkeypatch.setattr(vwsim.run, "FOLD_LIMIT_DEG", 1.0)
    res = CliRunner().invoke(main, ["run", str(write_case(tmp_path)), "-o", str(tmp_path / "out"), "--quiet"])
    assert res.exit_code == 3, res.output
    assert "membrane folded" in res.output and "step 20" in res.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "unstable" and "folded" in summary["error"]


def test_resume_of_a_run_with_an_older_column_set_keeps_one_table(tmp_path):
    """A run whose observables.csv lacks a newer column resumes into one consistent table."""
    case = write_case(tmp_path, steps=200, ckpt=100)
    out = tmp_path / "out"
    run_case(case, out)
    csv_path = out / "observables.csv"
    lines = csv_path.read_text().splitlines()
    header = lines[0].split(",")
    drop = header.index("max_dihedral_deg")
    old = [",".join(v for n, v in enumerate(line.split(",")) if n != drop) for line in lines if line]
    csv_path.write_text("\n".join(old) + "\n")  # the 200 steps, as an older vwsim wrote them
    case.write_text(case.read_text().replace("steps = 200", "steps = 300"))
    run_case(case, out, resume=True)
    obs = read_observables(csv_path)
    assert list(obs) == list(COLUMNS)
    assert obs["step"][-1] == 300 and np.all(np.diff(obs["step"]) == 20)
    assert np.all(np.isnan(obs["max_dihedral_deg"][obs["step"] <= 200]))
    assert np.all(obs["max_dihedral_deg"][obs["step"] > 200] > 0.0)


def test_a_folder_another_run_is_writing_to_is_refused_with_exit_2(tmp_path):
    from vwsim.run import folder_is_running, run_lock

    case = write_case(tmp_path, steps=40)
    out = tmp_path / "out"
    out.mkdir()
    assert not folder_is_running(out)
    with run_lock(out):
        assert folder_is_running(out)
        res = CliRunner().invoke(main, ["run", str(case), "-o", str(out), "--quiet"])
        assert res.exit_code == 2, res.output
        assert f"pid {os.getpid()}" in res.output and "another vwsim run" in res.output
        assert not (out / "observables.csv").exists()
    assert not folder_is_running(out)
    assert run_case(case, out).status == "completed"


def test_a_resumed_run_drops_the_old_summary_while_it_runs(tmp_path):
    """An 'interrupted' summary from an earlier stop must not outlive the run that resumes it
    (a hard kill of that run would leave it claiming the old step)."""
    case = write_case(tmp_path, steps=100, ckpt=50)
    out = tmp_path / "out"
    run_case(case, out, steps=50)
    assert json.loads((out / "summary.json").read_text())["steps"] == 50
    seen = []
    run_case(case, out, resume=True, progress=lambda *a: seen.append((out / "summary.json").exists()))
    assert seen and not any(seen)
    assert json.loads((out / "summary.json").read_text())["steps"] == 100


def test_one_thread_and_two_give_the_same_run(tmp_path):
    """The parallel kernels cut their work into fixed chunks, so run.threads changes the
    speed only: the observables agree to the last digit. Always 1 against 2 (tests/conftest.py
    gives numba a pool of two even on one core)."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip(f"numba's pool has {numba.config.NUMBA_NUM_THREADS} thread "
                    "(NUMBA_NUM_THREADS set below 2 before pytest started): no 2 to compare with 1")
    out = {}
    for n in (1, 2):
        path = write_case(tmp_path, steps=120, name=f"t{n}.toml")
        path.write_text(path.read_text().replace("seed = 7", f"seed = 7\nthreads = {n}"))
        res = run_case(path, tmp_path / f"t{n}")
        assert res.summary["threads"] == n
        out[n] = (tmp_path / f"t{n}" / "observables.csv").read_text()
    assert out[1] == out[2]


def _with_stop(path, stop_at_chi):
    """The case file at ``path`` with run.stop_at_chi set (in place)."""
    text = path.read_text().replace("[run]\n", f"[run]\nstop_at_chi = {stop_at_chi}\n", 1)
    path.write_text(text)
    return path


def test_stop_at_chi_ends_the_run_at_the_first_log_row_past_it_and_resume_respects_it(tmp_path):
    full = run_case(write_case(tmp_path, steps=600, name="full.toml"), tmp_path / "full")
    chi = read_observables(tmp_path / "full" / "observables.csv")["wrapping_fraction"]
    assert full.status == "completed" and chi[-1] > 0.05
    target = 0.5 * (chi[0] + chi[-1])
    first = int(np.argmax(chi >= target))  # the first log row at or past the target
    assert 0 < first < len(chi) - 1
    stopped = run_case(_with_stop(write_case(tmp_path, steps=600, name="stop.toml"), target), tmp_path / "stop")
    assert stopped.status == "completed" and stopped.steps == 20 * first
    assert "stopped" in stopped.summary and f"{target:g}" in stopped.summary["stopped"]
    assert stopped.summary["final"]["wrapping_fraction"] >= target
    lines = (tmp_path / "stop" / "observables.csv").read_text().splitlines()
    assert lines == (tmp_path / "full" / "observables.csv").read_text().splitlines()[:first + 2]
    with h5py.File(tmp_path / "stop" / "checkpoint.h5") as f:
        assert int(f.attrs["step"]) == stopped.steps
    # a resume of the same case has nothing to do; with the stop removed it runs on, and ends
    # where the uninterrupted run did
    again = run_case(tmp_path / "stop.toml", tmp_path / "stop", resume=True)
    assert again.steps == stopped.steps
    assert (tmp_path / "stop" / "observables.csv").read_text().splitlines() == lines
    on = run_case(_with_stop(write_case(tmp_path, steps=600, name="on.toml"), 0.0), tmp_path / "stop", resume=True)
    assert on.steps == 600 and on.summary["final"] == full.summary["final"]


def test_a_sweep_skips_a_job_that_stopped_at_chi(tmp_path):
    from vwsim.sweep import job_state

    job = tmp_path / "job"
    run_case(_with_stop(write_case(tmp_path, steps=600), 0.01), job)
    assert job_state(job, 600)[2] == "skip"


def _with_run_keys(path, **keys):
    """The case file at ``path`` with [run] keys added (in place)."""
    lines = "".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}\n" for k, v in keys.items())
    path.write_text(path.read_text().replace("[run]\n", "[run]\n" + lines, 1))
    return path


def test_settle_window_ends_the_run_once_chi_stays_within_the_tolerance(tmp_path):
    full = run_case(write_case(tmp_path, steps=600, name="full.toml"), tmp_path / "full")
    obs = read_observables(tmp_path / "full" / "observables.csv")
    t, chi = obs["time"], obs["wrapping_fraction"]
    window, tol = 0.2, 0.02
    # the first logged row at which the run has lasted the window and max - min of chi over
    # the rows within the window is below tol, worked out here on the full run's rows
    expect = next(k for k in range(len(t)) if t[k] - t[0] >= window - 1e-12 and
                  np.ptp(chi[(t >= t[k] - window - 1e-12) & (t <= t[k])]) < tol)
    assert 0 < expect < len(t) - 1, "the case must settle inside the run for the test to mean anything"
    stopped = run_case(_with_run_keys(write_case(tmp_path, steps=600, name="s.toml"), settle_window=window,
                                      settle_tol=tol), tmp_path / "s")
    assert stopped.status == "completed" and stopped.steps == int(obs["step"][expect])
    assert stopped.summary["stopped"].startswith("settled")
    assert stopped.summary["stop_rule"]["settle_window"] == window
    # resumed with the same stop: nothing to do; with the window removed it runs on to the end
    again = run_case(tmp_path / "s.toml", tmp_path / "s", resume=True)
    assert again.steps == stopped.steps
    on = run_case(write_case(tmp_path, steps=600, name="on.toml"), tmp_path / "s", resume=True)
    assert on.steps == 600 and on.summary["final"] == full.summary["final"]


def test_settle_window_counts_rows_from_before_a_resume(tmp_path):
    """A window that straddles a checkpoint stops where the uninterrupted run stops."""
    keys = dict(settle_window=0.2, settle_tol=0.02)
    whole = run_case(_with_run_keys(write_case(tmp_path, steps=600, name="w.toml"), **keys), tmp_path / "w")
    assert whole.summary.get("stopped")
    first = whole.steps - 40  # a checkpoint inside the window (the case checkpoints every 100 steps)
    part = _with_run_keys(write_case(tmp_path, steps=600, ckpt=20, name="p.toml"), **keys)
    run_case(part, tmp_path / "p", steps=first)
    resumed = run_case(part, tmp_path / "p", resume=True)
    assert resumed.steps == whole.steps
    assert resumed.summary["final"] == whole.summary["final"]


def test_stop_when_engulfed_ends_the_run_at_the_first_engulfed_row(tmp_path):
    path = write_case(tmp_path, steps=600, name="e.toml")
    run_case(path, tmp_path / "ref")
    eng = read_observables(tmp_path / "ref" / "observables.csv")["engulfed"]
    path = _with_run_keys(path, stop_when_engulfed=True)
    res = run_case(path, tmp_path / "e")
    if eng.max() < 1:
        assert res.steps == 600 and not res.summary.get("stopped")
    else:
        first = int(np.argmax(eng >= 1))
        assert res.steps == 20 * first and res.summary["stopped"].startswith("engulfed")


# ---------------------------------------------------------------------------
# `vwsim run`: exit 2 for inputs it cannot use, one line, no traceback


def _run_cli(*args):
    return CliRunner().invoke(main, ["run", *map(str, args), "--quiet"])


def _one_error_line(res):
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1, res.output
    return lines[0]


def test_run_of_a_missing_case_file_exits_2(tmp_path):
    line = _one_error_line(_run_cli(tmp_path / "nope.toml", "-o", tmp_path / "out"))
    assert "nope.toml" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("content, why", [
    (b"solid nothing\nthis is not an stl\n", "not a mesh"),
    (b"", "empty"),
])
def test_run_with_a_defective_particle_mesh_exits_2(tmp_path, content, why):
    (tmp_path / "broken.stl").write_bytes(content)
    case = write_case(tmp_path, steps=20)
    case.write_text(case.read_text().replace('shape = "sphere"', 'shape = "broken.stl"'))
    line = _one_error_line(_run_cli(case, "-o", tmp_path / "out"))
    assert "particle.shape" in line or "broken.stl" in line, line
    assert not (tmp_path / "out" / "observables.csv").exists()


def test_run_with_an_open_particle_mesh_exits_2(tmp_path):
    """A mesh that loads but is no closed surface (one face of a cube removed)."""
    import trimesh

    box = trimesh.creation.box(extents=(0.3, 0.3, 0.3))
    trimesh.Trimesh(box.vertices, box.faces[1:], process=False).export(tmp_path / "open.stl")
    case = write_case(tmp_path, steps=20)
    case.write_text(case.read_text().replace('shape = "sphere"', 'shape = "open.stl"').replace("vertices = 162\ngap",
                                                                                                 "gap"))
    line = _one_error_line(_run_cli(case, "-o", tmp_path / "out"))
    assert "open.stl" in line and "not closed" in line, line


def test_resume_from_a_truncated_checkpoint_exits_2(tmp_path):
    case = write_case(tmp_path, steps=100, ckpt=50)
    out = tmp_path / "out"
    run_case(case, out, steps=50)
    ckpt = out / "checkpoint.h5"
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 2])  # a copy cut short, a full disk
    before = (out / "observables.csv").read_text()
    line = _one_error_line(_run_cli(case, "-o", out, "--resume"))
    assert "checkpoint" in line, line
    assert (out / "observables.csv").read_text() == before  # nothing appended after the refusal


def test_provenance_in_summary_and_checkpoint_with_every_segment(tmp_path):
    import platform

    import numba

    from vwsim.provenance import package_digest

    case = write_case(tmp_path, steps=200, ckpt=100)
    first = run_case(case, tmp_path / "p", steps=100)
    prov = first.summary["provenance"]
    assert prov["vwsim_version"] and prov["code_digest"] == package_digest() and len(prov["code_digest"]) == 16
    assert prov["python"] == platform.python_version() and prov["numba"] == numba.__version__
    assert prov["host"] and isinstance(prov["command"], list) and isinstance(prov["slurm"], dict)
    assert [(s["start_step"], s["end_step"]) for s in prov["segments"]] == [(0, 100)]
    resumed = run_case(case, tmp_path / "p", resume=True)
    segs = resumed.summary["provenance"]["segments"]
    assert [(s["start_step"], s["end_step"]) for s in segs] == [(0, 100), (100, 200)]
    assert all(s["start"] <= s["end"] for s in segs)
    with h5py.File(tmp_path / "p" / "checkpoint.h5") as f:
        assert json.loads(f.attrs["provenance"])["segments"] == segs


def test_version_names_the_code_digest():
    from vwsim.provenance import package_digest

    res = CliRunner().invoke(main, ["--version"])
    assert res.exit_code == 0 and package_digest() in res.output and res.output.startswith("vwsim ")
