"""observables.csv: one row every ``log_every`` steps, columns of the user contract first."""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

COLUMNS = (
    "step", "time", "wrapping_fraction", "energy_bending", "energy_adhesion", "energy_area",
    "energy_volume", "energy_umbrella", "energy_kinetic", "energy_total", "area", "volume",
    "reduced_volume", "particle_x", "particle_y", "particle_z", "particle_vx", "particle_vy",
    "particle_vz", "particle_qw", "particle_qx", "particle_qy", "particle_qz", "particle_wx",
    "particle_wy", "particle_wz", "rotation_angle", "axis_azimuth", "axis_polar", "contact_vertices",
    # vwsim's own, beyond the contract
    "energy_local_area", "energy_tether", "min_angle_deg", "edge_spread", "max_local_area_change",
    "inverted_faces", "edge_flips", "max_dihedral_deg", "coverage", "engulfed", "local_area_rms",
)


class ObservablesWriter:
    """Appends rows to observables.csv; on resume, drops rows logged after the checkpoint."""

    def __init__(self, path: str | Path, resume_from_step: int | None = None):
        self.path = Path(path)
        if resume_from_step is not None and self.path.exists():
            with open(self.path, newline="") as fh:
                rows = list(csv.reader(fh))
            keep = [list(COLUMNS)] + _in_columns(rows[0], [r for r in rows[1:] if r and int(r[0]) <= resume_from_step])
            tmp = self.path.with_suffix(".csv.tmp")
            with open(tmp, "w", newline="") as fh:
                csv.writer(fh, lineterminator="\n").writerows(keep)  # as write() ends its rows
            os.replace(tmp, self.path)
            self._fh = open(self.path, "a", newline="")
        else:
            self._fh = open(self.path, "w", newline="")
            self._fh.write(",".join(COLUMNS) + "\n")
        self.last_row: dict | None = None

    def write(self, row: dict) -> None:
        self._fh.write(",".join(_fmt(row[c]) for c in COLUMNS) + "\n")
        self._fh.flush()  # visible to `tail -f` and `vwsim analyze` while the run goes on
        self.last_row = row

    def flush(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()


def _in_columns(header: list[str], rows: list[list[str]]) -> list[list[str]]:
    """Rows written under an older ``header``, rearranged into COLUMNS ("" where a column is
    new), so that a run resumed by a newer vwsim keeps one consistent table."""
    if header == list(COLUMNS):
        return rows
    where = {name: k for k, name in enumerate(header)}
    return [[r[where[c]] if c in where and where[c] < len(r) else "" for c in COLUMNS] for r in rows]


def _fmt(v) -> str:
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return repr(float(v))


def read_observables(path: str | Path) -> dict[str, np.ndarray]:
    """observables.csv as a dict of column arrays."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], [r for r in rows[1:] if r]
    # "" (a column added after a resumed run's first rows, see _in_columns) reads as NaN
    data = np.array([[v if v != "" else "nan" for v in r] for r in body], dtype=np.float64)
    data = data.reshape(len(body), len(header))
    return {h: data[:, i] for i, h in enumerate(header)}
