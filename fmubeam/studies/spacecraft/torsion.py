"""A pointing study with the panels off the booms' axes, torsion on against torsion off.

The panels of :class:`~.craft.ArrayDesign` sit on the booms' axes; real ones hang off it
(``panel_height``), so the craft's turn accelerates their centres across the axis and
puts a moment about it on the boom, and the boom twists. :func:`torsion_designs` gives the
craft of a study twice with the panels ``height`` m off the axis: the booms torsionally
rigid (the units as before), and with ``twist_modes`` linear torsion modes of stiffness
``GJ`` (:mod:`fmubeam.model.energies`). :func:`run_torsion_comparison` runs both as the
monolithic unit (one solver, no coupling error, so the difference is the torsion's alone)
and the craft with rigid arrays (the same panels off the axes) for scale, and writes
``rigid.csv``, ``torsion_off.csv``, ``torsion_on.csv``, ``torsion.<format>`` (the
pointing errors, the differences on − off and off − rigid, the panels' twist) and
``torsion.md`` (the figures of :func:`~.pointing.measure` side by side, the largest
differences and the estimate below).

What to expect: a panel of mass m whose centre is h off the axis of a boom of length L
and torsional stiffness GJ, accelerated across the axis by a, twists by φ = m a h L / GJ
and so moves across by h φ = m a h² L / GJ, beside the boom's bending m a L³ / 3EI: the
torsion adds :func:`added_compliance` c = 3 EI h² / (GJ L²) to the panel's lateral
compliance, and so changes the pointing error by about c times what the booms' bending
changes it from the rigid craft's.

Default: an open-section boom, GJ = EI/10 (its first torsional frequency with the panel,
about 8 rad/s, is above the first bending one and within reach of the slew's torque
steps), ρI_p = 2ρA·EI/EA (a thin tube's), panels 0.5 m off the axis.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmubeam.fmu import build_fmu
from fmubeam.model.beam import preset
from fmubeam.studies import metrics
from fmubeam.studies.cosim import compose_models, result_units, write_csv
from fmubeam.studies.spacecraft.craft import CraftDesign
from fmubeam.studies.spacecraft.pointing import (
    STUDIES,
    PointingStudy,
    Progress,
    Run,
    attitude,
    measure,
    quiet,
    simulate_run,
)
from fmubeam.studies.spacecraft.study import clipped_window
from fmubeam.studies.spacecraft.systems import PRECISE_SOLVER

TORSION_RUNS = ("rigid", "torsion off", "torsion on")
PANEL_HEIGHT = 0.5


def open_section(beam: str = "kane1987") -> tuple[float, float]:
    """(GJ, ρI_p) of an open-section boom of the preset ``beam``: GJ = EI/10 and a thin
    tube's ρI_p = 2ρA·EI/EA."""
    properties = preset(beam)
    return properties.EI / 10, 2 * properties.rhoA * properties.EI / properties.EA


def added_compliance(design: CraftDesign) -> float:
    """c = 3 EI h² / (GJ L²): the panel's lateral compliance the boom's twist adds, relative
    to the boom's bending (see the module's docstring); 0 without torsion."""
    array = design.array
    if not array.twist_modes:
        return 0.0
    beam = preset(array.beam)
    return 3 * beam.EI * array.panel_height**2 / (array.GJ * beam.L**2)


def torsion_designs(
    design: CraftDesign,
    GJ: float | None = None,
    rhoIp: float | None = None,
    height: float = PANEL_HEIGHT,
    twist_modes: int = 1,
) -> dict[str, CraftDesign]:
    """The craft with its panels ``height`` m off the booms' axes, by :data:`TORSION_RUNS`:
    with rigid arrays (``models(flexible=False)``), the booms torsionally rigid, and with
    ``twist_modes`` torsion modes (``GJ``, ``rhoIp``; default :func:`open_section`)."""
    if twist_modes < 1:
        raise ValueError(f"torsion needs at least one twist mode, got twist_modes={twist_modes}")
    default_gj, default_rho = open_section(design.array.beam)
    array = dataclasses.replace(design.array, panel_height=height)
    twisting = dataclasses.replace(
        array,
        GJ=default_gj if GJ is None else GJ,
        rhoIp=default_rho if rhoIp is None else rhoIp,
        twist_modes=twist_modes,
    )
    rigid_booms = dataclasses.replace(design, array=array)
    return {
        "rigid": rigid_booms,
        "torsion off": rigid_booms,
        "torsion on": dataclasses.replace(design, array=twisting),
    }


@dataclass
class TorsionOutcome:
    """The runs of a study with the panels off the axes, their figures, the largest
    differences of the pointing error (``difference``: torsion on − off; ``flexibility``:
    torsion off − rigid) and the files written."""

    study: PointingStudy
    runs: dict[str, Run]
    figures: dict[str, dict[str, float]] = field(default_factory=dict)
    difference: float = float("nan")
    flexibility: float = float("nan")
    files: list[Path] = field(default_factory=list)

    @property
    def compliance(self) -> float:
        """The estimate of :func:`added_compliance` for the study's craft."""
        return added_compliance(self.study.design)

    @property
    def failed(self) -> bool:
        return any(run.failure for run in self.runs.values())


def pointing_difference(
    study: PointingStudy, first: np.ndarray, second: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(t, e₂ − e₁): the difference of the pointing errors of two runs, at ``first``'s
    times."""
    mine = metrics.pointing_error(attitude(first), study.commanded)
    theirs = metrics.pointing_error(attitude(second), study.commanded)
    return first["time"], np.interp(first["time"], second["time"], theirs) - mine


def run_torsion_comparison(
    name: str,
    output: str | os.PathLike,
    *,
    GJ: float | None = None,
    rhoIp: float | None = None,
    height: float = PANEL_HEIGHT,
    twist_modes: int = 1,
    design: CraftDesign | None = None,
    cache_dir: str | os.PathLike | None = None,
    progress: Progress = quiet,
    stop_time: float | None = None,
    figure_format: str = "png",
) -> TorsionOutcome:
    """Run the pointing study ``name`` (of :data:`~.pointing.STUDIES`) with the panels off
    the axes: rigid arrays, torsion off and on (:func:`torsion_designs`), each as its
    monolithic unit, and write the files of the module's docstring into ``output``."""
    if name not in STUDIES:
        raise ValueError(f"unknown pointing study {name!r}; allowed: {', '.join(STUDIES)}")
    factory: Callable[[CraftDesign], PointingStudy] = STUDIES[name]  # type: ignore[assignment]
    designs = torsion_designs(design or CraftDesign(), GJ, rhoIp, height, twist_modes)
    studies = {label: factory(craft) for label, craft in designs.items()}
    if stop_time is not None:  # measured up to where the runs stop
        studies = {
            label: dataclasses.replace(each, window=clipped_window(each.window, stop_time))
            for label, each in studies.items()
        }
    study = studies["torsion on"]
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    end = stop_time or study.stop_time
    runs, files, units = {}, [], {}
    for label, each in studies.items():
        craft, flexible = each.design, label != "rigid"
        model = compose_models(
            "craft_monolithic" if flexible else "craft_rigid",
            craft.models(flexible),
            craft.connections(flexible),
        )
        progress(f"{name}: building the monolithic unit, {label}")
        unit = build_fmu(model, cache_dir=cache_dir, solver=PRECISE_SOLVER)
        progress(f"{name}: {label} run")
        runs[label] = simulate_run("monolithic" if flexible else "rigid", unit, each, end,
                                   each.step_size)  # fmt: skip
        runs[label].label = label
        units[label] = result_units({"monolithic": unit}, prefixed=False)
    outcome = TorsionOutcome(study, runs, files=files)
    csvs = ("rigid.csv", "torsion_off.csv", "torsion_on.csv")
    for label, csv in zip(TORSION_RUNS, csvs, strict=True):
        result = runs[label].result
        if result is not None and len(result) > 1:
            files.append(write_csv(result, output / csv, units[label]))
            outcome.figures[label] = measure(studies[label], result)
            twists = [n for n in result.dtype.names if n.endswith(".tip.twist")]
            if twists:
                outcome.figures[label]["peak panel twist"] = max(
                    metrics.largest_deviation(result["time"], result[n], 0.0) for n in twists
                )
    rigid, off, on = (runs[label].result for label in TORSION_RUNS)
    if _complete(off) and _complete(on):
        outcome.difference = float(np.max(np.abs(pointing_difference(study, off, on)[1])))
    if _complete(rigid) and _complete(off):
        outcome.flexibility = float(np.max(np.abs(pointing_difference(study, rigid, off)[1])))
    files.append(plot_torsion(outcome, output / f"torsion.{figure_format}"))
    files.append(write_torsion_report(outcome, output / "torsion.md"))
    return outcome


def _complete(result: np.ndarray | None) -> bool:
    return result is not None and len(result) > 1


def plot_torsion(outcome: TorsionOutcome, path: str | os.PathLike) -> Path:
    """The pointing error with torsion off and on, their difference and the panels' twist."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    study = outcome.study
    results = {k: r.result for k, r in outcome.runs.items() if r.result is not None}
    figure, axes = plt.subplots(3, 1, figsize=(8.5, 9), sharex=True)
    for label, result in results.items():
        if len(result) < 2:
            continue
        error = metrics.pointing_error(attitude(result), study.commanded)
        style = {"rigid": ":", "torsion off": "--", "torsion on": "-"}[label]
        axes[0].semilogy(result["time"], np.maximum(error, 1e-12), style, label=label)
    pairs = (("torsion off", "torsion on"), ("rigid", "torsion off"))
    for first, second in pairs:
        if _complete(results.get(first)) and _complete(results.get(second)):
            t, gap = pointing_difference(study, results[first], results[second])
            scale = 1.0 if first == "torsion off" else added_compliance(study.design)
            label = f"{second} − {first}" + ("" if scale == 1.0 else f", × c = {scale:.3g}")
            axes[1].plot(t, scale * gap, "-" if scale == 1.0 else "k:", label=label)
    on = results.get("torsion on")
    if on is not None:
        for name in (n for n in on.dtype.names if n.endswith(".tip.twist")):
            axes[2].plot(on["time"], on[name], label=name)
    labels = ("pointing error (rad)", "difference (rad)", "panel twist (rad)")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("time (s)")
    array = study.design.array
    figure.suptitle(
        f"{study.name}: panels {array.panel_height:g} m off the boom axis, "
        f"GJ = {array.GJ:g} N·m², {array.twist_modes} twist modes, against torsion off",
        fontsize=8,
    )
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def write_torsion_report(outcome: TorsionOutcome, path: str | os.PathLike) -> Path:
    """The two runs' figures side by side, the largest pointing-error difference and any
    failure."""
    study, array = outcome.study, outcome.study.design.array
    start, stop = study.window
    lines = [
        f"# {study.name}: torsion on against torsion off",
        "",
        f"{study.description}; the panels' centres {array.panel_height:g} m off the boom "
        f"axis. Torsion on: {array.twist_modes} linear torsion modes, GJ = {array.GJ:g} N·m², "
        f"ρI_p = {array.rhoIp:g} kg·m; torsion off: the same booms torsionally rigid; rigid "
        f"arrays: their inertia (panels off the axes) on the bus. Every run is a monolithic "
        f"unit; pointing error and jitter over {start:g}–{stop:g} s.",
        "",
        "| figure | rigid arrays | torsion off | torsion on |",
        "|---|---|---|---|",
    ]
    names = {figure: None for figures in outcome.figures.values() for figure in figures}
    for figure in names:
        values = [outcome.figures.get(label, {}).get(figure) for label in TORSION_RUNS]
        row = ["–" if value is None else f"{value:.4g}" for value in values]
        lines.append(f"| {figure} | {' | '.join(row)} |")
    lines += [
        "",
        f"Largest difference of the pointing error, torsion on − off: "
        f"{outcome.difference:.3g} rad; torsion off − rigid arrays: {outcome.flexibility:.3g} "
        f"rad. Their ratio {outcome.difference / outcome.flexibility:.3g} against the "
        f"compliance the twist adds to the panel's, c = 3 EI h² / (GJ L²) = "
        f"{outcome.compliance:.3g}.",
    ]
    for label, run in outcome.runs.items():
        if run.failure:
            lines.append(f"\nThe {label} run failed: {run.failure}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path
