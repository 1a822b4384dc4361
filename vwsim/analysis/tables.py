"""``vwsim analyze``: one row per run (or sweep job), filters, sorting and the wrapping-phase table.

A *run folder* is what ``vwsim run`` leaves behind (case.toml, observables.csv,
summary.json, trajectory); a *sweep folder* holds ``manifest.csv`` and one run folder
per job. Runs that are still going, were interrupted, became unstable or failed are read
as far as their files go and listed with their status; nothing here raises on a
half-written file.

Rows are plain dicts whose keys carry their unit (``t_chi50 [s]``), so every output
format, and the Python API, is self-describing. See docs/analyze.md for the columns.
"""
from __future__ import annotations

import csv
import difflib
import io
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from vwsim.config import UnitsConfig, VesicleConfig, read_toml
from vwsim.errors import ConfigError

# Final states (last logged row of a run). Where the run logs the geometric coverage, full
# means engulfed (vwsim.geometry.coverage: the neck has closed); runs from before it use chi.
UNWRAPPED_BELOW = 0.1   # chi < 0.1: unwrapped
FULL_AT = 0.9           # without an engulfed column: chi >= 0.9 is full; anything between: partial
STATES = ("unwrapped", "partial", "full", "suspect")
# suspect: chi above (1 + rho / R_eff)^2, the area of a shell one Morse range outside the
# particle (R_eff = sqrt(A_p / 4 pi)): more membrane in the well than can lie around the
# particle, e.g. vertices crowding onto it (docs/analyze.md)
# Wrapping fractions whose first crossing time is reported (t_chi50, t_chi90).
CHI_MARKS = (0.5, 0.9)
# The bending modulus of Table 1 in simulation units: [units].energy_kBT is its value in
# kBT, so one simulation energy unit is energy_kBT / KAPPA_B_REF kBT (2000 kBT by default).
KAPPA_B_REF = 0.01
UNIT_SYSTEMS = ("sim", "physical")
FORMATS = ("table", "csv", "json", "markdown")

# Case keys never counted as "varied": they name the run or only change output cadence.
IGNORED_KEYS = frozenset({"run.name", "run.threads", "run.log_every", "run.frame_every",
                          "run.checkpoint_every"})
# Columns shown in csv/json but not in the terminal or markdown table.
MACHINE_ONLY = ("path",)

# Unit labels of each dimension, per unit system.
UNIT_LABELS = {
    "sim": {"time": "tau", "length": "l0", "energy": "sim"},
    "physical": {"time": "s", "length": "um", "energy": "kBT"},
}


def column(name: str, dim: str | None, units: str) -> str:
    """The column header for ``name``: ``t_chi50 [s]``; angles get ``[rad]``, pure numbers nothing."""
    if dim is None:
        return name
    if dim == "angle":
        return f"{name} [rad]"
    return f"{name} [{UNIT_LABELS[units][dim]}]"


def chi_limit(rho: float | None, particle_area: float | None) -> float:
    """The largest credible chi, (1 + rho / R_eff)^2; 1 where rho or the particle's area is unknown."""
    if not rho or not particle_area:
        return 1.0
    return (1.0 + rho / math.sqrt(particle_area / (4 * math.pi))) ** 2


def state_of(chi: float | None, engulfed: float | None = None, limit: float = math.inf) -> str | None:
    """suspect (chi > limit), unwrapped (chi < UNWRAPPED_BELOW), full (engulfed, or without an
    engulfed value chi >= FULL_AT) or partial; None without a chi."""
    if chi is None:
        return None
    if chi > limit:
        return "suspect"
    if chi < UNWRAPPED_BELOW:
        return "unwrapped"
    if engulfed is not None:
        return "full" if engulfed >= 1 else "partial"
    return "full" if chi >= FULL_AT else "partial"


def crossing_time(t: np.ndarray, chi: np.ndarray, level: float) -> float | None:
    """First time chi reaches ``level``, linearly interpolated between log rows; None if never."""
    hits = np.flatnonzero(chi >= level)
    if hits.size == 0:
        return None
    i = int(hits[0])
    if i == 0 or not np.isfinite(chi[i - 1]):
        return float(t[i])
    c0, c1 = chi[i - 1], chi[i]
    return float(t[i - 1] + (level - c0) * (t[i] - t[i - 1]) / (c1 - c0))


# ---------------------------------------------------------------------------
# reading run and sweep folders


@dataclass
class RunData:
    """What one run folder holds, read tolerantly.

    ``case``: the resolved case.toml flattened to dotted keys ({} if not written yet);
    ``params``: the job's parameters from the sweep manifest ({} outside a sweep);
    ``sweep_keys``: the sweep's varied keys in grid order; ``observables``: column arrays
    (empty when none were logged); ``status``: see :func:`run_status`.
    """

    path: Path
    name: str
    status: str
    case: dict[str, Any]
    summary: dict | None
    observables: dict[str, np.ndarray]
    params: dict[str, Any] = field(default_factory=dict)
    sweep_keys: tuple[str, ...] = ()

    def get(self, key: str, default=None):
        """A case value by dotted key: case.toml first, then the sweep manifest."""
        return self.case.get(key, self.params.get(key, default))

    @property
    def final(self) -> dict[str, float]:
        """The last observables row: summary.json's ``final``, else the last logged row."""
        if self.summary and isinstance(self.summary.get("final"), dict):
            return self.summary["final"]
        if self.observables and len(self.observables.get("step", ())):
            return {k: float(v[-1]) for k, v in self.observables.items()}
        return {}

    def scale(self, dim: str | None, units: str) -> float:
        """Factor from simulation units to ``units`` for a dimension (time, length, energy)."""
        if units == "sim" or dim in (None, "angle"):
            return 1.0
        d = UnitsConfig()
        if dim == "time":
            return float(self.get("units.time_s", d.time_s))
        if dim == "length":
            return float(self.get("units.length_um", d.length_um))
        return float(self.get("units.energy_kBT", d.energy_kBT)) / KAPPA_B_REF


def _flatten(raw: dict) -> dict[str, Any]:
    """{"adhesion": {"u_mod": 4}} -> {"adhesion.u_mod": 4}; arrays become tuples (hashable)."""
    out = {}
    for section, table in raw.items():
        if not isinstance(table, dict):
            continue
        for key, value in table.items():
            out[f"{section}.{key}"] = tuple(value) if isinstance(value, list) else value
    return out


def read_observables_tolerant(path: Path) -> dict[str, np.ndarray]:
    """observables.csv as column arrays, skipping a half-written last line; {} if absent or empty."""
    try:
        with open(path, newline="") as fh:
            lines = list(csv.reader(fh))
    except OSError:
        return {}
    if not lines:
        return {}
    header, body = lines[0], []
    for row in lines[1:]:
        if len(row) != len(header):
            continue
        try:
            body.append([float(x) for x in row])
        except ValueError:
            continue
    data = np.array(body, dtype=np.float64).reshape(len(body), len(header))
    return {h: data[:, i] for i, h in enumerate(header)}


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def run_status(path: Path, summary: dict | None, manifest_status: str | None = None) -> str:
    """A run's status: summary.json's (completed | unstable | interrupted) if written; else the
    sweep manifest's (pending, running, failed, incomplete, ...); else ``running`` if it has
    logged anything and ``pending`` if not.
    """
    if summary is not None and summary.get("status"):
        return str(summary["status"])
    if manifest_status:
        return manifest_status
    return "running" if (path / "observables.csv").is_file() else "pending"


def read_run(path: Path, *, manifest_status: str | None = None, params: dict | None = None,
             sweep_keys: Sequence[str] = ()) -> RunData:
    """Read one run folder; missing or unreadable files leave their part empty."""
    try:
        case = _flatten(read_toml(path / "case.toml")) if (path / "case.toml").is_file() else {}
    except ConfigError:
        case = {}
    summary = _read_json(path / "summary.json")
    return RunData(path=path, name=path.name, status=run_status(path, summary, manifest_status), case=case,
                   summary=summary, observables=read_observables_tolerant(path / "observables.csv"),
                   params=dict(params or {}), sweep_keys=tuple(sweep_keys))


def is_run_folder(path: Path) -> bool:
    """A folder with any of the files ``vwsim run`` writes first (case.toml, observables.csv, summary.json)."""
    return any((path / f).is_file() for f in ("case.toml", "observables.csv", "summary.json"))


def _manifest_value(text: str):
    """A manifest cell: JSON (numbers, booleans, arrays) where it parses, else the string itself."""
    try:
        value = json.loads(text)
    except ValueError:
        return text
    return tuple(value) if isinstance(value, list) else value


def read_sweep(path: Path) -> list[RunData]:
    """The jobs of a sweep folder, from manifest.csv in its order.

    A folder without a manifest (a sweep from elsewhere, or a folder of runs such as
    ``runs/``) gives every subfolder with a case.toml, and the jobs of every subfolder
    with a manifest, in name order.
    """
    manifest = path / "manifest.csv"
    if not manifest.is_file():
        runs: list[RunData] = []
        for sub in sorted(p for p in path.iterdir() if p.is_dir()):
            if (sub / "manifest.csv").is_file():
                runs += read_sweep(sub)
            elif (sub / "case.toml").is_file():
                runs.append(read_run(sub))
        return runs
    with open(manifest, newline="") as fh:
        reader = csv.DictReader(fh)
        fields = reader.fieldnames or []
        keys = fields[fields.index("folder") + 1:fields.index("seed")] if {"folder", "seed"} <= set(fields) else []
        jobs = [row for row in reader if row.get("folder")]
    return [read_run(path / job["folder"], manifest_status=job.get("status") or None,
                     params={k: _manifest_value(job[k]) for k in keys if job.get(k) not in (None, "")},
                     sweep_keys=keys)
            for job in jobs]


def load_runs(paths: Iterable[str | Path]) -> list[RunData]:
    """Every run under ``paths`` (run folders and sweep folders), in the order given, each once.

    A path that is neither raises ConfigError (exit 2 on the command line).
    """
    runs: list[RunData] = []
    seen: set[Path] = set()
    for p in paths:
        p = Path(p)
        if not p.is_dir():
            raise ConfigError(str(p), "not a vwsim run or sweep folder (no such folder)")
        if (p / "manifest.csv").is_file():
            found = read_sweep(p)
        elif is_run_folder(p):
            found = [read_run(p)]
        else:
            found = read_sweep(p)
            if not found:
                raise ConfigError(str(p), "not a vwsim run or sweep folder (expected case.toml, summary.json "
                                          "or observables.csv, or a sweep's manifest.csv or job folders)")
        for run in found:
            key = run.path.resolve()
            if key not in seen:
                seen.add(key)
                runs.append(run)
    return runs


def varied_keys(runs: Sequence[RunData]) -> list[str]:
    """The dotted case keys whose values differ between runs: sweep grid order first, then case order.

    ``run.seed`` counts only when some run has thermal noise (kT > 0): sweeps give every job
    its own seed, which does not matter to a deterministic run.
    """
    order: dict[str, None] = {}
    for run in runs:
        order.update(dict.fromkeys(run.sweep_keys))
    for run in runs:
        order.update(dict.fromkeys(run.case))
        order.update(dict.fromkeys(run.params))
    noisy = any(float(run.get("thermal.kT", 0.0) or 0.0) > 0 for run in runs)
    keys = []
    for key in order:
        if key in IGNORED_KEYS or (key == "run.seed" and not noisy):
            continue
        values = {run.get(key) for run in runs if run.case or key in run.params}
        if len(values) > 1:
            keys.append(key)
    return keys


# ---------------------------------------------------------------------------
# rows


def _finite(v) -> float | None:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _param_value(v):
    """A case value for a table cell: arrays as lists (JSON-friendly), the rest unchanged."""
    return list(v) if isinstance(v, tuple) else v


def run_row(run: RunData, keys: Sequence[str], units: str = "sim") -> dict[str, Any]:
    """One table row for ``run``: its values of ``keys`` and the wrapping metrics in ``units``."""
    if units not in UNIT_SYSTEMS:
        raise ConfigError("--units", f"expected one of {', '.join(UNIT_SYSTEMS)}, got '{units}'")
    final, obs = run.final, run.observables
    t_s, e_s = run.scale("time", units), run.scale("energy", units)

    def fin(name, factor=1.0):
        v = _finite(final.get(name))
        return None if v is None else v * factor

    chi_final = fin("wrapping_fraction")
    chi = obs.get("wrapping_fraction", np.empty(0))
    time = obs.get("time", np.empty(0))
    finite_chi = chi[np.isfinite(chi)]
    chi_max = float(finite_chi.max()) if finite_chi.size else chi_final
    kappa_b = _finite(run.get("vesicle.kappa_b", VesicleConfig().kappa_b))
    e_bend = fin("energy_bending")
    steps = run.summary.get("steps") if run.summary else None
    if steps is None and final.get("step") is not None:
        steps = int(final["step"])

    row: dict[str, Any] = {"run": run.name}
    row.update({k: _param_value(run.get(k)) for k in keys})
    row["status"] = run.status
    row["steps"] = steps
    row[column("t_end", "time", units)] = fin("time", t_s)
    row["chi_final"] = chi_final
    row["chi_max"] = chi_max
    for level in CHI_MARKS:
        t = crossing_time(time, chi, level)
        row[column(f"t_chi{round(level * 100)}", "time", units)] = None if t is None else t * t_s
    row["coverage"] = fin("coverage")
    row["engulfed"] = fin("engulfed")
    limit = chi_limit(_finite(run.get("adhesion.rho", None)),
                      _finite(run.summary.get("particle_area")) if run.summary else None)
    row["state"] = state_of(chi_final, row["engulfed"], limit)
    for name in ("rotation_angle", "axis_azimuth", "axis_polar"):
        row[column(name, "angle", units)] = fin(name)
    row["E_bend_norm"] = e_bend / (8 * math.pi * kappa_b) if e_bend is not None and kappa_b else None
    row[column("E_bend", "energy", units)] = fin("energy_bending", e_s)
    row[column("E_total", "energy", units)] = fin("energy_total", e_s)
    row["reduced_volume"] = fin("reduced_volume")
    row["steps/s"] = _finite(run.summary.get("steps_per_second")) if run.summary else None
    row["path"] = str(run.path)
    return row


def summarize(runs: Sequence[RunData], units: str = "sim", params: Sequence[str] = ()) -> list[dict]:
    """Rows for already-loaded runs: the varied keys plus those of ``params`` (dotted case keys) that exist."""
    keys = varied_keys(runs)
    keys += [k for k in params if k not in keys and any(k in r.case or k in r.params for r in runs)]
    return [run_row(run, keys, units) for run in runs]


def summarize_runs(paths: Iterable[str | Path], units: str = "sim", params: Sequence[str] = ()) -> list[dict]:
    """One row per run under ``paths`` (run or sweep folders); see docs/analyze.md for the columns.

    ``units``: "sim" (the paper's simulation units) or "physical" (the case's [units]
    mapping); ``params``: dotted case keys to show even if they do not vary.
    """
    return summarize(load_runs(paths), units, params)


# ---------------------------------------------------------------------------
# selecting and ordering rows


_WHERE = re.compile(r"^\s*([^<>=!]+?)\s*(>=|<=|!=|==|=|>|<)\s*(.*?)\s*$")


def referenced_params(exprs: Sequence[str], *keys: str | None) -> list[str]:
    """The dotted case keys that ``--where`` expressions and other options name (to add as columns)."""
    named = [m.group(1) for m in map(_WHERE.match, exprs) if m] + [k for k in keys if k]
    return list(dict.fromkeys(k for k in named if "." in k))


def parse_times(text: str | None) -> list[float] | None:
    """``"0,5,10"`` -> [0.0, 5.0, 10.0]; None for None or blank."""
    if not text or not text.strip():
        return None
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError("--snapshot-times", f"expected comma-separated numbers, got '{text}'") from None


def resolve_key(rows: Sequence[dict], key: str, option: str = "--sort") -> str:
    """The column ``key`` names: exactly, or by its name without the unit (``t_chi50``)."""
    columns = list(rows[0]) if rows else []
    if key in columns:
        return key
    for c in columns:
        if c.split(" [")[0] == key:
            return c
    names = [c.split(" [")[0] for c in columns]
    close = difflib.get_close_matches(key, names, n=1)
    hint = f"did you mean '{close[0]}'? " if close else ""
    raise ConfigError(option, f"unknown column '{key}'; {hint}columns: {', '.join(names) or '(no runs)'}")


def _as_number(v) -> float | None:
    """``v`` as a float if it is (or reads as) a number; booleans and text are not."""
    if isinstance(v, bool):
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _matches(value, op: str, text: str) -> bool:
    if value is None:
        return op == "!="
    a, b = _as_number(value), _as_number(text)
    if a is None or b is None:
        a, b = cell_text(value), text
    return {"=": a == b, "==": a == b, "!=": a != b, "<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b}[op]


def filter_rows(rows: list[dict], exprs: Sequence[str]) -> list[dict]:
    """Rows satisfying every ``key<op>value`` (ops = == != < <= > >=); numbers compare as numbers.

    ``adhesion.u_mod>=6``, ``state=full``, ``status!=completed``. A row without a value
    fails every test but ``!=``.
    """
    for expr in exprs:
        m = _WHERE.match(expr)
        if not m:
            raise ConfigError("--where", f"expected KEY<op>VALUE with op one of = != < <= > >=, got '{expr}'")
        key, op, text = m.groups()
        if not rows:
            return rows
        col = resolve_key(rows, key, "--where")
        rows = [r for r in rows if _matches(r.get(col), op, text)]
    return rows


def sort_rows(rows: list[dict], key: str, descending: bool = False) -> list[dict]:
    """Rows ordered by one column (numbers numerically, states unwrapped < partial < full); blanks last."""
    if not rows:
        return rows
    col = resolve_key(rows, key)

    def order(r):
        v = r.get(col)
        if col == "state" and v in STATES:
            return (0, STATES.index(v), "")
        n = _as_number(v)
        return (0, n, "") if n is not None else (1, 0.0, cell_text(v))

    present = sorted((r for r in rows if r.get(col) is not None), key=order, reverse=descending)
    return present + [r for r in rows if r.get(col) is None]


def phase_table(rows: Sequence[dict], row_key: str, col_key: str) -> list[dict]:
    """The final states with one key down and one across (Figure 6: u_mod against orientation).

    Each cell lists the states of the runs with that pair of values (``full``, or
    ``partial / full`` when further parameters split them); a run that has not completed
    shows its status too (``partial (running)``). Returns rows for :func:`format_table`.
    """
    if not rows:
        return []
    rk, ck = resolve_key(rows, row_key, "--phase"), resolve_key(rows, col_key, "--phase")
    row_values = ordered_values(r.get(rk) for r in rows)
    col_values = ordered_values(r.get(ck) for r in rows)
    cells: dict[tuple, list[str]] = {}
    for r in rows:
        label = r.get("state") or "no data"
        if r.get("status") != "completed":
            label += f" ({r.get('status')})"
        cell = cells.setdefault((cell_text(r.get(rk)), cell_text(r.get(ck))), [])
        if label not in cell:
            cell.append(label)
    return [{rk: rv, **{f"{ck}={cell_text(cv)}": " / ".join(cells.get((cell_text(rv), cell_text(cv)), []))
                        or None for cv in col_values}}
            for rv in row_values]


def ordered_values(values: Iterable) -> list:
    """Distinct values, numerically sorted when all are numbers, else in order of appearance."""
    distinct: dict[str, Any] = {}
    for v in values:
        distinct.setdefault(cell_text(v), v)
    vals = list(distinct.values())
    if all(_as_number(v) is not None for v in vals):
        vals.sort(key=_as_number)
    return vals


# ---------------------------------------------------------------------------
# output formats


def cell_text(v) -> str:
    """A value as it reads in a table: booleans lower-case, arrays bracketed, None blank."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(cell_text(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _short_number(v: float) -> str:
    """Four significant digits (0.8312, 12.35, 0.04), whole numbers up to 1e6 (12346), else 1.235e+07."""
    text = f"{v:.4g}"
    if "e" in text and 1e-3 <= abs(v) < 1e6:
        text = f"{v:.0f}"
    return text


def _display(rows: Sequence[dict], columns: Sequence[str]) -> list[list[str]]:
    """Cells for the terminal and markdown: metrics to four digits, parameters as given."""
    metrics = {c for c in columns if c.split(" [")[0] in _METRIC_NAMES}
    return [[_short_number(r[c]) if c in metrics and isinstance(r.get(c), float) else cell_text(r.get(c))
             for c in columns] for r in rows]


_METRIC_NAMES = {"t_end", "chi_final", "chi_max", "rotation_angle", "axis_azimuth", "axis_polar", "E_bend_norm",
                 "E_bend", "E_total", "reduced_volume", "steps/s"} | {f"t_chi{round(c * 100)}" for c in CHI_MARKS}


def _is_numeric_column(rows: Sequence[dict], c: str) -> bool:
    values = [r.get(c) for r in rows if r.get(c) is not None]
    return bool(values) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def format_table(rows: Sequence[dict], fmt: str = "table") -> str:
    """Rows as ``table`` (aligned for a terminal), ``csv``, ``json`` or ``markdown``.

    csv and json carry full precision and the ``path`` of each run; the table and
    markdown round metrics to four significant digits. Blank cells are missing values
    (null in json).
    """
    if fmt not in FORMATS:
        raise ConfigError("--format", f"expected one of {', '.join(FORMATS)}, got '{fmt}'")
    columns: list[str] = []
    for r in rows:
        columns += [c for c in r if c not in columns]
    if fmt == "json":
        return json.dumps([{c: r.get(c) for c in columns} for r in rows], indent=2)
    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows([[_csv_cell(r.get(c)) for c in columns] for r in rows])
        return buf.getvalue().rstrip("\n")
    if not rows:
        return "(no runs)"
    columns = [c for c in columns if c not in MACHINE_ONLY]
    cells = _display(rows, columns)
    right = [c.split(" [")[0] in _METRIC_NAMES or _is_numeric_column(rows, c) for c in columns]
    if fmt == "markdown":
        def line(values):
            return "| " + " | ".join(v.replace("|", "\\|") for v in values) + " |"
        rule = "|" + "|".join("---:" if r else "---" for r in right) + "|"
        return "\n".join([line(columns), rule] + [line(row) for row in cells])
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]

    def aligned(values):
        return "  ".join(v.rjust(w) if r else v.ljust(w) for v, w, r in zip(values, widths, right)).rstrip()
    return "\n".join([aligned(columns), aligned(["-" * w for w in widths])] + [aligned(row) for row in cells])


def _csv_cell(v) -> str:
    if isinstance(v, float):
        return repr(v)
    return cell_text(v)
