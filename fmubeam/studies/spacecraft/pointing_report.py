"""The figure and the report of a pointing study (:mod:`~.pointing`).

The report states each figure for the three runs, the co-simulation's coupling error (its
largest differences from the monolithic run) and, figure by figure, whether the
co-simulation agrees with the monolithic run within it:

- pointing error, jitter: within the pointing-error coupling error (the largest sampled
  angle and the RMS of the angle's variation cannot differ by more than the largest
  difference of the two angle histories);
- peak rate: within √3 (the number of rate components) times the largest rate-component
  difference; peak wheel speed and
  tip deflection: within theirs;
- settling time: the monolithic run stays within the band plus the coupling error from
  the co-simulation's settling time on.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from fmubeam.studies import metrics
from fmubeam.studies.spacecraft.pointing import RUNS, StudyOutcome, attitude

UNITS = {
    "pointing error": "rad",
    "settling time": "s",
    "jitter": "rad",
    "peak rate": "rad/s",
    "peak wheel speed": "rad/s",
    "peak tip deflection": "m",
}
RATE_COMPONENTS = 3  # the body rate's: its norm differs by at most √3 × the largest component's
TOLERANCE = {  # which coupling error bounds a figure's difference, and by what factor
    "pointing error": ("pointing error", 1.0),
    "jitter": ("pointing error", 1.0),
    "peak rate": ("rate", math.sqrt(RATE_COMPONENTS)),
    "peak wheel speed": ("wheel speed", 1.0),
    "peak tip deflection": ("tip deflection", 1.0),
}


def _number(value: float) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.4g}"


def agreement(outcome: StudyOutcome) -> dict[str, tuple[float, float, bool]]:
    """Per figure: |co-simulation − monolithic|, the coupling error bounding it, agreed."""
    cosim = outcome.figures.get("co-simulation", {})
    mono = outcome.figures.get("monolithic", {})
    found = {}
    for name, (group, factor) in TOLERANCE.items():
        if name in cosim and name in mono and group in outcome.coupling:
            difference = abs(cosim[name] - mono[name])
            bound = factor * outcome.coupling[group]
            found[name] = (difference, bound, bool(difference <= bound * (1 + 1e-9)))
    settle = cosim.get("settling time", math.nan)
    reference = outcome.runs["monolithic"].result
    if math.isfinite(settle) and reference is not None and "pointing error" in outcome.coupling:
        error = metrics.pointing_error(attitude(reference), outcome.study.commanded)
        left = metrics.largest_deviation(reference["time"], error, settle)
        bound = outcome.study.settle_band + outcome.coupling["pointing error"]
        found["settling time"] = (
            abs(settle - mono.get("settling time", math.nan)),
            bound,
            left <= bound,
        )
    return found


def write_report(outcome: StudyOutcome, path: str | os.PathLike) -> Path:
    """``report.md``: the runs, their figures, the coupling error and the agreement."""
    study = outcome.study
    lines = [f"# {study.name}", "", study.description + ".", ""]
    q = ", ".join(f"{v:.6g}" for v in study.commanded)
    q0 = ", ".join(f"{v:.6g}" for v in study.bus_start("q"))
    rate = study.bus_start("omega")
    start = "rest" if not any(rate) else "ω = (" + ", ".join(f"{v:.6g}" for v in rate) + ") rad/s"
    lines += [
        f"Commanded attitude q = ({q}) (scalar first, body to inertial), from {start} at "
        f"({q0}). Settled: pointing error within "
        f"{study.settle_band:g} rad; pointing error and jitter measured over "
        f"{study.window[0]:g}–{study.window[1]:g} s.",
        "",
        "## Runs",
        "",
        "| run | what | wall time (s) | status |",
        "|---|---|---|---|",
    ]
    count = len(outcome.study.design.models())
    what = {
        "co-simulation": f"{count} units co-simulated by fmubeam's master",
        "monolithic": "the same models composed into one unit: no coupling error",
        "rigid": "the craft with rigid arrays (their inertia on the bus) as one unit",
    }
    for label in RUNS:
        run = outcome.runs[label]
        status = "complete" if not run.failure else f"FAILED: {run.failure}"
        if run.failure and run.result is not None and len(run.result):
            status += f" (kept: {len(run.result)} rows to t = {run.result['time'][-1]:g} s)"
        note = f" ({run.note})" if run.note else ""
        lines.append(f"| {label} | {what[label]}{note} | {run.seconds:.1f} | {status} |")
    lines += ["", "## Figures", ""]
    agreed = agreement(outcome)
    names = list(UNITS)
    lines += [
        "| figure | co-simulation | monolithic | rigid | abs(co-sim − monolithic) | agrees |",
        "|---|---|---|---|---|---|",
    ]
    for name in names:
        values = [outcome.figures.get(label, {}).get(name, math.nan) for label in RUNS]
        if all(not math.isfinite(v) for v in values):
            continue
        difference, _, ok = agreed.get(name, (math.nan, math.nan, None))
        verdict = "–" if ok is None else ("yes" if ok else "NO")
        lines.append(
            f"| {name} ({UNITS[name]}) | "
            + " | ".join(_number(v) for v in values)
            + f" | {_number(difference)} | {verdict} |"
        )
    lines += ["", "## Coupling error", ""]
    if outcome.coupling:
        parts = {
            "pointing error": "rad of pointing error",
            "rate": "rad/s of body rate",
            "wheel speed": "rad/s of wheel speed",
            "tip deflection": "m of tip deflection",
        }
        stated = ", ".join(
            f"{outcome.coupling[k]:.3g} {text}"
            for k, text in parts.items()
            if k in outcome.coupling
        )
        lines += [
            "The co-simulation differs from the monolithic run (the same equations, one "
            f"solver) by at most {stated}. That is its coupling error.",
            "",
        ]
        if agreed:
            verdict = "within" if all(ok for _, _, ok in agreed.values()) else "NOT all within"
            lines.append(
                f"The co-simulation's figures agree with the monolithic ones {verdict} it "
                f"(peak rate: √{RATE_COMPONENTS} × the rate error; settling time: the "
                "monolithic run stays "
                "within the band plus the pointing-error coupling error from the "
                "co-simulation's settling time on)."
            )
    else:
        lines.append("Not measured: the co-simulation or the monolithic run has no result.")
    lines.append("")
    path = Path(path)
    path.write_text("\n".join(lines))
    return path


def plot_study(outcome: StudyOutcome, path: str | os.PathLike) -> Path:
    """Pointing error, body rates, wheel speeds, tip deflections and the co-simulation's
    difference from the monolithic run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    study = outcome.study
    results = {label: run.result for label, run in outcome.runs.items() if run.result is not None}
    styles = {"co-simulation": "-", "monolithic": "--", "rigid": ":"}
    figure, axes = plt.subplots(5, 1, figsize=(8.5, 13), sharex=True)
    for label, result in results.items():
        if len(result) < 2:
            continue
        error = metrics.pointing_error(attitude(result), study.commanded)
        axes[0].semilogy(result["time"], np.maximum(error, 1e-12), styles[label], label=label)
        for i in (1, 2, 3):
            axes[1].plot(
                result["time"], result[f"bus.bus.omega[{i}]"], styles[label],
                label=f"ω{i} {label}", linewidth=1.0,
            )  # fmt: skip
    cosim = results.get("co-simulation")
    mono = results.get("monolithic")
    if cosim is not None and len(cosim) > 1:
        for name in (
            n for n in cosim.dtype.names if n.startswith("wheels.wheel[") and n.endswith("speed")
        ):
            axes[2].plot(cosim["time"], cosim[name], label=name.removeprefix("wheels."))
        for name in (n for n in cosim.dtype.names if n.endswith((".tip.v", ".tip.w"))):
            axes[3].plot(cosim["time"], cosim[name], label=name)
            if mono is not None and name in mono.dtype.names:
                axes[3].plot(mono["time"], mono[name], "k--", linewidth=0.6)
    if cosim is not None and mono is not None and len(cosim) > 1:
        mine = metrics.pointing_error(attitude(cosim), study.commanded)
        theirs = metrics.pointing_error(attitude(mono), study.commanded)
        gap = np.abs(np.interp(mono["time"], cosim["time"], mine) - theirs)
        axes[4].semilogy(mono["time"], np.maximum(gap, 1e-16), label="co-sim − monolithic")
    labels = (
        "pointing error (rad)",
        "body rate (rad/s)",
        "wheel speed (rad/s)",
        "tip deflection (m)",
        "difference (rad)",
    )
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=6, loc="best", ncol=2)
    axes[-1].set_xlabel("time (s)")
    figure.suptitle(f"{study.name}: {study.description}", fontsize=8)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
