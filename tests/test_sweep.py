"""`vwsim sweep`: expansion, job folders, manifest, seeds, rerun safety, local runs and Slurm scripts.

The scheduler tests swap `vwsim run` for a stub (FAKE_RUN) that behaves like it (exit 0/3/130,
summary.json, SIGTERM -> interrupted) in milliseconds; the tests marked "real" run real tiny
simulations through `vwsim sweep --jobs 2`.
"""
import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from vwsim.cli import main
from vwsim.sweep import derive_seed, load_sweep, plan, prepare, run_local, write_manifest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TINY_BASE = """
[base]
run.steps = 40
run.log_every = 20
run.frame_every = 0
run.dt = 0.002
run.seed = 5
vesicle.vertices = 162
particle.shape = "sphere"
particle.vertices = 162
"""

# Behaves like `vwsim run CASE -o DIR --resume --quiet`, chosen by the case:
#   run.dt >= 0.1: unstable (exit 3) | adhesion.u_mod 50: runs until SIGTERM, then interrupted (exit 130)
#   u_mod 60: sends SIGTERM to the sweep (a Ctrl-C), then as 50 | u_mod 70: crashes (exit 1, no summary)
#   otherwise: completed (exit 0). Every call appends its arguments and NUMBA_NUM_THREADS to calls.txt.
FAKE_RUN = r'''
import signal
stop = []
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
import json, os, sys, time
from pathlib import Path
try:
    import tomllib
except ImportError:
    import tomli as tomllib
args = sys.argv[1:]
case = tomllib.loads(Path(args[0]).read_text())
out = Path(args[args.index("-o") + 1])
with open(out / "calls.txt", "a") as fh:
    fh.write(json.dumps({"args": args, "threads": os.environ.get("NUMBA_NUM_THREADS")}) + "\n")
run, u = case["run"], case["adhesion"]["u_mod"]

def finish(status, code, steps, last_line):
    (out / "checkpoint.h5").write_bytes(b"state")
    (out / "summary.json").write_text(json.dumps(
        {"status": status, "steps": steps, "final": {"wrapping_fraction": 0.25}}))
    print(last_line)
    sys.exit(code)

if run["dt"] >= 0.1:
    finish("unstable", 3, 3, "error: step 3: non-finite positions")
if u == 70:
    sys.exit("Traceback: something broke")
if u in (50, 60):
    if u == 60:
        time.sleep(0.3)
        os.kill(os.getppid(), signal.SIGTERM)
    deadline = time.monotonic() + 120  # a test that never signals fails instead of hanging
    while not stop:
        if time.monotonic() > deadline:
            sys.exit("fake run: no SIGTERM within 120 s")
        time.sleep(0.01)
    finish("interrupted", 130, 7, "interrupted: 7 steps")
finish("completed", 0, run["steps"], f"completed: {run['steps']} steps")
'''


def wait_until(condition, what, proc=None, timeout=60.0):
    """Poll ``condition`` until it holds; fail the test after ``timeout`` seconds, or as soon as
    ``proc`` (a Popen) has exited, instead of hanging."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"{what}: the process exited ({proc.returncode}) first")
        if time.monotonic() > deadline:
            if proc is not None:
                proc.kill()
            pytest.fail(f"{what}: not within {timeout:g} s")
        time.sleep(0.01)


def write_grid(tmp_path, body, base=TINY_BASE, name="grid.toml"):
    path = tmp_path / name
    path.write_text(base + textwrap.dedent(body))
    return path


def cli(*args):
    return CliRunner().invoke(main, ["sweep", *map(str, args)])


def read_manifest(outdir):
    with open(outdir / "manifest.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture
def fake_run(tmp_path):
    script = tmp_path / "fake_run.py"
    script.write_text(FAKE_RUN)
    return lambda job_dir: [sys.executable, str(script), str(job_dir / "case.toml"), "-o", str(job_dir),
                            "--resume", "--quiet"]


def run_fake(grid, outdir, fake_run, workers=2):
    """Plan, prepare and run a sweep locally with the stub in place of `vwsim run`."""
    sweep = load_sweep(grid)
    outdir.mkdir(exist_ok=True)
    runs = plan(sweep, outdir)
    prepare(runs)
    finished = run_local(runs, workers, on_finish=lambda *a: None,
                         on_change=lambda: write_manifest(sweep, outdir, runs), command=fake_run)
    return finished, runs


# ---------------------------------------------------------------------------
# expansion


def test_grid_is_a_cartesian_product_and_zip_advances_together(tmp_path):
    grid = write_grid(tmp_path, """
        [grid]
        "adhesion.u_mod" = [2.0, 4.0, 6.0]
        "particle.orientation" = ["side", "tip"]
        [zip]
        "particle.mass_ratio" = [1e-4, 1e-3]
        "umbrella.chi0" = [0.3, 0.6]
    """)
    sweep = load_sweep(grid)
    assert sweep.varied == ("adhesion.u_mod", "particle.orientation", "particle.mass_ratio", "umbrella.chi0")
    assert len(sweep.jobs) == 3 * 2 * 2
    points = [tuple(j.params.values()) for j in sweep.jobs]
    assert points[:3] == [(2.0, "side", 1e-4, 0.3), (2.0, "side", 1e-3, 0.6), (2.0, "tip", 1e-4, 0.3)]
    assert len(set(points)) == 12
    for job in sweep.jobs:
        assert job.case["adhesion"]["u_mod"] == job.params["adhesion.u_mod"]
        assert job.case["particle"]["orientation"] == job.params["particle.orientation"]
        assert job.case["umbrella"]["chi0"] == job.params["umbrella.chi0"]
        assert job.case["vesicle"]["vertices"] == 162 and job.case["run"]["steps"] == 40
    assert [j.index for j in sweep.jobs] == list(range(12))


def test_base_from_a_case_file_and_toml_subtables_in_the_grid(tmp_path):
    (tmp_path / "cases").mkdir()
    (tmp_path / "cases" / "base.toml").write_text(TINY_BASE.replace("[base]\n", ""))
    grid = tmp_path / "grid.toml"
    grid.write_text('base = "cases/base.toml"\n[grid.adhesion]\nu_mod = [1.0, 3.0]\n')
    sweep = load_sweep(grid)
    assert sweep.varied == ("adhesion.u_mod",)
    assert [j.case["adhesion"]["u_mod"] for j in sweep.jobs] == [1.0, 3.0]
    assert sweep.jobs[0].case["run"]["steps"] == 40


def test_mesh_paths_stay_valid_from_the_job_folder(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "grain.stl").write_text("solid grain\nendsolid grain\n")
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0]\n',
                      base=TINY_BASE.replace('particle.shape = "sphere"', 'particle.shape = "meshes/grain.stl"'))
    out = tmp_path / "out"
    assert cli(grid, "-o", out, "--slurm").exit_code == 0
    (job_dir,) = [p for p in out.iterdir() if (p / "case.toml").is_file()]
    shape = tomllib.loads((job_dir / "case.toml").read_text())["particle"]["shape"]
    assert not Path(shape).is_absolute()
    assert (job_dir / shape).resolve() == (tmp_path / "meshes" / "grain.stl").resolve()
    assert CliRunner().invoke(main, ["validate", str(job_dir / "case.toml")]).exit_code == 0
    again = load_sweep(grid).jobs[0]
    assert job_dir.name == again.folder


# ---------------------------------------------------------------------------
# folders, hashes, seeds


def test_folder_is_a_readable_slug_plus_a_stable_hash_of_the_resolved_case(tmp_path):
    a = load_sweep(write_grid(tmp_path, """
        [grid]
        "adhesion.u_mod" = [2.0, 6.0]
        "particle.orientation" = ["side", "tip"]
    """, name="a.toml"))
    folders = [j.folder for j in a.jobs]
    assert folders[2].startswith("u_mod=6_orientation=side-") and len(folders[2].split("-")[-1]) == 6
    assert len(set(folders)) == 4 and len({j.job_id for j in a.jobs}) == 4
    assert folders == [j.folder for j in load_sweep(tmp_path / "a.toml").jobs]
    # the same parameters from another grid (default written out, other key order) get the same job
    b = load_sweep(write_grid(tmp_path, """
        [grid]
        "particle.orientation" = ["side"]
        "adhesion.u_mod" = [6.0, 8.0]
    """, base=TINY_BASE + 'adhesion.rho = 0.01\n', name="b.toml"))
    assert b.jobs[0].job_id == a.jobs[2].job_id
    assert b.jobs[0].folder.split("-")[-1] == folders[2].split("-")[-1]
    # ambiguous last components use the full key
    c = load_sweep(write_grid(tmp_path, '[grid]\n"vesicle.vertices" = [162]\n"particle.vertices" = [162, 642]\n',
                              name="c.toml"))
    assert c.jobs[1].folder.startswith("vesicle.vertices=162_particle.vertices=642-")


def test_seeds_are_derived_per_job_and_stable_unless_the_grid_sets_them(tmp_path):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 4.0, 6.0]\n')
    jobs = load_sweep(grid).jobs
    seeds = [j.seed for j in jobs]
    assert len(set(seeds)) == 3 and all(0 <= s < 2**31 for s in seeds)
    assert seeds == [j.seed for j in load_sweep(grid).jobs]
    assert [j.case["run"]["seed"] for j in jobs] == seeds
    assert seeds[0] == derive_seed(5, jobs[0].job_id)
    other = load_sweep(write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 4.0, 6.0]\n',
                                  base=TINY_BASE.replace("run.seed = 5", "run.seed = 6"), name="other.toml"))
    assert not set(seeds) & {j.seed for j in other.jobs}
    fixed = load_sweep(write_grid(tmp_path, '[grid]\n"run.seed" = [11, 12]\n', name="fixed.toml"))
    assert [j.seed for j in fixed.jobs] == [11, 12]
    assert [j.case["run"]["seed"] for j in fixed.jobs] == [11, 12]


def test_the_job_case_is_the_resolved_case_named_after_its_folder(tmp_path):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0]\n')
    out = tmp_path / "out"
    assert cli(grid, "-o", out, "--slurm").exit_code == 0
    job = load_sweep(grid).jobs[0]
    text = (out / job.folder / "case.toml").read_text()
    case = tomllib.loads(text)
    assert case["run"]["name"] == job.folder and case["run"]["seed"] == job.seed
    assert case["adhesion"]["cutoff"] == "auto" and "kappa_b" in case["vesicle"]
    resolved = CliRunner().invoke(main, ["validate", str(out / job.folder / "case.toml")])
    assert resolved.exit_code == 0 and resolved.output == text


# ---------------------------------------------------------------------------
# bad sweep files: exit 2, one line, nothing written


@pytest.mark.parametrize("body, message", [
    ('[grid]\n"adhesion.u_mod" = [2.0, -1]\n',
     "grid point 1 (adhesion.u_mod=-1): adhesion.u_mod: expected a number >= 0"),
    ('[grid]\n"adhesion.umod" = [2.0]\n',
     "grid point 0 (adhesion.umod=2): adhesion.umod: unknown key; did you mean 'u_mod'?"),
    ('[grid]\n"particle.orientation" = ["side", "sidewise"]\n',
     "grid point 1 (particle.orientation=sidewise): particle.orientation: expected one of"),
    ('[grid]\n"adhesin.u_mod" = [2.0]\n', "grid.adhesin.u_mod: unknown key; did you mean 'adhesion'?"),
    ('[grid]\n"u_mod" = [2.0]\n', "grid.u_mod: expected a key of the form section.key"),
    ('[grid]\n"adhesion.u_mod" = 2.0\n', "grid.adhesion.u_mod: expected a non-empty array of values"),
    ('[grid]\n"adhesion.u_mod" = []\n', "grid.adhesion.u_mod: expected a non-empty array of values"),
    ('[grid]\n"run.name" = ["a", "b"]\n', "grid.run.name: cannot be varied"),
    ('[zip]\n"adhesion.u_mod" = [2.0, 4.0, 6.0]\n"particle.orientation" = ["side", "tip"]\n',
     "zip: lists must all have the same length; adhesion.u_mod has 3, particle.orientation has 2"),
    ('[grid]\n"adhesion.u_mod" = [2.0]\n[zip]\n"adhesion.u_mod" = [4.0]\n', "zip.adhesion.u_mod: is also in [grid]"),
    ('[grid]\n"adhesion.u_mod" = [2.0, 2.0]\n', "grid point 1 (adhesion.u_mod=2): the same job as grid point 0"),
    ('[grid]\n"run.steps" = [10, 20]\n', "grid point 1 (run.steps=20): the same job as grid point 0"),
    ('[gird]\n"adhesion.u_mod" = [2.0]\n', "gird: unknown key; did you mean 'grid'?"),
    ('[slurm]\npartiton = "x"\n', "slurm.partiton: unknown key; did you mean 'partition'?"),
    ('[slurm]\ntime = "two hours"\n', "slurm.time: expected a Slurm time"),
    ('[slurm]\nmem = "lots"\n', "slurm.mem: expected a Slurm size"),
    ('[slurm]\ncpus_per_task = 0\n', "slurm.cpus_per_task: expected an integer >= 1"),
    ('[slurm]\nextra = ["constraint=x"]\n', "slurm.extra[0]: expected an sbatch option"),
    ('[slurm]\nsetup = "module load x"\n', "slurm.setup: expected an array of strings"),
])
def test_a_bad_sweep_file_exits_2_naming_the_key_and_point(tmp_path, body, message):
    out = tmp_path / "out"
    res = cli(write_grid(tmp_path, body), "-o", out)
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not out.exists()


def test_base_must_be_a_case_file_or_a_table(tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text('[grid]\n"adhesion.u_mod" = [2.0]\n')
    res = cli(grid)
    assert res.exit_code == 2 and "base: expected a case file path" in res.output
    grid.write_text('base = "missing.toml"\n')
    res = cli(grid)
    assert res.exit_code == 2 and "missing.toml: file not found" in res.output


# ---------------------------------------------------------------------------
# manifest, dry run, rerun decisions (stub runs)


def test_manifest_lists_every_job_with_its_parameters_and_status(tmp_path, fake_run):
    grid = write_grid(tmp_path, """
        [grid]
        "adhesion.u_mod" = [2.0, 4.0]
        "particle.orientation" = ["side", "tip"]
    """)
    out = tmp_path / "out"
    finished, runs = run_fake(grid, out, fake_run)
    assert finished
    rows = read_manifest(out)
    assert list(rows[0]) == ["index", "job_id", "folder", "adhesion.u_mod", "particle.orientation", "seed",
                             "status", "steps", "slurm_job", "threads", "wall_seconds"]
    jobs = load_sweep(grid).jobs
    assert [r["folder"] for r in rows] == [j.folder for j in jobs]
    assert [r["job_id"] for r in rows] == [j.job_id for j in jobs]
    assert [(r["adhesion.u_mod"], r["particle.orientation"]) for r in rows] == \
        [("2.0", "side"), ("2.0", "tip"), ("4.0", "side"), ("4.0", "tip")]
    assert {r["status"] for r in rows} == {"completed"} and {r["steps"] for r in rows} == {"40"}
    assert [int(r["seed"]) for r in rows] == [j.seed for j in jobs]
    call = json.loads((out / jobs[0].folder / "calls.txt").read_text())
    assert call["threads"] == "1" and "--resume" in call["args"]


def test_dry_run_lists_what_would_happen_and_writes_nothing(tmp_path, fake_run):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 50.0, 4.0, 0.5]\n"run.dt" = [0.002]\n')
    out = tmp_path / "out"
    res = cli(grid, "-o", out, "--dry-run")
    assert res.exit_code == 0 and not out.exists()
    assert "4 jobs" in res.output and res.output.count(" new\n") == 4 and "nothing written" in res.output
    # job 0 completes, job 1 is interrupted, job 2 never runs, job 3 is made unstable by hand
    sweep = load_sweep(grid)
    out.mkdir()
    runs = plan(sweep, out)
    prepare(runs)
    run_local(runs[:1], 1, on_finish=lambda *a: None, on_change=lambda: None, command=fake_run)
    proc = subprocess.Popen(fake_run(runs[1].path))
    wait_until((runs[1].path / "calls.txt").exists, "the fake run never started", proc)
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 130
    (runs[3].path / "summary.json").write_text('{"status": "unstable", "steps": 3}')
    before = sorted(p.name for p in out.rglob("*"))
    res = cli(grid, "-o", out, "--dry-run", "--slurm")
    assert res.exit_code == 0, res.output
    lines = {line.split()[1]: line for line in res.output.splitlines() if line.strip()[:1].isdigit()}
    assert lines[runs[0].path.name].endswith("skip (completed)")
    assert lines[runs[1].path.name].endswith("resume from step 7 of 40")
    assert lines[runs[2].path.name].endswith("new")
    assert lines[runs[3].path.name].endswith("skip (unstable)")
    assert "would write" in res.output and "a job array of 2 tasks" in res.output
    assert sorted(p.name for p in out.rglob("*")) == before


def test_rerun_skips_completed_resumes_interrupted_and_extends_longer_runs(tmp_path, fake_run):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 4.0]\n')
    out = tmp_path / "out"
    run_fake(grid, out, fake_run)
    runs = plan(load_sweep(grid), out)
    assert [r.action for r in runs] == ["skip", "skip"]
    # raising run.steps keeps the folders (steps is not part of the job id) and resumes them
    longer = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 4.0]\n',
                        base=TINY_BASE.replace("run.steps = 40", "run.steps = 80"))
    runs = plan(load_sweep(longer), out)
    assert [r.path for r in runs] == [out / j.folder for j in load_sweep(grid).jobs]
    assert [r.describe_action() for r in runs] == ["resume from step 40 of 80"] * 2
    finished, runs = run_fake(longer, out, fake_run)
    assert [r.status for r in runs] == ["completed"] * 2 and [r.steps for r in runs] == [80, 80]
    assert tomllib.loads((runs[0].path / "case.toml").read_text())["run"]["steps"] == 80


def test_a_changed_grid_adds_only_new_points_and_reuses_folders_by_hash(tmp_path, fake_run):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 4.0]\n')
    out = tmp_path / "out"
    run_fake(grid, out, fake_run)
    old = {p.name: (p / "summary.json").stat().st_mtime_ns for p in out.iterdir() if p.is_dir()}
    # a new key (rho, its default for the old points) renames the slugs, but the old jobs keep their folders
    grid.write_text(TINY_BASE + '[grid]\n"adhesion.u_mod" = [2.0, 4.0, 6.0]\n"adhesion.rho" = [0.01]\n')
    finished, runs = run_fake(grid, out, fake_run)
    assert [r.action for r in runs] == ["skip", "skip", "new"]
    assert sorted(r.path.name for r in runs[:2]) == sorted(old)
    assert runs[2].path.name.startswith("u_mod=6_rho=0.01-")
    assert {p.name: (p / "summary.json").stat().st_mtime_ns for p in out.iterdir()
            if p.is_dir() and p.name in old} == old
    assert len(read_manifest(out)) == 3


def test_a_failing_or_unstable_job_is_recorded_and_does_not_stop_the_others(tmp_path, fake_run):
    grid = write_grid(tmp_path, '[zip]\n"adhesion.u_mod" = [2.0, 70.0, 4.0, 6.0]\n'
                                '"run.dt" = [0.5, 0.002, 0.002, 0.002]\n')
    out = tmp_path / "out"
    finished, runs = run_fake(grid, out, fake_run, workers=2)
    assert finished
    assert [r.status for r in runs] == ["unstable", "failed", "completed", "completed"]
    assert "exit 3" in runs[0].message and "non-finite" in runs[0].message
    assert "exit 1" in runs[1].message and "something broke" in runs[1].message
    assert [r["status"] for r in read_manifest(out)] == ["unstable", "failed", "completed", "completed"]
    # a rerun leaves the unstable job alone and retries the crashed one
    assert [r.action for r in plan(load_sweep(grid), out)] == ["skip", "new", "skip", "skip"]


def test_sigterm_stops_the_sweep_and_the_running_jobs_checkpoint(tmp_path, fake_run):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [50.0, 60.0, 2.0]\n')
    out = tmp_path / "out"
    handler = signal.getsignal(signal.SIGTERM)
    finished, runs = run_fake(grid, out, fake_run, workers=2)
    assert not finished
    assert [r.status for r in runs] == ["interrupted", "interrupted", "pending"]
    assert [r["status"] for r in read_manifest(out)] == ["interrupted", "interrupted", "pending"]
    assert signal.getsignal(signal.SIGTERM) is handler
    assert [r.describe_action() for r in plan(load_sweep(grid), out)] == \
        ["resume from step 7 of 40", "resume from step 7 of 40", "new"]


def test_two_sweeps_cannot_work_in_one_folder_at_once(tmp_path):
    import fcntl

    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0]\n')
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".sweep.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        res = cli(grid, "-o", out, "--slurm")
    assert res.exit_code == 2 and "another vwsim sweep is working in this folder" in res.output


# ---------------------------------------------------------------------------
# Slurm


SLURM = """
[grid]
"adhesion.u_mod" = [2.0, 4.0, 6.0]
[slurm]
partition = "short"
time = "1:30:00"
cpus_per_task = 2
mem = "3G"
account = "lab"
qos = "normal"
max_parallel = 2
extra = ["--constraint=skylake", "--nice=10"]
setup = ["module load python/3.11", "echo setup done"]
"""


def test_slurm_script_is_a_job_array_with_the_settings_and_signal_forwarding(tmp_path):
    grid = write_grid(tmp_path, SLURM)
    out = tmp_path / "out"
    res = cli(grid, "-o", out, "--slurm")
    assert res.exit_code == 0, res.output
    script = (out / "sweep.sbatch").read_text()
    for line in ["#!/bin/bash", "#SBATCH --array=0-2%2", f"#SBATCH --output={out.resolve()}/logs/%A_%a.log",
                 "#SBATCH --partition=short", "#SBATCH --time=1:30:00", "#SBATCH --cpus-per-task=2",
                 "#SBATCH --mem=3G", "#SBATCH --account=lab", "#SBATCH --qos=normal",
                 "#SBATCH --signal=B:TERM@120", "#SBATCH --requeue", "#SBATCH --constraint=skylake",
                 "#SBATCH --nice=10", "module load python/3.11", 'export NUMBA_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"',
                 "kill -TERM"]:
        assert line in script, line
    lines = script.splitlines()
    last_sbatch = max(i for i, line in enumerate(lines) if line.startswith("#SBATCH"))
    first_command = min(i for i, line in enumerate(lines) if line and not line.startswith("#"))
    assert last_sbatch < first_command
    for job in load_sweep(grid).jobs:
        assert f"  {job.folder}\n" in script
    assert '"$job/case.toml" -o "$job" --resume' in script
    assert (out / "logs").is_dir()
    subprocess.run(["bash", "-n", str(out / "sweep.sbatch")], check=True)
    assert "submit it with: sbatch" in res.output


def test_slurm_script_lists_only_the_jobs_still_to_run(tmp_path, fake_run):
    grid = write_grid(tmp_path, SLURM)
    out = tmp_path / "out"
    sweep = load_sweep(grid)
    out.mkdir()
    runs = plan(sweep, out)
    prepare(runs)
    run_local(runs[1:2], 1, on_finish=lambda *a: None, on_change=lambda: None, command=fake_run)
    res = cli(grid, "-o", out, "--slurm")
    script = (out / "sweep.sbatch").read_text()
    assert "#SBATCH --array=0-1%2" in script
    assert sweep.jobs[1].folder not in script and sweep.jobs[2].folder in script
    run_local(plan(sweep, out), 1, on_finish=lambda *a: None, on_change=lambda: None, command=fake_run)
    res = cli(grid, "-o", out, "--slurm")
    assert res.exit_code == 0 and "nothing to submit" in res.output and "all 3 jobs completed" in res.output


def test_slurm_task_forwards_sigterm_so_the_job_checkpoints(tmp_path, fake_run):
    """The task script itself, run by bash as Slurm would, with the stub in place of vwsim."""
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [50.0, 2.0]\n')
    out = tmp_path / "out"
    assert cli(grid, "-o", out, "--slurm").exit_code == 0
    script = (out / "sweep.sbatch").read_text()
    vwsim_run = f"{sys.executable} -m vwsim.cli run"
    assert vwsim_run in script
    test_script = tmp_path / "task.sh"
    test_script.write_text(script.replace(vwsim_run, f"{sys.executable} {tmp_path / 'fake_run.py'}"))
    env = dict(os.environ, SLURM_ARRAY_TASK_ID="1", SLURM_CPUS_PER_TASK="2")
    done = subprocess.run(["bash", str(test_script)], env=env, capture_output=True, text=True)
    job1 = out / load_sweep(grid).jobs[1].folder
    assert done.returncode == 0, done.stdout + done.stderr
    assert json.loads((job1 / "summary.json").read_text())["status"] == "completed"
    assert json.loads((job1 / "calls.txt").read_text())["threads"] == "2"
    env["SLURM_ARRAY_TASK_ID"] = "0"
    job0 = out / load_sweep(grid).jobs[0].folder
    task = subprocess.Popen(["bash", str(test_script)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    wait_until((job0 / "calls.txt").exists, "the Slurm task never started its run", task)
    time.sleep(0.2)
    task.send_signal(signal.SIGTERM)  # what --signal=B:TERM@120 does before the time limit
    assert task.wait(timeout=20) == 130
    assert json.loads((job0 / "summary.json").read_text())["status"] == "interrupted"


def write_fake(bin_dir, name, body):
    bin_dir.mkdir(exist_ok=True)
    path = bin_dir / name
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)


def test_submit_runs_sbatch_and_records_the_task_ids(tmp_path, monkeypatch):
    bin_dir = tmp_path / "bin"
    write_fake(bin_dir, "sbatch", f'echo "$@" >> {tmp_path / "sbatch_calls"}\necho "4242;cluster"\n')
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    grid = write_grid(tmp_path, SLURM)
    out = tmp_path / "out"
    res = cli(grid, "-o", out, "--slurm", "--submit")
    assert res.exit_code == 0, res.output
    assert "submitted Slurm job array 4242 (3 tasks)" in res.output
    assert (tmp_path / "sbatch_calls").read_text().split() == ["--parsable", str(out / "sweep.sbatch")]
    assert [r["slurm_job"] for r in read_manifest(out)] == ["4242_0", "4242_1", "4242_2"]
    # resubmitting while task 4242_1 is still queued leaves that job to it
    write_fake(bin_dir, "squeue", 'echo "4242_1"\necho "999_0"\n')
    write_fake(bin_dir, "sbatch", 'echo "4343"\n')
    res = cli(grid, "-o", out, "--slurm", "--submit", "--dry-run")
    assert "queued on Slurm (4242_1)" in res.output
    res = cli(grid, "-o", out, "--slurm", "--submit")
    assert res.exit_code == 0 and "(2 tasks)" in res.output
    assert [r["slurm_job"] for r in read_manifest(out)] == ["4343_0", "4242_1", "4343_1"]
    assert load_sweep(grid).jobs[1].folder not in (out / "sweep.sbatch").read_text()


def test_submit_without_sbatch_exits_2_and_the_flags_are_checked(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    grid = write_grid(tmp_path, SLURM)
    res = cli(grid, "-o", tmp_path / "out", "--slurm", "--submit")
    assert res.exit_code == 2 and "sbatch not found on PATH" in res.output
    assert (tmp_path / "out" / "sweep.sbatch").is_file()
    res = cli(grid, "--submit")
    assert res.exit_code == 2 and "--submit needs --slurm" in res.output
    res = cli(grid, "--slurm", "--jobs", "2")
    assert res.exit_code == 2 and "--jobs" in res.output


def test_sbatch_refusing_the_script_exits_2_with_its_message(tmp_path, monkeypatch):
    bin_dir = tmp_path / "bin"
    write_fake(bin_dir, "sbatch", 'echo "sbatch: error: invalid partition specified: short" >&2\nexit 1\n')
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    res = cli(write_grid(tmp_path, SLURM), "-o", tmp_path / "out", "--slurm", "--submit")
    assert res.exit_code == 2 and "invalid partition specified" in res.output


def test_the_example_sweep_expands():
    example = Path(__file__).resolve().parents[1] / "configs" / "sweeps" / "example_sweep.toml"
    sweep = load_sweep(example)
    assert sweep.varied == ("adhesion.u_mod", "particle.orientation") and len(sweep.jobs) == 6
    assert sweep.slurm.max_parallel == 50


# ---------------------------------------------------------------------------
# real runs: `vwsim sweep --jobs 2` of tiny cases


@pytest.mark.timeout(1200)  # three real sweeps; a cold numba cache compiles for minutes
def test_real_local_sweep_runs_reruns_and_grows(tmp_path):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 6.0]\n')
    out = tmp_path / "out"
    res = cli(grid, "-o", out, "--jobs", "2")
    assert res.exit_code == 0, res.output + "".join(p.read_text() for p in out.glob("*/run.log"))
    assert "all 2 jobs completed" in res.output and res.output.count(": completed (wrapping fraction") == 2
    rows = read_manifest(out)
    assert [r["status"] for r in rows] == ["completed"] * 2 and [r["steps"] for r in rows] == ["40"] * 2
    for row in rows:
        summary = json.loads((out / row["folder"] / "summary.json").read_text())
        assert summary["status"] == "completed" and summary["steps"] == 40
    stamps = {r["folder"]: (out / r["folder"] / "summary.json").stat().st_mtime_ns for r in rows}

    res = cli(grid, "-o", out, "--jobs", "2")
    assert res.exit_code == 0 and "2 skip (completed)" in res.output and "[1/" not in res.output

    # one new point that completes and one that goes unstable (dt = 0.5): both recorded, exit 1
    grid.write_text(TINY_BASE + '[zip]\n"adhesion.u_mod" = [2.0, 6.0, 8.0, 10.0]\n'
                                '"run.dt" = [0.002, 0.002, 0.002, 0.5]\n')
    res = cli(grid, "-o", out, "--jobs", "2")
    assert res.exit_code == 1, res.output
    assert "1 of 4 jobs did not complete (1 unstable)" in res.output
    rows = read_manifest(out)
    assert [r["status"] for r in rows] == ["completed", "completed", "completed", "unstable"]
    assert {r["folder"]: (out / r["folder"] / "summary.json").stat().st_mtime_ns for r in rows[:2]} == stamps


@pytest.mark.timeout(1200)  # two real sweeps, each waited on for up to 120 s
def test_real_sweep_killed_midway_resumes_on_the_next_run(tmp_path):
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 6.0]\n',
                      base=TINY_BASE.replace("run.steps = 40", "run.steps = 1000\nrun.checkpoint_every = 100"))
    out = tmp_path / "out"
    sweep = subprocess.Popen([sys.executable, "-m", "vwsim.cli", "sweep", str(grid), "-o", str(out), "--jobs", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    first = out / load_sweep(grid).jobs[0].folder / "observables.csv"
    deadline = time.monotonic() + 120
    while not (first.parent / "checkpoint.h5").is_file():  # at step 100
        assert time.monotonic() < deadline and sweep.poll() is None, "the first job never started stepping"
        time.sleep(0.05)
    sweep.send_signal(signal.SIGTERM)
    output = sweep.communicate(timeout=120)[0]
    assert sweep.returncode == 130, output
    assert "run the same command again to resume" in output
    assert [r["status"] for r in read_manifest(out)] == ["interrupted", "pending"]
    summary = json.loads((first.parent / "summary.json").read_text())
    assert summary["status"] == "interrupted" and 100 <= summary["steps"] < 1000

    res = cli(grid, "-o", out, "--jobs", "2", "--dry-run")
    assert f"resume from step {summary['steps']} of 1000" in res.output
    res = cli(grid, "-o", out, "--jobs", "2")
    assert res.exit_code == 0, res.output
    assert [r["status"] for r in read_manifest(out)] == ["completed", "completed"]
    steps = [int(line.split(",")[0]) for line in first.read_text().splitlines()[1:]]
    assert steps == list(range(0, 1001, 20))


# ---------------------------------------------------------------------------
# real runs, the local test: a 4-job sweep on `--jobs 2` completes, a second run skips all
# four, and a sweep killed midway (hard, then cleanly) finishes the rest when run again. The sweeps
# run as `python -m vwsim.cli sweep` subprocesses, so they can be signalled like a user's would be.

ROOT = Path(__file__).resolve().parents[1]
FOUR_POINTS = '[grid]\n"adhesion.u_mod" = [2.0, 4.0, 6.0, 8.0]\n'
WAIT_REAL_S = 300  # a guard against hangs only: a cold numba cache makes the first jobs compile for minutes


def real_base(steps, log_every, checkpoint_every):
    """TINY_BASE with the given cadence and a 42-vertex particle: building the particle's near grid is
    most of a job's start-up (about 4 of 8 s with a 162-vertex particle on a loaded 2-core machine)."""
    return (TINY_BASE.replace("run.steps = 40", f"run.steps = {steps}")
            .replace("run.log_every = 20", f"run.log_every = {log_every}\nrun.checkpoint_every = {checkpoint_every}")
            .replace("particle.vertices = 162", "particle.vertices = 42"))


def sweep_env():
    """This environment (VWSIM_CACHE from conftest: meshes built once per session) and the project's
    numba cache, as test_reproduce uses, so every job process loads compiled kernels from disk."""
    env = dict(os.environ)
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    return env


def sweep_command(grid, out, *extra):
    return [sys.executable, "-m", "vwsim.cli", "sweep", str(grid), "-o", str(out), "--jobs", "2", *extra]


def start_sweep(grid, out):
    """`vwsim sweep GRID -o OUT --jobs 2` in its own session (its own process group)."""
    return subprocess.Popen(sweep_command(grid, out), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=sweep_env(), start_new_session=True)


def run_sweep(grid, out, *extra):
    return subprocess.run(sweep_command(grid, out, *extra), capture_output=True, text=True, env=sweep_env(),
                          timeout=WAIT_REAL_S)


def job_logs(out):
    return "".join(f"\n--- {p}\n{p.read_text(errors='replace')}" for p in sorted(out.glob("*/run.log")))


def summary_of(job_dir):
    try:
        return json.loads((job_dir / "summary.json").read_text())  # written atomically: never half a file
    except FileNotFoundError:
        return None


def status_of(job_dir):
    s = summary_of(job_dir)
    return None if s is None else s["status"]


def logged_steps(job_dir):
    """The step column of observables.csv (complete lines only: a running job may be mid-line)."""
    try:
        text = (job_dir / "observables.csv").read_text()
    except FileNotFoundError:
        return []
    lines = text.split("\n")[1:-1]
    return [int(line.split(",", 1)[0]) for line in lines if line]


def checkpoint_step(job_dir):
    from vwsim.io.checkpoint import read_checkpoint

    return read_checkpoint(job_dir / "checkpoint.h5")[1]["step"]


def checkpoint_id(job_dir):
    """(inode, mtime) of checkpoint.h5: a new checkpoint is a new file renamed over the old one."""
    try:
        st = (job_dir / "checkpoint.h5").stat()
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_mtime_ns


def folder_snapshot(job_dir):
    """Every file of a job folder: mtime and content hash."""
    import hashlib

    return {p.name: (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(job_dir.iterdir()) if p.is_file()}


def proc_state(pid):
    """The state letter of /proc/PID/stat ("R", "S", "T", "Z", ...), or None once it is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


def children_of(pid):
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(stat.parent.name))
        except (OSError, IndexError, ValueError):
            pass
    return kids


def pids_working_in(folder):
    """Live processes with an argument inside ``folder`` (this test's sweeps and their jobs)."""
    prefix = str(folder).encode()
    pids = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            args = cmdline.read_bytes().split(b"\0")
        except OSError:
            continue
        pid = int(cmdline.parent.name)
        if pid != os.getpid() and any(a.startswith(prefix) for a in args) and proc_state(pid) not in (None, "Z", "X"):
            pids.append(pid)
    return pids


def signal_groups(pids, sig):
    """Send ``sig`` to the process group of each pid (a local job runs in its own session)."""
    groups = set()
    for pid in pids:
        if proc_state(pid) not in (None, "Z", "X"):
            with contextlib.suppress(ProcessLookupError):
                groups.add(os.getpgid(pid))
    for pgid in groups:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(pgid, sig)


def wait_states(pids, states, what):
    deadline = time.monotonic() + 30
    while any(proc_state(pid) not in states for pid in pids):
        assert time.monotonic() < deadline, f"processes {pids} never {what}: {[proc_state(p) for p in pids]}"
        time.sleep(0.01)


def plan_counts(header, out):
    """``sweep grid: 4 jobs in OUT (1 skip (completed), 2 resume, 1 new)`` as {action: count}."""
    prefix = f"sweep grid: 4 jobs in {out} ("
    assert header.startswith(prefix) and header.endswith(")"), header
    return {label: int(n) for n, label in (part.split(" ", 1) for part in header[len(prefix):-1].split(", "))}


def freeze(sweep):
    """SIGSTOP the sweep (so it starts nothing new), then its jobs; returns [sweep pid, job pids...]."""
    os.killpg(sweep.pid, signal.SIGSTOP)
    wait_states([sweep.pid], ("T", "t", "Z", None), "stopped")
    pids = [sweep.pid, *children_of(sweep.pid)]
    signal_groups(pids[1:], signal.SIGSTOP)
    wait_states(pids, ("T", "t", "Z", None), "stopped")
    return pids


@pytest.fixture
def reaper(tmp_path):
    """Whatever happens in the test, no sweep or job of it is left running afterwards."""
    yield
    for pid in pids_working_in(tmp_path):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.timeout(1200)  # two sweeps, each waited on for up to WAIT_REAL_S
def test_four_job_sweep_on_two_processes_completes_and_a_rerun_skips_all_four(tmp_path, reaper):
    grid = write_grid(tmp_path, FOUR_POINTS, base=real_base(steps=300, log_every=50, checkpoint_every=100))
    out = tmp_path / "out"
    jobs = load_sweep(grid).jobs
    dirs = [out / j.folder for j in jobs]

    sweep = start_sweep(grid, out)
    most = 0  # the most job processes seen at once
    deadline = time.monotonic() + WAIT_REAL_S
    while sweep.poll() is None and time.monotonic() < deadline:
        most = max(most, sum(proc_state(pid) not in (None, "Z", "X") for pid in children_of(sweep.pid)))
        time.sleep(0.05)
    output = sweep.communicate(timeout=WAIT_REAL_S)[0]
    assert sweep.returncode == 0, output + job_logs(out)
    assert most == 2
    lines = output.splitlines()
    assert lines[0] == f"sweep grid: 4 jobs in {out} (4 new)"
    assert sorted(line.split("]")[0] for line in lines if line.startswith("[")) == ["[1/4", "[2/4", "[3/4", "[4/4"]
    assert output.count(": completed (wrapping fraction ") == 4
    assert lines[-1] == f"all 4 jobs completed; manifest: {out / 'manifest.csv'}"
    rows = read_manifest(out)
    assert [r["folder"] for r in rows] == [d.name for d in dirs]
    assert [r["status"] for r in rows] == ["completed"] * 4 and [r["steps"] for r in rows] == ["300"] * 4
    for d in dirs:
        summary = summary_of(d)
        assert summary["status"] == "completed" and summary["steps"] == 300, d
        assert summary["threads"] == 1  # --jobs: one numba thread per job process
        assert logged_steps(d) == list(range(0, 301, 50))
        assert checkpoint_step(d) == 300
    before = {d: folder_snapshot(d) for d in dirs}
    assert all({"summary.json", "observables.csv", "checkpoint.h5", "case.toml", "run.log"} <= set(s)
               for s in before.values())

    res = run_sweep(grid, out)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.splitlines() == [f"sweep grid: 4 jobs in {out} (4 skip (completed))",
                                       f"all 4 jobs completed; manifest: {out / 'manifest.csv'}"]
    assert read_manifest(out) == rows
    assert {d: folder_snapshot(d) for d in dirs} == before  # no job ran: every file as it was
    res = run_sweep(grid, out, "--dry-run")
    table = [line for line in res.stdout.splitlines() if line.strip()[:1].isdigit()]
    assert [line.split()[1] for line in table] == [d.name for d in dirs]
    assert all(line.endswith("  skip (completed)") for line in table), res.stdout


@pytest.mark.timeout(1800)  # several phases, each waited on for up to WAIT_REAL_S
def test_four_job_sweep_killed_midway_finishes_the_rest_on_rerun(tmp_path, reaper):
    steps, log_every = 4000, 50
    grid = write_grid(tmp_path, FOUR_POINTS, base=real_base(steps, log_every, checkpoint_every=400))
    out = tmp_path / "out"
    dirs = [out / j.folder for j in load_sweep(grid).jobs]
    all_rows = list(range(0, steps + 1, log_every))

    def wait_for(sweep, condition, what):
        deadline = time.monotonic() + WAIT_REAL_S
        while not condition():
            if sweep.poll() is not None or time.monotonic() > deadline:
                sweep.kill()
                pytest.fail(f"{what}: never happened\n{sweep.communicate()[0]}{job_logs(out)}")
            time.sleep(0.05)

    # 1. the hard path: once a job has completed and another is partway, with rows logged after its
    #    last checkpoint, SIGKILL everything -- the sweep's process group and each job's (a job runs in
    #    a session of its own, so killing the sweep's group alone leaves its jobs running)
    def partway():
        return [d for d in dirs if status_of(d) is None and (d / "checkpoint.h5").is_file()
                and logged_steps(d)[-1:] > [checkpoint_step(d)]]

    def hard_kill_point():
        return any(status_of(d) == "completed" for d in dirs) and partway()

    sweep = start_sweep(grid, out)
    deadline = time.monotonic() + WAIT_REAL_S
    while True:
        if time.monotonic() > deadline:
            sweep.kill()
            pytest.fail(f"no stable hard-kill point within {WAIT_REAL_S} s\n{job_logs(out)}")
        wait_for(sweep, hard_kill_point, "a completed job and a partway one")
        pids = freeze(sweep)  # the check again, on a state that cannot move
        if hard_kill_point():
            break
        signal_groups(pids, signal.SIGCONT)
    signal_groups(pids, signal.SIGKILL)
    sweep.wait(timeout=30)
    wait_states(pids, ("Z", "X", None), "died")
    done1 = [d for d in dirs if status_of(d) == "completed"]
    assert 1 <= len(done1) < 4
    killed = {d: checkpoint_step(d) for d in dirs if d not in done1 and (d / "checkpoint.h5").is_file()}
    assert killed and all(status_of(d) is None for d in killed)  # checkpoints readable, no summaries
    assert any(logged_steps(d)[-1] > k for d, k in killed.items())  # rows past the checkpoint to drop
    done1_files = {d: folder_snapshot(d) for d in done1}
    res = run_sweep(grid, out, "--dry-run")
    actions = {line.split()[1]: line.split(None, 2)[2] for line in res.stdout.splitlines()
               if line.strip()[:1].isdigit()}
    assert actions == {d.name: "skip (completed)" if d in done1 else "resume" if d in killed else "new"
                       for d in dirs}, res.stdout

    # 2. the clean path: rerun; once a job that was not done has written a new checkpoint and is far
    #    from its end, SIGTERM the sweep: the running jobs checkpoint and stop, marked interrupted
    ckpt_before = {d: checkpoint_id(d) for d in dirs}

    def stepping():
        return [d for d in dirs if d not in done1 and status_of(d) is None
                and checkpoint_id(d) not in (None, ckpt_before[d]) and logged_steps(d)[-1:] <= [steps * 3 // 4]]

    sweep = start_sweep(grid, out)
    wait_for(sweep, stepping, "a resumed or new job checkpointing")
    trigger = stepping()[0]
    sweep.send_signal(signal.SIGTERM)
    output = sweep.communicate(timeout=WAIT_REAL_S)[0]
    assert sweep.returncode == 130, output + job_logs(out)
    first, last = output.splitlines()[0], output.splitlines()[-1]
    expected = {"skip (completed)": len(done1), "resume": len(killed), "new": 4 - len(done1) - len(killed)}
    assert plan_counts(first, out) == {k: n for k, n in expected.items() if n}
    assert last.startswith("interrupted (") and "run the same command again to resume" in last, output
    manifest = {r["folder"]: r["status"] for r in read_manifest(out)}
    assert set(manifest.values()) <= {"completed", "interrupted", "pending"}, manifest
    assert all(manifest[d.name] == "completed" for d in done1) and manifest[trigger.name] == "interrupted"
    summary = summary_of(trigger)
    assert summary["status"] == "interrupted" and killed.get(trigger, 0) < summary["steps"] < steps
    assert checkpoint_step(trigger) == summary["steps"] and logged_steps(trigger)[-1] == summary["steps"]
    # it went on from its hard-kill checkpoint (or from step 0 if it had none), not from the start
    assert round(summary["steps_per_second"] * summary["wall_seconds"]) == summary["steps"] - killed.get(trigger, 0)
    assert f"interrupted: {summary['steps']} steps in " in (trigger / "run.log").read_text()
    assert {d: folder_snapshot(d) for d in done1} == done1_files

    # 3. rerun: the completed jobs are skipped untouched, the others go on from their checkpoints
    done2 = [d for d in dirs if status_of(d) == "completed"]
    done2_files = {d: folder_snapshot(d) for d in done2}
    resume_from = {d: checkpoint_step(d) if (d / "checkpoint.h5").is_file() else 0 for d in dirs if d not in done2}
    resumed = sum(1 for d in resume_from if (d / "checkpoint.h5").is_file())
    res = run_sweep(grid, out)
    assert res.returncode == 0, res.stdout + res.stderr + job_logs(out)
    lines = res.stdout.splitlines()
    expected = {"skip (completed)": len(done2), "resume": resumed, "new": 4 - len(done2) - resumed}
    assert plan_counts(lines[0], out) == {k: n for k, n in expected.items() if n}
    assert sum(line.startswith("[") for line in lines) == 4 - len(done2)
    assert lines[-1] == f"all 4 jobs completed; manifest: {out / 'manifest.csv'}"
    rows = read_manifest(out)
    assert [r["status"] for r in rows] == ["completed"] * 4 and [r["steps"] for r in rows] == [str(steps)] * 4
    for d in dirs:
        summary = summary_of(d)
        assert summary["status"] == "completed" and summary["steps"] == steps, d
        assert logged_steps(d) == all_rows, d  # every row once, in order, up to the last step
        assert checkpoint_step(d) == steps
    assert {d: folder_snapshot(d) for d in done2} == done2_files
    assert {d: folder_snapshot(d) for d in done1} == done1_files
    for d, start in resume_from.items():
        summary = summary_of(d)
        assert round(summary["steps_per_second"] * summary["wall_seconds"]) == steps - start, d
    assert resume_from[trigger] > 0
    assert (trigger / "run.log").read_text().rstrip().splitlines()[-2].startswith(f"completed: {steps} steps in ")


def test_a_job_whose_folder_a_run_still_holds_is_left_alone(tmp_path, fake_run):
    """A job folder whose run lock is held (a job of an earlier, hard-killed sweep that is still
    running) is 'running elsewhere': a rerun neither starts a second copy nor calls it done."""
    from vwsim.run import run_lock

    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 4.0]\n')
    out = tmp_path / "out"
    out.mkdir()
    sweep = load_sweep(grid)
    runs = plan(sweep, out)
    prepare(runs)
    with run_lock(runs[0].path):
        res = cli(grid, "-o", out, "--dry-run")
        lines = {line.split()[1]: line for line in res.output.splitlines() if line.strip()[:1].isdigit()}
        assert lines[runs[0].path.name].endswith("running elsewhere"), res.output
        assert lines[runs[1].path.name].endswith("new")
        finished, again = run_fake(grid, out, fake_run)
        assert [r.action for r in again] == ["busy", "new"]
        assert not (runs[0].path / "calls.txt").exists()  # never started
        assert (runs[1].path / "calls.txt").exists()
    assert plan(sweep, out)[0].action == "new"  # the lock released: the job can run again


def test_jobs_are_signalled_when_the_sweep_dies_hard(tmp_path):
    """Linux: each job process is started with PR_SET_PDEATHSIG = SIGTERM, so SIGKILL of the
    sweep reaches its jobs (they checkpoint and stop) instead of leaving them running."""
    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux only")
    child = tmp_path / "child.py"
    child.write_text("import signal, sys, time\n"
                     "signal.signal(signal.SIGTERM, lambda *a: (open(sys.argv[1], 'w').write('term'), sys.exit(0)))\n"
                     "open(sys.argv[1] + '.up', 'w').close()\n"
                     "time.sleep(30)\n")
    mark = tmp_path / "mark"
    parent = subprocess.Popen([sys.executable, "-c",
                               "import subprocess, sys, time\n"
                               "from vwsim.sweep.local import _die_with_parent\n"
                               f"subprocess.Popen([sys.executable, {str(child)!r}, {str(mark)!r}], "
                               "preexec_fn=_die_with_parent, start_new_session=True)\n"
                               "time.sleep(30)\n"])
    deadline = time.time() + 30
    while not Path(str(mark) + ".up").exists() and time.time() < deadline:
        time.sleep(0.05)
    parent.kill()
    parent.wait()
    while not mark.exists() and time.time() < deadline:
        time.sleep(0.05)
    assert mark.read_text() == "term"


def test_job_threads_share_the_cores_among_the_jobs_that_run_together():
    from vwsim.sweep import job_threads

    # 2 cores, 2 workers: one thread each while two run; the last job alone gets both
    assert job_threads(2, 2, running=0, queued=5) == 1
    assert job_threads(2, 2, running=1, queued=0) == 1
    assert job_threads(2, 2, running=0, queued=0) == 2
    # 8 cores, 3 workers, two jobs left: 4 each; a lone job on 16 cores with --jobs 1: all 16
    assert job_threads(8, 3, running=1, queued=0) == 4
    assert job_threads(16, 1, running=0, queued=9) == 16
    assert job_threads(1, 4, running=3, queued=2) == 1


def test_the_manifest_records_threads_and_wall_time(tmp_path, fake_run, monkeypatch):
    import vwsim.sweep.local as sweep_local

    monkeypatch.setattr(sweep_local, "available_cores", lambda: 4)
    grid = write_grid(tmp_path, """
        [grid]
        "adhesion.u_mod" = [2.0, 4.0]
    """)
    out = tmp_path / "out"
    finished, runs = run_fake(grid, out, fake_run, workers=1)
    assert finished
    rows = read_manifest(out)
    assert [r["threads"] for r in rows] == ["4", "4"]  # one job at a time: all four cores each
    for r in rows:
        call = json.loads((out / r["folder"] / "calls.txt").read_text())
        assert call["threads"] == "4"
    # wall time from summary.json where the run wrote one (the stub does not)
    summary = json.loads((out / rows[0]["folder"] / "summary.json").read_text())
    summary["wall_seconds"] = 12.34
    (out / rows[0]["folder"] / "summary.json").write_text(json.dumps(summary))
    write_manifest(load_sweep(grid), out, runs)
    assert [r["wall_seconds"] for r in read_manifest(out)] == ["12.3", ""]


def test_a_sweep_file_with_a_slurm_table_needs_jobs_or_slurm(tmp_path, monkeypatch):
    import vwsim.sweep.command as command_module

    grid = write_grid(tmp_path, """
        [grid]
        "adhesion.u_mod" = [2.0, 4.0]
        [slurm]
        time = "1:00:00"
    """)
    res = cli(grid, "-o", tmp_path / "out")
    assert res.exit_code == 2 and "[slurm] table" in res.output and "--jobs" in res.output
    assert not (tmp_path / "out").exists()  # nothing written
    assert cli(grid, "-o", tmp_path / "out", "--dry-run").exit_code == 0  # a plan is always fine
    # without a [slurm] table, no --jobs means one worker per core
    seen = {}
    monkeypatch.setattr(command_module, "available_cores", lambda: 3)
    monkeypatch.setattr(command_module, "run_local", lambda runs, workers, **kw: seen.setdefault("w", workers) and True)
    plain = write_grid(tmp_path, """
        [grid]
        "adhesion.u_mod" = [2.0]
    """, name="plain.toml")
    cli(plain, "-o", tmp_path / "plain")
    assert seen["w"] == 3


def test_hms_formats_durations():
    from vwsim.cli import hms

    assert hms(0) == "0:00:00" and hms(3725.4) == "1:02:05" and hms(float("inf")) == "-:--:--"


@pytest.mark.timeout(1200)  # two real sweeps of tiny cases
def test_a_truncated_checkpoint_fails_its_job_only_and_is_kept(tmp_path):
    """A job interrupted after its checkpoint, whose checkpoint.h5 was then cut short (a full
    disk, a copy stopped midway): the rerun sweep reports that job as failed, naming the file
    and how to start it afresh, exits 1, completes the other job, and deletes nothing."""
    grid = write_grid(tmp_path, '[grid]\n"adhesion.u_mod" = [2.0, 6.0]\n',
                      base=TINY_BASE.replace("run.steps = 40", "run.steps = 200\nrun.checkpoint_every = 100"))
    out = tmp_path / "out"
    assert cli(grid, "-o", out, "--jobs", "2").exit_code == 0
    folder = out / load_sweep(grid).jobs[0].folder
    summary = json.loads((folder / "summary.json").read_text())
    summary.update(status="interrupted", steps=100)  # as a job stopped at its checkpoint leaves it
    (folder / "summary.json").write_text(json.dumps(summary))
    ckpt = folder / "checkpoint.h5"
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 2])

    def files():  # run.log gets the attempt's lines; .run.lock is the run's lock file
        skip = ("run.log", ".run.lock")
        return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and p.name not in skip}

    before = files()

    res = cli(grid, "-o", out, "--jobs", "2")
    assert res.exit_code == 1, res.output
    assert "1 of 2 jobs did not complete (1 failed)" in res.output
    line = next(x for x in res.output.splitlines() if folder.name in x and "failed" in x)
    assert "checkpoint.h5" in line and "delete its folder" in line, line
    assert [r["status"] for r in read_manifest(out)] == ["failed", "completed"]
    after = files()
    assert [k for k in before if after.get(k) != before[k]] == [] and set(after) == set(before)
