"""Campaign files: one TOML file says what to design, on which car and track, with what budget.

Example (every field but ``name``, a vehicle, a track and one design variable has a default)::

    name = "powertrain-onboard"
    description = "Eq. 67 on-board, as in the paper's Table II"
    workers = 2

    [vehicle]
    preset = "yu2018-f3-electric"      # or: file = "my-car.toml"
    fixed = { mounting = "on-board" }   # catalogue names held at a value

    [track]
    name = "chicane-short"             # or: file = "tracks/monza.csv"

    [design]                           # catalogue names: [low, high] or a table
    base_speed_rpm = [3000, 12000]
    cpsr = { low = 1.5, high = 6.0, scale = "linear" }
    gear_ratio = [4.0, 12.0]
    # mounting = { choices = ["on-board", "in-wheel"] }   (categorical)

    [budget]
    solves = 40                        # and/or hours = 8.0

    [evaluator]
    spacing = 20.0                     # mesh [m]
    scheme = "hermite-simpson"
    tol = 1e-6
    time_limit_s = 600                 # per trial: all its attempts and IPOPT runs together
                                       # (the worker kills one that overruns it by a grace)
    lease_s = 60                       # a running solve's lease, renewed every lease_s / 3;
                                       # an expired lease marks the worker dead
    coarse_to_fine = false             # first solve of each worker on a 2x coarser mesh
    warm_start = true                  # start from the nearest stored solution (false: cold)
    reaction_torque = "physical"       # "paper-eq35": the paper's printed force points
    brakes = "physical"                # "ideal": the earlier brake-by-wire wheel torques
    control_rate_weight = 5e-3         # smoothing of the controls (fullmodel.laptime)
    energy_per_lap_mj = 6.5            # bound on the energy per lap [MJ] (default: none);
                                       # or the budget as a design axis:
                                       # [design] energy_budget_mj = [5.0, 7.5]

    [sampler]
    name = "surrogate"                 # surrogate | gp | tpe | random | grid
    seed = 0
    n_startup = 10
    startup = "auto"                   # start-up designs: "auto" (surrogate: scrambled
                                       # Sobol; the others their own random draws),
                                       # "random" or "sobol" (surrogate and gp)
    fidelities = ["full"]              # ["qss", "full"]: the QSS lap (~0.1 s) screens designs
                                       # (the prior mean of the surrogate; explore.fidelity);
                                       # ["coarse", "full"]: a 2x coarser 14-DOF mesh does

    [surrogate]
    n_members = 5
    hidden = 64

    [refine]
    top = 1                            # best designs re-solved with the design free (0: none)

    [storage]
    url = ""                           # default: an Optuna journal file in the campaign folder
                                       # postgresql://user@host/db: several machines
    outage_s = 600                     # how long workers retry through a storage outage

    [grid]                             # sampler = "grid": every combination, in order
                                       # ([sampler] grid_mode = "zip": element-wise)
    wheel_inertia = [0.5, 0.75, 1.0, 1.25]
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from fullmodel.errors import close_matches_hint

from .errors import CampaignError

__all__ = ["CampaignSpec", "DesignRange", "load_spec", "preset_specs", "PRESET_DIR", "ENERGY_AXIS"]

# the energy budget per lap [MJ] as a design axis: not a vehicle parameter but a bound of the
# lap (fullmodel.laptime); its gradient is dT/dE of the energy-limited solve
ENERGY_AXIS = "energy_budget_mj"

PRESET_DIR = Path(__file__).with_name("presets")

SAMPLERS = ("surrogate", "gp", "tpe", "random", "grid")
FIDELITIES = ("qss", "coarse", "full")
#: the start-up designs of the surrogate sampler (``explore.SurrogateSampler(startup=...)``) and
#: of Optuna's GPSampler (:class:`explore.claims.ClaimingSampler`): "auto" is Sobol for the
#: surrogate (a campaign's solves always return gradients, and its gradient-enhanced GP learns
#: more from a space-filling start: README, "Lap-time campaigns") and each Optuna sampler's own
#: random draws for the others
STARTUPS = ("auto", "random", "sobol")


def _fullmodel_name(module: str, name: str):
    """A callable giving ``fullmodel.<module>.<name>``, imported on use (the spec module
    loads without CasADi)."""
    def get():
        import importlib

        return getattr(importlib.import_module(f"fullmodel.{module}"), name)
    return get


@dataclass(frozen=True)
class DesignRange:
    name: str
    low: float | None = None
    high: float | None = None
    scale: str = "linear"
    choices: tuple = ()

    @property
    def categorical(self) -> bool:
        return bool(self.choices)


def _check_powertrain(path, ref: str, where: str, names) -> None:
    """Every named design variable means something for the spec's vehicle (an engine car has
    no motor variables, an electric car no engine power): the vehicle is read once here."""
    from fullmodel.errors import ChicaneError
    from fullmodel.vehicle import CATALOGUE, load_vehicle

    try:
        vehicle = load_vehicle(ref)
    except ChicaneError as exc:
        raise _err(path, where, str(exc)) from None
    for section, name in names:
        if name in CATALOGUE:
            try:
                CATALOGUE[name].check_applies(vehicle)
            except ChicaneError as exc:
                raise _err(path, f"{section}.{name}", str(exc)) from None


@dataclass(frozen=True)
class CampaignSpec:
    name: str
    path: str
    vehicle_preset: str | None
    vehicle_file: str | None
    fixed: dict
    track_name: str | None
    track_file: str | None
    design: tuple[DesignRange, ...]
    solves: int | None
    hours: float | None
    spacing: float = 20.0
    scheme: str = "hermite-simpson"
    tol: float = 1e-6
    time_limit_s: float = 600.0
    max_iter: int = 1500
    coarse_to_fine: bool = False
    lease_s: float = 60.0
    warm_start: bool = True
    reaction_torque: str = "physical"
    brakes: str = "physical"
    control_rate_weight: float = field(  # one definition: the evaluator's own
        default_factory=_fullmodel_name("laptime", "CONTROL_RATE_WEIGHT"))
    sampler: str = "surrogate"
    seed: int = 0
    n_startup: int = 10
    startup: str = "auto"
    surrogate: dict = field(default_factory=dict)
    refine_top: int = 1
    storage_url: str = ""
    outage_s: float = 600.0
    workers: int = 1
    grid: dict = field(default_factory=dict)
    grid_mode: str = "product"
    description: str = ""
    fidelities: tuple = ("full",)
    energy_per_lap_mj: float | None = None

    @property
    def energy_axis(self) -> DesignRange | None:
        """The energy budget as a design axis (``[design] energy_budget_mj``), or None."""
        return next((d for d in self.design if d.name == ENERGY_AXIS), None)

    @property
    def energy_limited(self) -> bool:
        return self.energy_per_lap_mj is not None or self.energy_axis is not None

    @property
    def cheap_fidelity(self) -> str | None:
        """The cheap fidelity that screens designs (``"qss"`` or ``"coarse"``), or None."""
        return self.fidelities[0] if len(self.fidelities) > 1 else None

    # -- derived -------------------------------------------------------------------------------
    @property
    def vehicle_ref(self) -> str:
        return self.vehicle_file or self.vehicle_preset

    @property
    def track_ref(self) -> str:
        return self.track_file or self.track_name

    @property
    def numeric(self) -> tuple[DesignRange, ...]:
        return tuple(d for d in self.design if not d.categorical)

    def fingerprint(self) -> str:
        """Hash of what defines the results (not the budget, workers or storage)."""
        keep = asdict(self)
        for k in ("path", "solves", "hours", "workers", "storage_url", "description", "lease_s",
                  "outage_s", "warm_start"):
            keep.pop(k)
        if tuple(keep["fidelities"]) == ("full",):  # campaigns from before the field
            keep.pop("fidelities")
        if keep["energy_per_lap_mj"] is None:  # ... and before energy-limited laps
            keep.pop("energy_per_lap_mj")
        return hashlib.sha256(json.dumps(keep, sort_keys=True, default=str).encode()).hexdigest()

    def grid_points(self) -> list[dict]:
        """The fixed grid, in order: every combination (``product``) or element-wise
        (``zip``, for paired values such as Table III's front and rear unsprung masses)."""
        names = list(self.grid)
        columns = [self.grid[n] for n in names]
        combos = zip(*columns, strict=True) if self.grid_mode == "zip" else itertools.product(
            *columns)
        return [dict(zip(names, combo, strict=True)) for combo in combos]

    def to_dict(self) -> dict:
        return asdict(self)


def _err(path, where: str, msg: str) -> CampaignError:
    return CampaignError(f"{path}: {where}: {msg}")


def _check_keys(path, where: str, table: dict, allowed: set) -> None:
    for key in table:
        if key not in allowed:
            raise _err(path, where, f"unknown field {key!r}; {close_matches_hint(key, allowed)}")


def _num(path, where, value, *, kind=float, positive=False, minimum=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(path, where, f"expected a number, got {value!r}")
    if kind is int and (not float(value).is_integer()):
        raise _err(path, where, f"expected an integer, got {value!r}")
    value = kind(value)
    if not math.isfinite(value) or (positive and value <= 0) or (
            minimum is not None and value < minimum):
        need = "> 0" if positive else f">= {minimum}"
        raise _err(path, where, f"expected a finite number {need}, got {value!r}")
    return value


def _design_range(path, name, spec) -> DesignRange:
    from fullmodel.vehicle import CATALOGUE

    where = f"design.{name}"
    if name == ENERGY_AXIS:
        if not (isinstance(spec, list) and len(spec) == 2):
            raise _err(path, where, f"expected [low, high] in MJ per lap, got {spec!r}")
        low = _num(path, where + ".low", spec[0], positive=True)
        high = _num(path, where + ".high", spec[1], positive=True)
        if not low < high:
            raise _err(path, where, f"`low < high` must hold, but got low={low:g}, high={high:g}")
        return DesignRange(name, low, high, "linear")
    if name not in CATALOGUE:
        raise _err(path, where, f"unknown design variable; {close_matches_hint(name, CATALOGUE)}")
    var = CATALOGUE[name]
    if var.categorical:
        choices = spec.get("choices") if isinstance(spec, dict) else spec
        if not isinstance(choices, list) or not choices:
            raise _err(path, where, f"expected choices = [...] among {list(var.choices)}")
        bad = [c for c in choices if c not in var.choices]
        if bad:
            raise _err(path, where, f"choices {bad} not among {list(var.choices)}")
        return DesignRange(name, choices=tuple(choices))
    scale = var.scale
    if isinstance(spec, list):
        if len(spec) != 2:
            raise _err(path, where, f"expected [low, high], got {spec!r}")
        low, high = spec
    elif isinstance(spec, dict):
        _check_keys(path, where, spec, {"low", "high", "scale"})
        low, high = spec.get("low", var.low), spec.get("high", var.high)
        scale = spec.get("scale", scale)
    else:
        raise _err(path, where, f"expected [low, high] or {{low, high, scale}}, got {spec!r}")
    low = _num(path, where + ".low", low)
    high = _num(path, where + ".high", high)
    if scale not in ("linear", "log"):
        raise _err(path, where + ".scale", f"expected 'linear' or 'log', got {scale!r}")
    if not low < high:
        raise _err(path, where, f"`low < high` must hold, but got low={low:g}, high={high:g}")
    if low < var.low or high > var.high:
        raise _err(path, where, f"[{low:g}, {high:g}] {var.unit} lies outside the catalogue's "
                                f"physical range [{var.low:g}, {var.high:g}]")
    if scale == "log" and low <= 0:
        raise _err(path, where, f"a log scale needs low > 0, got {low:g}")
    return DesignRange(name, low, high, scale)


# -- the scalar fields, each declared once: where it is in the file, what it must be ------------
def _number(kind=float, positive: bool = False, minimum=None):
    return lambda path, where, v: _num(path, where, v, kind=kind, positive=positive,
                                       minimum=minimum)


def _boolean(path, where, value):
    if not isinstance(value, bool):
        raise _err(path, where, f"expected true or false, got {value!r}")
    return value


def _string(path, where, value):
    if not isinstance(value, str):
        raise _err(path, where, f"expected a string, got {value!r}")
    return value


def _one_of(choices):
    """A check against ``choices()`` (a callable: the fullmodel names are imported on use)."""
    def check(path, where, value):
        allowed = list(choices())
        if value not in allowed:
            raise _err(path, where, f"expected one of {allowed}, got {value!r}")
        return value
    return check


@dataclass(frozen=True)
class Option:
    """A scalar field: its table (None: the top level), key, check, and the
    :class:`CampaignSpec` attribute it fills (default: the key), whose default it takes."""

    section: str | None
    key: str
    check: object
    attr: str | None = None


OPTIONS = (
    Option(None, "workers", _number(int, minimum=1)),
    Option(None, "description", lambda path, where, v: str(v)),
    Option("evaluator", "spacing", _number(positive=True)),
    Option("evaluator", "scheme", _one_of(_fullmodel_name("laptime", "SCHEMES"))),
    Option("evaluator", "tol", _number(positive=True)),
    Option("evaluator", "time_limit_s", _number(positive=True)),
    Option("evaluator", "max_iter", _number(int, minimum=1)),
    Option("evaluator", "coarse_to_fine", _boolean),
    Option("evaluator", "warm_start", _boolean),
    Option("evaluator", "reaction_torque", _one_of(_fullmodel_name("forces", "REACTION_TORQUE"))),
    Option("evaluator", "brakes", _one_of(_fullmodel_name("brakes", "BRAKE_MODELS"))),
    Option("evaluator", "control_rate_weight", _number(minimum=0.0)),
    Option("evaluator", "lease_s", _number(minimum=2.0)),
    Option("sampler", "seed", _number(int, minimum=0)),
    Option("sampler", "n_startup", _number(int, minimum=2)),
    Option("sampler", "startup", _one_of(lambda: STARTUPS)),
    Option("refine", "top", _number(int, minimum=0), "refine_top"),
    Option("storage", "url", _string, "storage_url"),
    Option("storage", "outage_s", _number(positive=True)),
)
#: the fields read by their own functions below (tables, choices that depend on each other)
_STRUCTURED = {
    None: {"name", "vehicle", "track", "design", "budget", "evaluator", "sampler",
           "surrogate", "refine", "storage", "grid"},
    "vehicle": {"preset", "file", "fixed"}, "track": {"name", "file"},
    "budget": {"solves", "hours"}, "evaluator": {"energy_per_lap_mj"},
    "sampler": {"name", "grid_mode", "fidelities"},
    "surrogate": {"n_members", "hidden", "n_layers", "weight_decay"}, "refine": set(),
    "storage": set(),
}
_SURROGATE_INTS = ("n_members", "hidden", "n_layers")


def _allowed(section: str | None) -> set:
    return _STRUCTURED[section] | {o.key for o in OPTIONS if o.section == section}


def _options(path, data: dict) -> dict:
    """The scalar fields as :class:`CampaignSpec` keyword arguments (defaults: the class's)."""
    from dataclasses import MISSING, fields

    defaults = {f.name: f.default if f.default is not MISSING else f.default_factory()
                for f in fields(CampaignSpec) if f.default is not MISSING
                or f.default_factory is not MISSING}
    out = {}
    for opt in OPTIONS:
        attr = opt.attr or opt.key
        table = data if opt.section is None else data.get(opt.section, {})
        where = opt.key if opt.section is None else f"{opt.section}.{opt.key}"
        out[attr] = opt.check(path, where, table[opt.key]) if opt.key in table else \
            defaults[attr]
    return out


def _read(path) -> dict:
    """The TOML file's tables, every key known (one-line errors that name the field)."""
    path = Path(path)
    if not path.is_file():
        raise CampaignError(f"campaign spec {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path}: not valid TOML ({exc})") from None
    _check_keys(path, "top level", data, _allowed(None))
    for sec in [*_STRUCTURED, "design", "grid"]:  # design and grid: catalogue names as keys
        if sec is not None and sec in data:
            if not isinstance(data[sec], dict):
                raise _err(path, sec, f"expected a table [{sec}], got {data[sec]!r}")
            if sec in _STRUCTURED:
                _check_keys(path, f"[{sec}]", data[sec], _allowed(sec))
    name = data.get("name")
    if not isinstance(name, str) or not name.strip() or any(c in name for c in "/\\"):
        raise _err(path, "name", f"expected a non-empty name without slashes, got {name!r}")
    return data


def _local_file(path, base: Path, where: str, name: str) -> str:
    resolved = (base / name).resolve()
    if not resolved.is_file():
        raise _err(path, where, f"{str(resolved)!r} does not exist")
    return str(resolved)


def _unknown_names(path, where: str, names) -> None:
    from fullmodel.vehicle import CATALOGUE

    for k in names:
        if k not in CATALOGUE:
            raise _err(path, f"{where}.{k}",
                       f"unknown design variable; {close_matches_hint(k, CATALOGUE)}")


def _vehicle(path, data: dict, base: Path) -> dict:
    veh = data.get("vehicle", {})
    preset, vfile = veh.get("preset"), veh.get("file")
    if preset and vfile:
        raise _err(path, "[vehicle]", "give either preset or file, not both")
    if vfile:
        vfile = _local_file(path, base, "vehicle.file", vfile)
    elif not preset:
        preset = "yu2018-f3-electric"
    fixed = veh.get("fixed", {})
    if not isinstance(fixed, dict):
        raise _err(path, "vehicle.fixed", f"expected a table of name = value, got {fixed!r}")
    _unknown_names(path, "vehicle.fixed", fixed)
    return {"vehicle_preset": preset, "vehicle_file": vfile, "fixed": dict(fixed)}


def _track(path, data: dict, base: Path) -> dict:
    trk = data.get("track", {})
    tname, tfile = trk.get("name"), trk.get("file")
    if tname and tfile:
        raise _err(path, "[track]", "give either name or file, not both")
    if tfile:
        tfile = _local_file(path, base, "track.file", tfile)
    elif not tname:
        raise _err(path, "[track]", "expected name = <built-in track> or file = <csv>")
    else:
        from fullmodel.track import load_track

        try:
            load_track(tname)
        except Exception as exc:  # noqa: BLE001 - reported as a spec error
            raise _err(path, "track.name", str(exc)) from None
    return {"track_name": tname, "track_file": tfile}


def _grid(path, data: dict, sampler: str) -> tuple[dict, str]:
    """``[grid]`` and ``[sampler] grid_mode`` (checked for the grid sampler)."""
    grid = data.get("grid", {})
    mode = data.get("sampler", {}).get("grid_mode", "product")
    if sampler != "grid":
        return grid, mode
    if not grid:
        raise _err(path, "[grid]", "sampler 'grid' needs a [grid] table of name = [values]")
    _unknown_names(path, "grid", grid)
    for k, vals in grid.items():
        if not isinstance(vals, list) or not vals:
            raise _err(path, f"grid.{k}", f"expected a non-empty list, got {vals!r}")
    if mode not in ("product", "zip"):
        raise _err(path, "sampler.grid_mode", f"expected 'product' or 'zip', got {mode!r}")
    if mode == "zip" and len({len(v) for v in grid.values()}) > 1:
        raise _err(path, "[grid]", "grid_mode 'zip' needs lists of equal length, got "
                   + ", ".join(f"{k}: {len(v)}" for k, v in grid.items()))
    return grid, mode


def _budget(path, data: dict, sampler: str, grid: dict, mode: str) -> dict:
    bud = data.get("budget", {})
    solves, hours = bud.get("solves"), bud.get("hours")
    if solves is not None:
        solves = _num(path, "budget.solves", solves, kind=int, minimum=1)
    if hours is not None:
        hours = _num(path, "budget.hours", hours, positive=True)
    if sampler == "grid" and solves is None:
        solves = (len(next(iter(grid.values()))) if mode == "zip"
                  else len(list(itertools.product(*grid.values()))))
    if solves is None and hours is None:
        raise _err(path, "[budget]", "expected solves = N and/or hours = H")
    return {"solves": solves, "hours": hours}


def _energy(path, data: dict, design, fidelities) -> float | None:
    """``[evaluator] energy_per_lap_mj``, or None; not with an energy design axis."""
    energy = data.get("evaluator", {}).get("energy_per_lap_mj")
    axis = any(d.name == ENERGY_AXIS for d in design)
    if energy is not None:
        energy = _num(path, "evaluator.energy_per_lap_mj", energy, positive=True)
        if axis:
            raise _err(path, "evaluator.energy_per_lap_mj", "the energy budget is also a design "
                       "axis ([design] energy_budget_mj); give one of the two")
    if axis and fidelities != ("full",):
        raise _err(path, "sampler.fidelities", "an energy axis needs fidelities = ['full'] "
                   "(the cheap fidelities know no energy bound)")
    return energy


def load_spec(path, base=None) -> CampaignSpec:
    """Read and validate a campaign TOML file; every error names the field.

    Relative vehicle and track files are resolved against ``base`` (default: the spec's own
    folder); a campaign folder keeps a copy of the spec and loads it with the original folder
    as ``base``."""
    path = Path(path)
    data = _read(path)
    base = Path(base) if base is not None else path.parent
    vehicle, track = _vehicle(path, data, base), _track(path, data, base)
    sampler = data.get("sampler", {}).get("name", "surrogate")
    if sampler not in SAMPLERS:
        raise _err(path, "sampler.name", f"expected one of {SAMPLERS}, got {sampler!r}")
    design = tuple(_design_range(path, n, s) for n, s in data.get("design", {}).items())
    ref = vehicle["vehicle_file"] or vehicle["vehicle_preset"]
    _check_powertrain(path, ref, "vehicle.file" if vehicle["vehicle_file"] else
                      "vehicle.preset", [("design", d.name) for d in design]
                      + [("vehicle.fixed", k) for k in vehicle["fixed"]])
    grid, grid_mode = _grid(path, data, sampler)
    if sampler != "grid" and not design:
        raise _err(path, "[design]", "expected at least one design variable with its bounds")
    overlap = set(vehicle["fixed"]) & ({d.name for d in design} | set(grid))
    if overlap:
        raise _err(path, "vehicle.fixed", f"{sorted(overlap)} are also design variables")
    budget = _budget(path, data, sampler, grid, grid_mode)
    sur = data.get("surrogate", {})
    surrogate = {k: (int if k in _SURROGATE_INTS else float)(
        _num(path, f"surrogate.{k}", v, positive=True)) for k, v in sur.items()}
    fidelities = _fidelities(path, data.get("sampler", {}).get("fidelities", ["full"]),
                             sampler, design)
    options = _options(path, data)
    if options.get("startup", "auto") == "sobol" and sampler not in ("surrogate", "gp"):
        raise _err(path, "sampler.startup", f"a start-up design needs sampler 'surrogate' or "
                   f"'gp' (the others draw their own), got sampler {sampler!r}")
    return CampaignSpec(
        name=data["name"].strip(), path=str(path.resolve()), **vehicle, **track, design=design,
        **budget, **options, sampler=sampler, surrogate=surrogate,
        grid={k: list(v) for k, v in grid.items()}, grid_mode=grid_mode, fidelities=fidelities,
        energy_per_lap_mj=_energy(path, data, design, fidelities))


def _fidelities(path, value, sampler: str, design) -> tuple:
    """``[sampler] fidelities``: cheap to costly, ending with ``"full"``; one cheap fidelity
    at most (the sampler's prior-mean model has one cheap level)."""
    where = "sampler.fidelities"
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value) or not value:
        raise _err(path, where, f"expected a list of names from {list(FIDELITIES)}, got "
                   f"{value!r}")
    for v in value:
        if v not in FIDELITIES:
            raise _err(path, where, f"unknown fidelity {v!r}; expected names from "
                       f"{list(FIDELITIES)}")
    if value[-1] != "full" or len(set(value)) != len(value):
        raise _err(path, where, f"expected cheap to costly, each once, ending with 'full', got "
                   f"{value!r}")
    if len(value) > 2:
        raise _err(path, where, f"expected at most one cheap fidelity before 'full' (e.g. "
                   f"['qss', 'full']), got {value!r}")
    if len(value) == 2:
        if sampler != "surrogate":
            raise _err(path, where, f"a cheap fidelity needs sampler 'surrogate', got "
                       f"{sampler!r}")
        cats = [d.name for d in design if d.categorical]
        if cats:
            raise _err(path, where, f"a cheap fidelity needs numeric design variables only; "
                       f"{cats} are categorical")
    return tuple(value)


def preset_specs() -> dict[str, Path]:
    """The campaign presets shipped with the package, by name."""
    return {p.stem: p for p in sorted(PRESET_DIR.glob("*.toml"))}
