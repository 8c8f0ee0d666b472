"""A co-simulation system: units, the connections between them, start values and master settings."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

METHODS = ("jacobi", "gauss-seidel", "iterative")
EXTRAPOLATIONS = ("constant", "linear")


@dataclass(frozen=True)
class Connection:
    """Output ``source_variable`` of unit ``source`` feeds ``target_variable`` of ``target``."""

    source: str
    source_variable: str
    target: str
    target_variable: str


@dataclass
class System:
    """Units, connections between them and start values: what an SSP file holds.

    ``start_values[unit][variable]`` sets parameters, initial states and the values of
    unconnected inputs. ``step_size``, ``stop_time``, ``method`` and ``extrapolation`` are
    the master settings stored with the system (run-time arguments override them).
    ``explicit_step_size`` is the macro step for masters that couple explicitly, as the
    fixed-step masters of other tools do (Jacobi, inputs held at the last values): it is
    the step written for them into an SSP file (None: ``step_size``).
    """

    name: str
    units: dict[str, Path]
    connections: list[Connection]
    start_values: dict[str, dict[str, float]] = field(default_factory=dict)
    stop_time: float = 10.0
    step_size: float = 0.01
    method: str = "iterative"
    extrapolation: str = "linear"
    description: str = ""
    explicit_step_size: float | None = None

    def __post_init__(self) -> None:
        self.units = {name: Path(path) for name, path in self.units.items()}
        for key in ("step_size", "stop_time", "explicit_step_size"):
            value = getattr(self, key)
            if value is None and key == "explicit_step_size":
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a finite number > 0, not {value!r}")
        names = sorted(self.units)
        for name in names:
            if not name or "." in name:
                raise ValueError(f"unit name {name!r} must be non-empty and contain no '.'")
        # fmpy.ssp matches parameter names by prefix: no unit name may start another's.
        for a in names:
            for b in names:
                if a != b and b.startswith(a):
                    raise ValueError(f"unit names {a!r} and {b!r}: one is a prefix of the other")
        targets: set[tuple[str, str]] = set()
        for connection in self.connections:
            for unit in (connection.source, connection.target):
                if unit not in self.units:
                    raise ValueError(f"connection {connection} names an unknown unit {unit!r}")
            key = (connection.target, connection.target_variable)
            if key in targets:
                raise ValueError(f"input {key[0]}.{key[1]} is connected twice")
            targets.add(key)
        for unit in self.start_values:
            if unit not in self.units:
                raise ValueError(f"start values given for an unknown unit {unit!r}")
        check_method(self.method, self.extrapolation)


def check_method(method: str, extrapolation: str) -> None:
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; allowed: {', '.join(METHODS)}")
    if extrapolation not in EXTRAPOLATIONS:
        raise ValueError(
            f"unknown extrapolation {extrapolation!r}; allowed: {', '.join(EXTRAPOLATIONS)}"
        )
