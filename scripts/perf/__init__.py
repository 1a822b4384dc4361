"""The benchmark behind `make bench` (scripts/bench.py): one module per measurement.

cases (the benchmark case), timing (the shared timer), parts (the step's parts as callables),
sizes (one vesicle size), run_case_check (the output cadence), children (subprocess
measurements: memory, start), science (simulated time per wall second, in subprocesses),
machine (profile, threads, machine, noise probe), report (docs/performance.md).
What is measured and how: scripts/bench.py's docstring.
"""
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CUBE_RP = 0.3
WARMUP_STEPS = 300
STEP_BLOCK_S = 0.4  # per block of whole steps: calls of advance(flip_every), the median call kept
MEM3DG_FILE = ROOT / "scripts" / "perf" / "mem3dg_reference.toml"
MEM3DG = tomllib.loads(MEM3DG_FILE.read_text())  # Mem3DG's step and where its numbers came from
MEM3DG_MS = {int(k): float(v) for k, v in MEM3DG["ms_per_step"].items()}
TARGETS = {"step_ms": 1.0, "scaling": 4.5, "adhesion_share": 0.20, "output_share": 0.05, "start_s": 5.0,
           "memory_mb": 1024.0,
           # issue 18: time to science
           "step_ms_2": 0.7, "step_ms_1": 1.2, "tau_per_s_core": 2.0, "fig6_hours": 1.2}


