"""Print the measured numbers of every built-in mesh (the tables in docs/meshes.md).

    .venv/bin/python scripts/mesh_table.py            # particles at 252/702/2802, vesicles
    .venv/bin/python scripts/mesh_table.py --quick    # 702 only, vesicles at 642/2562

Columns: vertices, faces, mesh volume and area (particles: after the secant offset) against
the smooth solid's (where a closed form exists), smallest triangle angle, edge-length spread std/mean, build time.
"""
import math
import sys
import time

import numpy as np

from vwsim.geometry.checks import signed_volume
from vwsim.geometry.particle import PARTICLE_SHAPES, build_particle, reference_area, reference_volume
from vwsim.geometry.vesicle import build_vesicle, reduced_volume, surface_area


def quality(V, F):
    """(smallest angle in degrees, std/mean of the edge lengths)."""
    e = np.stack([V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 1]], V[F[:, 0]] - V[F[:, 2]]], axis=1)
    L = np.linalg.norm(e, axis=2)
    cos = max(float(np.max(np.einsum("ij,ij->i", -e[:, k - 1], e[:, k]) / (L[:, k - 1] * L[:, k])))
              for k in range(3))
    return math.degrees(math.acos(min(cos, 1.0))), float(L.std() / L.mean())


def main(quick: bool) -> None:
    counts = (702,) if quick else (252, 702, 2802)
    print("| shape | vertices | faces | volume | smooth volume | rel. | area | smooth area | rel. "
          "| min angle | edge spread | build s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for shape in PARTICLE_SHAPES:
        for n in counts:
            t = time.perf_counter()
            V, F = build_particle(shape, n)
            dt = time.perf_counter() - t
            vol, ref = signed_volume(V, F), reference_volume(shape)
            area, ref_area = surface_area(V, F), reference_area(shape)
            angle, spread = quality(V, F)
            area_cols = (f"{ref_area:.5f} | {area / ref_area - 1:+.2%}" if ref_area else "- | -")
            print(f"| {shape} | {len(V)} | {len(F)} | {vol:.5f} | {ref:.5f} | {vol / ref - 1:+.2%} | {area:.5f} | "
                  f"{area_cols} | {angle:.1f} | {spread:.3f} | {dt:.2f} |")
    print()
    print("| vesicle | vertices | area / target - 1 | reduced volume | min angle | edge spread | build s |")
    print("|---|---|---|---|---|---|---|")
    for shape in ("sphere", "prolate", "oblate", "biconcave"):
        for n in ((642, 2562) if quick else (642, 2562, 10242, 40962)):
            t = time.perf_counter()
            V, F = build_vesicle(shape, n, 4 * math.pi)
            dt = time.perf_counter() - t
            angle, spread = quality(V, F)
            print(f"| {shape} | {n} | {surface_area(V, F) / (4 * math.pi) - 1:.1e} | {reduced_volume(V, F):.4f} | "
                  f"{angle:.1f} | {spread:.3f} | {dt:.2f} |")


if __name__ == "__main__":
    main("--quick" in sys.argv[1:])
