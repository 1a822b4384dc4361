"""Will a case fit this machine's memory? An estimate made before any mesh is built.

``vwsim run`` and ``vwsim mesh`` refuse (exit 2) a case whose estimate exceeds the machine's
memory (MemTotal of /proc/meminfo), naming the largest vesicle.vertices that fits; a
167-million-vertex vesicle otherwise spends minutes building before it runs out.
"""
from __future__ import annotations

from pathlib import Path

from vwsim.config import VESICLE_SHAPES, Case
from vwsim.errors import ConfigError

BYTES_PER_VERTEX = 2000
"""Peak memory per mesh vertex (vesicle and particle), with a margin. Measured: the peak of
building the meshes, Simulation.from_case and 20 steps (one thread, a 642-vertex sphere
particle) grew by 36.4 MB (tracemalloc) and 35.6 MB (peak RSS) from 10,242 to 40,962 vesicle
vertices, 1,160-1,190 bytes per vertex; at 2,562 and 10,242 a fixed ~35 MB (numba's cache,
imports) hides the per-vertex part. docs/performance.md's peak RSS of whole runs agrees
(214 MB at 10,242, 244 MB at 40,962: ~1,000 bytes per vertex). 2,000 leaves room for the
frame and checkpoint writers' copies."""

BASE_BYTES = 300 * 2**20
"""The process before any mesh: python, numpy, numba and vwsim imported, kernels loaded
(104 MB peak RSS, docs/performance.md), with the same margin."""


def machine_memory_bytes() -> int | None:
    """MemTotal of /proc/meminfo in bytes; None where there is none (not Linux)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def estimate_memory_bytes(n_vesicle: int, n_particle: int) -> int:
    """The estimated peak memory of a run with these vertex counts."""
    return BASE_BYTES + BYTES_PER_VERTEX * (n_vesicle + n_particle)


def _gb(n: int) -> str:
    return f"{n / 2**30:.1f} GB"


def check_memory(case: Case, available: int | None = None) -> None:
    """Raise ConfigError on vesicle.vertices when the case's estimate exceeds ``available``
    bytes (default: the machine's memory). A vesicle from a mesh file is not checked here
    (its count is the file's)."""
    if case.vesicle.shape not in VESICLE_SHAPES:
        return
    available = machine_memory_bytes() if available is None else available
    if available is None:
        return
    nv, np_ = case.vesicle.vertices, case.particle.vertices
    need = estimate_memory_bytes(nv, np_)
    if need <= available:
        return
    k, fits = 0, None
    while estimate_memory_bytes(10 * 4**k + 2, np_) <= available:
        fits = 10 * 4**k + 2
        k += 1
    largest = f"the largest icosphere count that fits is {fits:,}" if fits else "no vesicle fits"
    raise ConfigError("vesicle.vertices", f"{nv:,} vertices need about {_gb(need)}, more than this machine's "
                                          f"{_gb(available)}; {largest}")
