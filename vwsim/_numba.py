"""The one place numba flags are set: every kernel in vwsim is compiled through these.

``cache=True`` so a second start loads compiled kernels from disk; ``fastmath`` stays off
because finite-difference tests and bit-identical resume depend on IEEE semantics.
"""
import numba

jit = numba.njit(cache=True, fastmath=False, nogil=True)
"""Decorator for serial kernels."""

jit_parallel = numba.njit(cache=True, fastmath=False, nogil=True, parallel=True)
"""Decorator for kernels with ``numba.prange`` loops."""

prange = numba.prange
