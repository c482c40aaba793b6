"""The station configuration: one typed, validated object loaded once from TOML.

`load_config(path | None) -> StationConfig` (None = the shipped default,
`snp_host/station.toml`). Every key is checked at load: unknown keys, wrong types and
out-of-range values raise `ConfigError` (a ValueError) naming the key, e.g.
`gripper.max_aperture_mm: must be <= 200, got 500`. Nothing else in the code reads
configuration files or the environment.

Overrides for tests and tools: `load_config(path, overrides={"gripper.open_speed_mm_s": 30})`
or `dataclasses.replace` on the frozen sections.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


def _rng(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
         choices: tuple[str, ...] | None = None, length: int | None = None) -> dict[str, Any]:
    return {"lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "length": length}


def _f(default: Any, **meta: Any) -> Any:
    if isinstance(default, list | tuple):
        return field(default_factory=lambda: tuple(default), metadata=_rng(**meta))
    return field(default=default, metadata=_rng(**meta))


@dataclass(frozen=True)
class Geometry:
    safe_z_mm: float = _f(150.0, lo=0.0, hi=1000.0, lo_open=True)
    camera_height_mm: float = _f(600.0, lo=100.0, hi=3000.0)
    picking_area_center_mm: tuple[float, ...] = _f((0.0, 0.0), length=2)
    picking_area_size_mm: tuple[float, ...] = _f((300.0, 250.0), lo=1.0, length=2)
    container_center_mm: tuple[float, ...] = _f((0.0, 0.0), length=2)
    container_size_mm: tuple[float, ...] = _f((128.0, 106.0, 20.0), lo=1.0, length=3)
    return_box_size_mm: tuple[float, ...] = _f((180.0, 135.0, 70.0), lo=1.0, length=3)
    tray_center_mm: tuple[float, ...] = _f((320.0, 0.0), length=2)
    tray_size_mm: tuple[float, ...] = _f((150.0, 150.0, 30.0), lo=1.0, length=3)
    drop_z_mm: float = _f(150.0, lo=0.0, hi=1000.0)
    park_xy_mm: tuple[float, ...] = _f((320.0, 0.0), length=2)  # out of the camera's view of the pile
    approach_clearance_mm: float = _f(30.0, lo=0.0, hi=1000.0)  # fast down to this above the pile top


@dataclass(frozen=True)
class GripperConfig:
    plate_width_mm: float = _f(40.0, lo=1.0, hi=200.0)
    plate_thickness_mm: float = _f(3.0, lo=0.1, hi=50.0)
    max_aperture_mm: float = _f(71.12, lo=1.0, hi=200.0)
    min_aperture_mm: float = _f(0.0, lo=0.0, hi=200.0)
    open_speed_mm_s: float = _f(60.0, lo=0.0, hi=1000.0, lo_open=True)
    close_speed_mm_s: float = _f(40.0, lo=0.0, hi=1000.0, lo_open=True)
    spread_dwell_s: float = _f(0.3, lo=0.0, hi=30.0)
    grasp_close_mm: float = _f(0.0, lo=0.0, hi=200.0)
    partial_open_step_mm: float = _f(4.0, lo=0.0, hi=50.0, lo_open=True)
    aperture_tolerance_mm: float = _f(1.5, lo=0.0, hi=20.0, lo_open=True)
    # Simulator only: the plate faces' contacts as springs of this stiffness (0 = rigid), a
    # staple leg's give at the plates (sim/README.md, "Soft plate faces").
    sim_plate_contact_n_per_mm: float = _f(0.0, lo=0.0, hi=100.0)


@dataclass(frozen=True)
class ArmConfig:
    travel_speed_mm_s: float = _f(250.0, lo=0.0, hi=5000.0, lo_open=True)
    descend_speed_mm_s: float = _f(80.0, lo=0.0, hi=5000.0, lo_open=True)
    # The descent is guarded: it stops where the plates bear this upward force (0 = not
    # guarded, the plates are driven to the insertion depth whatever is under them).
    descend_stop_force_n: float = _f(10.0, lo=0.0, hi=200.0)
    lift_speed_mm_s: float = _f(80.0, lo=0.0, hi=5000.0, lo_open=True)
    shake_amplitude_mm: float = _f(4.0, lo=0.0, hi=50.0)
    shake_cycles: int = _f(3, lo=0, hi=50)


@dataclass(frozen=True)
class ScaleConfig:
    window_s: float = _f(0.5, lo=0.0, hi=30.0, lo_open=True)
    settle_std_g: float = _f(0.05, lo=0.0, hi=100.0, lo_open=True)
    timeout_s: float = _f(5.0, lo=0.0, hi=120.0, lo_open=True)
    weigh_held_open_loop: bool = _f(False)  # also weigh the held portion in FP/GI/SnP (needs a pile scale)
    # A held weighing that does not settle (material hanging from the plates still lying on
    # the pile, as rocket leaves do) raises the plates this much and weighs again, up to
    # held_lift_max_z_mm (plate tips); below the top a reading gets held_lift_after_s to
    # settle, at the top timeout_s. Step 0 = never: the trial ends scale_not_settled.
    held_lift_step_mm: float = _f(60.0, lo=0.0, hi=500.0)
    held_lift_max_z_mm: float = _f(330.0, lo=0.0, hi=1000.0, lo_open=True)
    held_lift_after_s: float = _f(1.0, lo=0.0, hi=120.0, lo_open=True)  # unsettled this long below the top: lift


@dataclass(frozen=True)
class CameraConfig:
    width_px: int = _f(640, lo=16, hi=8192)
    height_px: int = _f(480, lo=16, hi=8192)
    fps: int = _f(15, lo=1, hi=300)
    sim_depth_noise: bool = _f(False)  # simulated camera only: stereo depth noise and holes


@dataclass(frozen=True)
class PlannerConfig:
    orientations: int = _f(16, lo=1, hi=360)
    gaussian_sigma_mm: float = _f(10.0, lo=0.0, hi=200.0, lo_open=True)
    noise_mm: float = _f(2.0, lo=0.0, hi=50.0)
    insertion_mm: float = _f(15.0, lo=0.0, hi=500.0)  # 0 = down to the pile's floor
    min_tip_z_mm: float = _f(1.5, lo=0.0, hi=100.0)    # plate tips never lower (floor clearance)
    roi_margin_mm: float = _f(4.0, lo=0.0, hi=100.0)   # pile region shrunk by this (walls)


@dataclass(frozen=True)
class VibratorConfig:
    duty: float = _f(1.0, lo=0.0, hi=1.0)
    duration_s: float = _f(10.0, lo=0.0, hi=600.0)


@dataclass(frozen=True)
class Limits:
    target_mass_min_g: float = _f(0.5, lo=0.0, hi=10000.0, lo_open=True)
    target_mass_max_g: float = _f(60.0, lo=0.0, hi=10000.0, lo_open=True)
    aperture_min_mm: float = _f(10.0, lo=0.0, hi=200.0)
    aperture_max_mm: float = _f(71.12, lo=0.0, hi=200.0, lo_open=True)
    closed_loop_tolerance_g: float = _f(0.5, lo=0.0, hi=1000.0, lo_open=True)
    closed_loop_max_actions: int = _f(6, lo=1, hi=100)
    # A pick that overshot caps the portion's later picks this much narrower (0 = off; off by
    # default: s12-closed-loop-v2-nocap measured no gain from 10 mm, docs/results.md).
    closed_loop_repick_shrink_mm: float = _f(0.0, lo=0.0, hi=200.0)
    # The closed loop's first pick when no mass model sizes it (a new material); its later
    # picks are then sized from the portion's own picks (mass held per mm of aperture).
    closed_loop_start_aperture_mm: float = _f(40.0, lo=0.0, hi=200.0, lo_open=True)
    # The first pick aims at this share of the target: an overshoot costs returns that on
    # herbs let all go, a shortfall one top-up (1 = aim at the target; 0.6 measured no
    # better on plastic herbs, s20-learning-herbs-aimlow in docs/results.md).
    closed_loop_first_fraction: float = _f(1.0, lo=0.0, hi=1.0, lo_open=True)

    def clamp_aperture_mm(self, aperture_mm: float) -> float:
        """The nearest aperture a pick may use."""
        return min(max(aperture_mm, self.aperture_min_mm), self.aperture_max_mm)


@dataclass(frozen=True)
class Material:
    protrusion_mm: float = _f(0.0, lo=0.0, hi=200.0)
    pile_mass_g: float = _f(30.0, lo=0.0, hi=10000.0, lo_open=True)
    pile: str = _f("area", choices=("area", "container"))
    spread_scale: float = _f(1.0, lo=0.0, hi=10.0, lo_open=True)
    insertion_mm: float | None = _f(None, lo=0.0, hi=500.0)  # overrides planner.insertion_mm
    # Simulator only: herb stems as this many jointed pieces (1 = rigid) of this bending
    # stiffness EI (sim/README.md, "Flexible stems").
    sim_stem_pieces: int = _f(1, lo=1, hi=8)
    sim_stem_rigidity_n_m2: float = _f(1.19e-4, lo=0.0, hi=1.0, lo_open=True)
    # Simulator only: the staple wire / stem diameter, when not the material's built-in (the
    # simulated staples are 1.5 mm wire for stability, thicker than real: sim/README.md).
    sim_wire_mm: float | None = _f(None, lo=0.3, hi=10.0)


@dataclass(frozen=True)
class StationConfig:
    geometry: Geometry = field(default_factory=Geometry)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    vibrator: VibratorConfig = field(default_factory=VibratorConfig)
    limits: Limits = field(default_factory=Limits)
    materials: dict[str, Material] = field(default_factory=dict)
    source: str = "<defaults>"

    def material(self, name: str) -> Material:
        """The named material; ConfigError listing the known ones otherwise."""
        try:
            return self.materials[name]
        except KeyError:
            known = ", ".join(sorted(self.materials)) or "none"
            raise ConfigError(f"materials: unknown material {name!r} (known: {known})") from None

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON-serialisable), e.g. for the service's `config` query."""
        return dataclasses.asdict(self)


_SECTIONS = {f.name: f for f in fields(StationConfig) if f.name not in ("materials", "source")}


def _check_value(key: str, value: Any, tp: Any, meta: dict[str, Any]) -> Any:
    if isinstance(tp, types.UnionType):  # `float | None`: absent in TOML = None, else the type
        tp = next(a for a in get_args(tp) if a is not type(None))
    if get_origin(tp) is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: expected a list of numbers, got {value!r}")
        if meta.get("length") is not None and len(value) != meta["length"]:
            raise ConfigError(f"{key}: expected {meta['length']} numbers, got {len(value)}")
        elem = get_args(tp)[0]
        return tuple(_check_value(f"{key}[{i}]", v, elem, meta) for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{key}: must be finite, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        if meta.get("choices") and value not in meta["choices"]:
            raise ConfigError(f"{key}: must be one of {', '.join(meta['choices'])}, got {value!r}")
        return value
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value <= lo if meta.get("lo_open") else value < lo):
        raise ConfigError(f"{key}: must be {'>' if meta.get('lo_open') else '>='} {lo:g}, got {value!r}")
    if hi is not None and value > hi:
        raise ConfigError(f"{key}: must be <= {hi:g}, got {value!r}")
    return value


def _build(cls: type, prefix: str, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(f"{prefix}: expected a table, got {table!r}")
    hints = get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(f"{prefix}.{unknown[0]}: unknown key (known: {', '.join(known)})")
    kwargs = {name: _check_value(f"{prefix}.{name}", v, hints[name], dict(known[name].metadata))
              for name, v in table.items()}
    return cls(**kwargs)


def _cross_check(cfg: StationConfig) -> None:
    g, lim = cfg.gripper, cfg.limits
    if g.min_aperture_mm >= g.max_aperture_mm:
        raise ConfigError(f"gripper.min_aperture_mm: must be < gripper.max_aperture_mm ({g.max_aperture_mm:g}), got {g.min_aperture_mm:g}")
    if lim.aperture_max_mm > g.max_aperture_mm:
        raise ConfigError(f"limits.aperture_max_mm: must be <= gripper.max_aperture_mm ({g.max_aperture_mm:g}), got {lim.aperture_max_mm:g}")
    if lim.aperture_min_mm >= lim.aperture_max_mm:
        raise ConfigError(f"limits.aperture_min_mm: must be < limits.aperture_max_mm ({lim.aperture_max_mm:g}), got {lim.aperture_min_mm:g}")
    if lim.target_mass_min_g >= lim.target_mass_max_g:
        raise ConfigError(f"limits.target_mass_min_g: must be < limits.target_mass_max_g ({lim.target_mass_max_g:g}), got {lim.target_mass_min_g:g}")
    if g.grasp_close_mm >= lim.aperture_min_mm and lim.aperture_min_mm > 0:
        raise ConfigError(f"gripper.grasp_close_mm: must be < limits.aperture_min_mm ({lim.aperture_min_mm:g}), got {g.grasp_close_mm:g}")
    if cfg.geometry.drop_z_mm > cfg.geometry.safe_z_mm:
        raise ConfigError(f"geometry.drop_z_mm: must be <= geometry.safe_z_mm ({cfg.geometry.safe_z_mm:g}), got {cfg.geometry.drop_z_mm:g}")
    if cfg.scale.held_lift_step_mm > 0 and cfg.scale.held_lift_max_z_mm < cfg.geometry.safe_z_mm:
        raise ConfigError(f"scale.held_lift_max_z_mm: must be >= geometry.safe_z_mm ({cfg.geometry.safe_z_mm:g}), got {cfg.scale.held_lift_max_z_mm:g}")


def _set_override(data: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{dotted}: cannot override inside a non-table")
    node[parts[-1]] = value


def config_from_dict(data: dict[str, Any], source: str = "<dict>") -> StationConfig:
    """Validate plain data (as parsed from TOML) into a StationConfig."""
    unknown = sorted(set(data) - set(_SECTIONS) - {"materials"})
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown section (known: {', '.join([*_SECTIONS, 'materials'])})")
    kwargs: dict[str, Any] = {}
    for name in _SECTIONS:
        cls = get_type_hints(StationConfig)[name]
        kwargs[name] = _build(cls, name, data.get(name, {}))
    mats = data.get("materials", {})
    if not isinstance(mats, dict):
        raise ConfigError(f"materials: expected a table, got {mats!r}")
    kwargs["materials"] = {n: _build(Material, f"materials.{n}", t) for n, t in mats.items()}
    cfg = StationConfig(**kwargs, source=source)
    _cross_check(cfg)
    return cfg


DEFAULT_CONFIG_NAME = "station.toml"


def load_config(path: str | Path | None = None,
                overrides: dict[str, Any] | None = None) -> StationConfig:
    """Load and validate a station config; None loads the shipped default."""
    if path is None:
        # Shipped as package data next to this module.
        text = (Path(__file__).parent / DEFAULT_CONFIG_NAME).read_text("utf-8")
        source = f"<package>/{DEFAULT_CONFIG_NAME}"
    else:
        text = Path(path).read_text("utf-8")  # OSError for a missing file: reported by the CLI
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    for dotted, value in (overrides or {}).items():
        _set_override(data, dotted, value)
    return config_from_dict(data, source=source)
