"""The figures of the validation report."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fmubeam.studies import metrics

if TYPE_CHECKING:
    pass

from fmubeam.studies.validation.cases import CASES_BY_KEY, MODES_CASE, formulation_registry
from fmubeam.studies.validation.runs import Study

COLOURS = {
    "conventional": "tab:gray",
    "kane": "tab:blue",
    "hanagud_sarkar": "tab:orange",
    "likins": "tab:red",
    "vigneron": "tab:cyan",
    "kaza_kvaternik": "tab:brown",
    "laskin": "tab:purple",
    "banerjee": "tab:pink",
    "nonlinear": "tab:green",
    "exact": "tab:olive",
}


STYLES = {"vigneron": (0, (4, 2)), "banerjee": (0, (1, 1.5)), "hanagud_sarkar": (0, (6, 2))}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _axis_limits(reference: np.ndarray, curves: list[np.ndarray]) -> tuple[float, float]:
    """Limits that show the reference and every curve that stays near it; the rest
    (a divergent model) is clipped."""
    span = float(np.max(np.abs(reference))) or 1.0
    near = [c for c in curves if np.max(np.abs(c)) < 2.0 * span] + [reference]
    low = min(float(np.min(c)) for c in near)
    high = max(float(np.max(c)) for c in near)
    margin = 0.08 * (high - low)
    return low - margin, high + margin


def plot_case(study: Study, case_key: str, path: Path) -> None:
    """Tip deflection of every formulation against the reference (bold), and the error."""
    plt = _pyplot()
    case = CASES_BY_KEY[case_key]
    reference = study.references[case_key]
    runs = {
        k: study.runs[case_key][k] for k in formulation_registry().KEYS if k in study.runs[case_key]
    }
    panels = 3 if case.free else 2
    figure, axes = plt.subplots(
        panels, 1, figsize=(10, 3.4 * panels + 1.0), sharex=True, constrained_layout=True
    )
    top, bottom = axes[0], axes[1]
    top.plot(reference.t, reference.tip_v, color="black", linewidth=3.2, label="reference")
    curves, errors = [], []
    for key, run in runs.items():
        h = run.histories
        style = {"color": COLOURS[key], "linestyle": STYLES.get(key, "-"), "linewidth": 1.3}
        top.plot(h["time"], h["tip.v"], label=key, **style)
        difference = np.interp(reference.t, h["time"], h["tip.v"]) - reference.tip_v
        bottom.plot(reference.t, difference, label=key, **style)
        curves.append(h["tip.v"])
        errors.append(difference)
        if case.free:
            axes[2].plot(h["time"], h["hub.omega"], label=key, **style)
    top.set_ylim(*_axis_limits(reference.tip_v, curves))
    scale = float(np.max(np.abs(reference.tip_v)))
    small = [e for e in errors if np.max(np.abs(e)) < 0.5 * scale]
    limit = max([float(np.max(np.abs(e))) for e in small] + [1e-6]) * 1.15
    bottom.set_ylim(-limit, limit)
    bottom.axhline(0.0, color="black", linewidth=1.0)
    clipped = [k for k, c in zip(runs, curves, strict=True) if np.max(np.abs(c)) >= 2.0 * scale]
    note = f"; {', '.join(clipped)} diverges and is clipped" if clipped else ""
    top.set_title(f"{case.title}\nin-plane tip deflection (reference bold{note})")
    top.set_ylabel("tip v (m)")
    bottom.set_ylabel("tip v − reference (m)")
    bottom.set_title("difference from the reference (formulations far off are clipped)")
    if case.free:
        axes[2].plot(reference.t, reference.omega, color="black", linewidth=3.2)
        axes[2].set_ylabel("hub spin rate (rad/s)")
        axes[2].set_ylim(-0.3, case.Omega_s * 1.25)
    axes[-1].set_xlabel("time (s)")
    for axis in axes:
        axis.axvline(case.T_s, color="0.6", linewidth=0.8, linestyle=":")
        axis.grid(alpha=0.3)
    top.legend(ncol=3, fontsize=9, loc="lower right")
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_modes(study: Study, path: Path) -> None:
    """Error against the number of in-plane modes on Kane's case at Ω_s = 6 (log scale)."""
    plt = _pyplot()
    reference = study.references[MODES_CASE]
    peak_reference, _ = metrics.peak(reference.t, reference.tip_v)
    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    for key in formulation_registry().KEYS:
        by_count = study.mode_runs.get(key)
        if not by_count:
            continue
        counts = list(by_count)
        style = {
            "color": COLOURS[key],
            "linestyle": STYLES.get(key, "-"),
            "marker": "o",
            "markersize": 4,
        }
        left.semilogy(counts, [by_count[n].max_error for n in counts], label=key, **style)
        right.semilogy(
            counts,
            [abs(by_count[n].peak / peak_reference - 1) for n in counts],
            label=key,
            **style,
        )
    left.set_title("largest |tip v − reference| over 0-30 s")
    left.set_ylabel("error (m)")
    right.set_title("relative error of the peak tip deflection")
    right.set_ylabel("|peak / reference peak − 1|")
    for axis in (left, right):
        axis.set_xlabel("in-plane bending modes")
        axis.set_xticks(range(1, max(study.settings.mode_counts) + 1))
        axis.grid(alpha=0.3, which="both")
    left.legend(fontsize=9)
    figure.suptitle(
        "Kane's beam, Ω_s = 6 rad/s: error against the number of modes "
        "(axial modes: as many as bending for DF-1 strain, "
        f"{study.settings.decoupled_axial_modes} otherwise)"
    )
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_locking(study: Study, path: Path) -> None:
    """hanagud_sarkar's peak error against the number of axial modes, rod vs complete."""
    plt = _pyplot()
    reference = study.references[MODES_CASE]
    peak_reference, _ = metrics.peak(reference.t, reference.tip_v)
    figure, axis = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for basis, marker in (("rod", "s"), ("complete", "o")):
        counts = list(study.locking[basis])
        axis.loglog(
            counts,
            [abs(study.locking[basis][n].peak / peak_reference - 1) for n in counts],
            marker=marker,
            label=f'axial_basis="{basis}"',
        )
    counts = study.settings.locking_axial_counts
    axis.set_xticks(counts, [str(n) for n in counts])
    axis.minorticks_off()
    failed = [n for n in counts if n not in study.locking["complete"]]
    if failed:
        axis.text(
            0.98,
            0.04,
            f"complete, {', '.join(map(str, failed))} axial modes: the unit's solver failed",
            transform=axis.transAxes,
            ha="right",
            fontsize=9,
        )
    axis.set_xlabel("axial modes")
    axis.set_ylabel("|peak / reference peak − 1|")
    axis.set_title(
        f"Membrane locking: hanagud_sarkar, {study.settings.locking_inplane_modes} in-plane "
        "modes, Kane Ω_s = 6"
    )
    axis.grid(alpha=0.3, which="both")
    axis.legend()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_frequencies(study: Study, path: Path) -> None:
    """First flapwise and chordwise frequencies against the dimensionless spin rate."""
    plt = _pyplot()
    check = study.frequencies
    rates = np.array(check.spin_rates)
    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    left.plot(rates, check.published_flapwise, "ko", markersize=8, label="published")
    right.plot(rates, check.reference_chordwise, "ko", markersize=8, label="reference")
    expected = np.sqrt(np.maximum(np.array(check.published_flapwise) ** 2 - rates**2, 0.0))
    right.plot(rates, expected, "k--", label="√(ω_f² − Ω²), published ω_f")
    for key in formulation_registry().KEYS:
        style = {"color": COLOURS[key], "linestyle": STYLES.get(key, "-"), "linewidth": 1.3}
        left.plot(rates, check.flapwise[key], label=key, **style)
        right.plot(rates, check.chordwise[key], label=key, **style)
    left.set_title("first flapwise frequency")
    right.set_title("first chordwise frequency")
    for axis in (left, right):
        axis.set_xlabel("λ = Ω·√(ρA L⁴/EI)")
        axis.set_ylabel("ω·√(ρA L⁴/EI)")
        axis.grid(alpha=0.3)
    left.legend(fontsize=8, ncol=2)
    figure.savefig(path, dpi=110)
    plt.close(figure)
