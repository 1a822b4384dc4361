"""Set-up for the whole test run.

- numba's thread pool holds at least two threads, so the tests that compare one thread with
  two (tests/test_membrane_forces.py, tests/test_run.py) compare 1 with 2 on every machine,
  a one-core CI runner included. The pool's size is read once, when numba is imported, so
  NUMBA_NUM_THREADS is set here, before any test module imports vwsim (and numba). Where
  the cores or an explicit NUMBA_NUM_THREADS already give two or more, nothing changes; a
  NUMBA_NUM_THREADS=1 set by the caller is left alone, and those tests skip, saying so.
  Runs with run.threads = 0 then use two threads on a one-core machine (vwsim.run reads
  NUMBA_NUM_THREADS): oversubscribed, but the results are the same bits.
- Built and relaxed meshes are cached in a temporary folder, not in ~/.cache.
"""
import os
import sys

import pytest


def _default_thread_count() -> int:
    """numba's default pool size (numba.core.config.num_threads_default): the usable cores."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


# Only before numba is imported: once imported, its pool size is fixed (and numba refuses a
# changed NUMBA_NUM_THREADS when it rereads its configuration).
if "numba" not in sys.modules and "NUMBA_NUM_THREADS" not in os.environ and _default_thread_count() < 2:
    os.environ["NUMBA_NUM_THREADS"] = "2"


@pytest.fixture(scope="session", autouse=True)
def _mesh_cache(tmp_path_factory):
    if "VWSIM_CACHE" not in os.environ:
        os.environ["VWSIM_CACHE"] = str(tmp_path_factory.mktemp("vwsim-cache"))
    yield
