"""The one place numba flags are set: every kernel in vwsim is compiled through these.

``cache=True`` so a second start loads compiled kernels from disk. Floating point:

- ``error_model="numpy"``: a division by zero gives inf or nan (which the run's guard
  catches) instead of a check and a Python exception on every division (3% of the
  membrane kernel).
- ``jit_kernel``, for the fused membrane kernel only: ``fastmath={"contract", "reassoc",
  "nsz"}``. a * b + c may be one fused multiply-add, and LLVM may reorder sums: round-off,
  the same on every call and for 1 or 2 threads (the chunks are fixed), 9% of that kernel.
  No ``nnan``/``ninf``: the guard's isfinite checks must stay.
- Every other kernel keeps strict IEEE arithmetic (``fastmath=False``). With contraction the
  integrators' fused ``kick_open`` and its unfused pair (``closing_kick`` then
  ``vertex_open``, where ``advance`` calls end and begin) rounded differently, so the
  trajectory depended on where a run's log, frame and checkpoint calls cut it (tested now:
  ``test_split_advance_is_bit_identical``).

Measured with scripts/bench_membrane.py (docs/performance_notes.md, "Compiler flags and the half-angle
dihedral").
"""
import os

# Parallel kernels wait at a barrier between passes, and between kernels. GNU OpenMP's
# default is to spin there 300,000 times before sleeping: fastest on idle cores, ruinous
# on shared ones (with one other busy process on this 2-core machine the two-thread
# membrane kernel took 40 ms a call instead of 1.9). OMP_WAIT_POLICY=PASSIVE sleeps at
# once, but then every parallel region pays a wake-up (~15 us; 75 us a membrane call, 0.09
# ms a step at 10,242). A short spin, 1,000 rounds, keeps the threads awake across one
# step's regions and bounds the cost on shared cores (docs/performance_notes.md, "OpenMP's
# wait at barriers").
# Set before numba starts its OpenMP pool; any wait setting already in the environment
# wins. KMP_BLOCKTIME=0 is the passive policy of Intel's OpenMP, if numba uses that one.
if not any(k in os.environ for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME")):
    os.environ["GOMP_SPINCOUNT"] = "1000"
    os.environ["KMP_BLOCKTIME"] = "0"

import numba  # noqa: E402

_KERNEL = frozenset({"contract", "reassoc", "nsz"})

jit = numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")
"""Decorator for serial kernels."""

jit_parallel = numba.njit(cache=True, fastmath=False, nogil=True, parallel=True, error_model="numpy")
"""Decorator for kernels with ``numba.prange`` loops."""

jit_kernel = numba.njit(cache=True, fastmath=set(_KERNEL), nogil=True, error_model="numpy")
"""Serial passes of the fused membrane kernel (reassociation allowed, see above)."""

jit_kernel_parallel = numba.njit(cache=True, fastmath=set(_KERNEL), nogil=True, parallel=True,
                                 error_model="numpy")
"""The fused membrane kernel's parallel driver."""

prange = numba.prange
