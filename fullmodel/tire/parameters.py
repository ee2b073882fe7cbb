"""Magic Formula coefficient sets: version detection, required keys and defaults.

Version (``shared/tires/MF_NOTES.md`` pitfall 3):

* ``FITTYP`` 6, 21 (MFeval) and 52 (FSAE/OptimumT exports) mean MF 5.2 (PAC2002);
  61 means MF 6.1 and 62 MF 6.2, whose steady-state force and moment equations (no turn slip)
  are those of 6.1;
* ``FITTYP`` 5 (MF-Tyre 5.0) is refused: its equations differ from 5.2 and are not implemented;
* without ``FITTYP``, ``PROPERTY_FILE_FORMAT`` = ``'PAC2002'``, ``'MF_05'``, ``'MF_52'`` or
  ``'MF52'`` means MF 5.2 and ``'MF_61'``, ``'MF61'``, ``'MF_62'``, ``'MF62'`` mean MF 6.1; anything
  else is an error naming both keys.

Missing keys: scaling factors ``L*`` default to 1 (``LMUV`` to 0, where it is neutral),
other coefficients to 0. The keys that carry the model (nominal load, radius, reference speed,
shape, peak and stiffness of each force, and the trail and shape of ``Mz``) are required: a
file without them is an error naming the key. The defaulted keys are listed in
:attr:`TireParameters.defaulted` rather than silently filled.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

from fullmodel.errors import TireFileError
from fullmodel.tire.tirfile import TirFile

__all__ = ["TireParameters", "detect_version", "parameters_from_tir", "MF52", "MF61"]

MF52 = "5.2"
MF61 = "6.1"

_FITTYP_VERSIONS = {6: MF52, 21: MF52, 52: MF52, 61: MF61, 62: MF61}
_FORMAT_VERSIONS = {
    "PAC2002": MF52,
    "MF_05": MF52,
    "MF_52": MF52,
    "MF52": MF52,
    "MF_61": MF61,
    "MF61": MF61,
    "MF_62": MF61,
    "MF62": MF61,
}

# Keys every file of a version must hold; without them the model has no meaning.
_REQUIRED_COMMON = (
    "FNOMIN",
    "UNLOADED_RADIUS",
    "LONGVL",
    "PCX1",
    "PDX1",
    "PKX1",
    "PCY1",
    "PDY1",
    "PKY1",
    "PKY2",
    "QBZ1",
    "QCZ1",
    "QDZ1",
)
_REQUIRED = {MF52: _REQUIRED_COMMON, MF61: _REQUIRED_COMMON + ("NOMPRES", "PKY4")}

# Coefficients the equations read; any absent one takes its neutral default.
_COEFFICIENTS = """
PCX1 PDX1 PDX2 PDX3 PEX1 PEX2 PEX3 PEX4 PKX1 PKX2 PKX3 PHX1 PHX2 PVX1 PVX2 PPX1 PPX2 PPX3 PPX4
RBX1 RBX2 RBX3 RCX1 REX1 REX2 RHX1
PCY1 PDY1 PDY2 PDY3 PEY1 PEY2 PEY3 PEY4 PEY5 PKY1 PKY2 PKY3 PKY4 PKY5 PKY6 PKY7
PHY1 PHY2 PHY3 PVY1 PVY2 PVY3 PVY4 PPY1 PPY2 PPY3 PPY4 PPY5
RBY1 RBY2 RBY3 RBY4 RCY1 REY1 REY2 RHY1 RHY2 RVY1 RVY2 RVY3 RVY4 RVY5 RVY6
QBZ1 QBZ2 QBZ3 QBZ4 QBZ5 QBZ9 QBZ10 QCZ1 QDZ1 QDZ2 QDZ3 QDZ4 QDZ6 QDZ7 QDZ8 QDZ9 QDZ10 QDZ11
QEZ1 QEZ2 QEZ3 QEZ4 QEZ5 QHZ1 QHZ2 QHZ3 QHZ4 PPZ1 PPZ2 SSZ1 SSZ2 SSZ3 SSZ4
QSX1 QSX2 QSX3 QSX4 QSX5 QSX6 QSX7 QSX8 QSX9 QSX10 QSX11 QSX12 QSX13 QSX14 PPMX1
QSY1 QSY2 QSY3 QSY4 QSY5 QSY6 QSY7 QSY8
""".split()

_SCALING = """
LFZO LCX LMUX LEX LKX LHX LVX LGAX LCY LMUY LEY LKY LHY LVY LGAY LTR LRES LGAZ LXAL LYKA LVYKA
LS LKYC LKZC LMX LVMX LMY LMP
""".split()

# The coefficient sections and the keys of the equations each holds. Every complete public
# file of ../shared/tires and the shipped slick holds 79-100% of each; a file that ends inside
# one holding fewer than half of them has most likely been cut there.
_SECTION_KEYS = {
    "LONGITUDINAL_COEFFICIENTS": [k for k in _COEFFICIENTS if k[0] in "PR" and
                                  k.rstrip("0123456789").endswith("X") and k != "PPMX1"],
    "LATERAL_COEFFICIENTS": [k for k in _COEFFICIENTS if k[0] in "PR" and
                             k.rstrip("0123456789").endswith("Y")],
    "ALIGNING_COEFFICIENTS": [k for k in _COEFFICIENTS if k.rstrip("0123456789").endswith("Z")],
}

# Global values with a documented default when a file omits them.
_GLOBAL_DEFAULTS = {"VXLOW": 1.0}

_SI_UNITS = {
    "LENGTH": {"METER", "METRE", "M"},
    "FORCE": {"NEWTON", "N"},
    "ANGLE": {"RADIAN", "RADIANS", "RAD"},
    "MASS": {"KG", "KILOGRAM"},
    "TIME": {"SECOND", "SEC", "S"},
    "PRESSURE": {"PASCAL", "PA"},
}

_RANGE_KEYS = ("FZMIN", "FZMAX", "KPUMIN", "KPUMAX", "ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX")
# vertical and rolling-radius data: not used by the force equations, kept for vehicle models
_VERTICAL_KEYS = ("VERTICAL_STIFFNESS", "VERTICAL_DAMPING", "BREFF", "DREFF", "FREFF")


@dataclass(frozen=True)
class TireParameters:
    """A complete, validated coefficient set in SI units (plain Python floats).

    ``values`` maps every coefficient the equations read to a number; ``defaulted`` lists the
    keys that were absent from the file and took their neutral default (0, or 1 for scaling
    factors). ``ranges`` holds the validity ranges (FZMIN ... CAMMAX) that are present, and
    ``vertical`` the vertical stiffness, damping and rolling-radius keys that are present.
    """

    version: str
    source: str
    values: MappingProxyType
    defaulted: tuple[str, ...] = ()
    ranges: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    tyreside: str = ""
    vertical: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    cut_in: str = ""  # the coefficient section a file ends in with under half of its keys

    def cut_note(self) -> str:
        """One line when the file looks cut (it ends inside a coefficient section holding
        under half of that section's keys), else ""."""
        if not self.cut_in:
            return ""
        keys = _SECTION_KEYS[self.cut_in]
        held = sum(k not in self.defaulted for k in keys)
        return (f"{self.source}: the file ends inside [{self.cut_in}] with {held} of its "
                f"{len(keys)} coefficients (the rest take neutral defaults): a cut file?")

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    @property
    def fnomin(self) -> float:
        """Nominal load FNOMIN [N]."""
        return self.values["FNOMIN"]

    @property
    def unloaded_radius(self) -> float:
        """Free tyre radius R0 [m]."""
        return self.values["UNLOADED_RADIUS"]


def detect_version(tir: TirFile) -> str:
    """Return ``"5.2"`` or ``"6.1"`` from FITTYP or, when absent, PROPERTY_FILE_FORMAT."""
    if tir.has("FITTYP"):
        fittyp = tir.number("FITTYP")
        version = _FITTYP_VERSIONS.get(int(fittyp)) if float(fittyp).is_integer() else None
        if version is None:
            hint = "MF-Tyre 5.0 is not supported; " if fittyp == 5 else ""
            raise TireFileError(
                f"{tir.where('FITTYP')}: FITTYP = {fittyp:g} is not a known Magic Formula "
                f"version; {hint}expected one of 6, 21, 52 (MF 5.2) or 61, 62 (MF 6.1/6.2)"
            )
        return version
    fmt = tir.string("PROPERTY_FILE_FORMAT")
    if fmt is None:
        raise TireFileError(
            f"{tir.path}: neither FITTYP nor PROPERTY_FILE_FORMAT is given; cannot tell the "
            "Magic Formula version (add FITTYP = 6 for MF 5.2 or 61 for MF 6.1)"
        )
    version = _FORMAT_VERSIONS.get(fmt.strip().upper())
    if version is None:
        raise TireFileError(
            f"{tir.where('PROPERTY_FILE_FORMAT')}: PROPERTY_FILE_FORMAT = {fmt!r} without "
            f"FITTYP does not name a Magic Formula version; expected one of "
            f"{', '.join(repr(k) for k in _FORMAT_VERSIONS)} or a FITTYP key"
        )
    return version


def _check_units(tir: TirFile) -> None:
    units = tir.sections.get("UNITS", {})
    for key, entry in units.items():
        allowed = _SI_UNITS.get(key)
        if allowed is None or not isinstance(entry.value, str):
            continue
        if entry.value.strip().upper() not in allowed:
            raise TireFileError(
                f"{tir.path}:{entry.line}: [UNITS] {key} = {entry.value!r} is not supported; "
                f"only SI units are read (expected one of {sorted(allowed)})"
            )


def parameters_from_tir(tir: TirFile) -> TireParameters:
    """Validate a parsed file and build its :class:`TireParameters`."""
    _check_units(tir)
    version = detect_version(tir)
    missing = [k for k in _REQUIRED[version] if not tir.has(k)]
    if missing:
        raise TireFileError(
            f"{tir.path}: MF {version} needs key(s) {', '.join(missing)}, which the file lacks "
            "(truncated file?)"
        )
    values: dict[str, float] = {}
    defaulted: list[str] = []
    for key in ("FNOMIN", "UNLOADED_RADIUS", "LONGVL"):
        values[key] = tir.number(key)
        if values[key] <= 0:
            raise TireFileError(f"{tir.where(key)}: {key} = {values[key]:g} must be > 0")
    for key, default in _GLOBAL_DEFAULTS.items():
        if tir.has(key):
            values[key] = tir.number(key)
        else:
            values[key] = default
            defaulted.append(key)
    if version == MF61:
        values["NOMPRES"] = tir.number("NOMPRES")
        if values["NOMPRES"] <= 0:
            raise TireFileError(
                f"{tir.where('NOMPRES')}: NOMPRES = {values['NOMPRES']:g} Pa must be > 0"
            )
        if tir.has("INFLPRES"):
            values["INFLPRES"] = tir.number("INFLPRES")
        else:
            values["INFLPRES"] = values["NOMPRES"]
            defaulted.append("INFLPRES")
    for key in _COEFFICIENTS:
        if tir.has(key):
            values[key] = tir.number(key)
        else:
            values[key] = 0.0
            defaulted.append(key)
    for key in _SCALING:
        if tir.has(key):
            values[key] = tir.number(key)
        else:
            values[key] = 1.0
            defaulted.append(key)
    values["LMUV"] = tir.number("LMUV") if tir.has("LMUV") else 0.0
    if values["LFZO"] <= 0:
        raise TireFileError(f"{tir.where('LFZO')}: LFZO = {values['LFZO']:g} must be > 0")
    ranges = {k: tir.number(k) for k in _RANGE_KEYS if tir.has(k)}
    vertical = {k: tir.number(k) for k in _VERTICAL_KEYS if tir.has(k)}
    last = next(reversed(tir.sections), "")
    keys = _SECTION_KEYS.get(last, ())
    cut = last if keys and 2 * sum(k in tir.sections[last] for k in keys) < len(keys) else ""
    return TireParameters(
        version=version,
        source=tir.path,
        values=MappingProxyType(values),
        defaulted=tuple(defaulted),
        ranges=MappingProxyType(ranges),
        tyreside=(tir.string("TYRESIDE") or "").strip().upper(),
        vertical=MappingProxyType(vertical),
        cut_in=cut,
    )
