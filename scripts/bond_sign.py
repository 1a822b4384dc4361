"""vertex_to_vertex's bond readings (adhesion.bond_sign) on Figure 4's meshes (docs/adhesion.md).

    .venv/bin/python scripts/bond_sign.py [--chi0 0.2 0.6]   # the starting meshes
    .venv/bin/python scripts/bond_sign.py --profile          # one vertex through a face
    .venv/bin/python scripts/bond_sign.py --inside RUN [RUN ...]  # penetration at a run's end

Starting meshes: for each pre-wrapped window mesh (configs/paper/fig4/meshes) and the
642-vertex R = 0.3 sphere particle, prints the bonds, how many are read as inside (d < 0),
chi and the largest vertex force for every adhesion.bond_sign, and chi by vertex_to_surface.

--profile: one membrane vertex of area A_t / N_v of the 2,562-vertex sphere, above the centroid
of a face of that particle (0.027 from the face's corners, the length of a bond of a vertex
lying on a face), moved along the face normal from 0.02 outside to 0.03 inside: its energy E/(U A)
(bond + wall) for each bond_sign, and for two readings vwsim does not offer: a sign made
continuous over a band of width rho inside the surface, d = |x - X_j| sigma(s), sigma the C2
step from +1 at s = 0 to -1 at s = -rho; and a side test with hysteresis (inside below
s = -h, outside above s = 0; h = rho / 2), whose energy depends on the path: printed for the
way in.

--inside: for each run folder (a Figure 4 window), the vesicle vertices of its checkpoint that
lie inside the particle mesh (signed distance < 0), the deepest of them, and the surface wall's
energy there.
"""
import argparse
import math
from pathlib import Path

import numpy as np
import trimesh

from vwsim.config import BOND_SIGNS
from vwsim.geometry.closest_point import build_mesh_query
from vwsim.physics.adhesion import AdhesionModel, adhesion_potential

ROOT = Path(__file__).resolve().parents[1]
CENTRES = {"outside": (0.0, 0.0, 1.3), "inside": (0.0, 0.0, 0.695)}
U = 2.0 * 0.01 / 0.3**2       # u_mod kappa_b / R_eff^2 at u = 2
RHO, CUTOFF = 0.01, 0.11331637387037763   # configs/paper/fig4
AREA = 4.0 * math.pi / 2562   # A_t / N_v of the 2,562-vertex unit sphere


def particle():
    m = trimesh.creation.icosphere(3, 0.3)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def meshes(chi0s):
    pv, pf = particle()
    q = np.array([1.0, 0.0, 0.0, 0.0])
    surface = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=pv, faces=pf)
    models = {sign: AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=pv, faces=pf,
                                  bond_sign=sign, wall_area=AREA, surface=surface.surface) for sign in BOND_SIGNS}
    print("side     chi0  bond_sign      bonds  d < 0  chi      max|f|   E_wall   (vertex_to_surface chi)")
    for side, centre in CENTRES.items():
        for chi0 in chi0s:
            mesh = trimesh.load(ROOT / f"configs/paper/fig4/meshes/{side}_chi{chi0:.2f}.ply", process=False)
            x = np.ascontiguousarray(mesh.vertices, dtype=float)
            faces = np.asarray(mesh.faces, np.int64)
            c = np.asarray(centre)
            chi_s = surface.energy_forces(x, faces, c, q, np.zeros_like(x)).wrapping_fraction
            for sign, model in models.items():
                forces, d = np.zeros_like(x), np.empty(len(x))
                res = model.energy_forces(x, faces, c, q, forces, d)
                bonded = np.isfinite(d)
                print(f"{side:8s} {chi0:.2f}  {sign:13s} {bonded.sum():5d} {np.sum(d[bonded] < 0):6d}  "
                      f"{res.wrapping_fraction:7.3f}  {np.linalg.norm(forces, axis=1).max():7.3f}  "
                      f"{res.energy_wall:.1e}  ({chi_s:.3f})")


def step_c2(u):
    """1 at u <= 0, -1 at u >= 1, the quintic C2 step between."""
    u = np.clip(u, 0.0, 1.0)
    return 1.0 - 2.0 * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def profile():
    pv, pf = particle()
    f = 0
    n = np.cross(pv[pf[f, 1]] - pv[pf[f, 0]], pv[pf[f, 2]] - pv[pf[f, 0]])
    n /= np.linalg.norm(n)
    centroid = pv[pf[f]].mean(axis=0)
    query = build_mesh_query(pv, pf, CUTOFF)
    q, c = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    models = {sign: AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=pv, faces=pf,
                                  bond_sign=sign, area="reference", reference_areas=np.array([AREA]),
                                  quadrature="vertices", wall_area=AREA, surface=query) for sign in BOND_SIGNS}
    no_faces = np.empty((0, 3), dtype=np.int64)
    heights = np.round(np.arange(0.02, -0.0301, -0.0025), 6)
    print(f"one vertex above the centroid of face {f}, bond length at the face "
          f"{np.linalg.norm(centroid - pv[pf[f, 0]]):.4f}; E / (U A), A = {AREA:.5f}")
    print("height  s        r       " + "  ".join(f"{s:>13s}" for s in BOND_SIGNS) + "   band-sign  hysteresis-in")
    for h in heights:
        x = np.ascontiguousarray((centroid + h * n)[None, :])
        row = []
        for sign, model in models.items():
            res = model.energy_forces(x, no_faces, c, q, np.zeros_like(x))
            row.append(res.energy / (U * AREA))
        s = float(query.signed_distance(x, exact=True)[0][0])
        r = float(np.min(np.linalg.norm(pv - x[0], axis=1)))
        band = adhesion_potential([r * step_c2(-s / RHO)], U, RHO, 0.5 * CUTOFF, CUTOFF)[0][0] / U
        hyst = adhesion_potential([-r if s < -0.5 * RHO else r], U, RHO, 0.5 * CUTOFF, CUTOFF)[0][0] / U
        print(f"{h:+.4f} {s:+.4f}  {r:.4f}  " + "  ".join(f"{e:13.3f}" for e in row) + f"  {band:10.3f}  {hyst:12.3f}")


def inside(runs):
    from vwsim.io.checkpoint import read_checkpoint

    pv, pf = particle()
    query = build_mesh_query(pv, pf, CUTOFF)
    print("run                                      step    inside  deepest  E_wall (A_t/N_v U sum phi)")
    for run in runs:
        arrays, attrs = read_checkpoint(Path(run) / "checkpoint.h5")
        x = np.ascontiguousarray(arrays["x"] - arrays["c"].reshape(-1)[:3])  # the particle is not rotated
        s = query.signed_distance(x, exact=True)[0]
        t = np.maximum(0.0, -s / RHO)
        wall = AREA * U * float(np.sum((np.exp(t) - 1.0) ** 2 - t * t))
        print(f"{Path(run).name[-40:]:40s} {attrs['step']:7d} {int(np.sum(s < 0)):6d}  {s.min():+.4f}  {wall:.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chi0", type=float, nargs="+", default=[0.2, 0.6])
    parser.add_argument("--profile", action="store_true", help="one vertex through a face, every reading")
    parser.add_argument("--inside", nargs="+", metavar="RUN", help="vertices inside the particle at a run's end")
    args = parser.parse_args()
    if args.inside:
        inside(args.inside)
    elif args.profile:
        profile()
    else:
        meshes(args.chi0)


if __name__ == "__main__":
    main()
