"""Trajectory frames: one VTU file per frame and mesh, indexed by a ParaView .pvd collection.

ParaView opens ``trajectory.pvd`` as an animated time series with moving geometry; each
vesicle frame carries per-vertex mean curvature, adhesion distance and force, the
particle frame its own positions. The .pvd index is rewritten atomically after every
frame, so it always lists exactly the frames on disk.
"""
from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np


class FrameWriter:
    def __init__(self, outdir: str | Path, resume_from_step: int | None = None):
        self.outdir = Path(outdir)
        self.frame_dir = self.outdir / "frames"
        self.frame_dir.mkdir(parents=True, exist_ok=True)
        self.index = self.outdir / "trajectory.pvd"
        self.entries: list[tuple[float, int, str]] = []  # (time, part, file)
        if resume_from_step is not None and self.index.exists():
            self.entries = [e for e in _read_pvd(self.index) if _step_of(e[2]) <= resume_from_step]

    def write(self, step: int, time: float, vesicle_V, vesicle_F, vesicle_data: dict,
              particle_V, particle_F) -> None:
        for part, name, V, F, data in ((0, "vesicle", vesicle_V, vesicle_F, vesicle_data),
                                       (1, "particle", particle_V, particle_F, {})):
            fname = f"{name}_{step:09d}.vtu"
            # positions exact (float64); connectivity as int32 and the per-vertex data, which
            # only colour the frames, as float32: a third less zlib work per frame (66 -> 46 ms
            # at 10,242 vertices), the output share of a run's step. The checkpoint holds the
            # exact state.
            mesh = meshio.Mesh(np.asarray(V, dtype=np.float64), [("triangle", np.asarray(F, dtype=np.int32))],
                               point_data={k: np.asarray(v, dtype=np.float32) for k, v in data.items()})
            meshio.write(self.frame_dir / fname, mesh, binary=True)
            self.entries = [e for e in self.entries if not (e[1] == part and e[2] == f"frames/{fname}")]
            self.entries.append((time, part, f"frames/{fname}"))
        self._write_index()

    def _write_index(self) -> None:
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
        for t, part, f in sorted(self.entries, key=lambda e: (e[0], e[1])):
            lines.append(f'    <DataSet timestep="{t:.10g}" group="" part="{part}" file={quoteattr(f)}/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        tmp = self.index.with_suffix(".pvd.tmp")
        tmp.write_text("\n".join(lines))
        os.replace(tmp, self.index)


def _step_of(fname: str) -> int:
    return int(Path(fname).stem.rsplit("_", 1)[1])


def _read_pvd(path: Path) -> list[tuple[float, int, str]]:
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), int(d.get("part", 0)), d.get("file")) for d in root.iter("DataSet")]


def read_frames(outdir: str | Path) -> list[tuple[float, int, Path]]:
    """The (time, part, path) entries of a run's trajectory.pvd (part 0 vesicle, 1 particle)."""
    outdir = Path(outdir)
    return [(t, p, outdir / f) for t, p, f in _read_pvd(outdir / "trajectory.pvd")]
