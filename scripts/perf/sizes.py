"""One vesicle size: the whole step and its parts, timed at each particle size and thread count."""
from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

from perf import STEP_BLOCK_S, WARMUP_STEPS
from perf.cases import bench_case, clone_simulation
from perf.parts import (
    adhesion_fn, flip_fn, integration_fns, membrane_kernel_fn, membrane_pass_fns, output_fns, raw_frame_fn,
    surface_query_fn, working_set_mb,
)
from perf.timing import Item, Stat, THREADS, advance_fn, block_reps, threads, time_calls, time_group


def bench_size(nv: int, nps: list[int], log) -> dict:
    """Everything measured at one vesicle size: whole steps for each Np and scheme at 1 and 2
    threads, parts at Np = 702."""
    from vwsim.dynamics.simulation import Simulation
    from vwsim.assemble import build_case_meshes

    out = {"nv": nv, "by_np": {}, "parts": None}
    for np_ in nps:
        case = bench_case(nv, np_)
        meshes = build_case_meshes(case)
        sim = Simulation.from_case(case, meshes)
        c0 = sim.contacts
        sim.advance(WARMUP_STEPS)
        c1 = sim.contacts
        v2v = clone_simulation(sim, bench_case(nv, np_, "vertex_to_vertex"))
        row = {"np": np_, "contacts_start": c0, "contacts": c1, "chi": sim.chi, "bonds_v2v": v2v.contacts,
               "cutoff": sim.cutoff}
        with_parts = np_ == 702 or (702 not in nps and np_ == nps[0])
        step_v2s, n_v2s = advance_fn(sim)
        step_v2v, n_v2v = advance_fn(v2v)
        with threads(1):
            reps = block_reps(step_v2s, STEP_BLOCK_S)
        items = {}
        for n in THREADS:
            items[f"step_v2s@{n}"] = Item(step_v2s, n_v2s, reps, n)
            items[f"step_v2v@{n}"] = Item(step_v2v, n_v2v, reps, n)
            items[f"adh_v2s@{n}"] = Item(adhesion_fn(sim), n_threads=n)
        items["adh_v2v"] = adhesion_fn(v2v)  # serial kernel
        query = surface_query_fn(sim)
        if query is not None:
            for n in THREADS:
                items[f"adh_query_v2s@{n}"] = Item(query, n_threads=n)
        if with_parts:
            items.update(part_fns(sim))
        stats, rounds = time_group(items)
        row.update({k: v for k, v in stats.items() if k.startswith(("step_", "adh_"))})
        for n in THREADS:
            row.setdefault(f"adh_query_v2s@{n}", None)
        row["contacts_after"] = sim.contacts
        row["bonds_v2v_after"] = v2v.contacts
        t1, t2 = THREADS
        log(f"  Nv={nv:>6} Np={np_:>5}: step v2s {row[f'step_v2s@{t1}'].fmt()} ms ({t1} thread), "
            f"{row[f'step_v2s@{t2}'].fmt()} ({t2}); v2v {row[f'step_v2v@{t1}'].fmt()} ({t1}), "
            f"{row[f'step_v2v@{t2}'].fmt()} ({t2}); adhesion v2s {row[f'adh_v2s@{t1}'].fmt()} ({t1}), "
            f"{row[f'adh_v2s@{t2}'].fmt()} ({t2}) with {c1} contacts, v2v {row['adh_v2v'].fmt()} "
            f"({row['bonds_v2v']} bonds)")
        if with_parts:
            out["parts"] = finish_parts(sim, stats, rounds, log)
        out["by_np"][np_] = row
    return out


def kernel_parts(n: int) -> tuple[str, ...]:
    """The step's kernels at n threads, as part_fns names them (the residual is the step less these)."""
    return (f"membrane@{n}", f"adh_v2s@{n}", "integration", "flips")


def part_fns(sim) -> dict:
    import numpy as np

    fl = flip_fn(sim)
    every = sim.case.membrane.flip_every
    items = {}
    F = np.zeros_like(sim.x)
    for n in THREADS:
        items[f"membrane@{n}"] = Item(membrane_kernel_fn(sim), n_threads=n)
        items[f"add_forces@{n}"] = Item(lambda: sim.membrane.add_forces(sim.x, sim.topology, F), n_threads=n)
        items[f"compute_forces@{n}"] = Item(sim.compute_forces, n_threads=n)
    items.update(membrane_pass_fns(sim))
    items.update(integration_fns(sim))
    with threads(1):
        flip_reps = max(1, block_reps(fl, 0.12))
    items["flips"] = Item(fl, every, flip_reps)
    return items


def finish_parts(sim, stats, rounds, log) -> dict:
    cfg = sim.case.run
    flip_every = sim.case.membrane.flip_every
    p = {k: v for k, v in stats.items() if k.startswith(("membrane@", "add_forces@", "compute_forces@", "mk_"))}
    for k in ("integration", "kick_open", "flips"):
        p[k] = stats[k]
    passes = sum(p[k].med for k in ("mk_face", "mk_edge", "mk_vertex", "mk_force"))
    p["mk_passes"] = passes
    p["mk_rest"] = p[f"membrane@{THREADS[0]}"].med - passes
    p["flip_every"] = flip_every
    p["flip_call"] = p["flips"].scaled(flip_every)
    with tempfile.TemporaryDirectory(prefix="vwsim-bench-") as tmp:
        fns, obs = output_fns(sim, Path(tmp))
        p["observables_call"] = time_calls(fns["observables"], blocks=5)
        p["frame_call"] = time_calls(fns["frame"], blocks=3, block_s=0.3)
        p["frame_raw_call"] = time_calls(raw_frame_fn(sim, Path(tmp)), blocks=3, block_s=0.3)
        p["checkpoint_call"] = time_calls(fns["checkpoint"], blocks=3, block_s=0.3)
        obs.close()
        p["frame_kb"] = sum(f.stat().st_size for f in (Path(tmp) / "frames").glob("*.vtu")) / 1024
        p["frame_raw_kb"] = sum(f.stat().st_size for f in Path(tmp).glob("raw_*.vtu")) / 1024
    p["observables"] = p["observables_call"].scaled(1.0 / cfg.log_every)
    p["frame"] = p["frame_call"].scaled(1.0 / cfg.frame_every)
    p["checkpoint"] = p["checkpoint_call"].scaled(1.0 / cfg.checkpoint_every)
    out_med = p["observables"].med + p["frame"].med + p["checkpoint"].med
    p["output_ms"] = out_med
    for n in THREADS:
        step = stats[f"step_v2s@{n}"]
        p[f"step@{n}"] = step
        p[f"step_with_output@{n}"] = Stat(step.med + out_med, step.lo + out_med, step.hi + out_med)
        ks = kernel_parts(n)
        p[f"kernel_sum@{n}"] = sum(stats[k].med for k in ks)
        # residual per round (the parts and the step of one round ran under the same load)
        resid = [rounds[f"step_v2s@{n}"][b] - sum(rounds[k][b] for k in ks)
                 for b in range(len(rounds[f"step_v2s@{n}"]))]
        p[f"python_overhead@{n}"] = Stat(statistics.median(resid), min(resid), max(resid))
    p["working_set_mb"] = working_set_mb(sim)
    t1, t2 = THREADS
    log(f"  Nv={sim.n_vertices:>6} parts: membrane kernel {p[f'membrane@{t1}'].med:.3f} ({t1} thread) / "
        f"{p[f'membrane@{t2}'].med:.3f} ({t2}) [passes face {p['mk_face'].med:.3f}, edge {p['mk_edge'].med:.3f}, "
        f"vertex {p['mk_vertex'].med:.3f}, force {p['mk_force'].med:.3f}, rest {p['mk_rest']:.3f}], "
        f"integration {p['integration'].med:.3f}, flips/{flip_every} {p['flips'].med:.3f}, output {out_med:.3f}, "
        f"residual {p[f'python_overhead@{t1}'].fmt()} ({t1}) / {p[f'python_overhead@{t2}'].fmt()} ({t2}) ms")
    return p
