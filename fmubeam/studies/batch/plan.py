"""What a sweep runs: its settings, its runs (one per unit and parameter set), their keys
and the columns of its table.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import numbers
import os
import socket
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy

Row = dict[str, Any]

#: Summary values of every run: (column, output it comes from).
SUMMARY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("peak_tip_v", "tip.v"),  # signed peak of tip.v (metrics.peak), m
    ("residual_amplitude_tip_v", "tip.v"),  # residual amplitude after the settle time, m
    ("peak_tip_u", "tip.u"),  # signed peak of tip.u, m
    ("peak_hub_torque", "hub.torque"),  # signed peak of hub.torque, N.m
    ("final_hub_omega", "hub.omega"),  # hub.omega at the stop time, rad/s
)


SUMMARY_NAMES = tuple(name for name, _ in SUMMARY_COLUMNS)
STATUS_COLUMNS = ("status", "message", "end_time", "wall_time", "cpu_time", "worker")
STATUS_UNITS = {"end_time": "s", "wall_time": "s", "cpu_time": "s"}
TEXT_COLUMNS = ("key", "unit", "status", "message", "worker")
OK = "ok"
FAILED = "failed"


@dataclass(frozen=True)
class RunSettings:
    """Settings shared by every run of a sweep.

    ``bounds`` maps outputs to the largest magnitude accepted: a run that passes one is
    stopped and recorded as failed (divergence). ``samples`` lists (output, time) pairs
    recorded as columns ``"<output>@<time>"``; the communication grid includes those
    times. ``settle_time`` is where the residual begins (default: the run's
    ``spinup.T_s``). ``time_limit`` stops a run after that many seconds of wall time
    (checked between communication steps; not part of a run's key).
    """

    stop_time: float | None = None
    output_interval: float | None = None
    start_time: float = 0.0
    bounds: tuple[tuple[str, float], ...] = ()
    samples: tuple[tuple[str, float], ...] = ()
    settle_time: float | None = None
    time_limit: float | None = None

    def as_key_data(self) -> dict[str, Any]:
        return {
            "stop_time": self.stop_time,
            "output_interval": self.output_interval,
            "start_time": self.start_time,
            "bounds": [list(b) for b in self.bounds],
            "samples": [list(s) for s in self.samples],
            "settle_time": self.settle_time,
        }


@dataclass(frozen=True)
class Run:
    """One run: which unit (label and path) and which start values."""

    key: str
    unit: str
    fmu_path: str
    parameters: dict[str, float | int] = field(hash=False)


def sample_column(name: str, at: float) -> str:
    """Column name of output ``name`` sampled at time ``at``."""
    return f"{name}@{at:g}"


def blank_values(settings: RunSettings) -> Row:
    """The summary and sample columns of a run, all NaN (what a failed run reports)."""
    row: Row = dict.fromkeys(SUMMARY_NAMES, math.nan)
    row.update({sample_column(n, t): math.nan for n, t in settings.samples})
    return row


def worker_name() -> str:
    """host:pid of this process, the worker column of its rows."""
    return f"{socket.gethostname()}:{os.getpid()}"


def run_key(
    unit: str, guid: str, parameters: Mapping[str, float | int], settings: RunSettings
) -> str:
    """A stable identifier of a run: a hash of its unit and all its inputs."""
    data = {
        "unit": unit,
        "guid": guid,
        "parameters": sorted((name, value) for name, value in parameters.items()),
        "settings": settings.as_key_data(),
    }
    text = json.dumps(data, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def grid_points(grid: Mapping[str, Sequence[float]]) -> list[dict[str, float]]:
    """Every combination of the grid's values (the last name varies fastest)."""
    names = list(grid)
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*grid.values())]


Chunk = list[Run]


def _unit_facts(fmu_path: Path) -> tuple[str, dict[str, str]]:
    """The GUID and the settable variables (name -> type) of a unit."""
    description = fmpy.read_model_description(str(fmu_path), validate=False)
    settable = {
        v.name: v.type
        for v in description.modelVariables
        if v.causality in ("parameter", "input")
        or (v.initial == "exact" and v.causality != "independent")
    }
    return description.guid, settable


def variable_units(fmu_path: str | os.PathLike) -> dict[str, str]:
    """The unit of every variable of a unit that has one (its modelDescription.xml)."""
    description = fmpy.read_model_description(str(fmu_path), validate=False)
    return {v.name: v.unit for v in description.modelVariables if v.unit}


def column_units(units: Mapping[str, str | os.PathLike], columns: Sequence[str]) -> dict[str, str]:
    """The physical unit of each column of a sweep's table that has one: a parameter's
    or a start value's from the units' descriptions, a summary's from the output it is
    taken from, ``<output>@<time>`` from the output, and seconds for the times."""
    known: dict[str, str] = {}
    for path in units.values():
        for name, unit in variable_units(path).items():
            known.setdefault(name, unit)
    summary = dict(SUMMARY_COLUMNS)
    found: dict[str, str] = {}
    for column in columns:
        source = summary.get(column, column.split("@")[0])
        unit = STATUS_UNITS.get(column) or known.get(source)
        if unit:
            found[column] = unit
    return found


def column_label(column: str, units: Mapping[str, str]) -> str:
    """``name [unit]``: a column as the CSV header and the plot axes show it."""
    unit = units.get(column)
    return f"{column} [{unit}]" if unit else column


def plan_runs(
    units: Mapping[str, str | os.PathLike],
    parameter_sets: Sequence[Mapping[str, float | int]],
    settings: RunSettings,
    unit_values: Mapping[str, Mapping[str, float | int]] | None = None,
) -> tuple[list[Run], dict[str, type]]:
    """Every run of the sweep (units outer, parameter sets inner) and each parameter's
    Python type; checks that every unit has every parameter. ``unit_values`` are start
    values of each unit applied under the parameter sets."""
    runs: list[Run] = []
    types: dict[str, type] = {}
    for label, path in units.items():
        path = Path(path).resolve()
        guid, settable = _unit_facts(path)
        base = dict((unit_values or {}).get(label, {}))
        for swept in parameter_sets:
            values = {**base, **swept}
            unknown = [n for n in values if n not in settable]
            if unknown:
                raise ValueError(
                    f"unit {label!r} ({path.name}) has no settable variable "
                    f"{', '.join(unknown)} (a scene's 'fixed' parameters are constants of "
                    "the unit)"
                )
            parameters = {name: _typed(label, name, settable[name], value)
                          for name, value in values.items()}  # fmt: skip
            for name, value in parameters.items():
                types.setdefault(name, type(value))
            key = run_key(label, guid, parameters, settings)
            runs.append(Run(key=key, unit=label, fmu_path=str(path), parameters=parameters))
    return runs, types


def _typed(unit: str, name: str, kind: str, value: float | int) -> float | int:
    """``value`` as the variable's Python type; a non-integer for an Integer, Boolean or
    Enumeration variable is an error (it would be truncated), as is a non-number."""
    if isinstance(value, bool) and kind == "Boolean":
        return int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} of unit {unit!r}: {value!r} is not a number")
    if kind not in ("Integer", "Boolean", "Enumeration"):
        return float(value)
    if not (math.isfinite(value) and float(value).is_integer()):
        raise ValueError(
            f"{name} of unit {unit!r} is an {kind} variable: {value!r} is not an integer "
            "(allowed: whole numbers such as 0, 1, 2)"
        )
    if kind == "Boolean" and value not in (0, 1):
        raise ValueError(f"{name} of unit {unit!r} is a Boolean variable: {value!r} is not 0 or 1")
    return int(value)


def chunked(runs: Sequence[Run], size: int) -> Iterator[Chunk]:
    for start in range(0, len(runs), size):
        yield list(runs[start : start + size])


def default_chunk_size(run_count: int, workers: int) -> int:
    """About eight tasks per worker, at most 32 runs a task: enough to balance the load
    and stream results, few enough to amortise the cost of a task."""
    return max(1, min(32, math.ceil(run_count / (8 * max(1, workers)))))
