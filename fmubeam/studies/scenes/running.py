"""Building and running a scene's units; their results as CSV files and a figure."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fmubeam.model.contract import Model
from fmubeam.studies.scenes.scene import Scene, SceneError


@dataclass
class UnitRun:
    """One unit of a scene: where it is, how long it took to build and run, its result."""

    formulation: str
    path: Path
    build_seconds: float
    model: Model | None = None
    result: np.ndarray | None = None
    run_seconds: float = 0.0


def unit_file_name(name: str, fmi_version: int) -> str:
    """``NAME.fmu`` for an FMI 2.0 unit, ``NAME_fmi3.fmu`` for FMI 3.0: building one
    version never overwrites the other's unit in the same folder."""
    return f"{name}.fmu" if fmi_version == 2 else f"{name}_fmi{fmi_version}.fmu"


def build_scene_units(
    scene: Scene,
    directory: str | Path | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    fmi_version: int = 2,
) -> dict[str, UnitRun]:
    """Build (or take from the cache) the unit of every formulation of the scene.

    Every model is built and every name checked before the first unit is written.
    ``directory`` None leaves the units in the cache; ``fmi_version`` is 2 or 3 (the
    file names differ, :func:`unit_file_name`, so one folder can hold both).
    """
    from fmubeam.fmu import build_fmu
    from fmubeam.fmu.build import check_fmi_version

    check_fmi_version(fmi_version)
    models = scene.models()
    units: dict[str, UnitRun] = {}
    for key, model in models.items():
        if progress:
            progress(f"building {model.name}")
        started = time.perf_counter()
        target = (
            None if directory is None else Path(directory) / unit_file_name(model.name, fmi_version)
        )
        path = build_fmu(model, target, cache_dir, solver=scene.solver, fmi_version=fmi_version)
        units[key] = UnitRun(key, Path(path), time.perf_counter() - started, model)
    return units


def simulate_scene(
    scene: Scene,
    units: dict[str, UnitRun],
    stop_time: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, UnitRun]:
    """Run every unit through FMPy with the scene's start values, parameters and inputs."""
    from fmubeam.runtime.simulate import simulate

    if stop_time is not None:
        scene = _with_stop_time(scene, stop_time)
    for key, unit in units.items():
        model = unit.model or scene.model(key)
        if progress:
            progress(f"simulating {model.name}")
        started = time.perf_counter()
        unit.result = simulate(
            unit.path,
            start_values=scene.start_values_for(model),
            stop_time=scene.stop_time,
            output_interval=scene.output_interval,
            input=scene.input_table(model),
        )
        unit.run_seconds = time.perf_counter() - started
    return units


def _with_stop_time(scene: Scene, stop_time: float) -> Scene:
    if not (math.isfinite(stop_time) and stop_time > 0):
        raise SceneError(f"stop time must be a number > 0, got {stop_time!r}")
    return replace(
        scene, stop_time=stop_time, output_interval=min(scene.output_interval, stop_time)
    )


def write_result_csv(
    result: np.ndarray, path: Path, model: Model | None = None, all_outputs: bool = False
) -> Path:
    """One row per output time: time, then the outputs of ``model`` (those its scene
    asked for), or every recorded variable (states too) with ``all_outputs`` or without
    a model; each header names its unit, ``tip.v [m]``."""
    from fmubeam.studies.batch.plan import column_label

    names = list(result.dtype.names)
    units = {"time": "s"}
    if model is not None:
        variables = model.states + model.inputs + model.parameters + model.outputs
        units.update({v.name: v.unit for v in variables if v.unit})
        if not all_outputs:
            kept = set(model.output_names)
            names = [name for name in names if name == "time" or name in kept]
    header = ",".join(column_label(name, units) for name in names)
    columns = np.column_stack([result[name] for name in names])
    np.savetxt(path, columns, delimiter=",", header=header, comments="", fmt="%.10g")
    return path


def plot_scene(scene: Scene, units: dict[str, UnitRun], path: Path) -> Path:
    """One panel per tip displacement (or the first output), every formulation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = {key: unit.result for key, unit in units.items()}
    names = [
        n for n in ("tip.u", "tip.v", "tip.w") if any(n in r.dtype.names for r in results.values())
    ]
    if not names:
        names = [next(iter(results.values())).dtype.names[1]]
    figure, axes = plt.subplots(
        len(names),
        1,
        figsize=(10, 2.6 * len(names) + 1),
        sharex=True,
        squeeze=False,
        constrained_layout=True,
    )
    handles = {}
    styles = ("-", "--", "-.", ":")
    for ax, name in zip(axes[:, 0], names, strict=True):
        for index, (key, result) in enumerate(results.items()):
            if name in result.dtype.names:  # one colour and dash per formulation
                style = {"color": f"C{index % 10}", "ls": styles[index % len(styles)]}
                (handles[key],) = ax.plot(result["time"], result[name], lw=1.4, **style)
        ax.set_ylabel(f"{name} [m]" if name.startswith("tip") else name)
        ax.grid(alpha=0.25)
    axes[0, 0].set_title(scene.description or scene.name, fontsize=11)
    axes[0, 0].legend(
        handles.values(),
        handles.keys(),
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        frameon=False,
        fontsize=9,
    )
    axes[-1, 0].set_xlabel("time [s]")
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path
