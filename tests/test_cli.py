"""The command line a new user meets: a folder holding a run is refused unless --resume or
--overwrite, an empty case file is refused, --set overrides, python -m vwsim, exit codes."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from vwsim.cli import main
from vwsim.config import load_case, parse_override
from vwsim.errors import ConfigError
from vwsim.io.frames import read_frames
from vwsim.io.observables import read_observables
from vwsim.io.outputs import clear_run_outputs, holds_run
from test_run import write_case as write_run_case

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

def write_case(folder: Path, steps: int = 60, name: str = "case.toml") -> Path:
    """test_run's small case (162 + 162 vertices; a row every 20 steps, a frame every 100)."""
    return write_run_case(folder, steps=steps, ckpt=0, name=name)


def _one_line(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1, text
    return lines[0]


# ----------------------------------------------------------------------------- a folder holding a run

@pytest.mark.parametrize("marker", ["summary.json", "checkpoint.h5"])
def test_a_folder_holding_a_run_is_refused_without_resume_or_overwrite(tmp_path, marker):
    case = write_case(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / marker).write_text("the first run's")
    (out / "observables.csv").write_text("step\n0\n20\n")
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(out), "--quiet"])
    assert res.exit_code == 2, res.output
    line = _one_line(res.stderr)
    assert "--resume" in line and "--overwrite" in line and str(out) in line
    assert (out / marker).read_text() == "the first run's"
    assert (out / "observables.csv").read_text() == "step\n0\n20\n"
    assert sorted(p.name for p in out.iterdir()) == sorted([marker, "observables.csv"])


def test_resume_and_overwrite_together_are_refused(tmp_path):
    res = CliRunner().invoke(main, ["run", str(write_case(tmp_path)), "-o", str(tmp_path / "o"),
                                    "--resume", "--overwrite"])
    assert res.exit_code == 2 and "--resume and --overwrite" in res.output
    assert not (tmp_path / "o").exists()


def test_clear_run_outputs_removes_what_a_run_writes_and_nothing_else(tmp_path):
    out = tmp_path / "out"
    (out / "frames").mkdir(parents=True)
    ours = ["observables.csv", "summary.json", "checkpoint.h5", "case.toml", "trajectory.pvd",
            "summary.json.tmp", ".checkpoint.h5.abc123.tmp", "frames/vesicle_000000100.vtu",
            "frames/particle_000000100.vtu"]
    users = ["notes.txt", "plot.png", "frames/my_render.png", "meshes/vesicle.ply"]
    for name in ours + users:
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text("x")
    assert holds_run(out)
    removed = clear_run_outputs(out)
    assert sorted(p.relative_to(out).as_posix() for p in removed) == sorted(ours)
    left = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert left == sorted(users)
    assert not holds_run(out)
    # frames/ goes when only the run's frames were in it
    (out / "frames" / "my_render.png").unlink()
    (out / "frames" / "vesicle_000000000.vtu").write_text("x")
    clear_run_outputs(out)
    assert not (out / "frames").exists()


def test_overwrite_clears_the_old_run_frames_included_and_keeps_the_users_files(tmp_path):
    case = write_case(tmp_path, steps=100)
    out = tmp_path / "out"
    runner = CliRunner()
    assert runner.invoke(main, ["run", str(case), "-o", str(out), "--quiet"]).exit_code == 0
    assert len(list((out / "frames").glob("*.vtu"))) == 4  # steps 0 and 100, vesicle and particle
    (out / "notes.txt").write_text("mine")

    res = runner.invoke(main, ["run", str(case), "-o", str(out), "--quiet", "--steps", "40"])
    assert res.exit_code == 2  # refused: the first run is intact
    assert list(read_observables(out / "observables.csv")["step"]) == list(range(0, 101, 20))

    res = runner.invoke(main, ["run", str(case), "-o", str(out), "--quiet", "--steps", "40", "--overwrite"])
    assert res.exit_code == 0, res.output
    assert list(read_observables(out / "observables.csv")["step"]) == [0, 20, 40]
    on_disk = sorted((out / "frames").glob("*.vtu"))
    # steps 0 and 40 (a run writes its final state as a frame), vesicle and particle
    assert on_disk == sorted(p for _, _, p in read_frames(out)) and len(on_disk) == 4
    assert json.loads((out / "summary.json").read_text())["steps"] == 40
    assert (out / "notes.txt").read_text() == "mine"


def test_overwrite_keeps_a_case_file_that_lies_in_the_folder(tmp_path):
    """`vwsim run runs/x/case.toml -o runs/x --overwrite` must not delete its own input."""
    out = tmp_path / "out"
    out.mkdir()
    case = write_case(out, steps=20)
    (out / "summary.json").write_text("{}")
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(out), "--quiet", "--overwrite"])
    assert res.exit_code == 0, res.output
    assert case.is_file() and json.loads((out / "summary.json").read_text())["status"] == "completed"


# ----------------------------------------------------------------------------- empty case files

@pytest.mark.parametrize("text", ["", "  \n\n\t\n", "# nothing here yet\n\n# [run]\n"])
def test_an_empty_case_file_is_refused_by_run_and_leaves_nothing_behind(tmp_path, text):
    case = tmp_path / "empty.toml"
    case.write_text(text)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(out), "--quiet"])
    assert res.exit_code == 2
    line = _one_line(res.stderr)
    assert "case file is empty" in line and str(case) in line
    assert not out.exists()
    with pytest.raises(ConfigError, match="case file is empty"):
        load_case(case)


def test_validate_prints_the_defaults_of_an_empty_case_file_with_a_warning(tmp_path):
    case = tmp_path / "empty.toml"
    case.write_text("")
    res = CliRunner().invoke(main, ["validate", str(case)])
    assert res.exit_code == 0, res.output
    assert "case file is empty" in _one_line(res.stderr) and res.stderr.startswith("warning:")
    resolved = tomllib.loads(res.stdout)
    assert resolved["run"]["steps"] == 100000 and resolved["run"]["name"] == "empty"
    # a case with keys gets no warning
    res = CliRunner().invoke(main, ["validate", str(write_case(tmp_path))])
    assert res.exit_code == 0 and res.stderr == ""


# ----------------------------------------------------------------------------- --set

@pytest.mark.parametrize("text, expected", [
    ("adhesion.u_mod=8", ("adhesion.u_mod", 8)),
    ("adhesion.u_mod = 8.5", ("adhesion.u_mod", 8.5)),
    ("particle.shape=rod", ("particle.shape", "rod")),
    ('particle.shape="rod"', ("particle.shape", "rod")),
    ("particle.mobile=false", ("particle.mobile", False)),
    ("particle.center=[0, 0, 1.2]", ("particle.center", [0, 0, 1.2])),
    ("run.name=my run", ("run.name", "my run")),
    ("vesicle.shape=meshes/a=b.ply", ("vesicle.shape", "meshes/a=b.ply")),
])
def test_parse_override_reads_toml_values_with_a_bare_string_fallback(text, expected):
    assert parse_override(text) == expected


def test_set_overrides_validate_before_the_case_is_checked(tmp_path):
    case = write_case(tmp_path)
    res = CliRunner().invoke(main, ["validate", str(case), "--set", "adhesion.u_mod=8", "--set", "particle.shape=rod",
                                    "--set", "run.seed=3"])
    assert res.exit_code == 0, res.output
    resolved = tomllib.loads(res.stdout)
    assert resolved["adhesion"]["u_mod"] == 8.0 and resolved["particle"]["shape"] == "rod"
    assert resolved["run"]["seed"] == 3


def test_set_is_applied_to_the_run_and_recorded_in_case_toml(tmp_path):
    case = write_case(tmp_path, steps=60)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(out), "--quiet",
                                    "--set", "adhesion.u_mod=8", "--set", "run.steps=40"])
    assert res.exit_code == 0, res.output
    resolved = tomllib.loads((out / "case.toml").read_text())
    assert resolved["adhesion"]["u_mod"] == 8.0 and resolved["run"]["steps"] == 40
    assert list(read_observables(out / "observables.csv")["step"]) == [0, 20, 40]
    assert "u_mod = 6.0" in case.read_text()  # the case file itself is untouched


@pytest.mark.parametrize("override, named", [
    ("particle.colour=red", "particle.colour"),
    ("nosuch.key=1", "nosuch"),
    ("adhesion.u_mod=-1", "adhesion.u_mod"),
    ("adhesion.u_mod=lots", "adhesion.u_mod"),
    ("u_mod=8", "u_mod"),
    ("adhesion.u_mod", "--set adhesion.u_mod"),
])
def test_a_bad_set_exits_2_with_one_line_naming_the_key(tmp_path, override, named):
    case = write_case(tmp_path)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(case), "-o", str(out), "--quiet", "--set", override])
    assert res.exit_code == 2, res.output
    assert named in _one_line(res.stderr)
    assert not out.exists()


# ----------------------------------------------------------------------------- make run / make clean

ROOT = Path(__file__).resolve().parents[1]


def _clone(tmp_path: Path) -> tuple[Path, dict]:
    """The Makefile in a scratch folder whose .venv runs this checkout's vwsim and whose
    configs/quickstart.toml is the small 40-step case (the real quickstart takes minutes)."""
    import os
    import shutil

    root = tmp_path / "clone"
    (root / "configs").mkdir(parents=True)
    shutil.copy(ROOT / "Makefile", root / "Makefile")
    (root / "pyproject.toml").write_text("")
    write_case(root / "configs", steps=40, name="quickstart.toml")
    bin_ = root / ".venv" / "bin"
    bin_.mkdir(parents=True)
    for name, cmd in (("python", ""), ("vwsim", " -m vwsim.cli")):
        (bin_ / name).write_text(f'#!/bin/sh\nexec {sys.executable}{cmd} "$@"\n')
        (bin_ / name).chmod(0o755)
    stamp = root / ".venv" / ".installed"
    stamp.write_text("")
    later = (root / "pyproject.toml").stat().st_mtime + 10
    os.utime(stamp, (later, later))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return root, env


def _make(root: Path, env: dict, target: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", target], cwd=root, env=env, capture_output=True,
                          text=True, timeout=600)


def test_make_run_twice_keeps_the_first_runs_observables(tmp_path):
    root, env = _clone(tmp_path)
    out = root / "runs" / "quickstart"
    first = _make(root, env, "run")
    assert first.returncode == 0, first.stdout + first.stderr
    assert "final wrapping fraction" in first.stdout
    observables = (out / "observables.csv").read_text()
    summary = (out / "summary.json").read_text()
    assert json.loads(summary)["status"] == "completed"

    second = _make(root, env, "run")
    assert second.returncode == 0, second.stdout + second.stderr
    assert "nothing to do" in second.stdout and "vwsim run" not in second.stdout
    assert (out / "observables.csv").read_text() == observables
    assert (out / "summary.json").read_text() == summary


def test_make_run_resumes_a_quickstart_that_did_not_complete(tmp_path):
    root, env = _clone(tmp_path)
    out = root / "runs" / "quickstart"
    out.mkdir(parents=True)
    (out / "summary.json").write_text(json.dumps({"status": "interrupted", "steps": 0}))
    res = _make(root, env, "run")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "--resume" in res.stdout and "nothing to do" not in res.stdout
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


def test_make_clean_leaves_runs_alone_and_clears_the_numba_cache(tmp_path):
    root, env = _clone(tmp_path)
    keep = [root / "runs" / "quickstart" / "observables.csv", root / "vwsim" / "__pycache__" / "a.cpython-311.pyc"]
    gone = [root / "vwsim" / "__pycache__" / "kernels.f-1.py311.nbi",
            root / "vwsim" / "physics" / "__pycache__" / "kernels.f-1.py311.1.nbc"]
    for p in keep + gone:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("x")
    res = _make(root, env, "clean")
    assert res.returncode == 0, res.stdout + res.stderr
    assert all(p.is_file() for p in keep)
    assert not any(p.exists() for p in gone)
    assert not (root / ".venv").exists()


# ----------------------------------------------------------------------------- python -m vwsim, --help

def _python_m_vwsim(*args, **kwargs):
    import os

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "vwsim", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=kwargs.get("cwd"))


def test_python_m_vwsim_is_the_cli_and_help_lists_the_exit_codes():
    proc = _python_m_vwsim("--help")
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert stdout.startswith("Usage: vwsim ")
    codes = stdout[stdout.index("Exit status:"):]
    for code, meaning in (("0", "success"), ("2", "bad input"), ("3", "unstable"), ("130", "interrupted")):
        assert any(line.split()[:1] == [code] and meaning in line for line in codes.splitlines()), code
    assert "_VWSIM_COMPLETE=bash_source vwsim" in stdout


def test_python_m_vwsim_passes_exit_2_through(tmp_path):
    proc = _python_m_vwsim("validate", str(tmp_path / "missing.toml"))
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "file not found" in _one_line(stderr)


def test_shell_completion_script_is_printed():
    res = CliRunner().invoke(main, [], prog_name="vwsim", env={"_VWSIM_COMPLETE": "bash_source"})
    assert res.exit_code == 0 and "_VWSIM_COMPLETE=bash_complete" in res.output


def test_ctrl_c_during_a_run_exits_130_after_a_checkpoint(tmp_path):
    import signal
    import time

    case = write_case(tmp_path, steps=200000)
    out = tmp_path / "out"
    proc = _python_m_vwsim("run", str(case), "-o", str(out), "--quiet")
    t0 = time.time()
    while not (out / "observables.csv").exists():
        assert proc.poll() is None and time.time() - t0 < 120, proc.stderr.read() if proc.poll() else "timeout"
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert (out / "checkpoint.h5").is_file()


def test_ctrl_c_before_the_run_steps_exits_130(tmp_path, monkeypatch):
    import vwsim.run

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(vwsim.run, "run_case", interrupted)
    res = CliRunner().invoke(main, ["run", str(write_case(tmp_path)), "-o", str(tmp_path / "out")])
    assert res.exit_code == 130 and _one_line(res.stderr) == "interrupted"


def test_readme_lists_the_exit_codes_help_lists():
    import re

    from vwsim.cli import EXIT_CODES

    readme = (ROOT / "README.md").read_text()
    in_readme = set(re.findall(r"^\| (\d+) \|", readme, flags=re.M))
    in_help = set(re.findall(r"^  (\d+) ", EXIT_CODES, flags=re.M))
    assert in_readme == in_help == {"0", "1", "2", "3", "130"}
    for text in ("source .venv/bin/activate", "pip install .", "python -m vwsim", "_VWSIM_COMPLETE=bash_source vwsim"):
        assert text in readme, text


# ----------------------------------------------------------------------------- memory estimate

def test_check_memory_names_the_largest_vesicle_that_fits():
    from vwsim.resources import check_memory, estimate_memory_bytes

    gib = 2**30
    check_memory(load_case({"vesicle": {"vertices": 40962}}), available=1 * gib)
    huge = load_case({"vesicle": {"vertices": 10 * 4**12 + 2}})
    with pytest.raises(ConfigError, match=r"^vesicle\.vertices: 167,772,162 vertices need about .* GB, more than "
                                          r"this machine's 4\.0 GB; the largest icosphere count that fits is 655,362$"):
        check_memory(huge, available=4 * gib)
    assert estimate_memory_bytes(655362, 702) <= 4 * gib < estimate_memory_bytes(2621442, 702)


def test_machine_memory_is_read_from_proc_meminfo():
    from vwsim.resources import machine_memory_bytes

    if not Path("/proc/meminfo").is_file():
        pytest.skip("no /proc/meminfo")
    assert machine_memory_bytes() > 2**28


@pytest.mark.parametrize("command", ["run", "mesh"])
def test_a_vesicle_too_large_for_the_machine_exits_2_before_building(tmp_path, monkeypatch, command):
    import vwsim.resources

    import vwsim.assemble

    def no_build(*args, **kwargs):  # without the check the test fails here, not after minutes of meshing
        raise AssertionError("the meshes were built")

    monkeypatch.setattr(vwsim.resources, "machine_memory_bytes", lambda: 8 * 2**30)
    monkeypatch.setattr(vwsim.assemble, "build_case_meshes", no_build)
    case = tmp_path / "big.toml"
    case.write_text(f"[vesicle]\nvertices = {10 * 4**12 + 2}\n")
    out = tmp_path / "out"
    res = CliRunner().invoke(main, [command, str(case), "-o", str(out)])
    assert res.exit_code == 2, res.output
    line = _one_line(res.stderr)
    assert line.startswith("error: vesicle.vertices: 167,772,162 vertices") and "2,621,442" in line
    assert not out.exists()
