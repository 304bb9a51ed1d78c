"""Load and validate vehicle, track and scenario files into immutable parameter objects.

Model data lives in ``models/`` (TOML, SI units). Every value is checked on load: a missing,
non-finite, wrongly typed or physically impossible value raises :class:`ConfigError` with a message
naming the file, the dotted key and the problem. Nothing downstream re-validates.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping


class ConfigError(ValueError):
    """A model or scenario file (or an override) holds an invalid value."""


# --------------------------------------------------------------------------------------------
# where the model data lives


def models_dir() -> Path:
    """The folder holding vehicles/, tracks/, profiles/, scenarios/.

    Installed (and inside an FMU) it is ``models/`` within the package; in a source checkout it is the
    repository's ``models/`` beside the package.
    """
    here = Path(__file__).resolve().parent
    for candidate in (here / "models", here.parent / "models"):
        if (candidate / "scenarios").is_dir():
            return candidate
    raise ConfigError(f"model data folder not found beside {here}")


def _resolve(kind: str, name_or_path: str, suffix: str, base: Path | None, root: Path | None = None) -> Path:
    """A preset name (``crh``) from ``<root>/<kind>/`` or a file path (absolute or relative to base)."""
    root = root or models_dir()
    p = Path(name_or_path)
    candidates = []
    if p.suffix:
        candidates += [p] if p.is_absolute() else ([base / p] if base else []) + [p]
    candidates.append(root / kind / f"{name_or_path}{suffix}")
    for c in candidates:
        if c.is_file():
            return c
    known = sorted(f.stem for f in (root / kind).glob(f"*{suffix}"))
    raise ConfigError(f"{kind[:-1]} '{name_or_path}' not found (looked in {[str(c) for c in candidates]}); "
                      f"presets: {known}")


def read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
                          "TOML files are UTF-8") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a TOML file") from None


# --------------------------------------------------------------------------------------------
# value checking

_RULES = {
    "positive": (lambda v: v > 0, "must be > 0"),
    "nonnegative": (lambda v: v >= 0, "must be >= 0"),
    "finite": (lambda v: True, ""),
    "fraction": (lambda v: 0 <= v < 0.5, "must be in [0, 0.5)"),
}


def _get(data: Mapping, dotted: str):
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(dotted)
        node = node[part]
    return node


def number(src: str, data: Mapping, key: str, rule: str = "positive", default: float | None = None,
           label: str = "") -> float:
    """Read ``key`` (dotted) as a finite real number obeying ``rule``; the error names src and key."""
    shown = label or key
    try:
        v = _get(data, key)
    except KeyError:
        if default is not None:
            return float(default)
        raise ConfigError(f"{src}: key '{shown}' is missing") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{src}: key '{shown}' must be a number, got {type(v).__name__} {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ConfigError(f"{src}: key '{shown}' must be finite, got {v}")
    ok, why = _RULES[rule]
    if not ok(v):
        raise ConfigError(f"{src}: key '{shown}' {why}, got {v}")
    return v


def integer(src: str, data: Mapping, key: str, minimum: int = 0, default: int | None = None,
            label: str = "") -> int:
    shown = label or key
    try:
        v = _get(data, key)
    except KeyError:
        if default is not None:
            return default
        raise ConfigError(f"{src}: key '{shown}' is missing") from None
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{src}: key '{shown}' must be an integer, got {type(v).__name__} {v!r}")
    if v < minimum:
        raise ConfigError(f"{src}: key '{shown}' must be >= {minimum}, got {v}")
    return v


def choice(src: str, data: Mapping, key: str, options: tuple[str, ...], default: str | None = None,
           label: str = "") -> str:
    shown = label or key
    try:
        v = _get(data, key)
    except KeyError:
        if default is not None:
            return default
        raise ConfigError(f"{src}: key '{shown}' is missing") from None
    if not isinstance(v, str) or v not in options:
        raise ConfigError(f"{src}: key '{shown}' must be one of {list(options)}, got {v!r}")
    return v


def flag(src: str, data: Mapping, key: str, default: bool) -> bool:
    """Read ``key`` (dotted) as a boolean (TOML true/false)."""
    try:
        v = _get(data, key)
    except KeyError:
        return default
    if not isinstance(v, bool):
        raise ConfigError(f"{src}: key '{key}' must be true or false, got {v!r}")
    return v


def text(src: str, data: Mapping, key: str, default: str | None = None, label: str = "") -> str:
    shown = label or key
    try:
        v = _get(data, key)
    except KeyError:
        if default is not None:
            return default
        raise ConfigError(f"{src}: key '{shown}' is missing") from None
    if not isinstance(v, str) or not v:
        raise ConfigError(f"{src}: key '{shown}' must be a non-empty string, got {v!r}")
    return v


def reject_unknown(src: str, data: Mapping, allowed: Mapping[str, Any], prefix: str = "") -> None:
    """Unknown keys are typos more often than not: reject them, naming the key."""
    for k, v in data.items():
        dotted = f"{prefix}{k}"
        if k not in allowed:
            raise ConfigError(f"{src}: unknown key '{dotted}' (allowed: {sorted(allowed)})")
        sub = allowed[k]
        if isinstance(sub, dict):
            if not isinstance(v, Mapping):
                raise ConfigError(f"{src}: key '{dotted}' must be a table")
            reject_unknown(src, v, sub, dotted + ".")


# --------------------------------------------------------------------------------------------
# vehicle


@dataclass(frozen=True)
class Body:
    mass: float          # kg
    Ixx: float           # roll inertia, kg m^2
    Iyy: float           # pitch inertia, kg m^2
    Izz: float           # yaw inertia, kg m^2
    cg_height: float     # height of the centre of gravity above top of rail, m


@dataclass(frozen=True)
class Suspension:
    kx: float; ky: float; kz: float   # N/m, per element (axle box or bogie side)
    cx: float; cy: float; cz: float   # N s/m
    lateral_half_spacing: float       # m, from the vehicle centre line
    height: float                     # m above top of rail


@dataclass(frozen=True)
class VehicleParams:
    name: str
    carbody: Body
    bogie: Body
    wheelset: Body
    wheel_radius: float           # nominal rolling radius R0, m
    primary: Suspension           # per axle box
    secondary: Suspension         # per bogie side
    bogie_half_spacing: float     # lc, m
    half_wheelbase: float         # lt, m
    source: str = ""

    @property
    def static_wheel_load(self) -> float:
        """(Mc + 2 Mt + 4 Mw) g / 8 [N]."""
        return (self.carbody.mass + 2 * self.bogie.mass + 4 * self.wheelset.mass) * G_ACC / 8.0


G_ACC = 9.81  # m/s^2

_BODY_KEYS = {"mass": 0, "Ixx": 0, "Iyy": 0, "Izz": 0, "cg_height": 0}
_SUSP_KEYS = {k: 0 for k in ("kx", "ky", "kz", "cx", "cy", "cz", "lateral_half_spacing", "height")}
_VEHICLE_KEYS = {"name": 0, "source": 0, "notes": 0, "carbody": _BODY_KEYS, "bogie": _BODY_KEYS,
                 "wheelset": {**_BODY_KEYS, "wheel_radius": 0}, "primary": _SUSP_KEYS,
                 "secondary": _SUSP_KEYS,
                 "geometry": {"bogie_half_spacing": 0, "half_wheelbase": 0}}


def _body(src, d, name):
    return Body(*(number(src, d, f"{name}.{k}") for k in ("mass", "Ixx", "Iyy", "Izz")),
                number(src, d, f"{name}.cg_height", "nonnegative"))


def _susp(src, d, name):
    return Suspension(*(number(src, d, f"{name}.{k}") for k in ("kx", "ky", "kz")),
                      *(number(src, d, f"{name}.{k}", "nonnegative") for k in ("cx", "cy", "cz")),
                      number(src, d, f"{name}.lateral_half_spacing"),
                      number(src, d, f"{name}.height"))


def vehicle_from_dict(d: Mapping, src: str) -> VehicleParams:
    reject_unknown(src, d, _VEHICLE_KEYS)
    return VehicleParams(
        name=text(src, d, "name"), carbody=_body(src, d, "carbody"), bogie=_body(src, d, "bogie"),
        wheelset=_body(src, d, "wheelset"), wheel_radius=number(src, d, "wheelset.wheel_radius"),
        primary=_susp(src, d, "primary"), secondary=_susp(src, d, "secondary"),
        bogie_half_spacing=number(src, d, "geometry.bogie_half_spacing"),
        half_wheelbase=number(src, d, "geometry.half_wheelbase"), source=d.get("source", ""))


# --------------------------------------------------------------------------------------------
# track


@dataclass(frozen=True)
class TrackParams:
    name: str
    # rail (one rail), SI
    E: float; I_vertical: float; I_lateral: float; I_torsion: float; GK: float
    rail_mass: float            # kg/m
    rail_density: float         # kg/m^3
    head_height: float          # running surface above the rail's shear centre, m
    foot_depth: float           # rail seat (foot) below the shear centre, m
    rail_half_spacing: float    # lateral distance of each rail centre line from track centre, m
    gauge: float                # m, between gauge faces 14 mm below top of rail
    # fastener / pad, per rail seat
    pad_kz: float; pad_cz: float; pad_ky: float; pad_cy: float; pad_k_roll: float; pad_c_roll: float
    # sleeper (whole)
    sleeper_spacing: float; sleeper_mass: float; sleeper_Ixx: float; sleeper_length: float
    # ballast, per rail seat (block under each rail)
    ballast_mass: float; ballast_kz: float; ballast_cz: float; ballast_ky: float; ballast_cy: float
    ballast_k_shear: float; ballast_c_shear: float; ballast_support_half_spacing: float
    subgrade_kz: float; subgrade_cz: float
    # discretisation
    elements_per_bay: int = 2
    margin: float = 20.0        # m of track ahead of the leading and behind the trailing wheelset
    source: str = ""


_TRACK_SPEC = {
    "rail": {"E": "positive", "I_vertical": "positive", "I_lateral": "positive", "I_torsion": "positive",
             "GK": "positive", "mass_per_m": "positive", "density": "positive", "head_height": "positive",
             "foot_depth": "positive", "half_spacing": "positive"},
    "geometry": {"gauge": "positive"},
    "fastener": {"kz": "positive", "cz": "nonnegative", "ky": "positive", "cy": "nonnegative",
                 "k_roll": "positive", "c_roll": "nonnegative"},
    "sleeper": {"spacing": "positive", "mass": "positive", "Ixx": "positive", "length": "positive"},
    "ballast": {"mass": "positive", "kz": "positive", "cz": "nonnegative", "ky": "positive",
                "cy": "nonnegative", "k_shear": "nonnegative", "c_shear": "nonnegative",
                "support_half_spacing": "positive"},
    "subgrade": {"kz": "positive", "cz": "nonnegative"},
}


def track_from_dict(d: Mapping, src: str) -> TrackParams:
    allowed = {"name": 0, "source": 0, "notes": 0, **{k: dict(v) for k, v in _TRACK_SPEC.items()},
               "discretisation": {"elements_per_bay": 0, "margin": 0}}
    reject_unknown(src, d, allowed)
    v = {f"{s}.{k}": number(src, d, f"{s}.{k}", rule) for s, t in _TRACK_SPEC.items() for k, rule in t.items()}
    epb = integer(src, d, "discretisation.elements_per_bay", minimum=1, default=2)
    return TrackParams(
        name=text(src, d, "name"), E=v["rail.E"], I_vertical=v["rail.I_vertical"],
        I_lateral=v["rail.I_lateral"], I_torsion=v["rail.I_torsion"], GK=v["rail.GK"],
        rail_mass=v["rail.mass_per_m"], rail_density=v["rail.density"], head_height=v["rail.head_height"],
        foot_depth=v["rail.foot_depth"], rail_half_spacing=v["rail.half_spacing"], gauge=v["geometry.gauge"],
        pad_kz=v["fastener.kz"], pad_cz=v["fastener.cz"], pad_ky=v["fastener.ky"], pad_cy=v["fastener.cy"],
        pad_k_roll=v["fastener.k_roll"], pad_c_roll=v["fastener.c_roll"],
        sleeper_spacing=v["sleeper.spacing"], sleeper_mass=v["sleeper.mass"], sleeper_Ixx=v["sleeper.Ixx"],
        sleeper_length=v["sleeper.length"], ballast_mass=v["ballast.mass"], ballast_kz=v["ballast.kz"],
        ballast_cz=v["ballast.cz"], ballast_ky=v["ballast.ky"], ballast_cy=v["ballast.cy"],
        ballast_k_shear=v["ballast.k_shear"], ballast_c_shear=v["ballast.c_shear"],
        ballast_support_half_spacing=v["ballast.support_half_spacing"], subgrade_kz=v["subgrade.kz"],
        subgrade_cz=v["subgrade.cz"], elements_per_bay=epb,
        margin=number(src, d, "discretisation.margin", default=20.0), source=d.get("source", ""))


# --------------------------------------------------------------------------------------------
# irregularity and scenario

SPECTRA = ("none", "german-low", "german-high", "fra-1", "fra-2", "fra-3", "fra-4", "fra-5", "fra-6",
           "china-hsr", "file")
CONTACT_MODELS = ("hertz", "constraint")
# internal step when a scenario gives none: the explicit Hertz coupling needs ~1e-4 s; the implicit
# constraint model is stable and accurate at 2 ms (the seed paper's step)
DEFAULT_DT = {"hertz": 1e-4, "constraint": 2e-3}
NORMAL_LAWS = ("hertz-zhai", "hertz-exact")
CREEP_LAWS = ("kalker-she", "kalker-linear", "fastsim-parabolic", "fastsim-elliptic")
DEFECT_KINDS = ("cosine-pit", "dipped-joint", "lateral-bump")


MAX_DEFECT_DEPTH = 0.050    # m: the bound irregularity samples have too (unit mistakes)
MAX_DEFECT_LENGTH = 50.0    # m: a cosine pit or a dipped joint is a local defect


@dataclass(frozen=True)
class Defect:
    kind: str          # cosine-pit | dipped-joint | lateral-bump
    x: float           # start of the defect along the track, m
    length: float      # cosine pit or lateral bump length L, or half-length of each dipped-joint ramp, m
    depth: float       # m (pit depth d, joint dip depth = alpha_total/2 * length, or the lateral bump's
    #                    amplitude towards the right rail: a kick for stability studies)
    rail: str          # left | right | both


@dataclass(frozen=True)
class IrregularityParams:
    spectrum: str = "none"
    seed: int = 1
    wavelength_min: float = 1.0       # m
    wavelength_max: float = 120.0     # m
    components: tuple[str, ...] = ("vertical", "alignment", "cross_level", "gauge")
    scale: float = 1.0
    sample_spacing: float = 0.05      # m, grid on which the profile is synthesised and interpolated
    mu: float = 0.0                   # m, lateral position of the 3-D peak on the rail head
    sigma: float = math.inf           # m, Gaussian spread across the head; inf = conventional 2-D
    cross_wavelength_max: float = math.inf   # m: only wavelengths up to this vary across the head (3-D);
    #                                          longer ones (track geometry) move the head as a whole
    file: str = ""                    # CSV of measured geometry (spectrum = "file")
    grid_file: str = ""               # CSV of a user grid w(s) across the rail head (overrides mu/sigma)
    defects: tuple[Defect, ...] = ()
    # how a 3-D irregularity meets the wheel: "search" — the contact search on the perturbed head (the
    # contact point migrates across it: the seed paper's model); "nominal" — sampled at the contact point
    # of the unperturbed head, as a vertical displacement there (a model that "only uses the displacement
    # information"): the comparison the seed paper draws
    cross_sampling: str = "search"


COMPONENTS = ("vertical", "alignment", "cross_level", "gauge")
CROSS_SAMPLING = ("search", "nominal")


@dataclass(frozen=True)
class Scenario:
    source: str
    base_dir: Path
    vehicle: VehicleParams
    track: TrackParams
    wheel_profile: Path | str     # a file, or 'conical' / 'conical-1:N'
    rail_profile: Path
    speed_kmh: float
    distance_m: float
    start_x: float
    contact_model: str
    dt: float
    output_interval: float
    normal_contact: str
    creep_law: str
    friction: float
    poisson: float
    youngs_modulus: float
    irregularity: IrregularityParams
    gyroscopic: bool = True        # the spinning wheelsets' roll–yaw coupling I_wy Ω (docs/MODEL.md)
    layout: "TrackLayoutParams" = None   # horizontal alignment; None: tangent track throughout
    creep_speed_floor: float = 5.0  # m/s: creepages are referred to max(V, this) (creep theory has no V = 0)
    rho_inf: float | None = None   # generalized-α's spectral radius at ωΔt → ∞; None: the model's own
    #                                (constraint 0.5, Hertz 0.8; README, Known behaviour: flange impacts)
    raw: dict = field(repr=False, compare=False, default_factory=dict)

    @property
    def speed(self) -> float:
        """m/s"""
        return self.speed_kmh / 3.6

    @property
    def duration(self) -> float:
        """Simulated time to cover distance_m [s]."""
        return self.distance_m / self.speed if self.speed > 0 else self.distance_m


_SCENARIO_KEYS = {
    "name": 0, "description": 0, "vehicle": 0, "track": 0, "wheel_profile": 0, "rail_profile": 0,
    "speed_kmh": 0, "distance_m": 0, "start_x": 0, "contact_model": 0, "dt": 0, "output_interval": 0,
    "normal_contact": 0, "creep_law": 0, "friction": 0, "poisson": 0, "youngs_modulus": 0, "gyroscopic": 0, "creep_speed_floor": 0,
    "rho_inf": 0,
    "layout": {"start_x": 0, "segments": 0, "file": 0},
    "irregularity": {"spectrum": 0, "seed": 0, "wavelength_min": 0, "wavelength_max": 0, "components": 0,
                     "scale": 0, "sample_spacing": 0, "mu": 0, "sigma": 0, "cross_wavelength_max": 0,
                     "cross_sampling": 0,
                     "file": 0, "grid_file": 0,
                     "defects": 0},
}


def _irregularity(src: str, d: Mapping) -> IrregularityParams:
    k = "irregularity"
    spectrum = choice(src, d, f"{k}.spectrum", SPECTRA, default="none")
    comps = d.get(k, {}).get("components", list(COMPONENTS))
    if not isinstance(comps, list) or any(c not in COMPONENTS for c in comps):
        raise ConfigError(f"{src}: key '{k}.components' must be a list drawn from {list(COMPONENTS)}, got {comps!r}")
    wl_min = number(src, d, f"{k}.wavelength_min", default=1.0)
    wl_max = number(src, d, f"{k}.wavelength_max", default=120.0)
    if wl_max <= wl_min:
        raise ConfigError(f"{src}: key '{k}.wavelength_max' ({wl_max}) must exceed '{k}.wavelength_min' ({wl_min})")
    spacing = number(src, d, f"{k}.sample_spacing", default=0.05)
    if spacing > wl_min / 4:
        raise ConfigError(f"{src}: key '{k}.sample_spacing' ({spacing} m) must be <= wavelength_min/4 "
                          f"({wl_min / 4} m) to resolve the band")
    sig = d.get(k, {}).get("sigma", "inf")
    sigma = math.inf if sig in ("inf", "infinity") else number(src, d, f"{k}.sigma")
    cwl = d.get(k, {}).get("cross_wavelength_max", "inf")
    cross_wl = math.inf if cwl in ("inf", "infinity") else number(src, d, f"{k}.cross_wavelength_max")
    file = text(src, d, f"{k}.file", default="-")
    if spectrum == "file" and file == "-":
        raise ConfigError(f"{src}: key '{k}.file' is required when '{k}.spectrum' = \"file\"")
    defects = []
    raw = d.get(k, {}).get("defects", [])
    if not isinstance(raw, list):
        raise ConfigError(f"{src}: key '{k}.defects' must be an array of tables")
    for i, dd in enumerate(raw):
        pre = f"{k}.defects[{i}]"
        if not isinstance(dd, Mapping):
            raise ConfigError(f"{src}: key '{pre}' must be a table")
        reject_unknown(src, dd, {"kind": 0, "x": 0, "length": 0, "depth": 0, "rail": 0}, pre + ".")
        kind = choice(src, dd, "kind", DEFECT_KINDS, label=f"{pre}.kind")
        defect = Defect(kind=kind,
                        x=number(src, dd, "x", "finite", label=f"{pre}.x"),
                        length=number(src, dd, "length", "positive", label=f"{pre}.length"),
                        # a lateral bump's amplitude is signed (+ towards the right rail); a pit's depth is not
                        depth=number(src, dd, "depth", "finite" if kind == "lateral-bump" else "nonnegative",
                                     label=f"{pre}.depth"),
                        rail=choice(src, dd, "rail", ("left", "right", "both"), default="both",
                                    label=f"{pre}.rail"))
        if abs(defect.depth) > MAX_DEFECT_DEPTH:
            raise ConfigError(f"{src}: key '{pre}.depth' = {defect.depth} m is beyond any track defect "
                              f"(> {MAX_DEFECT_DEPTH * 1e3:.0f} mm): depths are in metres — millimetres by mistake?")
        if defect.length > MAX_DEFECT_LENGTH:
            raise ConfigError(f"{src}: key '{pre}.length' = {defect.length} m is longer than a local defect "
                              f"(> {MAX_DEFECT_LENGTH:.0f} m; longer waves belong in the irregularity spectrum)")
        defects.append(defect)
    return IrregularityParams(
        spectrum=spectrum, seed=integer(src, d, f"{k}.seed", default=1), wavelength_min=wl_min,
        wavelength_max=wl_max, components=tuple(comps),
        scale=number(src, d, f"{k}.scale", "nonnegative", default=1.0), sample_spacing=spacing,
        mu=number(src, d, f"{k}.mu", "finite", default=0.0), sigma=sigma, cross_wavelength_max=cross_wl,
        file="" if file == "-" else file, grid_file=text(src, d, f"{k}.grid_file", default="-").strip("-"),
        defects=tuple(defects),
        cross_sampling=choice(src, d.get(k, {}), "cross_sampling", CROSS_SAMPLING, default="search",
                              label=f"{k}.cross_sampling"))


# --------------------------------------------------------------------------------------------
# horizontal alignment (curves)

LAYOUT_KINDS = ("tangent", "transition", "curve")
MAX_CANT = 0.200            # m: EN 13803 allows up to 180–200 mm; Chinese high-speed lines 175 mm
MIN_RADIUS = 100.0          # m: below it (tram and yard track) the track frame's small angles and the
#                             contact geometry's ±lateral range no longer hold


@dataclass(frozen=True)
class TrackLayoutParams:
    """The track centre line as breakpoints of piecewise-linear curvature and cant along x.

    ``x`` [m] (increasing), ``curvature`` [1/m] (right-hand curve positive), ``cant`` [m] signed like the
    curvature: positive raises the left rail, i.e. the outer rail of a right-hand curve. Between
    breakpoints both are linear (a clothoid with a linear cant ramp); before the first and after the last
    breakpoint they keep their end values.
    """
    x: tuple[float, ...]
    curvature: tuple[float, ...]
    cant: tuple[float, ...]

    @property
    def is_tangent(self) -> bool:
        return not any(self.curvature) and not any(self.cant)


def _layout(src: str, d: Mapping, base_dir: Path) -> TrackLayoutParams | None:
    """``[layout]``: ``segments`` (an array of tables ``{kind, length, radius, cant}``) from ``start_x``, or
    ``file`` (CSV x, curvature, cant). Checked: lengths > 0, |R| ≥ MIN_RADIUS, 0 ≤ cant ≤ MAX_CANT,
    curvature and cant continuous at every joint (a curve is entered through a transition)."""
    lay = d.get("layout")
    if lay is None:
        return None
    if not isinstance(lay, Mapping):
        raise ConfigError(f"{src}: key 'layout' must be a table")
    has_file, has_segments = "file" in lay, "segments" in lay
    if has_file == has_segments:
        raise ConfigError(f"{src}: key 'layout' needs exactly one of 'layout.segments' and 'layout.file'")
    if has_file:
        path = Path(text(src, d, "layout.file"))
        return read_layout_csv(path if path.is_absolute() else base_dir / path)
    x0 = number(src, d, "layout.start_x", "finite", default=0.0)
    raw = lay["segments"]
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{src}: key 'layout.segments' must be a non-empty array of tables")
    # each segment's own end values (curvature, cant); a transition's come from its neighbours
    kinds, lengths, ends = [], [], []
    for i, seg in enumerate(raw):
        pre = f"layout.segments[{i}]"
        if not isinstance(seg, Mapping):
            raise ConfigError(f"{src}: key '{pre}' must be a table")
        kind = choice(src, seg, "kind", LAYOUT_KINDS, label=f"{pre}.kind")
        allowed = {"kind": 0, "length": 0, **({"radius": 0, "cant": 0} if kind == "curve" else {})}
        reject_unknown(src, seg, allowed, pre + ".")
        lengths.append(number(src, seg, "length", label=f"{pre}.length"))
        kinds.append(kind)
        if kind == "curve":
            R = number(src, seg, "radius", "finite", label=f"{pre}.radius")
            if abs(R) < MIN_RADIUS:
                raise ConfigError(f"{src}: key '{pre}.radius' = {R:g} m: |R| must be >= {MIN_RADIUS:g} m (tighter "
                                  "curves are outside the model's track frame and contact geometry)")
            h = number(src, seg, "cant", "nonnegative", default=0.0, label=f"{pre}.cant")
            if h > MAX_CANT:
                raise ConfigError(f"{src}: key '{pre}.cant' = {h:g} m exceeds {MAX_CANT:g} m (in metres: 150 mm "
                                  "is 0.150)")
            ends.append((1.0 / R, math.copysign(h, R)))
        else:
            ends.append((0.0, 0.0) if kind == "tangent" else None)
    for i, kind in enumerate(kinds):
        if kind == "transition":
            before = ends[i - 1] if i > 0 else (0.0, 0.0)
            after = ends[i + 1] if i + 1 < len(kinds) else (0.0, 0.0)
            if before is None or after is None:
                raise ConfigError(f"{src}: layout.segments[{i}] (transition) must lie between a tangent or curve "
                                  "on each side, not another transition")
        elif i > 0 and kinds[i - 1] != "transition" and ends[i - 1] != ends[i]:
            raise ConfigError(f"{src}: layout.segments[{i}] ({kind}) follows layout.segments[{i - 1}] "
                              f"({kinds[i - 1]}) with a jump in curvature or cant "
                              f"({ends[i - 1][0]:.6g} → {ends[i][0]:.6g} 1/m, {ends[i - 1][1]:g} → {ends[i][1]:g} m): "
                              "put a transition between them")
    # breakpoints: the start and end of every constant segment, joined linearly across transitions
    xs, ks, hs = [], [], []
    x = x0
    first = ends[0] if ends[0] is not None else (0.0, 0.0)
    xs.append(x)
    ks.append(first[0])
    hs.append(first[1])
    for i, (kind, L) in enumerate(zip(kinds, lengths)):
        x += L
        if kind == "transition":
            k, h = ends[i + 1] if i + 1 < len(kinds) else (0.0, 0.0)
        else:
            k, h = ends[i]
        xs.append(x)
        ks.append(k)
        hs.append(h)
    return TrackLayoutParams(tuple(xs), tuple(ks), tuple(hs))


def read_layout_csv(path: Path) -> TrackLayoutParams:
    """A layout CSV as track databases deliver it: a header line ``x,curvature,cant`` (any order) and rows
    of x [m] (increasing), curvature [1/m] (right-hand +) and cant [m] (signed like the curvature: + raises
    the left rail). Every value is checked; the error names the file, line and column."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise ConfigError(f"{path}: layout file not found") from None
    except (UnicodeDecodeError, OSError) as exc:
        raise ConfigError(f"{path}: layout file cannot be read as UTF-8 text ({exc})") from None
    rows = [(n, ln) for n, ln in enumerate(lines, 1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise ConfigError(f"{path}: layout file is empty")
    header = [h.strip() for h in rows[0][1].split(",")]
    need = ("x", "curvature", "cant")
    missing = [h for h in need if h not in header]
    if missing:
        raise ConfigError(f"{path}: line {rows[0][0]}: header must name the columns {list(need)}; missing {missing}")
    cols = [header.index(h) for h in need]
    data = []
    for n, ln in rows[1:]:
        cells = [c.strip() for c in ln.split(",")]
        if len(cells) != len(header):
            raise ConfigError(f"{path}: line {n}: {len(cells)} values, the header has {len(header)}")
        vals = []
        for name, c in zip(need, cols):
            try:
                v = float(cells[c])
            except ValueError:
                raise ConfigError(f"{path}: line {n}: {name} {cells[c]!r} is not a number") from None
            if not math.isfinite(v):
                raise ConfigError(f"{path}: line {n}: {name} must be finite, got {v}")
            vals.append(v)
        x, k, h = vals
        if data and x <= data[-1][0]:
            raise ConfigError(f"{path}: line {n}: x = {x:g} m does not increase (previous {data[-1][0]:g} m)")
        if k != 0.0 and abs(1.0 / k) < MIN_RADIUS:
            raise ConfigError(f"{path}: line {n}: curvature {k:g} 1/m is a radius under {MIN_RADIUS:g} m")
        if abs(h) > MAX_CANT:
            raise ConfigError(f"{path}: line {n}: cant {h:g} m exceeds ±{MAX_CANT:g} m (in metres: 150 mm is 0.150)")
        data.append((x, k, h))
    if len(data) < 2:
        raise ConfigError(f"{path}: layout file needs at least two rows of x, curvature, cant")
    xs, ks, hs = zip(*data)
    return TrackLayoutParams(tuple(xs), tuple(ks), tuple(hs))


def parse_override(assignment: str) -> tuple[str, Any]:
    """``key.sub=value`` -> (dotted key, value); value is read as a TOML literal, else as a string."""
    if "=" not in assignment:
        raise ConfigError(f"override '{assignment}' must look like key=value")
    key, value = assignment.split("=", 1)
    key = key.strip()
    if "\n" in assignment or "\r" in assignment:
        raise ConfigError(f"override {assignment!r}: one key=value per --set, without line breaks")
    if not key:
        raise ConfigError(f"override '{assignment}' has no key before '='")
    try:
        doc = tomllib.loads(f"v = {value}")
        parsed = doc["v"] if list(doc) == ["v"] else value.strip()
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


def apply_overrides(data: dict, overrides: Mapping[str, Any] | list[str]) -> dict:
    out = copy.deepcopy(data)
    items = [parse_override(o) for o in overrides] if isinstance(overrides, list) else list(overrides.items())
    for key, value in items:
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override '{key}': '{p}' is not a table")
        node[parts[-1]] = value
    return out


def scenario_from_dict(d: Mapping, src: str = "<scenario>", base_dir: Path | None = None,
                       models_root: Path | None = None) -> Scenario:
    base_dir = base_dir or Path.cwd()
    root = models_root
    reject_unknown(src, d, _SCENARIO_KEYS)
    vpath = _resolve("vehicles", text(src, d, "vehicle", default="crh"), ".toml", base_dir, root)
    tpath = _resolve("tracks", text(src, d, "track", default="zhai-ballasted"), ".toml", base_dir, root)
    wheel_name = text(src, d, "wheel_profile", default="MBench_S1002_v3")
    wheel = wheel_name if wheel_name.startswith("conical") else _resolve("profiles", wheel_name, ".prw", base_dir, root)
    rail = _resolve("profiles", text(src, d, "rail_profile", default="MBench_UIC60_v3"), ".prr", base_dir, root)
    contact_model = choice(src, d, "contact_model", CONTACT_MODELS, default="constraint")
    dt_default = DEFAULT_DT[contact_model]
    dt = number(src, d, "dt", default=dt_default)
    if dt > 0.01:
        raise ConfigError(f"{src}: key 'dt' ({dt} s) is larger than 0.01 s, beyond any stable use of this model")
    out_int = number(src, d, "output_interval", default=max(1e-3, dt))
    if out_int < dt * (1 - 1e-9):
        raise ConfigError(f"{src}: key 'output_interval' ({out_int}) must be >= 'dt' ({dt})")
    irr = _irregularity(src, d)
    if irr.spectrum == "file" and not Path(irr.file).is_absolute():
        irr = dataclasses.replace(irr, file=str(base_dir / irr.file))
    if irr.grid_file and not Path(irr.grid_file).is_absolute():
        irr = dataclasses.replace(irr, grid_file=str(base_dir / irr.grid_file))
    scenario = Scenario(
        source=src, base_dir=base_dir,
        vehicle=vehicle_from_dict(read_toml(vpath), str(vpath)),
        track=track_from_dict(read_toml(tpath), str(tpath)),
        wheel_profile=wheel, rail_profile=rail,
        speed_kmh=number(src, d, "speed_kmh", "nonnegative", default=200.0),
        distance_m=number(src, d, "distance_m", default=100.0),
        start_x=number(src, d, "start_x", "finite", default=0.0),
        contact_model=contact_model, dt=dt, output_interval=out_int,
        normal_contact=choice(src, d, "normal_contact", NORMAL_LAWS, default="hertz-zhai"),
        creep_law=choice(src, d, "creep_law", CREEP_LAWS, default="kalker-she"),
        friction=number(src, d, "friction", default=0.3),
        poisson=number(src, d, "poisson", "fraction", default=0.3),
        youngs_modulus=number(src, d, "youngs_modulus", default=2.1e11),
        irregularity=irr, gyroscopic=flag(src, d, "gyroscopic", True),
        creep_speed_floor=number(src, d, "creep_speed_floor", default=5.0),
        rho_inf=_rho_inf(src, d, contact_model),
        layout=_layout(src, d, base_dir), raw=dict(d))
    _check_physical_ranges(src, d)          # after the keys' own checks (a negative speed says so first)
    return scenario


def _rho_inf(src: str, d: Mapping, contact_model: str) -> float | None:
    """The scenario's ``rho_inf`` (generalized-α, 0 … 1), or None for the model's own."""
    if "rho_inf" not in d:
        return None
    rho = number(src, d, "rho_inf", "nonnegative")
    if rho > 1.0:
        raise ConfigError(f"{src}: key 'rho_inf' must lie in [0, 1] (generalized-α's spectral radius at "
                          f"infinite frequency), got {rho}")
    if contact_model == "constraint" and rho >= 1.0:
        raise ConfigError(f"{src}: key 'rho_inf' = 1 (the trapezoidal rule) is unstable with the rigid contact's "
                          "index-3 constraint; use < 1 (the model's own is 0.5)")
    return rho


# Physical ranges a scenario must stay in, with the reason (a value outside is a typo or a unit mistake
# far more often than an intended case): (key, low, high, why)
PHYSICAL_RANGES = (
    ("friction", 0.0, 1.0, "a wheel–rail friction coefficient lies within 0…1 (dry steel ≈ 0.3–0.5)"),
    ("speed_kmh", 0.0, 600.0, "no wheel–rail vehicle runs above 600 km/h (the rail speed record is 575 km/h)"),
    ("irregularity.mu", -0.040, 0.040, "the 3-D peak position lies on the rail head, within ±40 mm of its "
                                       "profile origin (in metres: 7.2 mm is 0.0072)"),
)


def _check_physical_ranges(src: str, d: Mapping) -> None:
    for key, lo, hi, why in PHYSICAL_RANGES:
        try:
            v = _get(d, key)
        except KeyError:
            continue
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not (lo <= v <= hi):
            raise ConfigError(f"{src}: key '{key}' = {v} is outside {lo:g} … {hi:g}: {why}")


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | list[str] | None = None,
                  models_root: Path | None = None) -> Scenario:
    """Load a scenario file (or preset name from models/scenarios/) and apply dotted overrides.

    ``models_root`` replaces the package's model data folder (the FMU passes its own resources).
    """
    path = _resolve("scenarios", str(name_or_path), ".toml", Path.cwd(), models_root)
    data = read_toml(path)
    if overrides:
        data = _model_step_follows_the_model(data, apply_overrides(data, overrides), overrides)
    return scenario_from_dict(data, str(path), path.parent, models_root)


# the Hertz model's explicit coupling: accurate at 1e-4 s, unstable from 2e-4 s (example4, README)
HERTZ_DT_STABLE = 1e-4


def _model_step_follows_the_model(before: dict, after: dict, overrides) -> dict:
    """An override that switches the contact model and sets no ``dt`` takes the new model's own step when
    the scenario's step is beyond it (a constraint scenario's 2 ms made the Hertz model diverge 12 ms in,
    reported as a derailment); an explicit ``dt`` is kept as given."""
    keys = {parse_override(o)[0] for o in overrides} if isinstance(overrides, list) else set(overrides)
    model = after.get("contact_model", "constraint")
    if ("contact_model" in keys and "dt" not in keys and model == "hertz" and model != before.get("contact_model")
            and isinstance(after.get("dt"), (int, float)) and after["dt"] > HERTZ_DT_STABLE):
        after = dict(after)
        after.pop("dt")
        if isinstance(after.get("output_interval"), (int, float)) and after["output_interval"] < DEFAULT_DT[model]:
            after.pop("output_interval")
    return after
