"""docs/performance.md and docs/scaling.png from the results."""
from __future__ import annotations

from pathlib import Path

from perf import CUBE_RP, MEM3DG, MEM3DG_FILE, MEM3DG_MS, ROOT, TARGETS, WARMUP_STEPS
from perf.timing import PROBE_BUSY_RATIO, Stat, THREADS


def verdict(value: float, target: float, unit: str, lower_is_better: bool = True) -> str:
    if lower_is_better and value <= target:
        return f"**met** ({value:.3g} {unit} <= {target:g} {unit})".replace("  ", " ")
    if not lower_is_better and value >= target:
        return f"**met** ({value:.3g} {unit} >= {target:g} {unit})".replace("  ", " ")
    return f"**missed** by {max(value / target, target / value):.2f}x ({value - target:+.3g} {unit})".replace("  ", " ")


def fmt_int(n: int) -> str:
    return f"{n:,}"


def scaling_plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(res["sizes"])
    nvs = [res["sizes"][n]["nv"] for n in sizes]
    parts = [res["sizes"][n]["parts"] for n in sizes]
    rows = [res["sizes"][n]["by_np"][702] for n in sizes]
    fig, ax = plt.subplots(figsize=(10.0, 5.4))
    t1, t2 = THREADS
    series = [(f"whole step, vertex_to_surface (+ output), {t2} threads",
               [p[f"step_with_output@{t2}"].med for p in parts], "o-", "k"),
              (f"whole step, vertex_to_surface (+ output), {t1} thread",
               [p[f"step_with_output@{t1}"].med for p in parts], "o:", "k"),
              (f"whole step, vertex_to_vertex, {t2} threads", [r[f"step_v2v@{t2}"].med for r in rows], "s--", "0.4"),
              (f"membrane kernel (all terms), {t2} threads", [p[f"membrane@{t2}"].med for p in parts], "^-", "C0"),
              (f"membrane kernel (all terms), {t1} thread", [p[f"membrane@{t1}"].med for p in parts], "^:", "C0"),
              (f"adhesion vertex_to_surface, {t2} threads", [r[f"adh_v2s@{t2}"].med for r in rows], "D-", "C3"),
              ("adhesion vertex_to_vertex", [r["adh_v2v"].med for r in rows], "d--", "C3"),
              ("integration", [p["integration"].med for p in parts], "x-", "C4"),
              ("edge flips (amortised)", [p["flips"].med for p in parts], "+-", "C5")]
    for label, ys, style, color in series:
        ax.plot(nvs, ys, style, color=color, label=label, ms=5)
    ref_i = nvs.index(10242) if 10242 in nvs else 0
    ref = parts[ref_i][f"step_with_output@{t2}"].med
    xs = [min(nvs) / 1.3, max(nvs) * 1.3]
    ax.plot(xs, [ref * x / nvs[ref_i] for x in xs], ":", color="k", lw=1,
            label=f"linear in Nv (through 10,242, {t2} threads)")
    ax.plot([10242], [TARGETS["step_ms"]], "*", color="C2", ms=12, label="target: 1.0 ms at 10,242")
    ax.plot(list(MEM3DG_MS), list(MEM3DG_MS.values()), "P", color="C6", ms=8, label="Mem3DG 0.0.7 Euler step")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("vesicle vertices Nv")
    ax.set_ylabel("ms per step (median wall time)")
    ax.set_title(f"vwsim step cost, cube Np = 702, {t1} and {t2} threads ({res['machine']['cores']}-core shared VM)")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_xticks(nvs)
    ax.set_xticklabels([fmt_int(n) for n in nvs])
    ax.minorticks_off()
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def science_section(res: dict, add) -> None:
    """Issue 18's targets: simulated time per wall second, the Figure 6 grid, the step, Mem3DG beside it."""
    sc = res.get("science")
    t10 = res["sizes"].get(10242)
    if not sc or not t10:
        return
    t1, t2 = THREADS
    p10 = t10["parts"]
    w2, w1 = p10[f"step_with_output@{t2}"].med, p10[f"step_with_output@{t1}"].med
    dt = sc["sweep"][0]["dt"]
    g = sc["fig6"]
    add("## Time to science (issue 18)")
    add("")
    add(f"Whole `run_case` calls of the case below (Nv = {fmt_int(sc['nv'])}, Np = {sc['np']}, every default: "
        f"dt {dt:g}, output at the default cadence), {fmt_int(sc['steps'])} steps each, in child processes "
        "(`scripts/perf/science.py`): two 1-thread runs at once, as `vwsim sweep` runs its jobs on this machine, "
        f"then one {t2}-thread run alone. Rate: dt x steps per second of the step loop (summary.json). The "
        f"Figure 6 projection: `configs/paper/fig6.toml`'s {g['jobs']} jobs, each to t = {g['t_end']:g} at its "
        f"dt {g['dt']:g}, two at once at the sweep's ms per step (an upper bound: most jobs end sooner, "
        "engulfed or settled).")
    add("")
    add("| target | measured | verdict |")
    add("|---|---|---|")
    per_core = sc["tau_per_s_per_core_sweep"]
    jobs = ", ".join(f"{j['ms_per_step']:.3f} ms/step ({j['tau_per_s']:.2f} tau/s)" for j in sc["sweep"])
    add(f"| simulated time per wall second per core, two 1-thread jobs at once, >= 2.0 tau/s | {per_core:.2f} "
        f"tau/s per core ({jobs}) | {verdict(per_core, TARGETS['tau_per_s_core'], 'tau/s', lower_is_better=False)} |")
    lone = sc["lone"]
    add(f"| (reported) a lone run on {t2} threads | {lone['ms_per_step']:.3f} ms/step = {lone['tau_per_s']:.2f} "
        f"tau/s, {sc['tau_per_s_per_core_lone']:.2f} per core | - |")
    add(f"| Figure 6 grid to t = {g['t_end']:g} in about an hour (<= {TARGETS['fig6_hours']:g} h) | "
        f"{g['hours']:.2f} h at dt {g['dt']:g}"
        + (f" (at dt {dt:g}: {g['hours_at_default_dt']:.2f} h)" if dt != g["dt"] else "") + " | "
        f"{verdict(g['hours'], TARGETS['fig6_hours'], 'h')} |")
    add(f"| the step, 10,242 / 702 with output, <= {TARGETS['step_ms_2']:g} ms on {t2} threads | {w2:.3f} ms | "
        f"{verdict(w2, TARGETS['step_ms_2'], 'ms')} |")
    add(f"| the step, 10,242 / 702 with output, <= {TARGETS['step_ms_1']:g} ms on {t1} thread (a sweep job) | "
        f"{w1:.3f} ms; in the two-jobs-at-once runs {sum(j['ms_per_step'] for j in sc['sweep']) / 2:.3f} ms | "
        f"{verdict(w1, TARGETS['step_ms_1'], 'ms')} |")
    m10 = MEM3DG_MS[10242]
    add(f"| (reported) against Mem3DG {MEM3DG['version']}'s {MEM3DG['scheme']} at 10,242 ({m10:g} ms, "
        f"`{MEM3DG_FILE.relative_to(ROOT)}`: {MEM3DG['source']['10242']}) | {m10 / w2:.0f}x on {t2} threads, "
        f"{m10 / w1:.0f}x on {t1}, per step | - |")
    add("")


def write_report(res: dict, path: Path, plot_name: str) -> str:
    sizes = sorted(res["sizes"])
    S = res["sizes"]
    m = res["machine"]
    th = res["threads"]
    st = res["start"]
    t1, t2 = THREADS
    L = []
    add = L.append
    add("# Performance")
    add("")
    add("Generated by `make bench` (`.venv/bin/python scripts/bench.py`; `--quick` for Nv = 2,562 and 10,242 "
        "only). Every number below is this script's output from the run described here; rerun it to refresh. "
        "Timings are of one machine, shared: read the ranges.")
    add("")
    add(f"- Machine: {m['cpu']}, {m['cores']} cores ({m['caches']}), **shared with other jobs during the run**; "
        f"Python {m['python']}, numba {m['numba']}, numpy {m['numpy']}.")
    add(f"- Load average (1 min) {res['load_start'][0]:.2f} at the start, {res['load_end'][0]:.2f} at the end "
        f"(5 min: {res['load_start'][1]:.2f} / {res['load_end'][1]:.2f}; 2.0 means both cores busy); "
        f"the run took {res['wall_s'] / 60:.1f} min.")
    p0, p1 = res["probe_start"], res["probe_end"]
    busy = max(p0[t2].med / p0[t1].med, p1[t2].med / p1[t1].med)
    add(f"- Noise probe (the membrane kernel, all five terms, on a clean 10,242-vertex icosphere numbered for "
        f"locality, 9 blocks): {p0[t1].fmt()} ms on {t1} thread and {p0[t2].fmt()} ms on {t2} at the start, "
        f"{p1[t1].fmt()} / {p1[t2].fmt()} ms at the end. A {t2}-thread figure near the {t1}-thread one means the "
        "second core was busy with other work"
        + (f": **here {t2} threads ran at {busy:.2f}x the {t1}-thread time, so the {t2}-thread figures of this "
           "run are not to be trusted.**" if busy > PROBE_BUSY_RATIO else "."))
    par_k = th["parallel_kernels"]
    waits = ", ".join(f"{k} = {v}" for k, v in th.get("wait", {}).items() if v is not None) or "none set"
    add(f"- Threads: numba has {th['numba_num_threads']} threads (NUMBA_NUM_THREADS = {th['env'] or 'unset'}; "
        f"threading layer {th['threading_layer']}; OpenMP wait: {waits}). Of the run's {th['n_kernels']} kernels "
        f"({', '.join(f'`{k}`' for k in th['kernels'])}) "
        + (f"**{len(par_k)} are parallel**: {', '.join(f'`{k}`' for k in par_k)} (each a `prange` over 2 fixed "
           "chunks, so the results do not depend on the thread count); the others are serial. "
           if par_k else "**none is parallel**. ")
        + f"The whole step, the membrane kernel, the adhesion pass and all forces are timed on {t1} and on "
        f"{t2} threads (`numba.set_num_threads`, restored after each block); `run.threads` (default: the cores "
        "of the process) picks the count in a run.")
    add("- Format: `median [lo, hi]` in ms: the median over 7 blocks of each block's median call, and the "
        "range of the block medians (the noise). The whole step is `Simulation.advance(20)` (one flip "
        "interval, so one flip sweep per call, as in a run), ~0.4 s of calls per block; the parts are the "
        "same kernels called on the same state, ~0.12 s of calls per block. All items of one size run "
        "interleaved, block by block, so each round sees the same load.")
    add("- **Wall-clock time.** Every figure is wall time (`time.perf_counter`, the timer's own overhead "
        "subtracted). The calling thread's CPU time would leave out the neighbours' time slices on this "
        "shared machine and, with two parallel kernels, the second thread's share of the work (and the wait "
        "for it), so it does not measure the step. Wall time does include other jobs' interference: a load "
        "average above "
        f"{m['cores']}, a drift of the noise probe between start and end, or wide [lo, hi] ranges mean the "
        f"figures are high; the {t2}-thread columns suffer first, because they need both cores at once.")
    add("")
    add("## The case")
    add("")
    add(f"Spherical vesicle (Nv vertices, area 4 pi) and the paper's superellipsoid cube (n = 6), Np vertices, "
        f"R_p = {CUBE_RP} (the size of scripts/bench_adhesion.py; the paper's R_p = 0.2 puts only ~150 "
        "vertices of a 10,242-vertex vesicle in the cutoff), placed face-down on the north pole with gap 0, "
        f"then {WARMUP_STEPS} steps so the contact patch forms; everything else default (mobile particle, "
        "u_mod = 4, r_c = auto, flips every 20 steps, log / frame / checkpoint every 100 / 1,000 / 10,000 "
        "steps, kT = 0). The vesicle mesh is numbered for locality as every run builds it "
        "(`vwsim.geometry.ordering.locality_order`). vertex_to_vertex runs on a copy of the same state. "
        "'contacts': vesicle vertices with d < r_c (vertex_to_surface); 'bonds': mutual-nearest bonds within "
        "r_c (vertex_to_vertex).")
    add("")
    science_section(res, add)
    # ---- targets
    t10 = S.get(10242)
    cs = st["cached"]
    cs_total = cs["import"] + cs["meshes"] + cs["simulation"] + cs["first_step"]
    add(f"## Targets (issue 8, with those of issues 3-5; the whole step judged on {t2} threads, the membrane "
        f"on {t1})")
    add("")
    add("| target | measured | verdict |")
    add("|---|---|---|")
    if t10:
        p10 = t10["parts"]
        r10 = t10["by_np"][702]
        w = p10[f"step_with_output@{t2}"].med
        w1 = p10[f"step_with_output@{t1}"].med
        add(f"| whole step, Nv = 10,242, Np = 702, vertex_to_surface, output at the default cadence, <= 1.0 ms | "
            f"{w:.3f} ms on {t2} threads (advance alone {p10[f'step@{t2}'].fmt()}); {w1:.3f} ms on {t1} | "
            f"{verdict(w, TARGETS['step_ms'], 'ms')} |")
        if 40962 in S:
            p40 = S[40962]["parts"]
            w40 = p40[f"step_with_output@{t2}"].med
            ratio = w40 / w
            r1 = p40[f"step_with_output@{t1}"].med / w1
            s40, s10 = p40[f"step_with_output@{t2}"], p10[f"step_with_output@{t2}"]
            add(f"| linear in Nv: the 40,962 step at most 4.5x the 10,242 one | {w40:.3f} / {w:.3f} ms = "
                f"{ratio:.2f}x on {t2} threads (from the block ranges {s40.lo / s10.hi:.2f}x to "
                f"{s40.hi / s10.lo:.2f}x); {r1:.2f}x on {t1} | {verdict(ratio, TARGETS['scaling'], 'x')}"
                + (" - borderline: the range straddles 4.5x" if s40.lo / s10.hi <= TARGETS["scaling"] <= s40.hi / s10.lo
                   else "") + " |")
        else:
            add("| linear in Nv: the 40,962 step at most 4.5x the 10,242 one | not run (no 40,962 in this run) | - |")
        share = r10[f"adh_v2s@{t2}"].med / r10[f"step_v2s@{t2}"].med
        share_v = r10["adh_v2v"].med / r10[f"step_v2v@{t2}"].med
        add(f"| adhesion at most 20% of a step (10,242 / 702, {t2} threads) | vertex_to_surface "
            f"{r10[f'adh_v2s@{t2}'].med:.3f} ms = {100 * share:.1f}%; vertex_to_vertex {r10['adh_v2v'].med:.3f} "
            f"ms = {100 * share_v:.1f}% | v2s {verdict(100 * share, 100 * TARGETS['adhesion_share'], '%')}; "
            f"v2v {verdict(100 * share_v, 100 * TARGETS['adhesion_share'], '%')} |")
        osh = p10["output_ms"] / p10[f"step@{t2}"].med
        rc = res["run_case"].get(10242)
        rc_txt = (f"; `run_case` cross-check ({rc['threads']} threads) {100 * rc['share']:+.1f}% of the loop, "
                  f"{100 * rc['call_share']:+.1f}% of the call ({rc['steps']} steps)" if rc else "")
        add(f"| output at the default cadence under 5% of the run (10,242) | {p10['output_ms']:.4f} ms/step = "
            f"{100 * osh:.2f}% of the {t2}-thread step{rc_txt} | "
            f"{verdict(100 * osh, 100 * TARGETS['output_share'], '%')} |")
    add(f"| cached start under 5 s: import + meshes + first forces + first step (10,242 / 702) | "
        f"{cs_total:.2f} s (whole process, interpreter to exit with every first call: {st['cached_wall']:.2f} s) "
        f"| {verdict(cs_total, TARGETS['start_s'], 's')} |")
    mem40 = [v for k, v in res["memory"].items() if k.startswith("40962")]
    if mem40:
        add(f"| peak memory under 1 GB at 40,962 vertices | {max(mem40):.0f} MB (peak RSS of a `run_case` with "
            f"every writer) | {verdict(max(mem40), TARGETS['memory_mb'], 'MB')} |")
    else:
        add("| peak memory under 1 GB at 40,962 vertices | not run (no 40,962 in this run) | - |")
    if t10:
        add(f"| (issue 5) whole step, 10,242 / 702, <= 1.5 ms ({t2} threads, with output) | {w:.3f} ms "
            f"({w1:.3f} on {t1}) | {verdict(w, 1.5, 'ms')} |")
        af1 = p10[f"add_forces@{t1}"].med
        add(f"| (issue 3) membrane energy + all forces, 10,242, <= 1.5 ms single-threaded | "
            f"`MembraneModel.add_forces` {af1:.3f} ms on {t1} thread (the kernel alone "
            f"{p10[f'membrane@{t1}'].med:.3f}; on {t2} threads {p10[f'add_forces@{t2}'].med:.3f}) | "
            f"{verdict(af1, 1.5, 'ms')} |")
        a2, a1 = r10[f"adh_v2s@{t2}"].med, r10[f"adh_v2s@{t1}"].med
        cap = res.get("adhesion_cap")
        if cap:
            c2, c1 = cap[t2].med, cap[t1].med
            add(f"| (issue 4) adhesion pass, 10,242 vertices with ~1,500 in the cutoff, <= 0.3 ms ({t2} threads) | "
                f"{c2:.3f} ms with {cap['contacts']} contacts on the 728-vertex cube (scripts/bench_adhesion.py's "
                f"cap; {c1:.3f} on {t1}); in the step above, 10,242 / 702 with {r10['contacts']} contacts, "
                f"{a2:.3f} ms ({a1:.3f} on {t1}) | {verdict(c2, 0.3, 'ms')} |")
        else:
            add(f"| (issue 4) adhesion pass, 10,242 / 702, <= 0.3 ms ({t2} threads) | {a2:.3f} ms with "
                f"{r10['contacts']} contacts ({a1:.3f} on {t1}; the issue's figure is for ~1,500) | "
                f"{verdict(a2, 0.3, 'ms')} |")
    add("")
    if t10:
        s2562 = S[2562]["parts"] if 2562 in S and S[2562]["parts"] else None
        m10, m2 = MEM3DG_MS[10242], MEM3DG_MS[2562]
        add(f"**Against Mem3DG {MEM3DG['version']}** ({m10:g} ms per Euler step at 10,242, {m2:g} ms at 2,562, "
            f"read from `{MEM3DG_FILE.relative_to(ROOT)}`, which names their source): vwsim's whole step with "
            f"output in this run is **{m10 / w:.0f}x faster at 10,242** on {t2} threads "
            f"({m10 / w1:.0f}x on {t1})"
            + (f" and {m2 / s2562[f'step_with_output@{t2}'].med:.0f}x at 2,562" if s2562 else "")
            + f" (the issue asks for above 70x, i.e. 1.0 ms). The exact-gradient cotangent prototype's bending "
              f"kernel took 1.9 ms single-threaded here; vwsim's membrane kernel, with all five terms (bending, "
              f"area, volume, local area, tethers), takes {p10[f'membrane@{t1}'].med:.2f} ms on {t1} thread and "
              f"{p10[f'membrane@{t2}'].med:.2f} ms on {t2}; the step also carries adhesion, flips and "
              f"integration.")
        add("")
    # ---- whole step table
    add("## Whole step and adhesion, by vesicle and particle size")
    add("")
    add("ms per step (wall). Adhesion: one pass as `Simulation.compute_forces` makes it "
        "(`AdhesionModel.energy_forces_unchecked`: query + energy + exact forces); query: vertex_to_surface's cull, "
        "frame change and closest-point query (`cutoff_signed_distances`, parallel) called on their own (the "
        "rest of its pass is the energy and force assembly). vertex_to_vertex's kernel is serial: one column. "
        f"Shares: of the {t2}-thread step.")
    add("")
    add(f"| Nv | Np | contacts (v2v bonds) | whole step v2s, {t1} thread | {t2} threads | whole step v2v, {t1} "
        f"thread | {t2} threads | adhesion v2s, {t1} thread | {t2} threads | of which query, {t2} threads "
        "| adhesion v2v | adhesion share v2s / v2v |")
    add("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in sizes:
        for np_, r in sorted(S[n]["by_np"].items()):
            q = r[f"adh_query_v2s@{t2}"].fmt() if r[f"adh_query_v2s@{t2}"] else "n/a"
            add(f"| {fmt_int(n)} | {fmt_int(np_)} | {r['contacts']}-{r['contacts_after']} ({r['bonds_v2v']}) | "
                f"{r[f'step_v2s@{t1}'].fmt()} | {r[f'step_v2s@{t2}'].fmt()} | {r[f'step_v2v@{t1}'].fmt()} | "
                f"{r[f'step_v2v@{t2}'].fmt()} | {r[f'adh_v2s@{t1}'].fmt()} | {r[f'adh_v2s@{t2}'].fmt()} | {q} | "
                f"{r['adh_v2v'].fmt()} | {100 * r[f'adh_v2s@{t2}'].med / r[f'step_v2s@{t2}'].med:.0f}% / "
                f"{100 * r['adh_v2v'].med / r[f'step_v2v@{t2}'].med:.0f}% |")
    add("")
    add("Contacts: when timing started - after it (the state moves on while it is timed).")
    add("")
    # ---- parts table
    add("## The step by part (Np = 702, vertex_to_surface)")
    add("")
    add(f"Serial kernels have one row (the thread count does not matter to them). The membrane kernel's passes "
        f"(vwsim.physics.membrane_kernel) are called on their own over their full range, on one thread, on a "
        f"copy of the kernel's scratch; 'rest' is the {t1}-thread kernel less passes 1-4: pass 5 (chunk 1's "
        "forces added in), zeroing the accumulators, the energies and the `prange` scheduling.")
    add("")
    both = 10242 in S and 40962 in S
    add("| part | " + " | ".join(f"Nv = {fmt_int(n)}" for n in sizes) + (" | 40,962 / 10,242" if both else "")
        + " |")
    add("|---|" + "---:|" * (len(sizes) + (1 if both else 0)))

    def prow(label, key=None, getter=None, digits=3, ratio=True):
        vals = [getter(n) if getter else S[n]["parts"][key] for n in sizes]
        cells = [(v.fmt(digits) if isinstance(v, Stat) else "n/a" if v is None else v if isinstance(v, str)
                  else f"{v:.{digits}f}") for v in vals]
        line = f"| {label} | " + " | ".join(cells)
        if both:
            a, b = vals[sizes.index(10242)], vals[sizes.index(40962)]
            a = a.med if isinstance(a, Stat) else a
            b = b.med if isinstance(b, Stat) else b
            line += (f" | {b / a:.2f}x" if ratio and isinstance(a, float) and isinstance(b, float) and a > 0
                     else " | -")
        add(line + " |")
    every = S[sizes[0]]["parts"]["flip_every"]
    prow(f"**membrane kernel** (`membrane_kernel`, all five terms), {t1} thread", f"membrane@{t1}")
    prow(f"(the same, {t2} threads)", f"membrane@{t2}")
    prow("... pass 1, faces: area vectors, A, V, barycentric and Voronoi vertex areas", "mk_face")
    prow("... pass 2, edges: dihedral angles, integrated curvature, tethers", "mk_edge")
    prow("... pass 3, vertices: H, E_bend, E_loc, force weights", "mk_vertex", digits=4)
    prow("... pass 4, faces: every force", "mk_force")
    prow(f"... rest ({t1}-thread kernel less passes 1-4)", "mk_rest", digits=4, ratio=False)
    prow(f"membrane total (`MembraneModel.add_forces`), {t1} thread", f"add_forces@{t1}")
    prow(f"(the same, {t2} threads)", f"add_forces@{t2}")
    prow(f"adhesion vertex_to_surface (pass), {t1} thread", getter=lambda n: S[n]["by_np"][702][f"adh_v2s@{t1}"])
    prow(f"(the same, {t2} threads)", getter=lambda n: S[n]["by_np"][702][f"adh_v2s@{t2}"])
    for nt in THREADS:
        prow(f"... of which query (cull + frame + closest point), {nt} thread{'s' if nt > 1 else ''}",
             getter=lambda n, nt=nt: S[n]["by_np"][702][f"adh_query_v2s@{nt}"])
    prow("adhesion vertex_to_vertex (pass; instead of v2s; serial)", getter=lambda n: S[n]["by_np"][702]["adh_v2v"])
    prow(f"all forces (`Simulation.compute_forces`), {t1} thread", f"compute_forces@{t1}")
    prow(f"(the same, {t2} threads)", f"compute_forces@{t2}")
    prow("integration (`particle_open`, energy check, `particle_close`, `kick_open`)",
         "integration", digits=4)
    prow("... `kick_open` (closing B + the next B A O A of the vertices, with the guard's max |v|^2, 2 threads)",
         "kick_open", digits=4)
    prow(f"edge flips, amortised (one sweep / {every})", "flips", digits=4)
    prow("(one flip sweep)", "flip_call")
    for nt in THREADS:
        prow(f"residual per round, {nt} thread{'s' if nt > 1 else ''}: the step - (membrane kernel + adhesion "
             "+ integration + flips): Python loop, wrappers, dispatch, the parts' slow-down in sequence",
             f"python_overhead@{nt}", ratio=False)
    prow(f"**whole step (`Simulation.advance`), {t1} thread**", f"step@{t1}")
    prow(f"**(the same, {t2} threads)**", f"step@{t2}")
    prow("observables row / 100", "observables", digits=4)
    prow("(one observables row + CSV line)", "observables_call")
    prow("VTU frame / 1,000", "frame", digits=4)
    prow("(one frame, vesicle + particle, meshio zlib)", "frame_call")
    prow("(the same frame, compression=None: not used by the run)", "frame_raw_call")
    prow("(frame size zlib / uncompressed, kB)", getter=lambda n: f"{S[n]['parts']['frame_kb']:.0f} / "
         f"{S[n]['parts']['frame_raw_kb']:.0f}", ratio=False)
    prow("checkpoint / 10,000", "checkpoint", digits=5)
    prow("(one checkpoint, h5py + fsync)", "checkpoint_call")
    prow(f"**whole step + output at the default cadence, {t1} thread**", f"step_with_output@{t1}")
    prow(f"**(the same, {t2} threads)**", f"step_with_output@{t2}")
    prow(f"output share of the {t2}-thread step, %",
         getter=lambda n: 100 * S[n]["parts"]["output_ms"] / S[n]["parts"][f"step@{t2}"].med, digits=2, ratio=False)
    prow("arrays one step streams through, MB", getter=lambda n: S[n]["parts"]["working_set_mb"], digits=1)
    add("")
    # ---- run_case
    if res["run_case"]:
        add("## Output through `run_case` (cross-check)")
        add("")
        add("Three `run_case` runs per mode, alternated, on the run's own thread count: default cadence against "
            "log_every = steps, frame_every = 0, checkpoint_every = 0. Loop: the loop's wall time in "
            "summary.json, fastest run of each mode. Call: the median wall time of the whole `run_case` call "
            "less that of a 1-step run (the setup). Both modes write the row at step 0, the last row and the "
            "final checkpoint; the default mode adds a row every 100 steps and a frame at step 0 and every "
            "1,000.")
        add("")
        add("| Nv | threads | steps | default cadence, ms/step loop (call) | no output, ms/step loop (call) | "
            "output, loop (call) | loop wall of the runs, s |")
        add("|---:|---:|---:|---:|---:|---:|---|")
        for n, rc in sorted(res["run_case"].items()):
            add(f"| {fmt_int(n)} | {rc['threads']} | {rc['steps']} | {rc['ms_default']:.3f} "
                f"({rc['call_ms_default']:.3f}) | {rc['ms_off']:.3f} ({rc['call_ms_off']:.3f}) | "
                f"{100 * rc['share']:+.1f}% ({100 * rc['call_share']:+.1f}%) | default "
                f"{', '.join(f'{x:.2f}' for x in rc['default_s'])}; off {', '.join(f'{x:.2f}' for x in rc['off_s'])} |")
        add("")
        add("Between whole runs on a shared machine a few percent is within the noise; the per-call figures "
            "above are the precise measure.")
        add("")
    # ---- memory and start
    add("## Peak memory")
    add("")
    add("VmHWM (peak resident set) of a fresh process running `run_case` for 100 steps with a row, a frame "
        "and a checkpoint every 50 steps.")
    add("")
    add("| process | peak RSS, MB |")
    add("|---|---:|")
    for k, v in res["memory"].items():
        label = ("imports only (python, numpy, numba, vwsim)" if k == "imports" else
                 f"Nv = {fmt_int(int(k.split('/')[0]))}, Np = {fmt_int(int(k.split('/')[1]))}")
        add(f"| {label} | {v:.0f} |")
    add("")
    add("## Start time")
    add("")
    add(f"Nv = {fmt_int(st['nv'])}, Np = {st['np']}, phases timed inside a fresh process, seconds. First run: an "
        "empty NUMBA_CACHE_DIR, so every kernel compiles; cached: a second process on the same cache.")
    add("")
    cold, warm = st["cold"], st["cached"]
    add("| phase | first run (compile) | cached |")
    add("|---|---:|---:|")
    labels = {"import": "import vwsim, numba", "meshes": "build_case_meshes (meshes from the mesh cache, placement)",
              "simulation": "Simulation.from_case (particle query structure, first forces)",
              "first_step": "first step", "first_flips": "steps 2-20 (first flip sweep)",
              "first_output": "first row, frame, checkpoint",
              "v2v": "first vertex_to_vertex step (not in the totals)",
              "query_build": "build_mesh_query again, uncached, kernels loaded (not in the totals)"}
    for k, lab in labels.items():
        add(f"| {lab} | {cold[k]:.2f} | {warm[k]:.2f} |" if cold else f"| {lab} | - | {warm[k]:.2f} |")
    ct = (cold["import"] + cold["meshes"] + cold["simulation"] + cold["first_step"]) if cold else None
    add(f"| **import + meshes + first forces + first step** | **{ct:.2f}** | **{cs_total:.2f}** |" if cold else
        f"| **import + meshes + first forces + first step** | - | **{cs_total:.2f}** |")
    add("| whole process (interpreter start to exit, all phases) | "
        + (f"{st['cold_wall']:.2f}" if cold else "-") + f" | {st['cached_wall']:.2f} |")
    add("")
    add("Where a cached start goes (cProfile of a third, cached process; cumulative seconds, under the "
        f"profiler; its phases: {', '.join(f'{k} {v:.2f}' for k, v in st['profile_phases'].items())}):")
    add("")
    add("| function | seconds |")
    add("|---|---:|")
    for k, v in sorted(st["profile"].items(), key=lambda kv: -kv[1]):
        add(f"| {k} | {v:.2f} |")
    add("")
    add(f"![scaling]({plot_name})")
    add("")
    add(f"`{plot_name}`: ms per step against Nv (log-log) for the whole step and its parts on {t1} and {t2} "
        f"threads, a line linear in Nv through the 10,242 whole step ({t2} threads), the 1.0 ms target and "
        "Mem3DG's Euler step.")
    add("")
    # ---- what bounds the misses
    add("## What bounds the misses")
    add("")
    if t10:
        mk1, mk2 = p10[f"membrane@{t1}"].med, p10[f"membrane@{t2}"].med
        s1, s2 = p10[f"step@{t1}"].med, p10[f"step@{t2}"].med
        a1, a2 = r10[f"adh_v2s@{t1}"].med, r10[f"adh_v2s@{t2}"].med
        po1, po2 = p10[f"python_overhead@{t1}"], p10[f"python_overhead@{t2}"]
        passes = [("face pass", p10["mk_face"].med), ("edge pass", p10["mk_edge"].med),
                  ("vertex pass", p10["mk_vertex"].med), ("force pass", p10["mk_force"].med),
                  ("rest", p10["mk_rest"])]
        serial = p10["integration"].med + p10["flips"].med
        add(f"**The whole step at 10,242 ({w:.2f} ms with output on {t2} threads, against 1.0 ms; "
            f"{w1:.2f} ms on {t1}).** On {t1} thread the membrane kernel takes {mk1:.2f} ms "
            f"({100 * mk1 / s1:.0f}% of the {s1:.2f} ms step): "
            + ", ".join(f"{k} {v:.3f}" for k, v in passes)
            + f" ms. On {t2} threads it takes {mk2:.2f} ms (a speed-up of {mk1 / mk2:.2f}x; 2.0x would be "
            "perfect), "
            f"the adhesion pass {a2:.3f} ms ({a1:.3f} on {t1}), and the rest of the step, integration "
            f"{p10['integration'].med:.3f} (two cores) and flips amortised {p10['flips'].med:.3f} (serial), "
            f"{serial:.3f} ms. These "
            f"kernels sum to {p10[f'kernel_sum@{t2}']:.2f} ms of the {s2:.2f} ms {t2}-thread step "
            f"({p10[f'kernel_sum@{t1}']:.2f} of {s1:.2f} on {t1}); the residual per interleaved round is "
            f"{po2.fmt()} ms on {t2} threads ({po1.fmt()} on {t1}). It holds the Python loop, the wrappers "
            f"(`add_forces`, `compute_forces`) and dispatch, but also the kernels' own slow-down in sequence: "
            f"each part above is timed alone, repeatedly, on caches it filled itself, while in the step each "
            f"runs after the others have streamed the mesh through the caches. `compute_forces` alone takes "
            f"{p10[f'compute_forces@{t2}'].med:.3f} ms on {t2} threads against "
            f"{mk2 + a2:.3f} for the membrane kernel and the adhesion pass timed apart.")
        pk = res.get("profile_kernels") or {}
        if pk:
            in_seq = sum(pk.values())
            add("")
            add(f"In the profile below (`advance(200)` on {res.get('profile_threads', t2)} threads, "
                f"{res['profile_ms']:.2f} ms/step under the profiler), the kernels' dispatcher entries (numba "
                f"code is opaque to cProfile) take, per step: "
                + ", ".join(f"`{k}` {v:.3f}" for k, v in pk.items())
                + f" ms, {in_seq:.2f} ms in all; the rest, {res['profile_ms'] - in_seq:.2f} ms, is Python "
                f"(and the profiler's own cost). Timed alone the membrane kernel takes {mk2:.3f} ms and the "
                f"adhesion pass {a2:.3f} ms on {t2} threads.")
            if "kick_open" in pk:
                ko = p10["kick_open"].med
                add("")
                add(f"The clearest case is the vertex update `kick_open`: {pk['kick_open']:.3f} ms a step inside "
                    f"the step against {ko:.3f} ms called alone on the same arrays ({pk['kick_open'] / ko:.1f}x). "
                    "It does the same arithmetic either way; in the step the adhesion pass before it (its cull "
                    "reads x and writes the distances of every vertex on the calling core) has pushed that "
                    "core's half of x, v and F out of its cache, so it waits on memory and the other core waits "
                    "for it (docs/performance_notes.md, \"The step call by call\"). Each part of the step is fast "
                    "on its own; what the step adds is moving the mesh's arrays between the parts and between "
                    "the cores.")
        add("")
        add(f"Dispatch: a call of a trivial numba kernel costs {res['dispatch_us']:.2f} us here and `advance` "
            f"makes {res['profile_calls']} Python-visible calls per step, so the Python layer is of the order of "
            f"{res['profile_calls'] * res['dispatch_us'] / 1e3:.3f} ms plus numpy and dataclass work. To reach "
            f"1.0 ms on {t2} threads the step must lose {max(w - TARGETS['step_ms'], 0.0):.2f} ms: the membrane "
            f"kernel on {t2} threads ({mk2:.2f} ms) is the largest part; the serial parts (flips, "
            f"adhesion assembly, output) do not shrink with the second core.")
        add("")
        add(f"cProfile of `advance(200)` at Nv = 10,242 / 702 on {res.get('profile_threads', t2)} threads, by own "
            f"time ({res['profile_ms']:.2f} ms/step under the profiler):")
        add("")
        add("```")
        add(res["profile"])
        add("```")
        add("")
        if 40962 in S:
            p40 = S[40962]["parts"]
            r40 = S[40962]["by_np"][702]
            cache = m["caches"].split(", ")[-1] if m["caches"] else "last-level"
            add(f"**Scaling 10,242 -> 40,962 ({w40 / w:.2f}x against 4.5x on {t2} threads).** By part (last "
                f"column of the parts table; linear is 4.0x): membrane kernel "
                f"{p40[f'membrane@{t1}'].med / mk1:.2f}x on {t1} thread and {p40[f'membrane@{t2}'].med / mk2:.2f}x "
                f"on {t2} (face pass {p40['mk_face'].med / p10['mk_face'].med:.2f}x, edge pass "
                f"{p40['mk_edge'].med / p10['mk_edge'].med:.2f}x, force pass "
                f"{p40['mk_force'].med / p10['mk_force'].med:.2f}x), adhesion "
                f"{r40[f'adh_v2s@{t2}'].med / a2:.2f}x (with {r40['contacts']} against {r10['contacts']} "
                f"contacts), integration {p40['integration'].med / p10['integration'].med:.2f}x, flips "
                f"{p40['flips'].med / p10['flips'].med:.2f}x. The work per vertex is constant; what changes is "
                f"where the data lives: one step streams through about {p10['working_set_mb']:.1f} MB of arrays "
                f"at 10,242 and {p40['working_set_mb']:.1f} MB at 40,962 (the {cache} cache), so more of the "
                f"indexed gathers and scatters (x[faces[f, k]], forces[...] +=) go to memory even with the "
                f"locality numbering; a ratio above 4.0x is that, plus noise.")
            add("")
        add(f"**Adhesion** is {100 * share:.0f}% of the {t2}-thread step (vertex_to_surface) at 10,242 / 702 "
            f"with {r10['contacts']} contacts; vertex_to_vertex costs "
            f"{r10['adh_v2v'].med / r10[f'adh_v2s@{t2}'].med:.1f}x as much (nearest-vertex searches both ways, "
            f"every step, serial).")
        add("")
    prof = st["profile"]
    qb = warm["query_build"]
    add(f"**Start.** A cached start spends, by phase, import {cs['import']:.2f} s, meshes {cs['meshes']:.2f} s, "
        f"first forces {cs['simulation']:.2f} s, first step {cs['first_step']:.2f} s. In the profile: loading "
        f"the cached kernels (numba `load_overload`) "
        f"{prof.get('numba: load cached kernels (load_overload)', float('nan')):.2f} s; kernels compiled "
        f"from scratch {prof.get('numba: compiled from scratch (should be 0 when cached)', 0.0):.2f} s (non-zero "
        f"means a kernel was not cached, or a source file changed between the runs); the vertex_to_surface "
        f"query structure is read from its disk cache (`cached_mesh_query`) in a run, and takes {qb:.2f} s to "
        f"build uncached with its kernels loaded; `place_particle` "
        f"{prof.get('place_particle', float('nan')):.2f} s (it bisects the particle's offset with a "
        f"triangle-pair distance search at every start; the meshes are cached, the pose is not). The first-run "
        f"figure is numba compiling the step's kernels (LLVM) once per machine and source version.")
    add("")
    add("## Reproduce")
    add("")
    add("    make bench                                   # writes docs/performance.md and docs/scaling.png")
    add("    .venv/bin/python scripts/bench.py --quick    # 2,562 and 10,242 only; prints")
    add("")
    add("Single-term benchmarks with more repeats: scripts/bench_membrane.py (the membrane kernel on "
        "icospheres, 1 and 2 threads), scripts/bench_adhesion.py (adhesion on a synthetic ~1,500-vertex "
        "wrapped cap) and scripts/bench_local_area.py (the standalone local-area reference kernels, with an "
        "exactness check).")
    add("")
    add("Hand-written notes on why the step is built as it is (kernel design, caches), each with its own "
        "measurements: docs/performance_notes.md (this file is regenerated by make bench).")
    add("")
    text = "\n".join(L)
    path.write_text(text)
    return text
