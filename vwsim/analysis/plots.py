"""``vwsim analyze --plot DIR``: the paper's kinds of figure, as PNGs, from run and sweep folders.

==========================  =========================================================
file                        what it shows (paper figure)
==========================  =========================================================
wrapping_fraction.png       chi against time (Figs 7a/7c, S2, S3, S5c)
membrane.png                E_bend / 8 pi kappa_b and reduced volume against time (S5, S6)
orientation.png             rotation angle and axis angles against time (Fig 5)
energy_vs_chi.png           final E_bend and E_total against final chi, runs with
                            umbrella.k > 0, one series per adhesion.scheme (Fig 4)
snapshot_<run>.png          vesicle and particle at chosen times, coloured by mean
                            curvature: 3-D view and cross-section (insets of Figs 5, 7, 8)
==========================  =========================================================

Curves are coloured by the first varied parameter, split into panels by the second and
drawn in different line styles by the third (see :func:`vwsim.analysis.tables.varied_keys`).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from vwsim.analysis.tables import (FULL_AT, UNIT_LABELS, UNWRAPPED_BELOW, RunData, cell_text, load_runs,
                                   ordered_values, varied_keys)

DPI = 150
LINESTYLES = ("-", "--", ":", "-.")
PARTICLE_COLOUR = (0.93, 0.72, 0.18)  # the paper's yellow particles
LIGHT = np.array([-0.4, -0.7, 0.6]) / np.linalg.norm([-0.4, -0.7, 0.6])
# Snapshot view: looking along +y (the cross-section's normal), slightly from above.
VIEW_ELEV, VIEW_AZIM = 15.0, -90.0


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _unit(dim: str, units: str) -> str:
    return {"tau": "τ", "l0": "l₀", "sim": "sim. units", "um": "µm"}.get(UNIT_LABELS[units][dim],
                                                                         UNIT_LABELS[units][dim])


# ---------------------------------------------------------------------------
# grouping runs into colours, panels and line styles


class Styling:
    """Colour, panel and line style of each run from the varied keys (first, second, third)."""

    def __init__(self, runs: Sequence[RunData]):
        plt = _pyplot()
        keys = varied_keys(runs)
        self.colour_key = keys[0] if keys else None
        self.panel_key = keys[1] if len(keys) > 1 else None
        self.style_key = keys[2] if len(keys) > 2 else None
        self.panels = ordered_values(run.get(self.panel_key) for run in runs) if self.panel_key else [None]
        colour_values = ordered_values(run.get(self.colour_key) for run in runs) if self.colour_key else []
        styles = ordered_values(run.get(self.style_key) for run in runs) if self.style_key else []
        self._styles = {cell_text(v): LINESTYLES[i % len(LINESTYLES)] for i, v in enumerate(styles)}
        if colour_values and all(_is_number(v) for v in colour_values) and len(colour_values) > 1:
            cmap = plt.get_cmap("viridis")
            lo, hi = min(colour_values), max(colour_values)
            self._colours = {cell_text(v): cmap(0.9 * (v - lo) / (hi - lo)) for v in colour_values}
        else:
            cycle = plt.get_cmap("tab10")
            names = [cell_text(v) for v in colour_values] or [r.name for r in runs]
            self._colours = {n: cycle(i % 10) for i, n in enumerate(names)}

    def panel_of(self, run: RunData) -> int:
        return self.panels.index(run.get(self.panel_key)) if self.panel_key else 0

    def panel_title(self, index: int) -> str | None:
        return f"{self.panel_key} = {cell_text(self.panels[index])}" if self.panel_key else None

    def colour(self, run: RunData):
        return self._colours[cell_text(run.get(self.colour_key)) if self.colour_key else run.name]

    def linestyle(self, run: RunData) -> str:
        return self._styles[cell_text(run.get(self.style_key))] if self.style_key else "-"

    def label(self, run: RunData) -> str:
        if not self.colour_key:
            return run.name
        parts = [f"{self.colour_key.split('.')[-1]} = {cell_text(run.get(self.colour_key))}"]
        if self.style_key:
            parts.append(f"{self.style_key.split('.')[-1]} = {cell_text(run.get(self.style_key))}")
        return ", ".join(parts)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _legend(target, axes, **kwargs) -> None:
    """A legend on ``target`` (an axes or the figure) with one entry per distinct label of ``axes``."""
    unique = {}
    for ax in axes:
        handles, labels = ax.get_legend_handles_labels()
        for handle, label in zip(handles, labels):
            unique.setdefault(label, handle)
    if unique:
        target.legend(unique.values(), unique.keys(), fontsize=8, title_fontsize=8, **kwargs)


# ---------------------------------------------------------------------------
# time series


def _series(run: RunData, name: str) -> np.ndarray:
    return run.observables.get(name, np.empty(0))


def _time_grid(runs: Sequence[RunData], styling: Styling, rows: Sequence[tuple[str, str, Any]], units: str,
               path: Path, title: str, marks=None) -> Path:
    """One row of panels per quantity, one column per panel group; every run a line.

    ``rows``: (observable or callable, y label, y limits) per quantity; ``marks(ax)``
    draws reference lines on the panels of the first quantity.
    """
    plt = _pyplot()
    ncol = len(styling.panels)
    fig, axes = plt.subplots(len(rows), ncol, figsize=(5.2 * ncol + 1.8, 3.0 * len(rows) + 0.6), squeeze=False,
                             sharex="col", sharey="row", layout="constrained")
    for run in runs:
        t = _series(run, "time") * run.scale("time", units)
        if t.size == 0:
            continue
        col = styling.panel_of(run)
        for i, (quantity, _, _) in enumerate(rows):
            y = quantity(run) if callable(quantity) else _series(run, quantity)
            ax = axes[i, col]
            ax.plot(t, y, color=styling.colour(run), ls=styling.linestyle(run), lw=1.6, label=styling.label(run))
            if i == 0 and marks:
                ax.plot(t[-1:], y[-1:], marker="*", ms=11, color=styling.colour(run), mec="k", mew=0.5)
    for col in range(ncol):
        for i, (_, ylabel, ylim) in enumerate(rows):
            ax = axes[i, col]
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
            if ylim:  # the nominal range, widened where the data go beyond it
                lo, hi = ax.get_ylim()
                ax.set_ylim(min(lo, ylim[0]), max(hi, ylim[1]))
            if i == 0 and marks:
                marks(ax)
            if i == 0 and styling.panel_title(col):
                ax.set_title(styling.panel_title(col), fontsize=10)
        axes[-1, col].set_xlabel(f"time t [{_unit('time', units)}]")
    _legend(fig, axes.flat, loc="outside right upper", title=styling.colour_key)
    fig.suptitle(title)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _state_marks(ax) -> None:
    for level, text in ((UNWRAPPED_BELOW, f"unwrapped below {UNWRAPPED_BELOW:g}"),
                        (FULL_AT, f"full from {FULL_AT:g}")):
        ax.axhline(level, color="0.5", lw=0.8, ls="--", zorder=0)
        ax.text(0.01, level, text, transform=ax.get_yaxis_transform(), fontsize=7, color="0.4", va="bottom")


def plot_wrapping(runs, styling, units, path: Path) -> Path:
    """chi(t) of every run; a star marks each run's last state (Figs 7a/7c, S2, S3, S5c)."""
    return _time_grid(runs, styling, [("wrapping_fraction", "wrapping fraction χ", (-0.02, 1.05))], units, path,
                      "Wrapping fraction", marks=_state_marks)


def _bending_norm(run: RunData) -> np.ndarray:
    return _series(run, "energy_bending") / (8 * math.pi * float(run.get("vesicle.kappa_b", 0.01)))


def plot_membrane(runs, styling, units, path: Path) -> Path:
    """Bending energy (over 8 pi kappa_b, a sphere's) and reduced volume against time (S5, S6)."""
    return _time_grid(runs, styling, [(_bending_norm, "bending energy E_b / 8πκ_b", None),
                                      ("reduced_volume", "reduced volume v", None)], units, path,
                      "Membrane deformation")


def plot_orientation(runs, styling, units, path: Path) -> Path:
    """Euler-vector rotation angle and the azimuth and polar angle of its axis (Fig 5)."""
    return _time_grid(runs, styling, [("rotation_angle", "rotation angle θ [rad]", (0, math.pi)),
                                      ("axis_azimuth", "axis azimuth [rad]", (-math.pi, math.pi)),
                                      ("axis_polar", "axis polar angle [rad]", (0, math.pi))], units, path,
                      "Particle orientation (Euler vector θe)")


def plot_energy_vs_chi(runs: Sequence[RunData], units: str, path: Path) -> Path | None:
    """Final E_bend and E_total against final chi of umbrella runs, one series per adhesion.scheme (Fig 4).

    E_total here leaves out the umbrella bias and the kinetic energy, so it is the
    energy of the sampled state. Only completed runs count (their final state is the
    equilibrated one). None if there are none with umbrella.k > 0.
    """
    points: dict[str, list[tuple[float, float, float]]] = {}
    for run in runs:
        final = run.final
        if float(run.get("umbrella.k", 0.0) or 0.0) <= 0 or run.status != "completed" or not final:
            continue
        e = run.scale("energy", units)
        total = final["energy_total"] - final.get("energy_umbrella", 0.0) - final.get("energy_kinetic", 0.0)
        points.setdefault(str(run.get("adhesion.scheme", "?")), []).append(
            (final["wrapping_fraction"], final["energy_bending"] * e, total * e))
    if not points:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10.4, 3.8), layout="constrained")
    markers = ("s", "o", "^", "D")
    eu = _unit("energy", units)
    for i, (scheme, pts) in enumerate(sorted(points.items())):
        chi, eb, et = np.array(sorted(pts)).T
        for ax, y in zip(axes, (eb, et)):
            ax.plot(chi, y, marker=markers[i % len(markers)], ls="-", lw=1, ms=6, label=scheme.replace("_", "-"))
    for ax, ylabel, title in zip(axes, ("bending energy E_bend", "total energy E_total"),
                                 ("(a) bending energy", "(b) total energy, without umbrella bias and kinetic")):
        ax.set_xlabel("wrapping fraction χ")
        ax.set_ylabel(f"{ylabel} [{eu}]")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        _legend(ax, [ax], title="adhesion scheme")
    fig.suptitle("Energy against wrapping fraction (umbrella sampling)")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------
# snapshots


def _frame_pairs(run: RunData) -> list[tuple[float, Path, Path | None]]:
    """(time, vesicle frame, particle frame) of a run's trajectory.pvd; [] without one."""
    from vwsim.io.frames import read_frames

    try:
        entries = read_frames(run.path)
    except (OSError, ValueError, SyntaxError):  # missing, or half-written XML
        return []
    def exists(p):  # a VTU path, or an XDMF frame's "<trajectory.h5>:/<step>/<part>" reference
        return Path(p).is_file() if ".h5:/" not in str(p) else Path(str(p).split(":/", 1)[0]).is_file()

    vesicle = {t: p for t, part, p in entries if part == 0 and exists(p)}
    particle = {t: p for t, part, p in entries if part == 1 and exists(p)}
    return [(t, vesicle[t], particle.get(t)) for t in sorted(vesicle)]


def _pick(pairs, times: Sequence[float] | None, scale: float):
    """Frames nearest to ``times`` (in report units), else the first, middle and last."""
    if not times:
        idx = sorted({0, len(pairs) // 2, len(pairs) - 1})
    else:
        frame_t = np.array([p[0] * scale for p in pairs])
        idx = list(dict.fromkeys(int(np.argmin(np.abs(frame_t - t))) for t in times))
    return [pairs[i] for i in idx]


def _shade(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Lambert factor per face (0.45 ... 1) for a fixed light, so the 3-D shape reads in print."""
    n = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return 0.45 + 0.55 * np.abs(n @ LIGHT)


def _face_curvature(vesicle) -> np.ndarray:
    """Mean curvature per vesicle face (mean of its vertices'; zeros if the frame has none)."""
    faces = vesicle.cells_dict["triangle"]
    h = np.asarray(vesicle.point_data.get("mean_curvature", np.zeros(len(vesicle.points)))).reshape(-1)
    return h[faces].mean(axis=1)


def _draw_view(ax, vesicle, particle, norm, cmap, length: float, limits) -> None:
    """Vesicle (coloured by mean curvature) and particle in one depth-sorted 3-D collection."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    vp, vf = vesicle.points * length, vesicle.cells_dict["triangle"]
    colours = cmap(norm(_face_curvature(vesicle)))
    colours[:, :3] *= _shade(vp, vf)[:, None]
    polys, facecolours = [vp[vf]], [colours]
    if particle is not None:
        pp, pf = particle.points * length, particle.cells_dict["triangle"]
        pc = np.tile((*PARTICLE_COLOUR, 1.0), (len(pf), 1))
        pc[:, :3] *= _shade(pp, pf)[:, None]
        polys.append(pp[pf])
        facecolours.append(pc)
    facecolours = np.concatenate(facecolours)  # edges in the face colour hide anti-aliasing seams
    ax.add_collection3d(Poly3DCollection(np.concatenate(polys), facecolors=facecolours, edgecolors=facecolours,
                                         linewidths=0.3))
    for setter, (lo, hi) in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), limits):
        setter(lo, hi)
    ax.set_box_aspect((1, 1, 1), zoom=1.15)
    ax.view_init(elev=VIEW_ELEV, azim=VIEW_AZIM)
    ax.tick_params(labelsize=6, pad=0)


def _draw_section(ax, vesicle, particle, norm, cmap, length: float, limits) -> None:
    """The xz cross-section through the particle's centre: membrane coloured by curvature, particle gold."""
    import trimesh
    from matplotlib.collections import LineCollection

    centre = (particle.points if particle is not None else vesicle.points).mean(axis=0)
    for mesh, colour in ((vesicle, None), (particle, PARTICLE_COLOUR)):
        if mesh is None:
            continue
        tm = trimesh.Trimesh(mesh.points, mesh.cells_dict["triangle"], process=False)
        lines, faces = trimesh.intersections.mesh_plane(tm, plane_normal=[0, 1, 0], plane_origin=centre,
                                                        return_faces=True)
        segments = lines[:, :, [0, 2]] * length
        if colour is None:
            lc = LineCollection(segments, colors=cmap(norm(_face_curvature(mesh)[faces])), linewidths=2.2)
        else:
            lc = LineCollection(segments, colors=[colour], linewidths=2.2)
        ax.add_collection(lc)
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[2])
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    ax.grid(alpha=0.25)


def plot_snapshots(run: RunData, units: str, path: Path, times: Sequence[float] | None = None) -> Path | None:
    """The run's vesicle and particle at chosen times: 3-D view (top) and the xz cross-section
    through the particle's centre (bottom), the membrane coloured by mean curvature.

    ``times`` are in report units (tau, or s with physical units); each picks the nearest
    frame. None if the run has no frames.
    """
    from vwsim.io.frames import load_frame

    pairs = _frame_pairs(run)
    if not pairs:
        return None
    plt = _pyplot()
    from matplotlib.colors import Normalize

    chosen = _pick(pairs, times, run.scale("time", units))
    length = run.scale("length", units)
    frames = [(t, load_frame(v), load_frame(p) if p else None) for t, v, p in chosen]
    h = np.concatenate([_face_curvature(f[1]) for f in frames])
    h = h[np.isfinite(h)]
    hmax = float(np.percentile(np.abs(h), 98)) if h.size else 0.0
    norm, cmap = Normalize(-(hmax or 1.0), hmax or 1.0), plt.get_cmap("coolwarm")
    allpts = np.concatenate([f[1].points for f in frames] + [f[2].points for f in frames if f[2] is not None])
    mid, half = (allpts.max(0) + allpts.min(0)) / 2 * length, (allpts.max(0) - allpts.min(0)).max() / 2 * length
    limits = [(c - 1.05 * half, c + 1.05 * half) for c in mid]
    lu, tu = _unit("length", units), _unit("time", units)
    chi_t = _series(run, "time") * run.scale("time", units)
    chi = _series(run, "wrapping_fraction")

    n = len(frames)
    fig = plt.figure(figsize=(3.0 * n + 1.2, 6.4))
    for j, (t, ves, par) in enumerate(frames):
        t_rep = t * run.scale("time", units)
        ax = fig.add_subplot(2, n, j + 1, projection="3d")
        _draw_view(ax, ves, par, norm, cmap, length, limits)
        ax.set_xlabel(f"x [{lu}]", fontsize=7, labelpad=-5)
        ax.set_zlabel(f"z [{lu}]", fontsize=7, labelpad=-6)
        ax.set_yticklabels([])
        title = f"t = {t_rep:.3g} {tu}"
        if chi.size:
            title += f", χ = {np.interp(t_rep, chi_t, chi):.2f}"
        ax.set_title(title, fontsize=9)
        ax = fig.add_subplot(2, n, n + j + 1)
        _draw_section(ax, ves, par, norm, cmap, length, limits)
        ax.set_xlabel(f"x [{lu}]", fontsize=7)
        ax.set_ylabel(f"z [{lu}]", fontsize=7)
        if j == 0:
            ax.set_title("section through the particle centre", fontsize=8, loc="left", color="0.3")
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    cax = fig.add_axes([1 - 0.95 / fig.get_figwidth(), 0.2, 0.12 / fig.get_figwidth(), 0.6])
    fig.colorbar(sm, cax=cax).set_label(f"mean curvature H [1/{lu}]")
    if units == "physical":  # the frames hold curvature in 1/l0
        cax.yaxis.set_major_formatter(_scaled_formatter(1.0 / length))
    fig.suptitle(f"{run.name} ({run.status})", fontsize=10)
    fig.subplots_adjust(left=0.08, right=1 - 1.2 / fig.get_figwidth(), bottom=0.07, top=0.9, wspace=0.25,
                        hspace=0.12)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _scaled_formatter(factor: float):
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _: f"{v * factor:.3g}")


# ---------------------------------------------------------------------------


def make_plots(paths: Sequence[str | Path | RunData], outdir: str | Path, *, units: str = "sim",
               snapshot_times: Sequence[float] | None = None) -> list[Path]:
    """Write every plot that the runs under ``paths`` have data for into ``outdir``; return the files.

    ``paths``: run or sweep folders, or RunData already loaded (e.g. a filtered set).
    ``snapshot_times``: times (report units) of the snapshot frames, default first/middle/last.
    """
    runs = [p for p in paths if isinstance(p, RunData)] if all(isinstance(p, RunData) for p in paths) \
        else load_runs(paths)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    with_data = [r for r in runs if _series(r, "time").size]
    if with_data:
        styling = Styling(with_data)
        written.append(plot_wrapping(with_data, styling, units, outdir / "wrapping_fraction.png"))
        written.append(plot_membrane(with_data, styling, units, outdir / "membrane.png"))
        written.append(plot_orientation(with_data, styling, units, outdir / "orientation.png"))
    written.append(plot_energy_vs_chi(runs, units, outdir / "energy_vs_chi.png"))
    for run in runs:
        written.append(plot_snapshots(run, units, outdir / f"snapshot_{run.name}.png", snapshot_times))
    return [p for p in written if p is not None]
