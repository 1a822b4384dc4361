"""On-disk cache of built arrays, and atomic file writes: the leaf helpers the layers share.

Built meshes, relaxed vesicles and particle queries are cached by a hash of everything they
depend on (the payload, the vwsim version and ``code_digest``, a digest of the mesh-building
code), so a sweep of a hundred jobs builds and relaxes each distinct vesicle once. The cache
lives in ``$VWSIM_CACHE`` (default ``~/.cache/vwsim``); a corrupt entry is rebuilt.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np


def cache_dir() -> Path:
    return Path(os.environ.get("VWSIM_CACHE", Path.home() / ".cache" / "vwsim"))


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """A digest of the source of the code that builds, relaxes and queries meshes (vwsim's
    geometry, physics and dynamics packages and the case assembly). Part of every cache key:
    the version number alone once served a particle mesh built by an older builder (another
    volume, 2% off) to a newer one, so a run's result depended on what the cache had seen."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for sub in ("geometry", "physics", "dynamics"):
        for path in sorted((root / sub).glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    h.update((root / "assemble.py").read_bytes())
    return h.hexdigest()[:16]


def cache_key(payload: dict) -> str:
    text = json.dumps({**payload, "code": code_digest()}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cached_arrays(kind: str, payload: dict, build: Callable[[], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Return the arrays ``build()`` makes, from the cache if present, else built and stored atomically."""
    path = cache_dir() / f"{kind}-{cache_key(payload)}.npz"
    if path.is_file():
        try:
            with np.load(path) as data:
                return {k: data[k].copy() for k in data.files}
        except Exception:  # a truncated or foreign file: rebuild it
            pass
    arrays = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only cache only costs time
    return arrays


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: a reader (or a kill)
    sees the old file or the new one, never half of one."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
