"""Trajectory frames, in one of two formats (``run.trajectory``):

- ``"vtu"`` (default): one VTU file per frame and mesh under ``frames/``, indexed by the
  ParaView collection ``trajectory.pvd``;
- ``"xdmf"``: every frame in one HDF5 file, ``trajectory.h5`` (group ``/<step>`` with
  ``vesicle/`` and ``particle/`` points, faces and fields, and the frame's time), indexed by
  ``trajectory.xdmf``, a temporal collection that ParaView opens as one series.

Either way ParaView shows an animated series with moving geometry and a topology of its
own per frame (edge flips change the vesicle's faces). Vesicle fields, per vertex:
``mean_curvature`` (H, 1/length, the bending kernel's), ``adhesion_distance`` (signed
distance to the particle surface, length; blank beyond the cutoff) and ``force`` (the
total force on the vertex, energy/length, as integrated: divided by s_i under
membrane.drag = "per_area"). The index is rewritten atomically after every frame, so it
always lists exactly the frames that are complete.
"""
from __future__ import annotations

import contextlib
import zlib
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import meshio.vtu._vtu as _meshio_vtu
import numpy as np

from vwsim.cache import write_text_atomic

FRAME_ZLIB_LEVEL = 1
"""zlib level of the VTU frames' binary blocks (meshio uses zlib's default, 6)."""


class _ZlibAtLevel:
    """What meshio's VTU writer calls of the zlib module (``compress``), at FRAME_ZLIB_LEVEL."""

    @staticmethod
    def compress(data):
        return zlib.compress(data, FRAME_ZLIB_LEVEL)


@contextlib.contextmanager
def _fast_zlib():
    """Let meshio's VTU writer compress at FRAME_ZLIB_LEVEL while a frame is written.

    meshio offers no level, and the compression is most of a frame's cost: level 1 writes a
    10,242-vertex frame 2.5x faster than level 6, to the same size within 1 % (positions
    barely compress at any level; docs/performance_notes.md). The files are ordinary
    zlib-compressed VTU. Where meshio's writer does not look zlib up as a module global
    (another meshio version), frames are written at its default level."""
    if getattr(_meshio_vtu, "zlib", None) is not zlib:
        yield
        return
    _meshio_vtu.zlib = _ZlibAtLevel
    try:
        yield
    finally:
        _meshio_vtu.zlib = zlib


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
            with _fast_zlib():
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
        write_text_atomic(self.index, "\n".join(lines))


class XdmfFrameWriter:
    """The ``"xdmf"`` format (module docstring); the same ``write`` as FrameWriter."""

    def __init__(self, outdir: str | Path, resume_from_step: int | None = None):
        import h5py

        self.outdir = Path(outdir)
        self.data = self.outdir / "trajectory.h5"
        self.index = self.outdir / "trajectory.xdmf"
        self.frames: dict[int, dict] = {}  # step -> {"time", part name -> (n_points, n_faces, fields)}
        mode = "a" if resume_from_step is not None and self.data.exists() else "w"
        with h5py.File(self.data, mode) as h5:
            for name in list(h5):
                step = int(name)
                if resume_from_step is not None and step > resume_from_step:
                    del h5[name]
                else:
                    self.frames[step] = _describe_group(h5[name])
        self._write_index()

    def write(self, step: int, time: float, vesicle_V, vesicle_F, vesicle_data: dict,
              particle_V, particle_F) -> None:
        import h5py

        name = f"{step:09d}"
        with h5py.File(self.data, "a") as h5:
            if name in h5:
                del h5[name]
            g = h5.create_group(name)
            g.attrs["time"] = float(time)
            for part, V, F, data in (("vesicle", vesicle_V, vesicle_F, vesicle_data),
                                     ("particle", particle_V, particle_F, {})):
                sub = g.create_group(part)
                sub.create_dataset("points", data=np.asarray(V, dtype=np.float64))
                sub.create_dataset("faces", data=np.asarray(F, dtype=np.int32))
                for key, value in data.items():
                    sub.create_dataset(f"fields/{key}", data=np.asarray(value, dtype=np.float32))
            self.frames[step] = _describe_group(g)
        self._write_index()

    def _write_index(self) -> None:
        h5name = self.data.name
        out = ['<?xml version="1.0"?>', '<Xdmf Version="3.0">', "  <Domain>",
               '    <Grid Name="trajectory" GridType="Collection" CollectionType="Temporal">']
        for step in sorted(self.frames):
            frame = self.frames[step]
            out.append(f'      <Grid Name="{step:09d}" GridType="Collection" CollectionType="Spatial">')
            out.append(f'        <Time Value="{frame["time"]!r}"/>')
            for part in ("vesicle", "particle"):
                n_points, n_faces, fields = frame[part]
                path = f"{h5name}:/{step:09d}/{part}"
                out += [f'        <Grid Name="{part}" GridType="Uniform">',
                        f'          <Topology TopologyType="Triangle" NumberOfElements="{n_faces}">',
                        f'            <DataItem Dimensions="{n_faces} 3" NumberType="Int" Precision="4" '
                        f'Format="HDF">{path}/faces</DataItem>',
                        "          </Topology>", '          <Geometry GeometryType="XYZ">',
                        f'            <DataItem Dimensions="{n_points} 3" NumberType="Float" Precision="8" '
                        f'Format="HDF">{path}/points</DataItem>', "          </Geometry>"]
                for key, width in fields:
                    kind, dims = ("Vector", f"{n_points} 3") if width == 3 else ("Scalar", f"{n_points}")
                    out += [f'          <Attribute Name="{key}" AttributeType="{kind}" Center="Node">',
                            f'            <DataItem Dimensions="{dims}" NumberType="Float" Precision="4" '
                            f'Format="HDF">{path}/fields/{key}</DataItem>', "          </Attribute>"]
                out.append("        </Grid>")
            out.append("      </Grid>")
        out += ["    </Grid>", "  </Domain>", "</Xdmf>", ""]
        write_text_atomic(self.index, "\n".join(out))


def _describe_group(g) -> dict:
    out = {"time": float(g.attrs["time"])}
    for part in ("vesicle", "particle"):
        sub = g[part]
        fields = [(k, 1 if sub["fields"][k].ndim == 1 else sub["fields"][k].shape[1])
                  for k in sub["fields"]] if "fields" in sub else []
        out[part] = (sub["points"].shape[0], sub["faces"].shape[0], fields)
    return out


def frame_writer(fmt: str, outdir: str | Path, resume_from_step: int | None = None):
    """The writer of ``run.trajectory``: FrameWriter ("vtu") or XdmfFrameWriter ("xdmf")."""
    return (XdmfFrameWriter if fmt == "xdmf" else FrameWriter)(outdir, resume_from_step)


def _step_of(fname: str) -> int:
    return int(Path(fname).stem.rsplit("_", 1)[1])


def _read_pvd(path: Path) -> list[tuple[float, int, str]]:
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), int(d.get("part", 0)), d.get("file")) for d in root.iter("DataSet")]


def read_frames(outdir: str | Path) -> list[tuple[float, int, Path | str]]:
    """The (time, part, frame) entries of a run's trajectory (part 0 vesicle, 1 particle): VTU
    paths from trajectory.pvd, or ``"<trajectory.h5>:/<step>/<part>"`` references from
    trajectory.xdmf; ``load_frame`` reads either."""
    outdir = Path(outdir)
    if (outdir / "trajectory.xdmf").is_file() and not (outdir / "trajectory.pvd").is_file():
        return _read_xdmf(outdir / "trajectory.xdmf")
    return [(t, p, outdir / f) for t, p, f in _read_pvd(outdir / "trajectory.pvd")]


def _read_xdmf(path: Path) -> list[tuple[float, int, str]]:
    """The frames trajectory.xdmf lists, read from the index itself (its HDF references)."""
    import xml.etree.ElementTree as ET

    out = []
    for frame in ET.parse(path).getroot().iter("Grid"):
        if frame.get("CollectionType") != "Spatial":
            continue
        t = float(frame.find("Time").get("Value"))
        for grid in frame.findall("Grid"):
            ref = grid.find("Geometry/DataItem").text.strip()  # <file>:/<step>/<part>/points
            part = 0 if grid.get("Name") == "vesicle" else 1
            out.append((t, part, str(path.parent / ref.rsplit("/", 1)[0])))
    return out


def load_frame(frame) -> meshio.Mesh:
    """One frame of ``read_frames`` as a meshio.Mesh (points, triangles, point data)."""
    text = str(frame)
    if ".h5:/" not in text:
        return meshio.read(frame)
    import h5py

    file, group = text.split(":/", 1)
    with h5py.File(file, "r") as h5:
        g = h5[group]
        data = {k: g["fields"][k][()] for k in g["fields"]} if "fields" in g else {}
        return meshio.Mesh(g["points"][()], [("triangle", g["faces"][()])], point_data=data)
