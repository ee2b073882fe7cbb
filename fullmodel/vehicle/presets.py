"""Vehicle presets: TOML files in which every value states its source.

A leaf of a preset is an inline table ``{ value = ..., unit = "...", source = "...", ... }``
with ``source`` one of ``"paper"`` or ``"derived"`` (then ``ref`` says where from) or
``"assumed"`` (then ``why`` gives the reasoning). :func:`load_vehicle` checks all of it and
returns a :class:`~fullmodel.vehicle.parameters.Vehicle` whose ``sources`` maps each dotted
field name (``"geometry.cog_height"``) to its provenance.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from fullmodel.errors import UnknownNameError, VehicleError, close_matches_hint
from fullmodel.vehicle.parameters import (
    Aerodynamics,
    AntiRollBar,
    AxleKinematics,
    AxlePowertrain,
    AxleSuspension,
    AxleTires,
    Brakes,
    Geometry,
    KinematicTable,
    MassProperties,
    MotorAndGearbox,
    Powertrain,
    Vehicle,
)

__all__ = ["load_vehicle", "preset_values", "preset_names", "kinematics_from_gains", "DATA_DIR"]

DATA_DIR = Path(str(resources.files("fullmodel") / "data"))
SOURCES = ("paper", "derived", "assumed")

# preset section -> (dataclass, vehicle field)
_SECTIONS = {
    "mass": (MassProperties, "mass"),
    "geometry": (Geometry, "geometry"),
    "suspension.front": (AxleSuspension, "suspension_front"),
    "suspension.rear": (AxleSuspension, "suspension_rear"),
    "antiroll.front": (AntiRollBar, "antiroll_front"),
    "antiroll.rear": (AntiRollBar, "antiroll_rear"),
    "aero": (Aerodynamics, "aero"),
    "brakes": (Brakes, "brakes"),
}
_KINEMATIC_GAINS = (
    "static_camber",
    "camber_gain",
    "camber_steer_gain",
    "static_toe",
    "toe_gain",
    "steering_ratio",
    "ackermann",
    "jounce_range",
    "steer_range",
)


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    return sorted(p.stem for p in (DATA_DIR / "vehicles").glob("*.toml"))


def _resolve(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise VehicleError(f"{path}: vehicle file not found")
        return path
    names = preset_names()
    if str(name_or_path) not in names:
        raise UnknownNameError(
            f"unknown vehicle preset {str(name_or_path)!r}; "
            f"{close_matches_hint(str(name_or_path), names)}"
        )
    return DATA_DIR / "vehicles" / f"{name_or_path}.toml"


class _Reader:
    """Reads leaves with provenance from one preset file, remembering the sources."""

    def __init__(self, path: Path, data: dict):
        self.path = path
        self.data = data
        self.sources: dict[str, dict] = {}

    def section(self, dotted: str) -> dict:
        node = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                raise VehicleError(f"{self.path}: section [{dotted}] is missing")
            node = node[part]
        return node

    def leaf(self, dotted_section: str, key: str, field_name: str | None = None):
        section = self.section(dotted_section)
        where = f"{self.path}: [{dotted_section}] {key}"
        if key not in section:
            raise VehicleError(f"{where} is missing")
        leaf = section[key]
        if not isinstance(leaf, dict) or "value" not in leaf:
            raise VehicleError(
                f"{where} must be an inline table {{ value = ..., source = ... }}, got {leaf!r}"
            )
        source = leaf.get("source")
        if source not in SOURCES:
            raise VehicleError(f"{where}: source = {source!r}; expected one of {SOURCES}")
        need = "why" if source == "assumed" else "ref"
        if not str(leaf.get(need, "")).strip():
            raise VehicleError(f"{where}: a value with source = {source!r} needs a '{need}'")
        self.sources[f"{field_name or dotted_section}.{key}"] = {
            k: v for k, v in leaf.items() if k != "value"
        }
        value = leaf["value"]
        if isinstance(value, list):
            return tuple(float(v) for v in value)
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        return value

    def build(self, cls, dotted_section: str, field_name: str):
        section = self.section(dotted_section)
        known = set(cls.__dataclass_fields__)
        unknown = [k for k in section if k not in known and not isinstance(section[k], dict)]
        unknown += [
            k for k, v in section.items() if isinstance(v, dict) and "value" in v and k not in known
        ]
        if unknown:
            raise UnknownNameError(
                f"{self.path}: [{dotted_section}] has unknown key {unknown[0]!r}; "
                f"{close_matches_hint(unknown[0], known)}"
            )
        kwargs = {
            k: self.leaf(dotted_section, k, field_name)
            for k, v in section.items()
            if isinstance(v, dict) and "value" in v
        }
        try:
            return cls(**kwargs)
        except (TypeError, VehicleError) as exc:
            raise VehicleError(f"{self.path}: [{dotted_section}]: {exc}") from None


def _grid(half_range: float, n: int = 9) -> tuple[float, ...]:
    return tuple(-half_range + 2.0 * half_range * i / (n - 1) for i in range(n))


def kinematics_from_gains(
    *,
    static_camber: float,
    camber_gain: float,
    camber_steer_gain: float,
    static_toe: float,
    toe_gain: float,
    steering_ratio: float,
    ackermann: float,
    jounce_range: float,
    steer_range: float,
) -> AxleKinematics:
    """Tables of the left wheel from linear gains (eqs. 45-48).

    With D the jounce [m], d the steering input [rad] and d_rw = d / steering_ratio the mean
    road-wheel angle (0 when steering_ratio = 0, i.e. a rear axle):
    camber = static_camber + camber_gain D + camber_steer_gain d_rw;
    toe = static_toe + toe_gain D; road_wheel_steer = d_rw + ackermann d_rw**2 (the left wheel is
    the inner one for d > 0 and steers more).
    """
    jounce = _grid(jounce_range)
    steer = _grid(steer_range)

    def rw(d: float) -> float:
        return d / steering_ratio if steering_ratio else 0.0

    camber = tuple(
        tuple(static_camber + camber_gain * D + camber_steer_gain * rw(d) for d in steer)
        for D in jounce
    )
    toe = tuple((static_toe + toe_gain * D,) for D in jounce)
    road = tuple(tuple(rw(d) + ackermann * rw(d) ** 2 for d in steer) for D in jounce)
    return AxleKinematics(
        camber=KinematicTable(jounce=jounce, steer=steer, values=camber),
        toe=KinematicTable(jounce=jounce, steer=(0.0,), values=toe),
        road_wheel_steer=KinematicTable(jounce=jounce, steer=steer, values=road),
    )


def preset_values(name_or_path: str | Path = "yu2018-f3-electric") -> dict:
    """Every value of a preset or vehicle TOML file as written, by the dotted key of
    :attr:`Vehicle.sources` (``kinematics.front.camber_gain``: the gains, before they become
    tables)."""
    data = tomllib.loads(_resolve(name_or_path).read_text())
    out: dict = {}

    def walk(node: dict, prefix: str) -> None:
        for key, leaf in node.items():
            if isinstance(leaf, dict) and "value" in leaf:
                out[f"{prefix}{key}"] = leaf["value"]
            elif isinstance(leaf, dict):
                walk(leaf, f"{prefix}{key}.")

    walk(data, "")
    renamed = {sec: name for sec, (_, name) in _SECTIONS.items()}  # [antiroll.front] -> field
    return {(f"{renamed[k.rsplit('.', 1)[0]]}.{k.rsplit('.', 1)[1]}"
             if k.rsplit(".", 1)[0] in renamed else k): v for k, v in out.items()}


def load_vehicle(name_or_path: str | Path = "yu2018-f3-electric", **options) -> Vehicle:
    """Load a vehicle preset by name (see :func:`preset_names`), from a TOML file path, or
    from a fastest-lap vehicle XML file (``options`` go to
    :func:`fullmodel.fastest_lap.read_vehicle`: ``suspension``, ``drag_moment``)."""
    if Path(str(name_or_path)).suffix.lower() == ".xml":
        from fullmodel.fastest_lap import read_vehicle

        return read_vehicle(name_or_path, **options)
    if options:
        raise VehicleError(
            f"load_vehicle options {', '.join(sorted(options))} apply to fastest-lap .xml files "
            f"only, not to {str(name_or_path)!r}"
        )
    path = _resolve(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise VehicleError(f"{path}: not valid TOML ({exc})") from None
    r = _Reader(path, data)
    parts = {
        field_name: r.build(cls, sec, field_name) for sec, (cls, field_name) in _SECTIONS.items()
    }
    for axle in ("front", "rear"):
        gains = {k: r.leaf(f"kinematics.{axle}", k) for k in _KINEMATIC_GAINS}
        parts[f"kinematics_{axle}"] = kinematics_from_gains(**gains)
    components = r.build(MotorAndGearbox, "powertrain.components", "powertrain.components")
    axles = {
        axle: r.build(AxlePowertrain, f"powertrain.{axle}", f"powertrain.{axle}")
        for axle in ("front", "rear")
    }
    try:
        parts["powertrain"] = Powertrain(
            total_power_kw=r.leaf("powertrain", "total_power_kw"),
            power_rear_kw=r.leaf("powertrain", "power_rear_kw"),
            mounting=r.leaf("powertrain", "mounting"),
            charge_power_kw=r.leaf("powertrain", "charge_power_kw"),
            components=components,
            **axles,
        )
    except VehicleError as exc:
        raise VehicleError(f"{path}: {exc}") from None
    tires = {}
    for axle in ("front", "rear"):
        name = str(r.leaf("tires", axle))
        candidate = (
            (path.parent / name) if (path.parent / name).is_file() else DATA_DIR / "tires" / name
        )
        if not candidate.is_file():
            raise VehicleError(
                f"{path}: [tires] {axle} = {name!r} is neither next to the preset nor a "
                f"packaged tire ({', '.join(p.name for p in (DATA_DIR / 'tires').glob('*.tir'))})"
            )
        tires[axle] = str(candidate)
    parts["tires"] = AxleTires(**tires)
    name = data.get("name", path.stem)
    return Vehicle(name=str(name), sources=r.sources, **parts)
