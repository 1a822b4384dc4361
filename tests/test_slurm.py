"""`vwsim sweep --slurm --submit` against a real Slurm cluster.

Needs a cluster that answers `scontrol ping` (start a single-node one on this machine with
`sudo scripts/slurm_local.sh start` and export the SLURM_CONF it prints). Without one the
test skips; with VWSIM_REQUIRE_SLURM=1 (as .ci/run sets) it fails instead.

The tasks run `<this python> -m vwsim.cli run ...` (the interpreter that wrote sweep.sbatch)
with the environment of the submitting process (sbatch's default --export=ALL), so they use
this virtual environment, the session's VWSIM_CACHE and the same numba cache as the tests.
"""
import csv
import io
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

# A tiny case: 4 jobs of a 162-vertex vesicle and particle, 300 steps each.
GRID = """
[base]
run.steps = 300
run.log_every = 50
run.frame_every = 0
run.checkpoint_every = 100
run.dt = 0.002
run.seed = 5
vesicle.vertices = 162
particle.shape = "sphere"
particle.vertices = 162

[grid]
"adhesion.u_mod" = [2.0, 4.0, 6.0, 8.0]

[slurm]
time = "15"
cpus_per_task = 1
"""
WAIT_S = float(os.environ.get("VWSIM_SLURM_TEST_TIMEOUT", 480))
LOCAL_CONF = Path(os.environ.get("VWSIM_SLURM_DIR", "/tmp/vwsim-slurm")) / "slurm.conf"


def _slurm_env() -> dict[str, str]:
    """This process's environment, with SLURM_CONF pointing at scripts/slurm_local.sh's cluster
    when it is not set and there is no system-wide /etc/slurm/slurm.conf."""
    env = dict(os.environ)
    if "SLURM_CONF" not in env and not Path("/etc/slurm/slurm.conf").is_file() and LOCAL_CONF.is_file():
        env["SLURM_CONF"] = str(LOCAL_CONF)
    return env


def _cluster_problem(env) -> str | None:
    """Why no Slurm cluster answers here, or None if one does."""
    missing = [t for t in ("sbatch", "squeue", "scontrol", "scancel") if shutil.which(t) is None]
    if missing:
        return f"{', '.join(missing)} not found on PATH"
    conf = env.get("SLURM_CONF")
    if conf is not None and not Path(conf).is_file():
        return f"SLURM_CONF={conf} does not exist"
    if conf is None and not Path("/etc/slurm/slurm.conf").is_file():
        return "no SLURM_CONF and no /etc/slurm/slurm.conf"
    try:
        proc = subprocess.run(["scontrol", "ping"], capture_output=True, text=True, timeout=15, env=env)
    except subprocess.TimeoutExpired:
        return "`scontrol ping` did not answer within 15 s"
    if proc.returncode != 0 or "is UP" not in proc.stdout:
        said = (proc.stdout + proc.stderr).strip().splitlines()
        return f"`scontrol ping`: {said[0] if said else f'exit {proc.returncode}'}"
    return None


def require_cluster() -> dict[str, str]:
    """The environment for Slurm commands; skips the test, or fails it with VWSIM_REQUIRE_SLURM=1,
    when no cluster answers."""
    env = _slurm_env()
    problem = _cluster_problem(env)
    if problem is not None:
        message = (f"no Slurm cluster answers ({problem}; SLURM_CONF={env.get('SLURM_CONF', '<unset>')}): "
                   "start one with `sudo scripts/slurm_local.sh start` and export the SLURM_CONF it prints")
        if os.environ.get("VWSIM_REQUIRE_SLURM") == "1":
            pytest.fail(f"VWSIM_REQUIRE_SLURM=1 but {message}", pytrace=False)
        pytest.skip(message)
    return env


def vwsim(env, cwd, *args):
    """Run the vwsim CLI of this interpreter; (exit status, stdout, stdout + stderr)."""
    proc = subprocess.run([sys.executable, "-m", "vwsim.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stdout + proc.stderr


def read_manifest(outdir):
    with open(outdir / "manifest.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def summary_status(job_dir):
    try:
        return json.loads((job_dir / "summary.json").read_text()).get("status")
    except (OSError, ValueError):
        return None


def queued(env, array_id) -> str:
    proc = subprocess.run(["squeue", "-h", "-j", array_id, "--array", "-o", "%i %T %R"],
                          capture_output=True, text=True, timeout=30, env=env)
    if proc.returncode != 0 and "Invalid job id" not in proc.stderr:
        raise AssertionError(f"squeue failed: {proc.stderr.strip()}")
    return proc.stdout.strip()


def diagnostics(outdir) -> str:
    parts = []
    for log in sorted((outdir / "logs").glob("*.log")):
        parts.append(f"--- {log.name}\n" + "\n".join(log.read_text(errors="replace").splitlines()[-15:]))
    return "\n".join(parts)


@pytest.mark.timeout(1200)  # waits up to VWSIM_SLURM_TEST_TIMEOUT (480 s) for the array, then reruns
def test_sweep_on_a_real_slurm_cluster_completes_and_a_rerun_skips_every_job(tmp_path):
    slurm_env = require_cluster()
    grid = tmp_path / "slurm_sweep.toml"
    grid.write_text(textwrap.dedent(GRID))
    out = tmp_path / "out"
    t0 = time.monotonic()

    rc, _, output = vwsim(slurm_env, tmp_path, "sweep", grid, "-o", out, "--slurm", "--submit")
    assert rc == 0, output
    assert "submitted Slurm job array" in output and "(4 tasks)" in output, output
    rows = read_manifest(out)
    assert len(rows) == 4
    array_id = rows[0]["slurm_job"].split("_")[0]
    assert array_id.isdigit(), rows
    assert [r["slurm_job"] for r in rows] == [f"{array_id}_{i}" for i in range(4)]
    script = (out / "sweep.sbatch").read_text()
    assert "#SBATCH --array=0-3" in script and sys.executable in script

    try:
        # While the array is queued or running, a rerun leaves its jobs to Slurm.
        rc, _, output = vwsim(slurm_env, tmp_path, "sweep", grid, "-o", out, "--dry-run")
        assert rc == 0, output
        actions = [m.group(2) for m in re.finditer(r"^\s*(\d+)\s+\S+\s+(.+?)\s*$", output, re.M)]
        assert len(actions) == 4 and all(a in (f"queued on Slurm ({array_id}_{i})", "skip (completed)")
                                         for i, a in enumerate(actions)), output

        deadline = time.monotonic() + WAIT_S
        while True:
            waiting = queued(slurm_env, array_id)
            states = [summary_status(out / r["folder"]) for r in rows]  # written before a task ends
            if not waiting:
                break
            assert time.monotonic() < deadline, (
                f"the array {array_id} did not finish in {WAIT_S:.0f} s: summaries {states}, "
                f"squeue:\n{waiting}\n{diagnostics(out)}")
            time.sleep(2)
    finally:
        subprocess.run(["scancel", array_id], env=slurm_env, capture_output=True, timeout=30)
    elapsed = time.monotonic() - t0

    assert states == ["completed"] * 4, f"{states}\n{diagnostics(out)}"
    for row in rows:
        summary = json.loads((out / row["folder"] / "summary.json").read_text())
        assert summary["steps"] == 300
    logs = sorted(p.name for p in (out / "logs").glob("*.log"))
    assert logs == [f"{array_id}_{i}.log" for i in range(4)], logs

    rc, table, output = vwsim(slurm_env, tmp_path, "analyze", out, "--format", "csv")
    assert rc == 0, output
    listed = list(csv.DictReader(io.StringIO(table)))
    assert sorted(r["run"] for r in listed) == sorted(r["folder"] for r in rows)
    assert [r["status"] for r in listed] == ["completed"] * 4
    assert [r["steps"] for r in listed] == ["300"] * 4

    # A second submission finds every job completed and submits nothing.
    script_mtime = (out / "sweep.sbatch").stat().st_mtime_ns
    rc, _, output = vwsim(slurm_env, tmp_path, "sweep", grid, "-o", out, "--slurm", "--submit")
    assert rc == 0, output
    assert "4 skip (completed)" in output and "nothing to submit" in output, output
    assert "submitted" not in output and "all 4 jobs completed" in output, output
    assert (out / "sweep.sbatch").stat().st_mtime_ns == script_mtime
    assert [r["slurm_job"] for r in read_manifest(out)] == [r["slurm_job"] for r in rows]
    assert [r["status"] for r in read_manifest(out)] == ["completed"] * 4
    print(f"slurm array {array_id}: 4 jobs completed in {elapsed:.0f} s")
