"""The two vertex_to_vertex inside tests on Figure 4's starting meshes (docs/adhesion.md).

For each pre-wrapped window mesh (configs/paper/fig4/meshes) and the 642-vertex R = 0.3 sphere
particle, prints the bonds, how many are judged inside, chi and the largest vertex force with
adhesion.bond_sign = "one_ring" and "vertex_normal", and chi by vertex_to_surface.

    .venv/bin/python scripts/bond_sign.py [--chi0 0.2 0.6]
"""
import argparse
from pathlib import Path

import numpy as np
import trimesh

from vwsim.physics.adhesion import AdhesionModel

ROOT = Path(__file__).resolve().parents[1]
CENTRES = {"outside": (0.0, 0.0, 1.3), "inside": (0.0, 0.0, 0.695)}
U = 2.0 * 0.01 / 0.3**2       # u_mod kappa_b / R_eff^2 at u = 2
RHO, CUTOFF = 0.01, 0.11331637387037763   # configs/paper/fig4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chi0", type=float, nargs="+", default=[0.2, 0.6])
    args = parser.parse_args()
    particle = trimesh.creation.icosphere(3, 0.3)
    pv, pf = np.asarray(particle.vertices, float), np.asarray(particle.faces, np.int64)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    print("side     chi0  sign           bonds inside  chi      max|f|   (vertex_to_surface chi)")
    for side, centre in CENTRES.items():
        for chi0 in args.chi0:
            mesh = trimesh.load(ROOT / f"configs/paper/fig4/meshes/{side}_chi{chi0:.2f}.ply", process=False)
            x = np.ascontiguousarray(mesh.vertices, dtype=float)
            faces = np.asarray(mesh.faces, np.int64)
            c = np.asarray(centre)
            surface = AdhesionModel("vertex_to_surface", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=pv, faces=pf)
            chi_s = surface.energy_forces(x, faces, c, q, np.zeros_like(x)).wrapping_fraction
            for sign in ("one_ring", "vertex_normal"):
                model = AdhesionModel("vertex_to_vertex", U=U, rho=RHO, cutoff=CUTOFF, body_vertices=pv, faces=pf,
                                      bond_sign=sign)
                forces, d = np.zeros_like(x), np.empty(len(x))
                res = model.energy_forces(x, faces, c, q, forces, d)
                bonded = np.isfinite(d)
                print(f"{side:8s} {chi0:.2f}  {sign:13s} {bonded.sum():5d} {np.sum(d[bonded] < 0):6d}  "
                      f"{res.wrapping_fraction:7.3f}  {np.linalg.norm(forces, axis=1).max():7.3f}  ({chi_s:.3f})")


if __name__ == "__main__":
    main()
