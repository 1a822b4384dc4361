"""Where a run's numbers came from: versions, code, host, command line, scheduler ids, times.

``provenance()`` is what summary.json's ``provenance`` and checkpoint.h5's ``provenance``
attribute hold; a resumed run appends its segment to those the checkpoint carries.
"""
from __future__ import annotations

import functools
import hashlib
import os
import platform
import socket
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

from vwsim import __version__

PACKAGE = Path(__file__).resolve().parent
SLURM_VARIABLES = ("SLURM_JOB_ID", "SLURM_ARRAY_JOB_ID", "SLURM_ARRAY_TASK_ID", "SLURM_CLUSTER_NAME")


@functools.lru_cache(maxsize=1)
def package_digest() -> str:
    """sha256 (first 16 hex digits) of every .py file of the vwsim package, by relative path."""
    h = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The commit of the git work tree vwsim runs from (with "-dirty" if its vwsim/ differs), or None."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=PACKAGE, capture_output=True, text=True,
                              timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--", str(PACKAGE)], cwd=PACKAGE,
                               capture_output=True, text=True, timeout=5)
        return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def provenance() -> dict:
    """The software and host facts of this process (JSON-able)."""
    import numba
    import numpy

    return {
        "vwsim_version": __version__, "code_digest": package_digest(), "git_commit": git_commit(),
        "python": platform.python_version(), "numpy": numpy.__version__, "numba": numba.__version__,
        "host": socket.gethostname(), "command": [Path(sys.argv[0]).name] + sys.argv[1:],
        "slurm": {k: os.environ[k] for k in SLURM_VARIABLES if k in os.environ},
    }


def version_line() -> str:
    """`vwsim --version`: the version, the code digest and the git commit where there is one."""
    commit = git_commit()
    return f"vwsim {__version__} (code {package_digest()}" + (f", git {commit}" if commit else "") + ")"
