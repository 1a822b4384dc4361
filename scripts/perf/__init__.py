"""The benchmark behind `make bench` (scripts/bench.py): one module per measurement.

cases (the benchmark case), timing (the shared timer), parts (the step's parts as callables),
sizes (one vesicle size), run_case_check (the output cadence), children (subprocess
measurements: memory, start), machine (profile, threads, machine, noise probe), report
(docs/performance.md). What is measured and how: scripts/bench.py's docstring.
"""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CUBE_RP = 0.3
WARMUP_STEPS = 300
STEP_BLOCK_S = 0.4  # per block of whole steps: calls of advance(flip_every), the median call kept
MEM3DG_MS = {2562: 11.0, 10242: 74.0}  # Mem3DG 0.0.7 Euler step on this machine (issue 8)
TARGETS = {"step_ms": 1.0, "scaling": 4.5, "adhesion_share": 0.20, "output_share": 0.05, "start_s": 5.0,
           "memory_mb": 1024.0}


