"""Trajectory frames: the VTU and XDMF formats carry the same data; the XDMF index is
consistent with its HDF5 file; a resume drops the frames written after the checkpoint."""
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from vwsim.io.frames import load_frame, read_frames
from vwsim.run import run_case


def _case(fmt, steps=300):
    return {"run": {"steps": steps, "dt": 0.002, "log_every": 50, "frame_every": 100, "checkpoint_every": 100,
                    "trajectory": fmt},
            "vesicle": {"vertices": 162}, "particle": {"shape": "sphere", "vertices": 162, "gap": 0.005},
            "adhesion": {"u_mod": 6.0, "rho": 0.05}}


def test_vtu_and_xdmf_frames_hold_the_same_data(tmp_path):
    run_case(_case("vtu"), tmp_path / "vtu")
    run_case(_case("xdmf"), tmp_path / "xdmf")
    assert not (tmp_path / "xdmf" / "trajectory.pvd").exists() and not (tmp_path / "xdmf" / "frames").exists()
    a, b = read_frames(tmp_path / "vtu"), read_frames(tmp_path / "xdmf")
    assert [(t, p) for t, p, _ in a] == [(t, p) for t, p, _ in b]
    assert [t for t, p, _ in a if p == 0] == pytest.approx([0.0, 0.2, 0.4, 0.6])
    for (_, part, fa), (_, _, fb) in zip(a, b):
        ma, mb = load_frame(fa), load_frame(fb)
        assert np.array_equal(ma.points, mb.points)
        assert np.array_equal(ma.cells_dict["triangle"], mb.cells_dict["triangle"])
        assert set(ma.point_data) == set(mb.point_data) == ({"mean_curvature", "adhesion_distance", "force"}
                                                            if part == 0 else set())
        for k in ma.point_data:
            assert np.array_equal(np.asarray(ma.point_data[k], np.float32), mb.point_data[k], equal_nan=True)


def test_the_xdmf_index_points_at_datasets_of_the_stated_shape(tmp_path):
    run_case(_case("xdmf", steps=200), tmp_path / "x")
    root = ET.parse(tmp_path / "x" / "trajectory.xdmf").getroot()
    items = list(root.iter("DataItem"))
    assert items
    with h5py.File(tmp_path / "x" / "trajectory.h5") as h5:
        for item in items:
            file, path = item.text.strip().split(":", 1)
            assert file == "trajectory.h5"
            dims = tuple(int(d) for d in item.get("Dimensions").split())
            assert h5[path].shape == dims, path
    times = [float(t.get("Value")) for t in root.iter("Time")]
    assert times == pytest.approx([0.0, 0.2, 0.4])


def test_an_xdmf_resume_drops_later_frames_and_continues_the_series(tmp_path):
    whole = tmp_path / "whole"
    run_case(_case("xdmf", steps=300), whole)
    part = tmp_path / "part"
    run_case(_case("xdmf", steps=300), part, steps=200)
    with h5py.File(part / "trajectory.h5", "a") as h5:  # a frame written after the checkpoint, then a kill
        h5.copy(h5["000000200"], "000000250")
    run_case(_case("xdmf", steps=300), part, resume=True)
    assert [t for t, p, _ in read_frames(part)] == [t for t, p, _ in read_frames(whole)]
    with h5py.File(part / "trajectory.h5") as h5:
        assert sorted(h5) == ["000000000", "000000100", "000000200", "000000300"]
    last_a, last_b = read_frames(whole)[-2][2], read_frames(part)[-2][2]
    assert np.array_equal(load_frame(last_a).points, load_frame(last_b).points)


def test_snapshots_read_xdmf_frames(tmp_path):
    from vwsim.analysis.plots import plot_snapshots
    from vwsim.analysis.tables import read_run

    run_case(_case("xdmf", steps=200), tmp_path / "x")
    out = plot_snapshots(read_run(tmp_path / "x"), "sim", tmp_path / "snap.png", times=[0.4])
    assert out is not None and out.stat().st_size > 10_000


def test_vtu_frames_are_zlib_blocks_at_the_frame_level_and_meshio_is_left_as_it_was(tmp_path):
    import base64
    import zlib

    import meshio.vtu._vtu as meshio_vtu

    from vwsim.io import frames

    rng = np.random.default_rng(0)
    V = rng.normal(size=(500, 3))
    F = rng.integers(0, 500, size=(900, 3))
    H = rng.normal(size=500)
    frames.FrameWriter(tmp_path).write(0, 0.0, V, F, {"mean_curvature": H}, V[:4], F[:2] % 4)
    assert meshio_vtu.zlib is zlib  # the writer's level applies to the frame only
    path = tmp_path / "frames" / "vesicle_000000000.vtu"
    root = ET.parse(path).getroot()
    assert root.get("compressor") == "vtkZLibDataCompressor"
    points = next(d for d in root.iter("DataArray") if d.get("Name") == "Points").text.strip()
    # base64 of the header (UInt32: number of blocks, block size, last block size, each
    # compressed size), then base64 of the compressed 32 kB blocks
    n_blocks = -(-V.nbytes // 32768)
    header_chars = 4 * -(-4 * (3 + n_blocks) // 3)
    header = np.frombuffer(base64.b64decode(points[:header_chars]), dtype=np.uint32)
    blocks = base64.b64decode(points[header_chars:])
    first = blocks[:int(header[3])]
    assert first == zlib.compress(V.tobytes()[:32768], frames.FRAME_ZLIB_LEVEL)
    assert first != zlib.compress(V.tobytes()[:32768])  # not meshio's default level
    mesh = load_frame(path)
    assert np.array_equal(mesh.points, V) and np.array_equal(mesh.cells[0].data, F)
