"""The one builder of campaign spec files for tests and benchmarks.

Every test and benchmark that needs a campaign describes only what differs from a small
default campaign (the paper's powertrain case, on-board motors, the short built-in track, the
coarse mesh, random sampling); the TOML text is written here, so the tests cannot drift apart
from each other or from ``campaigns/spec.py``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["campaign_spec", "write_spec", "POWERTRAIN", "TWO_VARIABLES"]

#: the paper's eq. (67) design vector with the catalogue's ranges
POWERTRAIN = {"base_speed_rpm": [3000, 12000], "cpsr": [1.5, 6.0], "gear_ratio": [4.0, 12.0]}
#: a two-variable box (cheap solves, used by the fault and storage tests)
TWO_VARIABLES = {"gear_ratio": [6.0, 10.0], "cpsr": [2.0, 5.0]}


def _value(v) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, float) else str(v)


def _table(name: str, fields: dict) -> list[str]:
    return [f"[{name}]"] + [f"{k} = {_value(v)}" for k, v in fields.items()]


def campaign_spec(name: str = "t", *, solves: int = 4, design: dict | None = None,
                  workers: int = 1, track: str = "chicane-short", spacing: float = 20.0,
                  evaluator: dict | None = None, sampler: str = "random", seed: int = 1,
                  n_startup: int | None = None, refine_top: int | None = None,
                  storage: dict | None = None, surrogate: dict | None = None,
                  description: str | None = None, fidelities: list | None = None) -> str:
    """TOML text of a campaign spec; ``evaluator`` adds fields after ``spacing``."""
    lines = [f'name = "{name}"']
    if description is not None:
        lines.append(f'description = "{description}"')
    lines += [f"workers = {workers}", ""]
    lines += _table("vehicle", {"preset": "yu2018-f3-electric",
                                "fixed": {"mounting": "on-board"}}) + [""]
    lines += _table("track", {"name": track}) + [""]
    lines += _table("design", design if design is not None else POWERTRAIN) + [""]
    lines += _table("budget", {"solves": solves}) + [""]
    lines += _table("evaluator", {"spacing": float(spacing), **(evaluator or {})}) + [""]
    smp = {"name": sampler, "seed": seed}
    if n_startup is not None:
        smp["n_startup"] = n_startup
    if fidelities is not None:
        smp["fidelities"] = list(fidelities)
    lines += _table("sampler", smp) + [""]
    if refine_top is not None:
        lines += _table("refine", {"top": refine_top}) + [""]
    if storage:
        lines += _table("storage", storage) + [""]
    if surrogate:
        lines += _table("surrogate", surrogate) + [""]
    return "\n".join(lines)


def write_spec(folder, text: str, name: str = "c.toml") -> Path:
    path = Path(folder) / name
    path.write_text(text)
    return path
