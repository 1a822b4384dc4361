"""The sweep file: its keys, the grid and zip axes, the [slurm] table, and the jobs it expands to
(slug, identity hash, derived seed). See :mod:`vwsim.sweep`."""
from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import tomli_w

from vwsim.config import MESH_SUFFIXES, RUN_LENGTH_KEYS, case_from_dict, read_toml, set_dotted
from vwsim.errors import ConfigError


SWEEP_KEYS = ("base", "grid", "zip", "slurm")
SLURM_KEYS = ("partition", "time", "cpus_per_task", "mem", "account", "qos", "max_parallel", "extra", "setup")
HASH_CHARS = 6
SLUG_CHARS = 80


@dataclass(frozen=True)
class SlurmSettings:
    """``[slurm]``: the #SBATCH settings of the job-array script.

    ``extra`` are further sbatch options, one per entry, written as ``#SBATCH <option>``
    (e.g. ``"--constraint=skylake"``); ``setup`` are shell lines run before each task
    (e.g. ``"module load python"``). ``time`` is any Slurm time ("2:00:00", "1-00:00:00")
    or minutes; ``mem`` is a Slurm size ("4G") or megabytes.
    """

    partition: str | None = None
    time: str | None = None
    cpus_per_task: int = 1
    mem: str | None = None
    account: str | None = None
    qos: str | None = None
    max_parallel: int | None = None
    extra: tuple[str, ...] = ()
    setup: tuple[str, ...] = ()


@dataclass(frozen=True)
class Job:
    """One point of the grid: its varied values and its resolved case.

    ``case`` is the resolved case as nested data with ``run.name`` set to the folder
    name, the job's seed, and mesh files as absolute paths.
    """

    index: int
    params: dict[str, Any]
    job_id: str
    folder: str
    seed: int
    case: dict

    @property
    def steps(self) -> int:
        return self.case["run"]["steps"]

    @property
    def stop_rule(self) -> dict:
        """The job's early-stop keys (vwsim.config.RunConfig.stop_rule)."""
        return {k: self.case["run"][k] for k in RUN_LENGTH_KEYS if k != "steps"}

    def case_toml(self, job_dir: Path) -> str:
        """The job's case.toml, with mesh paths relative to ``job_dir`` so the tree can move."""
        case = copy.deepcopy(self.case)
        case["run"]["name"] = job_dir.name
        for section in ("vesicle", "particle"):
            if Path(case[section]["shape"]).is_absolute():
                case[section]["shape"] = os.path.relpath(case[section]["shape"], job_dir.resolve())
        return tomli_w.dumps(case)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: its jobs in grid order and its Slurm settings."""

    path: Path
    varied: tuple[str, ...]
    jobs: tuple[Job, ...]
    slurm: SlurmSettings = field(default_factory=SlurmSettings)
    has_slurm_table: bool = False  # the file has a [slurm] table: it is meant for a cluster

    @property
    def name(self) -> str:
        return self.path.stem


def _unknown(key: str, name: str, allowed: Sequence[str]) -> ConfigError:
    close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'?" if close else f"valid keys: {', '.join(allowed)}"
    return ConfigError(key, f"unknown key; {hint}")


def _base(raw: dict, path: Path) -> tuple[dict, Path, str]:
    """The base case as nested data, the folder its mesh paths are relative to, and its default name."""
    base = raw.get("base")
    if isinstance(base, str):
        base_path = path.parent / base
        return read_toml(base_path), base_path.resolve().parent, base_path.stem
    if isinstance(base, dict):
        return base, path.resolve().parent, path.stem
    raise ConfigError("base", "expected a case file path (base = \"case.toml\") or an inline [base] table"
                      + ("" if base is None else f", got {base!r}"))


def _axes(raw: dict, name: str) -> dict[str, list]:
    """``[grid]`` or ``[zip]`` as {dotted key: values}; TOML sub-tables are flattened."""
    table = raw.get(name, {})
    if not isinstance(table, dict):
        raise ConfigError(name, f"expected a table [{name}] of dotted case keys, got {table!r}")
    axes: dict[str, list] = {}

    def walk(t: dict, prefix: str) -> None:
        for k, v in t.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(v, key)
                continue
            if not isinstance(v, list) or not v:
                raise ConfigError(f"{name}.{key}", f"expected a non-empty array of values, got {v!r}")
            try:
                set_dotted({}, key, None)
            except ConfigError as exc:
                raise ConfigError(f"{name}.{key}", exc.message) from None
            if key == "run.name":
                raise ConfigError(f"{name}.{key}", "cannot be varied: each job's run.name is its folder name")
            axes[key] = v

    walk(table, "")
    return axes


def _points(grid: dict[str, list], zipped: dict[str, list]) -> list[dict[str, Any]]:
    """The grid points in order: the grid's product (last key fastest), each with every zip row."""
    lengths = {k: len(v) for k, v in zipped.items()}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{k} has {n}" for k, n in lengths.items())
        raise ConfigError("zip", f"lists must all have the same length; {listed}")
    rows = [dict(zip(zipped, values)) for values in zip(*zipped.values())] if zipped else [{}]
    return [dict(zip(grid, values)) | row for values in itertools.product(*grid.values()) for row in rows]


def _string_or_int(key: str, v, pattern: str, what: str) -> str:
    if isinstance(v, int) and not isinstance(v, bool) and v > 0:
        return str(v)
    if isinstance(v, str) and re.fullmatch(pattern, v):
        return v
    raise ConfigError(key, f"expected {what}, got {v!r}")


def _plain(key: str, v) -> str:
    if not isinstance(v, str) or not v or "\n" in v:
        raise ConfigError(key, f"expected a one-line string, got {v!r}")
    return v


def _lines(key: str, v, *, option: bool) -> tuple[str, ...]:
    if not isinstance(v, list):
        raise ConfigError(key, f"expected an array of strings, got {v!r}")
    lines = tuple(_plain(f"{key}[{i}]", x) for i, x in enumerate(v))
    for i, line in enumerate(lines):
        if option and not line.startswith("-"):
            raise ConfigError(f"{key}[{i}]", f"expected an sbatch option such as '--constraint=x', got {line!r}")
    return lines


def _positive(key: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(key, f"expected an integer >= 1, got {v!r}")
    return v


def parse_slurm(table) -> SlurmSettings:
    """Validate ``[slurm]``; every problem is a ConfigError naming ``slurm.<key>``."""
    if not isinstance(table, dict):
        raise ConfigError("slurm", f"expected a table [slurm], got {table!r}")
    for k in table:
        if k not in SLURM_KEYS:
            raise _unknown(f"slurm.{k}", k, SLURM_KEYS)
    s = {}
    for k in ("partition", "account", "qos"):
        if k in table:
            s[k] = _plain(f"slurm.{k}", table[k])
    if "time" in table:
        s["time"] = _string_or_int("slurm.time", table["time"], r"(\d+-)?\d+(:\d+){0,2}",
                                   "a Slurm time such as '2:00:00' or '1-00:00:00', or minutes")
    if "mem" in table:
        s["mem"] = _string_or_int("slurm.mem", table["mem"], r"\d+[KMGT]?", "a Slurm size such as '4G', or megabytes")
    for k in ("cpus_per_task", "max_parallel"):
        if k in table:
            s[k] = _positive(f"slurm.{k}", table[k])
    if "extra" in table:
        s["extra"] = _lines("slurm.extra", table["extra"], option=True)
    if "setup" in table:
        s["setup"] = _lines("slurm.setup", table["setup"], option=False)
    return SlurmSettings(**s)


def _describe(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={_value_text(v)}" for k, v in params.items())


def _value_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ",".join(_value_text(x) for x in v) + "]"
    return str(v)


def _slug(params: dict[str, Any], fallback: str) -> str:
    """``u_mod=6_orientation=side``: the varied values by their last key component (full key if ambiguous)."""
    last = [k.split(".")[-1] for k in params]
    parts = []
    for key, short in zip(params, last):
        v = params[key]
        if isinstance(v, str) and Path(v).suffix.lower() in MESH_SUFFIXES:
            v = Path(v).stem
        text = _value_text(v).strip("[]")
        parts.append(f"{short if last.count(short) == 1 else key}={text}")
    slug = re.sub(r"[^A-Za-z0-9.,+=_-]", "_", "_".join(parts))[:SLUG_CHARS]
    return slug or fallback


def _identity(case: dict, root: Path) -> dict:
    """The part of a resolved case that names a job: all of it but run.name and the keys of
    its length (RUN_LENGTH_KEYS: run.steps and the early stops), so that a longer run or a
    changed stop resumes the same job.

    Mesh paths are taken relative to ``root`` (the sweep file's folder), so moving the
    project tree keeps every job id.
    """
    ident = copy.deepcopy(case)
    del ident["run"]["name"]
    for key in RUN_LENGTH_KEYS:
        del ident["run"][key]
    for section in ("vesicle", "particle"):
        if Path(ident[section]["shape"]).is_absolute():
            ident[section]["shape"] = os.path.relpath(ident[section]["shape"], root)
    return ident


def derive_seed(base_seed: int, job_id: str) -> int:
    """A job's seed: 31 bits of sha256(base seed, job id), distinct per job and stable."""
    digest = hashlib.sha256(f"{base_seed}/{job_id}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def _make_job(index: int, params: dict, base: dict, base_dir: Path, base_name: str, root: Path) -> Job:
    raw = copy.deepcopy(base)
    for key, value in params.items():
        set_dotted(raw, key, copy.deepcopy(value))
    try:
        case = case_from_dict(raw, default_name=base_name, base_dir=base_dir)
    except ConfigError as exc:
        raise ConfigError(f"grid point {index} ({_describe(params)})", str(exc)) from None
    resolved = case.to_dict()
    for section in ("vesicle", "particle"):
        if getattr(case, section).is_file:
            resolved[section]["shape"] = str(case.resolve_path(resolved[section]["shape"]).resolve())
    ident = _identity(resolved, root)
    job_id = hashlib.md5(json.dumps(ident, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    seed = case.run.seed if "run.seed" in params else derive_seed(case.run.seed, job_id)
    folder = f"{_slug(params, case.run.name)}-{job_id[:HASH_CHARS]}"
    resolved["run"]["seed"] = seed
    resolved["run"]["name"] = folder
    return Job(index, dict(params), job_id, folder, seed, resolved)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every point is checked as a full case."""
    path = Path(path)
    raw = read_toml(path)
    for k in raw:
        if k not in SWEEP_KEYS:
            raise _unknown(k, k, SWEEP_KEYS)
    base, base_dir, base_name = _base(raw, path)
    grid, zipped = _axes(raw, "grid"), _axes(raw, "zip")
    for key in grid.keys() & zipped.keys():
        raise ConfigError(f"zip.{key}", "is also in [grid]; a key may be varied in one of them only")
    slurm = parse_slurm(raw.get("slurm", {}))
    root = path.resolve().parent
    jobs: list[Job] = []
    seen: dict[str, Job] = {}
    for i, params in enumerate(_points(grid, zipped)):
        job = _make_job(i, params, base, base_dir, base_name, root)
        if job.job_id in seen:
            first = seen[job.job_id]
            raise ConfigError(f"grid point {i} ({_describe(params)})",
                              f"the same job as grid point {first.index} ({_describe(first.params)}); "
                              "points must differ in more than run.steps")
        seen[job.job_id] = job
        jobs.append(job)
    return Sweep(path, tuple(grid) + tuple(zipped), tuple(jobs), slurm, has_slurm_table="slurm" in raw)
