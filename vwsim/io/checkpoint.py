"""Checkpoints: the complete simulation state in one HDF5 file, written atomically.

The file is written to a temporary name in the same folder, flushed and fsync'ed, then
renamed over the previous checkpoint (rename is atomic on POSIX), and the folder is
fsync'ed: a run killed at any instant, ``kill -9`` included, leaves either the old or the
new checkpoint, never a half-written one.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import h5py
import numpy as np

from vwsim.errors import CheckpointError

FORMAT_VERSION = 1


def write_checkpoint(path: str | Path, arrays: dict[str, np.ndarray], attrs: dict) -> None:
    """Atomically write ``arrays`` (datasets) and ``attrs`` (JSON-able scalars/strings) to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format_version"] = FORMAT_VERSION
            for k, v in attrs.items():
                h5.attrs[k] = json.dumps(v)
            for k, v in arrays.items():
                h5.create_dataset(k, data=np.ascontiguousarray(v))
            h5.flush()
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_checkpoint(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Read a checkpoint written by :func:`write_checkpoint`; CheckpointError if unreadable."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as h5:
            version = int(h5.attrs.get("format_version", -1))
            if version != FORMAT_VERSION:
                raise CheckpointError(f"{path}: unsupported checkpoint format {version}")
            attrs = {k: json.loads(v) for k, v in h5.attrs.items() if k != "format_version"}
            arrays = {k: np.array(h5[k]) for k in h5.keys()}
    except (OSError, KeyError, ValueError) as exc:
        raise CheckpointError(f"{path}: unreadable checkpoint ({exc})") from None
    return arrays, attrs
