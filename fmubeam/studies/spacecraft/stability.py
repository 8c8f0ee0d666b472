"""The stability map of the shipped attitude systems, and the check of their steps.

Each system is run once with its own settings (the run the map is linearised along),
then :func:`fmubeam.studies.cosim.stability.stability_map` gives the largest stable macro
step of every method. The steps the systems ship with must lie inside with a margin of
two: ``step_size`` for fmubeam's method, ``explicit_step_size`` (the SSP file's step for
other tools) for Jacobi with inputs held. :func:`write_map` puts the table into
``docs/cosimulation.md`` between two markers.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fmubeam.studies.cosim import CoSimulation, System
from fmubeam.studies.cosim.stability import (
    MAP_METHODS,
    StabilityMap,
    recorded_variables,
    stability_map,
)
from fmubeam.studies.spacecraft.pointing import (
    build_study_units,
    jitter_study,
    slew3d_study,
    study_system,
)
from fmubeam.studies.spacecraft.systems import (
    SPINUP_SYSTEM,
    build_units,
    slew_system,
    spinup_system,
)

MARGIN = 2.0
BEGIN, END = "<!-- stability map: begin -->", "<!-- stability map: end -->"
LADDER = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def shipped_systems() -> dict[str, Callable[[], System]]:
    """The systems the project writes and runs, by name (units built or from the cache)."""

    def study(make) -> Callable[[], System]:
        return lambda: study_system(make(), build_study_units(make()))

    return {
        "slew": lambda: slew_system(build_units(appendages=2)),
        "slew3d": study(slew3d_study),
        "jitter": study(jitter_study),
        SPINUP_SYSTEM: lambda: spinup_system(build_units(appendages=1), stop_time=10.0),
    }


@dataclass(frozen=True)
class SystemMap:
    """A shipped system, its stability map and whether its steps keep the margin."""

    system: System
    map: StabilityMap

    def margin(self, step: float, method: str, extrapolation: str) -> float:
        """The largest stable step over ``step`` (≥ :data:`MARGIN` wanted)."""
        key = ("iterative", "linear") if method == "iterative" else (method, extrapolation)
        return self.map.largest[key] / step

    @property
    def own_margin(self) -> float:
        system = self.system
        return self.margin(system.step_size, system.method, system.extrapolation)

    @property
    def explicit_margin(self) -> float:
        step = self.system.explicit_step_size or self.system.step_size
        return self.margin(step, "jacobi", "constant")


def map_system(system: System, progress: Callable[[str], None] = print) -> SystemMap:
    """Run ``system`` with its own settings and map its stability along the run."""
    progress(f"{system.name}: reference run ({system.method}, {system.step_size:g} s)")
    with CoSimulation(system) as master:
        result = master.run(record=recorded_variables(system))
    progress(f"{system.name}: linearising at {len(MAP_METHODS)} methods × 8 points")
    return SystemMap(system, stability_map(system, result))


def _label(method: str, extrapolation: str) -> str:
    return "iterative" if method == "iterative" else f"{method}, {extrapolation}"


def map_table(maps: list[SystemMap]) -> str:
    """The markdown of the map: largest stable steps, the steps shipped, step × method."""
    methods = " | ".join(_label(*m) for m in MAP_METHODS)
    lines = [
        f"| system | {methods} | fmubeam's run (margin) | SSP step for Jacobi masters (margin) |",
        "|---|" + "---|" * (len(MAP_METHODS) + 2),
    ]
    for entry in maps:
        system = entry.system
        cells = " | ".join(f"{entry.map.largest[m]:.3g}" for m in MAP_METHODS)
        own = f"{_label(system.method, system.extrapolation)} {system.step_size:g} s"
        explicit = system.explicit_step_size or system.step_size
        lines.append(
            f"| {system.name} | {cells} | {own} ({entry.own_margin:.3g}) | "
            f"{explicit:g} s ({entry.explicit_margin:.3g}) |"
        )
    lines += ["", "Stable (✓) or not (✗) at each step:", ""]
    header = " | ".join(f"{step:g}" for step in LADDER)
    lines += [f"| system, method | {header} |", "|---|" + "---|" * len(LADDER)]
    for entry in maps:
        for method in MAP_METHODS:
            marks = " | ".join("✓" if entry.map.stable(h, *method) else "✗" for h in LADDER)
            lines.append(f"| {entry.system.name}, {_label(*method)} | {marks} |")
    return "\n".join(lines)


def write_map(maps: list[SystemMap], document: str | os.PathLike) -> Path:
    """Replace the text between the map's markers in ``document`` with the table."""
    path = Path(document)
    text = path.read_text()
    if BEGIN not in text or END not in text:
        raise ValueError(f"{path} has no stability map markers {BEGIN!r} … {END!r}")
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.DOTALL)
    path.write_text(pattern.sub(lambda _: f"{BEGIN}\n{map_table(maps)}\n{END}", text))
    return path
