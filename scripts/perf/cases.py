"""The benchmark case (a spherical vesicle and the superellipsoid cube) and copies of its Simulation."""
from __future__ import annotations

from perf import CUBE_RP


def bench_case_dict(nv: int, np_: int, scheme: str = "vertex_to_surface", **run) -> dict:
    return {"run": {"name": f"bench-{nv}-{np_}", "steps": 100000, **run},
            "vesicle": {"shape": "sphere", "vertices": nv},
            "particle": {"shape": "cube", "vertices": np_, "R_p": CUBE_RP, "orientation": "face", "gap": 0.0},
            "adhesion": {"scheme": scheme}}


def bench_case(nv, np_, scheme="vertex_to_surface", **run):
    from vwsim.config import case_from_dict

    return case_from_dict(bench_case_dict(nv, np_, scheme, **run))


def clone_simulation(sim, case):
    """A Simulation of ``case`` (e.g. the other adhesion scheme) in the state of ``sim``."""
    from vwsim.dynamics.simulation import Simulation

    return Simulation(case, sim.x, sim.topology.faces, sim.particle_body, sim.particle_faces, sim.inertia, sim.mp,
                      sim.c[0], sim.q, v=sim.v, vc=sim.vc[0], Lb=sim.Lb, q_initial=sim.q_initial,
                      step=sim.step_count, tether_bounds=(sim.tether_min, sim.tether_max), cutoff=sim.cutoff,
                      reference_areas=sim.reference_areas, volume_target=sim.volume_target)
