"""The case-file and outputs references (docs/case_file.md, docs/outputs.md), generated here
from the code's own defaults, vocabularies and columns, so that neither can drift:
tests/test_reference.py fails when a key, default, column or field has no entry or the
committed file differs from what this module writes.

    python -m vwsim.reference            # rewrite docs/case_file.md and docs/outputs.md

Units are the paper's simulation units (Table 1): length = vesicle radius l0, energy = E0
(kappa_b = 0.01 E0), time = tau.
"""
from __future__ import annotations

import sys
from pathlib import Path

from vwsim import config as C
from vwsim.io.observables import COLUMNS

# dotted key -> (unit, allowed values, meaning); allowed values "" for a plain number
KEYS: dict[str, tuple[str, str, str]] = {
    "run.name": ("", "a plain folder name", "the run's name (default: the case file's stem)"),
    "run.steps": ("steps", "integer >= 1", "total steps (or give run.t_end, in tau, instead)"),
    "run.dt": ("tau", "> 0", "time step"),
    "run.seed": ("", "integer >= 0", "seed of the thermal noise and Metropolis flips"),
    "run.threads": ("", "integer >= 0", "numba threads; 0: the cores this process may use"),
    "run.log_every": ("steps", "integer >= 1", "a row of observables.csv every this many steps"),
    "run.frame_every": ("steps", "integer >= 0", "a trajectory frame every this many steps (0: none)"),
    "run.trajectory": ("", ", ".join(C.TRAJECTORIES), "frame format: VTU + trajectory.pvd, or one HDF5 + .xdmf"),
    "run.checkpoint_every": ("steps", "integer >= 0", "checkpoint.h5 every this many steps (0: at the end)"),
    "run.stop_at_chi": ("", ">= 0", "end at the first logged chi >= this (0: never)"),
    "run.stop_when_engulfed": ("", "true, false", "end at the first logged row with engulfed = 1"),
    "run.settle_window": ("tau", ">= 0", "end once chi stayed within settle_tol over this time (0: never)"),
    "run.settle_tol": ("", "> 0", "the settle window's tolerance on max - min of chi"),
    "vesicle.shape": ("", ", ".join(C.VESICLE_SHAPES) + ", or a mesh file", "starting shape"),
    "vesicle.vertices": ("", "10 4^k + 2", "vertex count of a built vesicle"),
    "vesicle.area": ("l0^2", "> 0", "target area A_t"),
    "vesicle.reduced_volume": ("", "(0, 1]", "target reduced volume v"),
    "vesicle.kappa_b": ("E0", ">= 0", "bending modulus"),
    "vesicle.kappa_a": ("E0 / l0^2", ">= 0", "global area penalty modulus"),
    "vesicle.kappa_v": ("E0 / l0^3", ">= 0", "volume penalty modulus (0: volume free)"),
    "vesicle.H0": ("1 / l0", "", "spontaneous curvature"),
    "vesicle.vertex_mass": ("mass", "> 0", "vertex mass m"),
    "vesicle.gamma": ("mass / tau", ">= 0", "vertex drag gamma"),
    "vesicle.relax": ("", "true, false", "relax a non-spherical start to its reduced volume before step 0"),
    "particle.shape": ("", ", ".join(C.PARTICLE_SHAPES) + ", or a mesh file", "particle shape"),
    "particle.vertices": ("", "integer >= 12", "particle mesh vertex count"),
    "particle.mass_ratio": ("", "> 0", "m_p / m_v, m_v the vesicle's total mass"),
    "particle.gamma": ("mass / tau", "auto or >= 0", "translational drag (auto: m_p, so m_p / gamma_p = 1)"),
    "particle.gamma_rot": ("1 / tau", ">= 0", "rotational damping coefficient (Eq. 10)"),
    "particle.rotation": ("", ", ".join(C.ROTATIONS), "Newtonian rotation, or the paper's Eq. 12 read literally"),
    "particle.eq12_dt": ("tau", "> 0", "Eq. 12's Delta t under rotation = paper_eq12"),
    "particle.mobile": ("", "true, false, " + ", ".join(C.MOBILITY[2:]), "which motions the particle has"),
    "particle.site": ("", ", ".join(C.SITES), "where the particle starts on the vesicle"),
    "particle.center": ("l0", "[x, y, z]", "explicit start position (instead of site and gap)"),
    "particle.gap": ("l0", ">= 0", "starting surface gap"),
    "particle.orientation": ("", "per shape (docs/meshes.md)", "starting pose name; default by shape"),
    "particle.quaternion": ("", "[w, x, y, z]", "explicit starting orientation"),
    "particle.velocity": ("l0 / tau", "[vx, vy, vz]", "initial velocity"),
    "particle.angular_velocity": ("1 / tau", "[wx, wy, wz]", "initial angular velocity (lab frame)"),
    "adhesion.scheme": ("", ", ".join(C.SCHEMES), "distance scheme"),
    "adhesion.u_mod": ("", ">= 0", "rescaled adhesion strength U R_eff^2 / kappa_b"),
    "adhesion.rho": ("l0", "> 0", "Morse range"),
    "adhesion.cutoff": ("l0", "auto or > 0", "cutoff r_c (auto: max(0.05, 1.5 mean edge))"),
    "adhesion.vertex_area": ("", ", ".join(C.VERTEX_AREAS), "adhesion vertex weight A_i"),
    "adhesion.quadrature": ("", ", ".join(C.QUADRATURES), "adhesion quadrature"),
    "adhesion.bond_sign": ("", ", ".join(C.BOND_SIGNS), "vertex_to_vertex bond distance and inside test"),
    "umbrella.k": ("E0", ">= 0", "harmonic bias 0.5 k (chi - chi0)^2"),
    "umbrella.chi0": ("", "[0, 1.5]", "the bias's target chi"),
    "thermal.kT": ("E0", ">= 0", "temperature (0: deterministic)"),
    "units.length_um": ("um", "> 0", "l0 in micrometres (reports only)"),
    "units.time_s": ("s", "> 0", "tau in seconds (reports only)"),
    "units.energy_kBT": ("kBT", "> 0", "kappa_b in kBT (reports only)"),
    "membrane.model": ("", ", ".join(C.MEMBRANE_MODELS), "vwsim's membrane, or the paper's as printed"),
    "membrane.flip_every": ("steps", "integer >= 0", "edge flips every this many steps (0: none)"),
    "membrane.flip_fraction": ("", "number in (0, 1]", "kT > 0: the share of the edges, drawn at random, that "
                               "each Metropolis flip pass proposes (kT = 0 flips every non-Delaunay edge)"),
    "membrane.k_local_area": ("E0 / l0^2", ">= 0", "local area constraint modulus"),
    "membrane.k_tether": ("E0 / l0^2", ">= 0", "tether wall modulus"),
    "membrane.tether_min": ("mean edge", "< 1", "lower tether bound"),
    "membrane.tether_max": ("mean edge", "> 1", "upper tether bound"),
    "membrane.refine_radius": ("l0", ">= 0", "refine the vesicle within this distance of the particle (0: off)"),
    "membrane.refine_levels": ("", "integer >= 1", "refinement levels"),
    "membrane.drag": ("", ", ".join(C.DRAGS), "vertex mass and drag per vertex or per reference area"),
}

# observables.csv column -> (unit, meaning)
OUTPUT_COLUMNS: dict[str, tuple[str, str]] = {
    "step": ("", "step number"), "time": ("tau", "simulated time"),
    "wrapping_fraction": ("", "chi = E_adh / (-U A_p)"),
    "energy_bending": ("E0", "E_bend"), "energy_adhesion": ("E0", "E_adh"), "energy_area": ("E0", "E_a (global)"),
    "energy_volume": ("E0", "E_v"), "energy_umbrella": ("E0", "the umbrella bias"),
    "energy_kinetic": ("E0", "vertex and particle kinetic energy"), "energy_total": ("E0", "sum of all energies"),
    "area": ("l0^2", "membrane area"), "volume": ("l0^3", "enclosed volume"), "reduced_volume": ("", "v"),
    "particle_x": ("l0", "particle centre"), "particle_y": ("l0", ""), "particle_z": ("l0", ""),
    "particle_vx": ("l0 / tau", "particle velocity"), "particle_vy": ("l0 / tau", ""),
    "particle_vz": ("l0 / tau", ""),
    "particle_qw": ("", "orientation quaternion"), "particle_qx": ("", ""), "particle_qy": ("", ""),
    "particle_qz": ("", ""),
    "particle_wx": ("1 / tau", "angular velocity, lab frame"), "particle_wy": ("1 / tau", ""),
    "particle_wz": ("1 / tau", ""),
    "rotation_angle": ("rad", "Euler-vector angle from the start (Fig. 5)"),
    "axis_azimuth": ("rad", "its axis's azimuth"), "axis_polar": ("rad", "its axis's polar angle"),
    "contact_vertices": ("", "membrane vertices within the cutoff"),
    "energy_local_area": ("E0", "E_loc"), "energy_tether": ("E0", "tether walls"),
    "min_angle_deg": ("deg", "smallest triangle angle"), "edge_spread": ("", "edge-length spread (std / mean)"),
    "max_local_area_change": ("", "max |A_i / A_i0 - 1|"),
    "local_area_rms": ("", "rms of A_i / A_i0 - 1 over the vertices (at kT > 0: equipartition gives "
                           "sqrt(kT / (2 k_loc A_i0)))"), "inverted_faces": ("", "inverted triangles"),
    "edge_flips": ("", "flips since the last row"), "max_dihedral_deg": ("deg", "largest dihedral angle"),
    "coverage": ("", "particle area share with membrane within one mean edge"),
    "engulfed": ("", "1 when coverage >= 0.95"),
}

FRAME_FIELDS = {
    "mean_curvature": ("1 / l0", "H at each vesicle vertex"),
    "adhesion_distance": ("l0", "signed distance to the particle surface; blank beyond the cutoff"),
    "force": ("E0 / l0", "total force on the vertex as integrated (divided by s_i under drag = per_area)"),
}


def case_keys() -> list[str]:
    """Every [section].key of a resolved case with a cube particle, plus the optional ones."""
    keys = [f"{s}.{k}" for s, sec in C.case_from_dict({}).to_dict().items() for k in sec]
    keys = [k for k in keys if not k.startswith("particle.") or k.split(".")[1] not in C.PARTICLE_DEFAULTS["cube"]]
    return keys + ["particle.center", "particle.quaternion"]


def _default(key: str) -> str:
    d = C.case_from_dict({}).to_dict()
    sec, name = key.split(".")
    if name not in d[sec]:
        return "-"
    v = d[sec][name]
    text = str(v).lower() if isinstance(v, bool) else repr(v) if isinstance(v, str) else f"{v:g}" \
        if isinstance(v, float) else str(v)
    if sec == "membrane" and name in C.THERMAL_MEMBRANE:
        text += f" (kT > 0: {C.THERMAL_MEMBRANE[name]:g})"
    return text


def case_file_md() -> str:
    lines = ["# Case file reference", "", "Generated by `python -m vwsim.reference` from vwsim/config.py; do not edit.",
             "Units: l0 = vesicle radius, E0 = the energy unit (kappa_b = 0.01 E0), tau = the time unit.", ""]
    section = None
    for key in case_keys():
        sec = key.split(".")[0]
        if sec != section:
            section = sec
            lines += ["", f"## [{sec}]", "", "| key | default | unit | allowed | meaning |", "|---|---|---|---|---|"]
        unit, allowed, meaning = KEYS[key]
        lines.append(f"| `{key.split('.')[1]}` | {_default(key)} | {unit} | {allowed} | {meaning} |")
    lines += ["", "## Particle shape parameters (in [particle])", "", "| shape | parameters (defaults) |", "|---|---|"]
    for shape, params in C.PARTICLE_DEFAULTS.items():
        lines.append(f"| {shape} | " + ", ".join(f"`{k}` = {v!r}" for k, v in params.items()) + " |")
    return "\n".join(lines) + "\n"


def outputs_md() -> str:
    lines = ["# Outputs reference", "", "Generated by `python -m vwsim.reference` from vwsim/io/observables.py and "
             "vwsim/io/frames.py; do not edit.", "", "## observables.csv", "", "| column | unit | meaning |",
             "|---|---|---|"]
    lines += [f"| `{c}` | {OUTPUT_COLUMNS[c][0]} | {OUTPUT_COLUMNS[c][1]} |" for c in COLUMNS]
    lines += ["", "## Trajectory frames (vesicle; the particle frames carry positions only)", "",
              "| field | unit | meaning |", "|---|---|---|"]
    lines += [f"| `{k}` | {u} | {m} |" for k, (u, m) in FRAME_FIELDS.items()]
    return "\n".join(lines) + "\n"


DOCS = Path(__file__).resolve().parent.parent / "docs"


def main() -> int:
    (DOCS / "case_file.md").write_text(case_file_md())
    (DOCS / "outputs.md").write_text(outputs_md())
    print(f"wrote {DOCS / 'case_file.md'} and {DOCS / 'outputs.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
