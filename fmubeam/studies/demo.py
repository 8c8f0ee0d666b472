"""The main job: Kane's spin-up beam with every formulation, as FMI units.

``run_demo()`` builds the unit of each formulation of the shipped scene ``kane_spinup``
(cached by content hash, so later runs skip the compiler), runs them and writes to the
output folder:

- ``demo.png``: in-plane tip deflection against time for every formulation (Kane, Ryan &
  Banerjee's picture: the conventional model diverges, the others stay bounded), with the
  hub-rate profile below;
- ``demo.csv``: time, hub rate and every formulation's tip deflections;
- ``report.md``: peak deflection (value, time), residual vibration after the spin-up and
  build and run times.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fmubeam.model import formulations
from fmubeam.model.hub import SPINUP
from fmubeam.studies import metrics
from fmubeam.studies.scenes import (
    Scene,
    SceneError,
    UnitRun,
    build_scene_units,
    load_scene,
    simulate_scene,
)

DEFAULT_SCENE = "kane_spinup"  # the shipped scene
# One colour per formulation besides conventional (red) and exact (black): matplotlib's
# tab10 without its red, then four lighter ones of tab20.
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
    "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#c5b0d5",
)  # fmt: skip
DIVERGED_FRACTION = 0.5  # a tip deflection beyond half the beam length has left the model


@dataclass(frozen=True)
class Summary:
    """Figures of one formulation's run for the report."""

    formulation: str
    peak: float  # the signed peak tip deflection (metrics.peak), m
    peak_time: float
    residual: float | None  # residual amplitude after the spin-up (metrics), m
    diverged: bool
    build_seconds: float
    run_seconds: float


@dataclass(frozen=True)
class DemoResult:
    scene: Scene
    units: dict[str, UnitRun]
    summaries: list[Summary]
    figure: Path
    csv: Path
    report: Path
    seconds: float


def summarize(scene: Scene, unit: UnitRun) -> Summary:
    """Peak, residual vibration and times of one unit's run (:mod:`fmubeam.studies.metrics`)."""
    t, v = unit.result["time"], unit.result["tip.v"]
    peak, peak_time = metrics.peak(t, v)
    residual = metrics.residual_amplitude(t, v, scene.hub.T_s)
    diverged = (not np.all(np.isfinite(v))) or abs(peak) > DIVERGED_FRACTION * scene.beam.L
    return Summary(
        unit.formulation,
        peak,
        peak_time,
        None if np.isnan(residual) else residual,
        bool(diverged),
        unit.build_seconds,
        unit.run_seconds,
    )


def run_demo(
    output_dir: str | Path = "out/demo",
    formulation_keys: Sequence[str] | None = None,
    stop_time: float | None = None,
    scene_path: str | Path = DEFAULT_SCENE,
    cache_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    figure_format: str = "png",
    fmi_version: int = 2,
) -> DemoResult:
    """Build, run and plot Kane's spin-up for the chosen formulations (default: the scene's)
    as FMI ``fmi_version`` units (2 or 3); the figure is ``demo.<figure_format>`` (png, svg or
    pdf)."""
    started = time.perf_counter()
    scene = load_scene(scene_path)
    if formulation_keys:
        unknown = [k for k in formulation_keys if k not in formulations.KEYS]
        if unknown:
            raise SceneError(
                f"unknown formulation(s) {', '.join(unknown)}; "
                f"known: {', '.join(formulations.KEYS)}"
            )
        scene = scene.only(formulation_keys)
    if scene.hub.type is not SPINUP or "tip.v" not in (scene.outputs or ("tip.v",)):
        raise SceneError(f"{scene.source}: the demo needs a spin-up scene with output tip.v")
    if stop_time is not None:
        if not (math.isfinite(stop_time) and stop_time > 0):
            raise SceneError(f"stop time must be a number > 0, got {stop_time!r}")
        scene = replace(
            scene, stop_time=stop_time, output_interval=min(scene.output_interval, stop_time)
        )
    units = build_scene_units(
        scene, cache_dir=cache_dir, progress=progress, fmi_version=fmi_version
    )
    simulate_scene(scene, units, progress=progress)
    summaries = [summarize(scene, unit) for unit in units.values()]

    output = Path(output_dir)
    output.mkdir(parents=True, exist_ok=True)
    if progress:
        progress("writing figure, CSV and report")
    figure = plot_demo(scene, units, summaries, output / f"demo.{figure_format}", fmi_version)
    table = write_csv(units, output / "demo.csv")
    seconds = time.perf_counter() - started
    report = write_report(scene, summaries, output / "report.md", seconds, fmi_version, figure.name)
    return DemoResult(scene, units, summaries, figure, table, report, seconds)


def write_csv(units: dict[str, UnitRun], path: Path) -> Path:
    """One row per output time: time, hub rate, then each formulation's tip outputs (each
    header with its unit)."""
    first = next(iter(units.values())).result
    columns: list[tuple[str, np.ndarray]] = [("time [s]", first["time"])]
    if "hub.omega" in first.dtype.names:
        columns.append(("hub.omega [rad/s]", first["hub.omega"]))
    for key, unit in units.items():
        for name in ("tip.u", "tip.v"):
            if name in unit.result.dtype.names:
                columns.append((f"{key}.{name} [m]", unit.result[name]))
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow([name for name, _ in columns])
        for row in zip(*(values for _, values in columns), strict=True):
            writer.writerow([f"{value:.10g}" for value in row])
    return path


def _style(key: str, index: int) -> dict:
    """Line style per formulation: conventional red, exact (the geometrically exact beam)
    black, every other one a colour of its own (:data:`PALETTE`, as many as formulations)."""
    if key == "conventional":
        return {"color": "#d62728", "lw": 1.8, "ls": "-"}
    if key == "exact":
        return {"color": "black", "lw": 2.2, "ls": "-", "zorder": 5}
    dashes = ["-", "--", "-.", ":"]
    return {"color": PALETTE[index % len(PALETTE)], "lw": 1.4, "ls": dashes[index % len(dashes)]}


def plot_demo(
    scene: Scene,
    units: dict[str, UnitRun],
    summaries: list[Summary],
    path: Path,
    fmi_version: int,
) -> Path:
    """The two-panel figure: tip deflection of every formulation, and the hub rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_key = {s.formulation: s for s in summaries}
    bounded = [s for s in summaries if not s.diverged]
    figure, (top, bottom) = plt.subplots(
        2,
        1,
        figsize=(11, 7),
        sharex=True,
        gridspec_kw={"height_ratios": [3, 1], "hspace": 0.08},
        constrained_layout=True,
    )
    if bounded:
        low = min(
            min(unit.result["tip.v"].min(), 0.0)
            for k, unit in units.items()
            if not by_key[k].diverged
        )
        high = max(
            max(unit.result["tip.v"].max(), 0.0)
            for k, unit in units.items()
            if not by_key[k].diverged
        )
        span = max(high - low, 1e-6)
        limits = (low - 0.3 * span, high + 0.12 * span)
    else:
        limits = None

    others = 0
    for key, unit in units.items():
        t, v = unit.result["time"], unit.result["tip.v"]
        style = _style(key, others)
        others += key not in ("conventional", "exact")
        summary = by_key[key]
        label = key + (" (diverges)" if summary.diverged else "")
        top.plot(t, v, label=label, **style)
        if summary.diverged and limits is not None:
            outside = np.nonzero((v < limits[0]) | (v > limits[1]) | ~np.isfinite(v))[0]
            if outside.size:
                i = outside[0]
                edge = limits[1] if v[i] > limits[1] else limits[0]
                top.plot(
                    [t[i]],
                    [edge],
                    marker="v" if edge < 0 else "^",
                    ms=10,
                    color=style["color"],
                    clip_on=False,
                    zorder=6,
                )
                top.annotate(  # low in the middle: left of the peak's inset, never over it
                    f"{key} leaves the axes\nat t = {t[i]:.1f} s and reaches\n"
                    f"|v| = {abs(summary.peak):.1e} m by t = {t[-1]:g} s",
                    xy=(t[i], edge),
                    xytext=(0.28, 0.12 if edge < 0 else 0.88),
                    textcoords="axes fraction",
                    color=style["color"],
                    fontsize=9,
                    ha="left",
                    va="center",
                    arrowprops={"arrowstyle": "->", "color": style["color"]},
                )
    if limits is not None:
        top.set_ylim(*limits)
    top.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    top.set_ylabel("in-plane tip deflection v(L, t)  [m]")
    top.set_title(
        f"Beam {scene.beam.name} spun up to Ω_s = {scene.hub.Omega_s:g} rad/s in "
        f"T_s = {scene.hub.T_s:g} s: "
        f"{'every formulation' if len(units) == len(formulations.KEYS) else 'formulations'}"
        f" as FMI {fmi_version}.0 units, run by FMPy",
        fontsize=11,
    )
    top.legend(
        loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=9, title="formulation"
    )
    top.grid(alpha=0.25)

    if bounded and units:
        peak = min(bounded, key=lambda s: s.peak)
        if peak.peak < 0 and scene.stop_time > peak.peak_time + 1:
            _zoom_on_peak(top, units, by_key, peak)

    first = next(iter(units.values())).result
    t, omega = first["time"], first["hub.omega"]
    bottom.plot(t, omega, color="0.2", lw=1.8)
    frequency = scene.beam.first_bending_frequency()
    bottom.axhline(frequency, color="#d62728", lw=1.0, ls="--")
    bottom.fill_between(t, frequency, omega, where=omega > frequency, color="#d62728", alpha=0.15)
    bottom.text(
        0.01 * t[-1],
        frequency + 0.08 * max(scene.hub.Omega_s, frequency),
        f"first bending frequency {frequency:.2f} rad/s: above it the conventional "
        "model has no bending stiffness left",
        color="#d62728",
        ha="left",
        va="bottom",
        fontsize=9,
    )
    bottom.axvline(scene.hub.T_s, color="0.6", lw=0.8, ls=":")
    top.axvline(scene.hub.T_s, color="0.6", lw=0.8, ls=":")
    bottom.set_ylabel("hub rate [rad/s]")
    bottom.set_xlabel("time [s]")
    bottom.set_xlim(t[0], t[-1])
    bottom.set_ylim(0, max(scene.hub.Omega_s, frequency) * 1.45)
    bottom.grid(alpha=0.25)
    figure.savefig(path, dpi=130)
    plt.close(figure)
    return path


def _zoom_on_peak(axes, units, by_key, peak: Summary) -> None:
    """An inset around the deepest peak, where the bounded formulations differ by mm."""
    near = [
        unit.result
        for key, unit in units.items()
        if not by_key[key].diverged and by_key[key].peak < 0.9 * peak.peak
    ]
    window = 0.5
    values = np.concatenate(
        [r["tip.v"][np.abs(r["time"] - peak.peak_time) <= window] for r in near]
    )
    low, high = float(values.min()), float(np.quantile(values, 0.5))
    pad = 0.1 * (high - low)
    inset = axes.inset_axes([0.6, 0.06, 0.36, 0.4])
    others = 0
    for key, unit in units.items():
        style = _style(key, others)
        others += key not in ("conventional", "exact")
        if not by_key[key].diverged:
            inset.plot(unit.result["time"], unit.result["tip.v"], **style)
    inset.set_xlim(peak.peak_time - window, peak.peak_time + window)
    inset.set_ylim(low - pad, high + pad)
    inset.set_title("the peak, enlarged", fontsize=8)
    inset.tick_params(labelsize=7)
    inset.grid(alpha=0.25)
    from matplotlib.patches import Rectangle

    axes.add_patch(
        Rectangle(
            (peak.peak_time - window, low - pad),
            2 * window,
            high - low + 2 * pad,
            fill=False,
            edgecolor="0.5",
            lw=0.8,
        )
    )
    axes.annotate(
        "",
        xy=(0.6, 0.3),
        xycoords="axes fraction",
        xytext=(peak.peak_time + window, high + pad),
        textcoords="data",
        arrowprops={"arrowstyle": "->", "color": "0.5", "lw": 0.8},
    )


def write_report(
    scene: Scene,
    summaries: list[Summary],
    path: Path,
    seconds: float,
    fmi_version: int,
    figure: str = "demo.png",
) -> Path:
    """A short Markdown report: the table of peaks, residual vibration and times."""
    lines = [
        f"# {scene.description or scene.name}",
        "",
        f"Scene `{scene.name}`: beam `{scene.beam.name}` (L = {scene.beam.L:g} m, "
        f"first bending frequency {scene.beam.first_bending_frequency():.2f} rad/s), hub spun "
        f"up to Ω_s = {scene.hub.Omega_s:g} rad/s in T_s = {scene.hub.T_s:g} s, "
        f"{scene.stop_time:g} s simulated; modes: {scene.modes.inplane} in-plane, "
        f"{scene.modes.axial} axial (where the formulation has an axial field). Each "
        f"formulation is an FMI {fmi_version}.0 unit run by FMPy.",
        "",
        f"![tip deflection]({figure})",
        "",
        "| formulation | peak tip v [m] | at t [s] | residual amplitude [m] "
        "| build [s] | run [s] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        peak = f"{s.peak:.3e} (diverges)" if s.diverged else f"{s.peak:.5f}"
        residual = "—" if s.residual is None or s.diverged else f"{s.residual:.5f}"
        lines.append(
            f"| `{s.formulation}` | {peak} | {s.peak_time:.2f} | {residual} | "
            f"{s.build_seconds:.2f} | {s.run_seconds:.3f} |"
        )
    build = sum(s.build_seconds for s in summaries)
    run = sum(s.run_seconds for s in summaries)
    lines += [
        "",
        "Residual amplitude: half the peak-to-peak tip deflection after the spin-up "
        f"(t ≥ {scene.hub.T_s:g} s). Build times are near zero for units found in the cache.",
        "",
        f"Total: {build:.1f} s building, {run:.2f} s running, {seconds:.1f} s in all.",
        "",
    ]
    path.write_text("\n".join(lines))
    return path
