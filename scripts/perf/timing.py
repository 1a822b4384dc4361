"""The timer: blocks of calls, the median call of each block, the median and range over blocks."""
from __future__ import annotations

import dataclasses
import os
import statistics
import time


@dataclasses.dataclass
class Stat:
    """Milliseconds: median over blocks of each block's median call, and the block range."""
    med: float
    lo: float
    hi: float

    def scaled(self, f: float) -> "Stat":
        return Stat(self.med * f, self.lo * f, self.hi * f)

    def fmt(self, digits: int = 3) -> str:
        return f"{self.med:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"

    def to_dict(self):
        return dataclasses.asdict(self)


PROBE_BUSY_RATIO = 0.85  # 2-thread / 1-thread noise probe above this: the second core was busy (idle: ~0.6)
THREADS = (1, 2)
"""The thread counts every parallel item is timed at (numba.set_num_threads)."""


def available_threads() -> int:
    """numba's thread pool size as it will be (NUMBA_NUM_THREADS, else the CPUs), without importing numba."""
    env = os.environ.get("NUMBA_NUM_THREADS")
    if env:
        return int(env)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def set_threads(n: int | None) -> int:
    """numba.set_num_threads(n) (None: leave as is); returns the previous count, to restore."""
    import numba

    prev = numba.get_num_threads()
    if n is not None and n != prev:
        numba.set_num_threads(n)
    return prev


class threads:
    """``with threads(n):`` run numba's parallel kernels on n threads, restore the count after."""

    def __init__(self, n: int | None):
        self.n = n

    def __enter__(self):
        self.prev = set_threads(self.n)
        return self

    def __exit__(self, *exc):
        set_threads(self.prev)
        return False


def block_reps(fn, block_s: float) -> int:
    fn()  # warm-up (compile or cache load, first touch)
    t0 = time.perf_counter()
    fn()
    return max(1, int(block_s / max(time.perf_counter() - t0, 1e-7)))


_OVERHEAD = None


def _raw_block(fn, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def _overhead() -> float:
    """Wall seconds that timing an empty call reads (mostly the clock calls themselves)."""
    global _OVERHEAD
    if _OVERHEAD is None:
        _OVERHEAD = _raw_block(lambda: None, 20000)
    return _OVERHEAD


def _block(fn, reps: int) -> float:
    """Median wall seconds of ``reps`` calls, less the timer's own overhead."""
    return max(_raw_block(fn, reps) - _overhead(), 0.0)


def _stat(meds: list[float], per_call: int) -> Stat:
    s = 1e3 / per_call
    return Stat(statistics.median(meds) * s, min(meds) * s, max(meds) * s)


def time_calls(fn, *, block_s: float = 0.12, blocks: int = 7, per_call: int = 1, n_threads: int | None = None) -> Stat:
    """Wall time of ``fn()`` (``per_call`` units of work) in ``blocks`` blocks of ~block_s, on
    ``n_threads`` numba threads (None: as set)."""
    with threads(n_threads):
        reps = block_reps(fn, block_s)
        return _stat([_block(fn, reps) for _ in range(blocks)], per_call)


@dataclasses.dataclass
class Item:
    """One thing ``time_group`` times: ``fn()`` does ``per_call`` units of work; ``reps`` calls per
    block (None: ~block_s of calls); ``n_threads`` numba threads (None: as set, for serial kernels)."""
    fn: object
    per_call: int = 1
    reps: int | None = None
    n_threads: int | None = None


def advance_fn(sim):
    """(fn, per_call): sim.advance(flip_every), one flip interval (so one flip sweep) per call."""
    every = sim.case.membrane.flip_every or 20
    return (lambda: sim.advance(every)), every


def time_group(items: dict, *, blocks: int = 7, block_s: float = 0.12) -> tuple[dict, dict]:
    """Time several things in interleaved rounds, so that each round sees the same machine load.

    items: name -> fn (one unit per call) or Item. Returns ({name: wall Stat}, {name: [wall ms
    per unit per round]}). The thread count is set before each item's block and restored at the
    end; each block is timed after the switch, so the switch itself is not in the figure.
    """
    plan = {}
    for name, it in items.items():
        it = it if isinstance(it, Item) else Item(it)
        with threads(it.n_threads):
            if it.reps is None:
                it = dataclasses.replace(it, reps=block_reps(it.fn, block_s))
            else:
                it.fn()
        plan[name] = it
    raw = {name: [] for name in plan}
    for _ in range(blocks):
        for name, it in plan.items():
            with threads(it.n_threads):
                raw[name].append(_block(it.fn, it.reps))
    stats = {name: _stat(raw[name], plan[name].per_call) for name in plan}
    per_round = {name: [1e3 * v / plan[name].per_call for v in raw[name]] for name in plan}
    return stats, per_round
