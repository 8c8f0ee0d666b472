"""Co-simulation results as CSV and figures, and one comparison of two results.

Every result names its columns ``<unit>.<variable>`` (a co-simulation's, and a monolithic
model's from :func:`~fmubeam.studies.cosim.monolithic.compose_models`); a result named
otherwise is brought to that naming with :func:`renamed` before it is compared.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

COLUMN_UNITS = {"time": "s", "iterations": "1"}  # the master's own columns


def result_units(units: Mapping[str, str | os.PathLike], prefixed: bool = True) -> dict[str, str]:
    """The physical unit of each result column a unit's description gives one:
    ``<unit>.<variable>`` for the units of a system (``prefixed``), the bare variable name
    for one unit run alone (a monolithic model already names them ``<unit>.<variable>``)."""
    from fmubeam.studies.batch.plan import variable_units

    found = dict(COLUMN_UNITS)
    for name, path in units.items():
        for variable, unit in variable_units(path).items():
            found[f"{name}.{variable}" if prefixed else variable] = unit
    return found


def write_csv(
    result: np.ndarray, path: str | os.PathLike, units: Mapping[str, str] | None = None
) -> Path:
    """Write a co-simulation result (one column per recorded variable) as CSV; each header
    names its unit, ``bus.theta [rad]`` (from ``units``, see :func:`result_units`; time in s
    and the coupling iterations as 1 always)."""
    from fmubeam.studies.batch.plan import column_label

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(result.dtype.names)
    known = {**COLUMN_UNITS, **(units or {})}
    header = ",".join(column_label(name, known) for name in names)
    columns = np.column_stack([result[name].astype(float) for name in names])
    np.savetxt(path, columns, delimiter=",", header=header, comments="", fmt="%.12g")
    return path


def read_csv(path: str | os.PathLike) -> np.ndarray:
    """A result written by :func:`write_csv` as a structured array whose fields are the
    bare column names (``bus.theta``, the `` [unit]`` of each header dropped)."""
    with open(path) as stream:
        header = stream.readline().rstrip("\n").split(",")
    names = [re.sub(r" \[[^\]]*\]$", "", label) for label in header]
    values = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    result = np.empty(len(values), dtype=[(name, float) for name in names])
    for index, name in enumerate(names):
        result[name] = values[:, index]
    return result


def renamed(result: np.ndarray, names: dict[str, str]) -> np.ndarray:
    """A copy of ``result`` with the columns in ``names`` renamed (old name → new name)."""
    unknown = sorted(set(names) - set(result.dtype.names))
    if unknown:
        raise KeyError(f"the result has no column {', '.join(unknown)}")
    copy = result.copy()
    copy.dtype.names = [names.get(name, name) for name in result.dtype.names]
    return copy


def compare_results(
    result: np.ndarray, reference: np.ndarray, columns: list[str] | None = None
) -> dict[str, float]:
    """Largest |result − reference| of each column on the reference's time points (the
    result interpolated; default: every column both have but ``time`` and ``iterations``)."""
    from fmubeam.studies.metrics import max_difference

    if columns is None:
        columns = [
            name
            for name in reference.dtype.names
            if name in result.dtype.names and name not in ("time", "iterations")
        ]
    missing = [c for c in columns if c not in result.dtype.names or c not in reference.dtype.names]
    if missing:
        raise KeyError(f"both results need the columns {', '.join(missing)}")
    return {
        column: max_difference(result["time"], result[column], reference["time"], reference[column])
        for column in columns
    }


def _columns_ending(result: np.ndarray, *suffixes: str) -> list[str]:
    return [name for name in result.dtype.names if name.endswith(suffixes)]


def plot_result(result: np.ndarray, path: str | os.PathLike, title: str = "") -> Path:
    """Attitude and rate, appendage tip deflections, wheel speed and torque (those present)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("attitude (rad)", _columns_ending(result, "bus.theta", "hub.theta")),
        ("rate (rad/s)", _columns_ending(result, "bus.omega", "hub.omega")),
        ("tip deflection (m)", _columns_ending(result, "tip.v")),
        ("wheel speed (rad/s)", _columns_ending(result, "wheel.speed")),
        ("wheel torque (N·m)", _columns_ending(result, "wheel.torque", "torque.bus")),
    ]
    panels = [(label, names) for label, names in panels if names]
    if not panels:
        panels = [("outputs", [n for n in result.dtype.names if n not in ("time", "iterations")])]
    figure, axes = plt.subplots(len(panels), 1, figsize=(8, 2.1 * len(panels) + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (label, names) in zip(axes, panels, strict=True):
        for name in names:
            ax.plot(result["time"], result[name], label=name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("time (s)")
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
