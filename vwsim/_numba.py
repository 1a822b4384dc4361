"""The one place numba flags are set: every kernel in vwsim is compiled through these.

``cache=True`` so a second start loads compiled kernels from disk; ``fastmath`` stays off
because finite-difference tests and bit-identical resume depend on IEEE semantics.
"""
import os

# Parallel kernels wait at a barrier between passes. OpenMP's default is to spin there,
# which is fastest on idle cores but ruinous when the cores are shared: with one other
# busy process on this 2-core machine the two-thread membrane kernel took 40 ms a call
# instead of 1.9 (docs/performance_notes.md). Passive waiting sleeps instead. Set before
# numba starts its OpenMP pool; an OMP_WAIT_POLICY already in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402

jit = numba.njit(cache=True, fastmath=False, nogil=True)
"""Decorator for serial kernels."""

jit_parallel = numba.njit(cache=True, fastmath=False, nogil=True, parallel=True)
"""Decorator for kernels with ``numba.prange`` loops."""

prange = numba.prange
