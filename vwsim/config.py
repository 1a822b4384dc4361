"""Case files: TOML -> validated, immutable configuration with every default filled.

A case file has the sections of the user contract (``[run]``, ``[vesicle]``,
``[particle]``, ``[adhesion]``, ``[umbrella]``, ``[thermal]``, ``[units]``) and vwsim's
own ``[membrane]`` (mesh upkeep and local incompressibility). Every problem is raised
as :class:`~vwsim.errors.ConfigError` naming the dotted key path, so the CLI can print
one line and exit 2.

Units are the paper's simulation units (Table 1): length = vesicle radius, energy =
kappa_b / 0.01, time = tau.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from vwsim.errors import ConfigError

VESICLE_SHAPES = ("sphere", "prolate", "oblate", "biconcave")
PARTICLE_DEFAULTS: dict[str, dict[str, float | int | str]] = {
    "sphere": {"radius": 0.3},
    "cube": {"R_p": 0.2, "n": 6},
    "rod": {"a": 0.15, "b": 0.3, "n": 6},
    "rounded_cube": {"edge": 0.6, "radius": 0.2, "edge_is": "overall"},
    "bowl": {"a": 0.33, "c": 0.24, "D_max": 0.27, "R_bowl": 0.33},
    "tetrahedron": {"edge": 0.6, "radius": 0.05, "edge_is": "overall"},
}
"""The paper's shape parameters (Sec. 2.2). ``vertices`` is not among them: it is the
separate argument of ``build_particle`` (default ``DEFAULT_VERTICES``)."""

PARTICLE_SHAPES = tuple(PARTICLE_DEFAULTS)
SCHEMES = ("vertex_to_surface", "vertex_to_vertex", "analytic_sphere")
VERTEX_AREAS = ("reference", "voronoi", "barycentric")  # adhesion vertex weight A_i (docs/adhesion.md)
QUADRATURES = ("auto", "edge_midpoints", "vertices")  # adhesion quadrature (docs/adhesion.md)
BOND_SIGNS = ("surface_wall", "unsigned", "one_ring", "vertex_normal")  # vertex_to_vertex bonds (docs/adhesion.md)
SITES = ("north_pole", "south_pole", "waist", "dimple")
ORIENTATIONS = ("corner", "face", "edge", "tip", "side", "rim", "concave", "convex", "identity")
SHAPE_ORIENTATIONS = {
    "cube": ("corner", "face", "edge"), "rounded_cube": ("corner", "face", "edge"), "rod": ("tip", "side"),
    "bowl": ("concave", "face", "convex", "rim"), "tetrahedron": ("corner", "face", "edge"),
    "sphere": ORIENTATIONS[:-1],
}
"""The orientation names each built-in shape defines (vwsim.geometry.placement.BODY_DIRECTIONS
gives their directions); ``identity`` is valid for every shape and for mesh files."""


def orientation_names(shape: str) -> tuple[str, ...]:
    """The orientation names valid for a particle shape (a mesh file: only ``identity``)."""
    return SHAPE_ORIENTATIONS.get(shape, ()) + ("identity",)
MOBILITY = ("all", "none", "translation", "rotation")
ROTATIONS = ("newton", "paper_eq12")  # particle rotation law (docs/dynamics.md)
MEMBRANE_MODELS = ("vwsim", "paper")  # membrane.model (docs/mesh_upkeep.md)
TRAJECTORIES = ("vtu", "xdmf")  # run.trajectory (vwsim.io.frames)
DRAGS = ("per_vertex", "per_area")  # membrane.drag: vertex mass and drag per vertex or per reference area
MESH_SUFFIXES = (".ply", ".stl", ".obj", ".off", ".vtk", ".vtu", ".msh", ".gltf", ".glb", ".mesh")


RUN_LENGTH_KEYS = ("steps", "stop_at_chi", "stop_when_engulfed", "settle_window", "settle_tol")
"""[run] keys that set how long a run goes on: a longer run or a changed stop is the same job."""


def is_icosphere_count(n: int) -> bool:
    """True for the vertex counts of a subdivided icosahedron, 10 * 4**k + 2."""
    k = 0
    while 10 * 4**k + 2 < n:
        k += 1
    return 10 * 4**k + 2 == n


# ---------------------------------------------------------------------------
# sections


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: length, step and output cadence of a simulation."""

    name: str
    steps: int
    dt: float = 0.004  # Table 1 has 0.001; the same outcome at 0.004 (docs/validation.md, "Time step")
    seed: int = 1
    threads: int = 0
    log_every: int = 100
    frame_every: int = 1000
    trajectory: str = "vtu"  # frame format: "vtu" (trajectory.pvd) or "xdmf" (trajectory.h5 + .xdmf)
    checkpoint_every: int = 10000
    stop_at_chi: float = 0.0  # end the run once a logged chi reaches this (0: never); no fission after it
    stop_when_engulfed: bool = False  # end the run at the first logged row with engulfed = 1
    settle_window: float = 0.0  # end the run once chi has stayed within settle_tol over this time (0: never)
    settle_tol: float = 0.01

    @property
    def stop_rule(self) -> dict:
        """The keys that can end a run before run.steps (vwsim.run's early stops)."""
        return {k: getattr(self, k) for k in RUN_LENGTH_KEYS if k != "steps"}

    @property
    def t_end(self) -> float:
        return self.steps * self.dt


@dataclass(frozen=True)
class VesicleConfig:
    """``[vesicle]``: membrane mesh, moduli and targets (Eqs. 1-3 of the paper)."""

    shape: str = "sphere"
    vertices: int = 2562
    area: float = 4.0 * math.pi
    reduced_volume: float = 1.0
    kappa_b: float = 0.01
    kappa_a: float = 1.0
    kappa_v: float = 0.0
    H0: float = 0.0
    vertex_mass: float = 1.0
    gamma: float = 1.0
    relax: bool = True

    @property
    def is_file(self) -> bool:
        return self.shape not in VESICLE_SHAPES

    @property
    def volume_target(self) -> float:
        """V_t = v (4 pi / 3) (A_t / (4 pi))^(3/2)."""
        return self.reduced_volume * (4.0 * math.pi / 3.0) * (self.area / (4.0 * math.pi)) ** 1.5


@dataclass(frozen=True)
class MembraneConfig:
    """``[membrane]``: mesh upkeep and local incompressibility (beyond the paper; see docs/mesh_upkeep.md).

    ``model = "paper"`` is the paper's membrane as printed: global area and volume penalties
    only (k_local_area 0), Voronoi adhesion weights, and soft tethers (k_tether 1) with edge
    flips, the upkeep the mesh cannot run without."""

    model: str = "vwsim"
    flip_every: int = 20
    flip_fraction: float = 1.0  # kT > 0: the share of the edges each Metropolis pass proposes
    k_local_area: float = 100.0
    k_tether: float = 10.0
    tether_min: float = 0.6
    tether_max: float = 1.4
    refine_radius: float = 0.0  # refine the vesicle within this distance of the particle's centre (0: off)
    refine_levels: int = 1
    drag: str = "per_vertex"  # "per_area": vertex mass and drag scale with the reference area (refined meshes)


@dataclass(frozen=True)
class ParticleConfig:
    """``[particle]``: rigid particle shape, inertia, drag and initial pose."""

    shape: str = "cube"
    vertices: int = 702
    params: Mapping[str, Any] = field(default_factory=dict)
    mass_ratio: float = 1e-4
    gamma: float | str = "auto"
    gamma_rot: float = 1.0
    rotation: str = "newton"
    eq12_dt: float = 0.001  # Eq. 12's Delta t under rotation = "paper_eq12": Table 1's step, not run.dt
    mobile: str = "all"
    site: str = "north_pole"
    center: tuple[float, float, float] | None = None
    gap: float = 0.0
    orientation: str = "corner"
    quaternion: tuple[float, float, float, float] | None = None
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def is_file(self) -> bool:
        return self.shape not in PARTICLE_SHAPES

    @property
    def translates(self) -> bool:
        return self.mobile in ("all", "translation")

    @property
    def rotates(self) -> bool:
        return self.mobile in ("all", "rotation")


@dataclass(frozen=True)
class AdhesionConfig:
    """``[adhesion]``: Morse adhesion (Eqs. 4-6); ``cutoff = "auto"`` ties r_c to the mesh."""

    scheme: str = "vertex_to_surface"
    u_mod: float = 4.0
    rho: float = 0.01
    cutoff: float | str = "auto"
    vertex_area: str = "reference"
    quadrature: str = "auto"
    bond_sign: str = "surface_wall"


@dataclass(frozen=True)
class UmbrellaConfig:
    """``[umbrella]``: harmonic bias 0.5 k (chi - chi0)^2 on the wrapping fraction."""

    k: float = 0.0
    chi0: float = 0.5


@dataclass(frozen=True)
class ThermalConfig:
    """``[thermal]``: optional Langevin noise at temperature kT (0: the paper's deterministic model)."""

    kT: float = 0.0


@dataclass(frozen=True)
class UnitsConfig:
    """``[units]``: the mapping to physical units of Table 1, for reports only."""

    length_um: float = 10.0
    time_s: float = 0.05
    energy_kBT: float = 20.0


@dataclass(frozen=True)
class Case:
    """A fully resolved case; ``base_dir`` resolves relative mesh paths."""

    run: RunConfig
    vesicle: VesicleConfig
    particle: ParticleConfig
    adhesion: AdhesionConfig
    umbrella: UmbrellaConfig
    thermal: ThermalConfig
    units: UnitsConfig
    membrane: MembraneConfig
    base_dir: str = "."

    def to_dict(self) -> dict:
        """The resolved case as nested plain data (TOML-writable: no None values)."""
        out: dict[str, dict] = {}
        for f in dataclasses.fields(self):
            if f.name == "base_dir":
                continue
            section = getattr(self, f.name)
            d = {}
            for sf in dataclasses.fields(section):
                value = getattr(section, sf.name)
                if value is None:
                    continue
                if sf.name == "params":
                    d.update(value)
                    continue
                if sf.name == "mobile" and value in ("all", "none"):
                    value = value == "all"
                d[sf.name] = list(value) if isinstance(value, tuple) else value
            out[f.name] = d
        return out

    def to_toml(self) -> str:
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    def resolve_path(self, path: str) -> Path:
        p = Path(path).expanduser()
        return p if p.is_absolute() else Path(self.base_dir) / p


# ---------------------------------------------------------------------------
# validation helpers


def _unknown(key: str, name: str, allowed) -> ConfigError:
    close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
    hint = f"; did you mean '{close[0]}'?" if close else f"; valid keys: {', '.join(sorted(allowed))}"
    return ConfigError(key, f"unknown key{hint}")


def _type_name(v) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(v), type(v).__name__)


def _number(key, v, *, gt=None, ge=None, le=None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(key, f"expected a number, got {_type_name(v)} ({v!r})")
    v = float(v)
    if not math.isfinite(v):
        raise ConfigError(key, f"expected a finite number, got {v}")
    if gt is not None and not v > gt:
        raise ConfigError(key, f"expected a number > {gt:g}, got {v:g}")
    if ge is not None and not v >= ge:
        raise ConfigError(key, f"expected a number >= {ge:g}, got {v:g}")
    if le is not None and not v <= le:
        raise ConfigError(key, f"expected a number <= {le:g}, got {v:g}")
    return v


def _integer(key, v, *, ge=None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        else:
            raise ConfigError(key, f"expected an integer, got {_type_name(v)} ({v!r})")
    if ge is not None and v < ge:
        raise ConfigError(key, f"expected an integer >= {ge}, got {v}")
    return v


def _boolean(key, v) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(key, f"expected true or false, got {_type_name(v)} ({v!r})")
    return v


def _string(key, v) -> str:
    if not isinstance(v, str):
        raise ConfigError(key, f"expected a string, got {_type_name(v)} ({v!r})")
    return v


def _choice(key, v, choices) -> str:
    v = _string(key, v)
    if v not in choices:
        close = difflib.get_close_matches(v, list(choices), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError(key, f"expected one of {', '.join(choices)}, got '{v}'{hint}")
    return v


def _vector(key, v, n) -> tuple:
    if not isinstance(v, list) or len(v) != n:
        raise ConfigError(key, f"expected an array of {n} numbers, got {v!r}")
    return tuple(_number(f"{key}[{i}]", x) for i, x in enumerate(v))


def _mesh_file(key, v, base_dir: Path) -> str:
    p = Path(v).expanduser()
    full = p if p.is_absolute() else base_dir / p
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ConfigError(key, f"expected a shape name or a mesh file ({', '.join(MESH_SUFFIXES)}), got '{v}'")
    if not full.is_file():
        raise ConfigError(key, f"mesh file not found: {full}")
    try:
        with open(full, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise ConfigError(key, f"mesh file not readable: {full} ({exc.strerror})") from None
    return v


def _section(raw: Mapping, name: str) -> dict:
    sec = raw.get(name, {})
    if not isinstance(sec, dict):
        raise ConfigError(name, f"expected a table [{name}], got {_type_name(sec)}")
    return dict(sec)


def _fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def _check_keys(sec: dict, name: str, allowed) -> None:
    for k in sec:
        if k not in allowed:
            raise _unknown(f"{name}.{k}", k, allowed)


# ---------------------------------------------------------------------------
# sections


def _parse_run(sec: dict, default_name: str) -> RunConfig:
    _check_keys(sec, "run", _fields(RunConfig) | {"t_end"})
    dt = _number("run.dt", sec.get("dt", RunConfig.dt), gt=0)
    if "steps" in sec and "t_end" in sec:
        raise ConfigError("run.t_end", "give either run.steps or run.t_end, not both")
    if "t_end" in sec:
        t_end = _number("run.t_end", sec["t_end"], gt=0)
        steps = max(1, int(round(t_end / dt)))
    else:
        steps = _integer("run.steps", sec.get("steps", 100000), ge=1)
    name = _string("run.name", sec.get("name", default_name))
    if not name or "/" in name or name in (".", ".."):
        raise ConfigError("run.name", f"expected a plain name usable as a folder, got '{name}'")
    return RunConfig(
        name=name, steps=steps, dt=dt,
        seed=_integer("run.seed", sec.get("seed", 1), ge=0),
        threads=_integer("run.threads", sec.get("threads", 0), ge=0),
        log_every=_integer("run.log_every", sec.get("log_every", 100), ge=1),
        frame_every=_integer("run.frame_every", sec.get("frame_every", 1000), ge=0),
        trajectory=_choice("run.trajectory", sec.get("trajectory", "vtu"), TRAJECTORIES),
        checkpoint_every=_integer("run.checkpoint_every", sec.get("checkpoint_every", 10000), ge=0),
        stop_at_chi=_number("run.stop_at_chi", sec.get("stop_at_chi", 0.0), ge=0),
        stop_when_engulfed=_boolean("run.stop_when_engulfed", sec.get("stop_when_engulfed", False)),
        settle_window=_number("run.settle_window", sec.get("settle_window", 0.0), ge=0),
        settle_tol=_number("run.settle_tol", sec.get("settle_tol", 0.01), gt=0),
    )


def _parse_vesicle(sec: dict, base_dir: Path) -> VesicleConfig:
    _check_keys(sec, "vesicle", _fields(VesicleConfig))
    d = VesicleConfig()
    shape = _string("vesicle.shape", sec.get("shape", d.shape))
    if shape not in VESICLE_SHAPES:
        if Path(shape).suffix == "":
            _choice("vesicle.shape", shape, VESICLE_SHAPES + ("<mesh file>",))
        _mesh_file("vesicle.shape", shape, base_dir)
    vertices = _integer("vesicle.vertices", sec.get("vertices", d.vertices), ge=12)
    if shape in VESICLE_SHAPES and not is_icosphere_count(vertices):
        raise ConfigError("vesicle.vertices",
                          f"expected an icosphere count 10*4^k+2 (162, 642, 2562, 10242, 40962), got {vertices}")
    rv = _number("vesicle.reduced_volume", sec.get("reduced_volume", d.reduced_volume), gt=0)
    if rv > 1:
        raise ConfigError("vesicle.reduced_volume", f"expected a value in (0, 1], got {rv:g}")
    return VesicleConfig(
        shape=shape, vertices=vertices,
        area=_number("vesicle.area", sec.get("area", d.area), gt=0),
        reduced_volume=rv,
        kappa_b=_number("vesicle.kappa_b", sec.get("kappa_b", d.kappa_b), ge=0),
        kappa_a=_number("vesicle.kappa_a", sec.get("kappa_a", d.kappa_a), ge=0),
        kappa_v=_number("vesicle.kappa_v", sec.get("kappa_v", d.kappa_v), ge=0),
        H0=_number("vesicle.H0", sec.get("H0", d.H0)),
        vertex_mass=_number("vesicle.vertex_mass", sec.get("vertex_mass", d.vertex_mass), gt=0),
        gamma=_number("vesicle.gamma", sec.get("gamma", d.gamma), ge=0),
        relax=_boolean("vesicle.relax", sec.get("relax", d.relax)),
    )


PAPER_MEMBRANE = {"k_local_area": 0.0, "k_tether": 1.0}
"""membrane.model = "paper": the defaults it changes (the paper has neither term; soft tethers
are the least upkeep a mesh under adhesion runs with, docs/mesh_upkeep.md)."""


THERMAL_MEMBRANE = {"k_tether": 2000.0, "tether_min": 0.75, "tether_max": 1.35, "flip_fraction": 0.2}
"""thermal.kT > 0 with membrane.model = "vwsim": the defaults it changes. Tether walls that a
thermal vertex does not cross (rms overshoot sqrt(kT / 2 k) = 0.9 % of the mean edge at 10,242
vertices), in a window with l_max / l_min = 1.8 < 2, in which no triangle can degenerate;
a Metropolis pass proposes a fifth of the edges (docs/mesh_upkeep.md, "Thermal upkeep")."""


def _parse_membrane(sec: dict, thermal: bool = False) -> MembraneConfig:
    """The [membrane] table; ``thermal`` (kT > 0) selects THERMAL_MEMBRANE's defaults for model "vwsim"."""
    _check_keys(sec, "membrane", _fields(MembraneConfig))
    model = _choice("membrane.model", sec.get("model", MembraneConfig.model), MEMBRANE_MODELS)
    d = MembraneConfig(model=model, **(PAPER_MEMBRANE if model == "paper" else THERMAL_MEMBRANE if thermal else {}))
    if model == "paper" and _number("membrane.k_local_area", sec.get("k_local_area", 0.0), ge=0) > 0:
        raise ConfigError("membrane.k_local_area",
                          "membrane.model = 'paper' has no local area constraint: leave k_local_area out "
                          "or use model = 'vwsim'")
    tmin = _number("membrane.tether_min", sec.get("tether_min", d.tether_min), gt=0)
    tmax = _number("membrane.tether_max", sec.get("tether_max", d.tether_max), gt=0)
    if not tmin < 1.0 < tmax:
        raise ConfigError("membrane.tether_min", f"expected tether_min < 1 < tether_max, got {tmin:g} and {tmax:g}")
    return MembraneConfig(
        model=model,
        flip_every=_integer("membrane.flip_every", sec.get("flip_every", d.flip_every), ge=0),
        flip_fraction=_number("membrane.flip_fraction", sec.get("flip_fraction", d.flip_fraction), gt=0, le=1),
        k_local_area=_number("membrane.k_local_area", sec.get("k_local_area", d.k_local_area), ge=0),
        k_tether=_number("membrane.k_tether", sec.get("k_tether", d.k_tether), ge=0),
        tether_min=tmin, tether_max=tmax,
        refine_radius=_number("membrane.refine_radius", sec.get("refine_radius", d.refine_radius), ge=0),
        refine_levels=_integer("membrane.refine_levels", sec.get("refine_levels", d.refine_levels), ge=1),
        drag=_choice("membrane.drag", sec.get("drag", d.drag), DRAGS),
    )


_PARTICLE_COMMON = _fields(ParticleConfig) - {"params"}


def particle_defaults(shape: str) -> dict:
    """The paper's default shape parameters for a built-in particle shape."""
    return dict(PARTICLE_DEFAULTS.get(shape, {}))


DEFAULT_ORIENTATIONS = {"sphere": "corner", "cube": "corner", "rounded_cube": "corner", "tetrahedron": "corner",
                        "rod": "side", "bowl": "concave"}
"""particle.orientation's default by shape (docs/meshes.md); a mesh file gets ``identity``."""


def default_orientation(shape: str) -> str:
    """particle.orientation when the case gives none: one the shape defines (vwsim.geometry.placement)."""
    return DEFAULT_ORIENTATIONS.get(shape, "identity")


def _orientation(sec: dict, shape: str) -> str:
    """particle.orientation: a name the shape defines (checked here, not first after meshing)."""
    name = _choice("particle.orientation", sec.get("orientation", default_orientation(shape)), ORIENTATIONS)
    valid = orientation_names(shape if shape in PARTICLE_SHAPES else "file")
    if name not in valid and "quaternion" not in sec:
        kind = f"particle.shape '{shape}'" if shape in PARTICLE_SHAPES else "a particle mesh file"
        raise ConfigError("particle.orientation", f"'{name}' is not defined for {kind}; expected one of "
                                                  f"{', '.join(valid)} (or give particle.quaternion)")
    return name


def _parse_particle(sec: dict, base_dir: Path) -> ParticleConfig:
    d = ParticleConfig()
    shape = _string("particle.shape", sec.get("shape", d.shape))
    if shape not in PARTICLE_SHAPES:
        if Path(shape).suffix == "":
            _choice("particle.shape", shape, PARTICLE_SHAPES + ("<mesh file>",))
        _mesh_file("particle.shape", shape, base_dir)
    defaults = particle_defaults(shape) if shape in PARTICLE_SHAPES else {}
    _check_keys(sec, "particle", _PARTICLE_COMMON | set(defaults))
    params = {}
    for k, dv in defaults.items():
        key = f"particle.{k}"
        v = sec.get(k, dv)
        if isinstance(dv, str):
            params[k] = _string(key, v)
        elif isinstance(dv, int) and not isinstance(dv, bool):
            params[k] = _integer(key, v, ge=1)
        else:
            params[k] = _number(key, v, gt=0)
    gamma = sec.get("gamma", d.gamma)
    if gamma != "auto":
        gamma = _number("particle.gamma", gamma, ge=0) if not isinstance(gamma, str) else \
            _choice("particle.gamma", gamma, ("auto",))
    mobile = sec.get("mobile", True)
    if isinstance(mobile, bool):
        mobile = "all" if mobile else "none"
    else:
        mobile = _choice("particle.mobile", mobile, MOBILITY)
    quaternion = None
    if "quaternion" in sec:
        quaternion = _vector("particle.quaternion", sec["quaternion"], 4)
        norm = math.sqrt(sum(x * x for x in quaternion))
        if norm < 1e-12:
            raise ConfigError("particle.quaternion", "expected a nonzero quaternion [w, x, y, z]")
        quaternion = tuple(x / norm for x in quaternion)
    center = _vector("particle.center", sec["center"], 3) if "center" in sec else None
    return ParticleConfig(
        shape=shape,
        vertices=_integer("particle.vertices", sec.get("vertices", d.vertices), ge=12),
        params=params,
        mass_ratio=_number("particle.mass_ratio", sec.get("mass_ratio", d.mass_ratio), gt=0),
        gamma=gamma,
        gamma_rot=_number("particle.gamma_rot", sec.get("gamma_rot", d.gamma_rot), ge=0),
        rotation=_choice("particle.rotation", sec.get("rotation", d.rotation), ROTATIONS),
        eq12_dt=_number("particle.eq12_dt", sec.get("eq12_dt", d.eq12_dt), gt=0),
        mobile=mobile,
        site=_choice("particle.site", sec.get("site", d.site), SITES),
        center=center,
        gap=_number("particle.gap", sec.get("gap", d.gap), ge=0),
        orientation=_orientation(sec, shape),
        quaternion=quaternion,
        velocity=_vector("particle.velocity", sec.get("velocity", [0.0, 0.0, 0.0]), 3),
        angular_velocity=_vector("particle.angular_velocity", sec.get("angular_velocity", [0.0, 0.0, 0.0]), 3),
    )


def _parse_adhesion(sec: dict, membrane: MembraneConfig) -> AdhesionConfig:
    _check_keys(sec, "adhesion", _fields(AdhesionConfig))
    d = AdhesionConfig(vertex_area="voronoi" if membrane.model == "paper" else AdhesionConfig.vertex_area)
    cutoff = sec.get("cutoff", d.cutoff)
    if isinstance(cutoff, str):
        cutoff = _choice("adhesion.cutoff", cutoff, ("auto",))
    else:
        cutoff = _number("adhesion.cutoff", cutoff, gt=0)
    vertex_area = _choice("adhesion.vertex_area", sec.get("vertex_area", d.vertex_area), VERTEX_AREAS)
    quadrature = _choice("adhesion.quadrature", sec.get("quadrature", d.quadrature), QUADRATURES)
    if vertex_area == "reference" and membrane.k_local_area == 0:
        # measured: a side-wise rod reached chi = 2.14 (docs/adhesion.md, "Vertex weights")
        raise ConfigError("adhesion.vertex_area",
                          "'reference' weights need membrane.k_local_area > 0 (without the local area "
                          "constraint vertices crowd onto the particle and chi exceeds 1); use 'voronoi'")
    if quadrature == "edge_midpoints" and vertex_area != "reference":
        raise ConfigError("adhesion.quadrature",
                          f"'edge_midpoints' needs vertex_area = 'reference', got {vertex_area!r}")
    return AdhesionConfig(
        scheme=_choice("adhesion.scheme", sec.get("scheme", d.scheme), SCHEMES),
        u_mod=_number("adhesion.u_mod", sec.get("u_mod", d.u_mod), ge=0),
        rho=_number("adhesion.rho", sec.get("rho", d.rho), gt=0),
        cutoff=cutoff,
        vertex_area=vertex_area,
        quadrature=quadrature,
        bond_sign=_choice("adhesion.bond_sign", sec.get("bond_sign", d.bond_sign), BOND_SIGNS),
    )


def _parse_simple(cls, sec: dict, name: str, rules: dict):
    _check_keys(sec, name, _fields(cls))
    d = cls()
    kwargs = {k: _number(f"{name}.{k}", sec.get(k, getattr(d, k)), **rule) for k, rule in rules.items()}
    return cls(**kwargs)


SECTIONS = ("run", "vesicle", "particle", "adhesion", "umbrella", "thermal", "units", "membrane")


def case_from_dict(raw: Mapping, *, default_name: str = "case", base_dir: str | Path = ".") -> Case:
    """Validate a case given as nested data (as parsed from TOML) and fill every default."""
    if not isinstance(raw, Mapping):
        raise ConfigError("case", "expected a table of sections")
    for k in raw:
        if k not in SECTIONS:
            raise _unknown(k, k, SECTIONS)
    base_dir = Path(base_dir)
    particle = _parse_particle(_section(raw, "particle"), base_dir)
    thermal = _parse_simple(ThermalConfig, _section(raw, "thermal"), "thermal", {"kT": {"ge": 0}})
    membrane = _parse_membrane(_section(raw, "membrane"), thermal=thermal.kT > 0)
    adhesion = _parse_adhesion(_section(raw, "adhesion"), membrane)
    if thermal.kT == 0 and membrane.flip_fraction != 1.0:
        raise ConfigError("membrane.flip_fraction", "applies to the Metropolis flips at thermal.kT > 0; at kT = 0 "
                                                    "the Delaunay sweep flips every non-Delaunay edge")
    if membrane.drag == "per_area" and thermal.kT > 0:
        raise ConfigError("membrane.drag", "'per_area' is deterministic only (its noise would need a mass per "
                                           "vertex); use it with thermal.kT = 0")
    if particle.rotation == "paper_eq12" and thermal.kT > 0:
        raise ConfigError("particle.rotation",
                          "'paper_eq12' has no fluctuation-dissipation partner; use it with thermal.kT = 0")
    if adhesion.scheme == "analytic_sphere" and particle.shape != "sphere":
        raise ConfigError("adhesion.scheme",
                          f"analytic_sphere needs particle.shape = 'sphere', got '{particle.shape}'")
    umbrella = _parse_simple(UmbrellaConfig, _section(raw, "umbrella"), "umbrella",
                             {"k": {"ge": 0}, "chi0": {"ge": 0, "le": 1.5}})
    return Case(
        run=_parse_run(_section(raw, "run"), default_name),
        vesicle=_parse_vesicle(_section(raw, "vesicle"), base_dir),
        particle=particle,
        adhesion=adhesion,
        umbrella=umbrella,
        thermal=thermal,
        units=_parse_simple(UnitsConfig, _section(raw, "units"), "units",
                            {"length_um": {"gt": 0}, "time_s": {"gt": 0}, "energy_kBT": {"gt": 0}}),
        membrane=membrane,
        base_dir=str(base_dir),
    )


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file; a missing, unreadable or malformed file is a ConfigError naming it."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(str(path), "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"cannot read file ({exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), f"not valid TOML: {exc}") from None


def is_empty_case(path: str | Path) -> bool:
    """True if the TOML file at ``path`` sets no key at all (0 bytes, or only whitespace and comments)."""
    return read_toml(path) == {}


def parse_override(text: str) -> tuple[str, object]:
    """``"section.key=value"`` (``vwsim run --set``) -> ``("section.key", value)``.

    The value is read as a TOML value (``8`` a number, ``true`` a boolean, ``[0, 0, 1.2]`` a
    list, ``"rod"`` a string); text that is not a TOML value is taken as a bare string, so
    ``particle.shape=rod`` works unquoted."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set {text}", "expected section.key=value")
    value = value.strip()
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return key, parsed


def load_case(source: str | Path | Mapping, *, overrides: tuple | list = (), allow_empty: bool = False) -> Case:
    """Load a case from a TOML file path or from nested data.

    ``overrides``: ``(dotted key, value)`` pairs set (config.set_dotted) before validation, as
    ``vwsim run --set`` does. A file with no keys at all is a ConfigError ("case file is
    empty": it would run a 100,000-step default case), unless ``allow_empty``."""
    import copy

    if isinstance(source, Mapping):
        raw, name, base_dir = (copy.deepcopy(dict(source)) if overrides else source), "case", Path(".")
    else:
        path = Path(source)
        raw, name, base_dir = read_toml(path), path.stem, path.resolve().parent
        if not raw and not allow_empty:
            raise ConfigError(str(path), "case file is empty (no keys set); `vwsim validate` prints the defaults")
    for key, value in overrides:
        set_dotted(raw, key, value)
    return case_from_dict(raw, default_name=name, base_dir=base_dir)


def set_dotted(raw: dict, dotted: str, value) -> None:
    """Set ``raw["a"]["b"] = value`` for ``dotted = "a.b"`` (used by sweeps and CLI overrides)."""
    parts = dotted.split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(dotted, "expected a key of the form section.key")
    section, key = parts
    if section not in SECTIONS:
        raise _unknown(dotted, section, SECTIONS)
    raw.setdefault(section, {})[key] = value
