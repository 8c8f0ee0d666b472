"""The validation report: docs/validation.md with its tables, figures and reading."""

from __future__ import annotations

import math
import os
import platform
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fmubeam.model.axial import COMPLETE, ROD
from fmubeam.studies import metrics

if TYPE_CHECKING:
    pass

from fmubeam.studies.validation.cases import (
    CASES_BY_KEY,
    COSTLY,
    MODES_CASE,
    ReferenceRun,
    formulation_registry,
)
from fmubeam.studies.validation.figures import plot_case, plot_frequencies, plot_locking, plot_modes
from fmubeam.studies.validation.measures import Measures
from fmubeam.studies.validation.runs import Study

FIGURES_FOLDER = "validation"
AGREEMENT_PERCENT = 1.0  # "agrees": peak within this much of the reference's on every fast case
SLOW_SPIN = 1.0  # rad/s: the cases at or below this spin are "slow", the others "fast"


def _number(value: float | None, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "—"
    if value != 0 and (abs(value) >= 1e4 or abs(value) < 1e-4):
        return f"{value:.{max(digits - 2, 1)}e}"
    return f"{value:.{digits}g}"


def _percent(value: float, reference: float) -> str:
    if not math.isfinite(value) or reference == 0:
        return "—"
    change = 100.0 * (value / reference - 1.0)
    return f"{change:+.3g} %" if abs(change) < 1e4 else "diverges"


def machine_description() -> dict[str, str]:
    """Where and when the study ran."""
    return {
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "uname": " ".join(platform.uname()),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "load": ", ".join(f"{value:.1f}" for value in os.getloadavg()),
    }


def case_table(study: Study, case_key: str) -> list[str]:
    """The table of one case, a Markdown list of lines."""
    case = CASES_BY_KEY[case_key]
    reference = study.references[case_key]
    peak, peak_time = metrics.peak(reference.t, reference.tip_v)
    after = reference.t >= case.T_s
    reference_residual = metrics.residual_amplitude(reference.t, reference.tip_v, case.T_s)
    reference_u = float(np.mean(reference.tip_u[after]))
    header = (
        "| formulation | peak tip v (m) | at t (s) | peak vs reference | max abs error (m) "
        "| RMS error (m) | residual amplitude after T_s (m) | mean tip u after T_s (mm) "
        "| tip u vs reference |"
    )
    rule = "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
    if case.free:
        header += " hub spin at the end (rad/s) | energy drift after T_s | H drift after T_s |"
        rule += "---:|---:|---:|"
    lines = [header, rule]
    row = (
        f"| **reference** | {peak:.6f} | {peak_time:.3f} | — | — | — "
        f"| {_number(reference_residual)} | {reference_u * 1e3:.4f} | — |"
    )
    if case.free:
        energy_drift = metrics.drift(reference.t, reference.energy, case.T_s)
        momentum_drift = metrics.drift(reference.t, reference.H, case.T_s)
        row += f" {reference.omega[-1]:.4f} | {energy_drift:.2e} | {momentum_drift:.2e} |"
    lines.append(row)
    for key in formulation_registry().KEYS:
        values = study.measures[case_key].get(key)
        if values is None:
            lines.append(f"| {key} | failed | | | | | | | |" + (" | | |" if case.free else ""))
            continue
        diverged = abs(values.peak) > 10 * abs(peak)
        stretch = values.tip_u_mean
        row = (
            f"| {key} | {_number(values.peak, 6) if not diverged else _number(values.peak)} "
            f"| {values.peak_time:.3f} | {_percent(values.peak, peak)} "
            f"| {_number(values.max_error, 3)} | {_number(values.rms_error, 3)} "
            f"| {_number(values.residual_amplitude, 3)} "
            f"| {'—' if stretch is None else _number(stretch * 1e3, 4)} "
            f"| {'—' if stretch is None else _percent(stretch, reference_u)} |"
        )
        if case.free:
            row += (
                f" {_number(values.final_omega, 5)} | {values.energy_drift:.2e} "
                f"| {values.momentum_drift:.2e} |"
            )
        lines.append(row)
    if case_key in study.closed_form:
        closed = study.closed_form[case_key]
        lines += [
            "",
            f"Steady-spin closed form ρAΩ²L³/(3EA) = {closed * 1e3:.4f} mm; the reference's mean "
            f"tip u after spin-up is {_percent(reference_u, closed)} from it (its tip u also "
            "holds the foreshortening of the residual vibration and the exact strain).",
        ]
    error = reference.tip_v_error
    levels = ", ".join(f"({n}, {dt:g} s)" for n, dt in reference.levels)
    lines += [
        "",
        f"Reference: levels (elements, step) {levels}; "
        f"estimated error of the finest: peak {_number(reference.peak_error, 2)} m, "
        f"history {_number(error, 2)} m.",
    ]
    return lines


def _reading(study: Study) -> list[str]:
    """The short reading of the results, with the measured numbers."""
    prescribed = [k for k in study.settings.cases if not CASES_BY_KEY[k].free]
    free = [k for k in study.settings.cases if CASES_BY_KEY[k].free]
    lines: list[str] = []

    def reference_peak(case_key: str) -> float:
        return metrics.peak(study.references[case_key].t, study.references[case_key].tip_v)[0]

    def peak_change(case_key: str, key: str) -> float:
        values = study.measures[case_key].get(key)
        return math.inf if values is None else 100.0 * (values.peak / reference_peak(case_key) - 1)

    def changes(key: str, cases: list[str]) -> str:
        return ", ".join(f"{peak_change(c, key):+.3g} % ({c})" for c in cases)

    fast = [c for c in prescribed if CASES_BY_KEY[c].Omega_s > SLOW_SPIN]
    good = [
        k
        for k in formulation_registry().KEYS
        if all(abs(peak_change(c, k)) < AGREEMENT_PERCENT for c in fast)
    ]
    worst = {key: max(abs(peak_change(c, key)) for c in fast) for key in good}
    lines.append(
        f"**Agreement.** Within {AGREEMENT_PERCENT:g} % of the reference peak on every "
        f"prescribed spin-up above {SLOW_SPIN:g} rad/s: "
        f"{', '.join(f'`{k}` (worst {worst[k]:.2g} %)' for k in good)}. "
        "Each keeps the axial load that the spin-up itself produces at the current hub rate: "
        "`nonlinear` and `hanagud_sarkar` through the axial field and its coupled strain, "
        "`kane` and `vigneron` through the foreshortening in the kinetic energy, "
        "`kaza_kvaternik` through both, `laskin` through the quasi-steady stretch, "
        "`banerjee` through the inertia-load stress. In the planar spin-up `kane`, "
        "`vigneron`, `laskin` and `banerjee` are the same linear equations to within the "
        "tabulated digits; their peak is a little off "
        f"({changes('kane', fast)} for `kane`), the error of a model truncated at second "
        "order in the deflection"
    )
    ratios = [
        peak_change(c, "kane") / 100 / (reference_peak(c) / CASES_BY_KEY[c].beam_properties.L) ** 2
        for c in fast
        if "kane" in study.measures[c]
    ]
    if ratios and min(ratios) > 0:
        lines[-1] += (
            f": it grows like the square of the relative deflection (relative peak error / "
            f"(peak/L)² = {min(ratios):.2g} to {max(ratios):.2g} over these cases)."
        )
    else:
        lines[-1] += "."
    if "kane_1" in study.settings.cases:
        spread = [abs(peak_change("kane_1", k)) for k in formulation_registry().KEYS]
        lines.append(
            f"At Ω_s = {CASES_BY_KEY['kane_1'].Omega_s:g} rad/s, below the first bending "
            f"frequency, all {len(spread)} peaks are "
            f"within {max(spread):.2g} % of the reference, `conventional` "
            f"({peak_change('kane_1', 'conventional'):+.3g} %) and `likins` "
            f"({peak_change('kane_1', 'likins'):+.3g} %) included: stiffening matters little "
            "until the spin approaches the bending frequency."
        )
    likins = {c: peak_change(c, "likins") for c in prescribed}
    lines.append(
        "**Likins departs.** Its axial load is frozen at the nominal (final) spin, "
        "P = ρΩ²∫ₓᴸ(R + ζ)dζ (Sharf Eq. 27). That is right once the spin is steady, and "
        "over-stiff during the spin-up, when the actual spin and its centrifugal load are "
        f"smaller: the peak is off by {changes('likins', prescribed)}, and it comes late."
    )
    kane_cases = sorted(
        (c for c in prescribed if c.startswith("kane_")), key=lambda c: CASES_BY_KEY[c].Omega_s
    )
    growing = [abs(likins[c]) for c in kane_cases]
    if len(growing) > 1 and growing == sorted(growing):
        lines[-1] += (
            " On Kane's beam the error grows with Ω_s: the frozen load grows like Ω_s², the "
            "load the beam actually carries like ω(t)²."
        )
    if "likins" in study.measures.get("kane_6", {}):
        values = study.measures["kane_6"]["likins"]
        lines[-1] += (
            " Its steady-spin frequencies are right (below), which is exactly Likins' "
            f"premise; in the time history the residual vibration after T_s "
            f"({_number(values.residual_amplitude, 2)} m at Ω_s = "
            f"{CASES_BY_KEY['kane_6'].Omega_s:g} against the reference's "
            f"{_number(_reference_residual(study.references['kane_6']), 2)} m) "
            "carries the wrong spin-up with it."
        )
    lines.append(
        "**Laskin and Banerjee follow the rates.** Laskin's quasi-steady field "
        "(EA u_qs'' = −ρ(R + x + u_qs)ω², Eqs. 38-39) and Banerjee's inertia-load stress "
        "(Eqs. 43-50) are evaluated at the current ω(t) and ω̇(t), so with a prescribed hub "
        f"they stiffen as much as the spin-up really does: `laskin` {changes('laskin', fast)}, "
        f"`banerjee` {changes('banerjee', fast)}, the same as `kane`."
    )
    for case_key in free:
        reference = study.references[case_key]
        measures = study.measures[case_key]
        reference_residual = _reference_residual(reference)
        parts = []
        for key in ("kane", "nonlinear", "laskin", "banerjee", "likins"):
            values = measures.get(key)
            if values is not None:
                parts.append(
                    f"`{key}` {_number(values.residual_amplitude, 3)} m, energy drift "
                    f"{values.energy_drift:.1e}, H drift {values.momentum_drift:.1e}"
                )
        lines.append(
            "**Where Laskin and Banerjee depart: the free hub.** Their stiffening potentials "
            "take the hub rate as given and act on the beam only: they depend on ω, but the "
            "hub equation gets no reaction from them. With a prescribed hub that does not "
            "matter. With a free hub the beam and the hub exchange motion during the spin-up "
            "and these models get the exchange wrong. Residual vibration amplitude after T_s "
            f"against the reference's {_number(reference_residual, 3)} m, and the largest "
            "relative drift of energy and angular momentum after T_s (τ = 0: both must stay): "
            + "; ".join(parts)
            + ". Once the torque is off the spin hardly changes, so energy and angular "
            "momentum stay constant to round-off in every model; the damage is done during "
            "the spin-up, and it shows as a residual vibration far too small. This is "
            "Sharf's objection to Banerjee & Dickens (§4.3): the stress that stiffens must "
            "be the complete stress, including that of the interbody (here hub) forces, not "
            "only that of the inertia loading."
        )
        conventional = measures.get("conventional")
        if conventional is not None:
            lines.append(
                f"On the free hub `conventional` reaches {_number(conventional.peak, 3)} m and "
                f"drags the hub down to {conventional.final_omega:.3g} rad/s (the reference "
                f"ends at {reference.omega[-1]:.4f} rad/s)."
            )
    conventional = [
        f"{c} {_number(study.measures[c]['conventional'].peak, 2)} m"
        for c in fast
        if "conventional" in study.measures[c]
    ]
    beams = {CASES_BY_KEY[c].beam: CASES_BY_KEY[c] for c in prescribed}  # one case per beam
    frequencies = ", ".join(
        f"{case.beam_properties.first_bending_frequency():.3g} rad/s for {case.title.split(',')[0]}"
        for case in beams.values()
    )
    lines.append(
        "**Conventional diverges.** Premature linearisation (Sharf §2, DF-1 with the linear "
        "strain ε = u') leaves the centrifugal softening −½ω²∫ρv² without the stiffening "
        f"that balances it; once the spin passes the first bending frequency ({frequencies}) "
        "the in-plane bending has negative stiffness and the tip runs away (largest |tip v| "
        f"by {study.settings.stop_time:g} s: {'; '.join(conventional)})."
    )
    rod, complete = study.locking.get(ROD.name, {}), study.locking.get(COMPLETE.name, {})
    if rod and complete:

        def row(values: dict[int, Measures]) -> str:
            return ", ".join(
                f"{n}: {100 * (m.peak / reference_peak(MODES_CASE) - 1):+.3g} %"
                for n, m in values.items()
            )

        missing = [n for n in study.settings.locking_axial_counts if n not in complete]
        lines.append(
            "**Membrane locking.** The DF-1 strain u' + ½v'² must be able to vanish at the "
            "free tip, where the axial load is zero but v' is not. The fixed-free rod modes "
            "sin((2i − 1)πξ/2) all have zero slope at the tip, so u' cannot cancel ½v'² "
            "there: a spurious axial strain is left, the bending is locked (too stiff) and "
            "the deflection comes out far too small, improving only slowly with more axial "
            f"modes. Peak error of `hanagud_sarkar` ({study.settings.locking_inplane_modes} "
            f"in-plane modes, Kane Ω_s = 6) against the number of axial modes, rod basis: "
            f"{row(rod)}; complete basis sin(iπξ/2): {row(complete)}"
            + (
                f" ({', '.join(map(str, missing))} complete modes: the unit's Radau solver "
                "stopped, see the failed runs above)"
                if missing
                else ""
            )
            + "."
        )
        if 1 in rod and 1 in complete:
            lines[-1] += " With one axial mode both bases are the same shape, sin(πξ/2)."
    if study.mode_runs:
        largest = {k: max(v) for k, v in study.mode_runs.items()}
        errors = ", ".join(
            f"`{k}` {_number(study.mode_runs[k][n].max_error, 2)} m ({n} modes)"
            for k, n in largest.items()
        )
        lines.append(
            "**Modes.** The linear formulations reach their own model error with 3 to 4 "
            "bending modes and stay there. The DF-1 formulations with the coupled strain "
            "need as many axial shapes of the complete basis as bending modes and converge "
            "slowly, from the stiff side; their units also cost the most to build and run. "
            f"Largest tip error at the most modes tried: {errors}."
        )
    return lines


def _reference_residual(reference: ReferenceRun) -> float:
    """The reference's residual amplitude after the spin-up."""
    case = CASES_BY_KEY[reference.case]
    return metrics.residual_amplitude(reference.t, reference.tip_v, case.T_s)


def write_report(
    study: Study,
    out_dir: str | os.PathLike,
    command: str | None = None,
    figure_format: str = "png",
) -> Path:
    """Write ``out_dir/validation.md`` and its figures (``figure_format``: png, svg or pdf)
    in ``out_dir/validation/``."""
    out_dir = Path(out_dir)
    figures = out_dir / FIGURES_FOLDER
    figures.mkdir(parents=True, exist_ok=True)
    settings = study.settings
    machine = machine_description()
    command = command or "fmubeam validate-formulations -o docs" + (
        " --quick" if settings.quick_run else ""
    )
    lines = [
        "# Validation: every formulation against the geometrically exact reference",
        "",
        "Generated by `fmubeam.studies.validation.write_report` from the study "
        "`fmubeam.studies.validation.run_study`; do not edit by hand.",
        "",
        "- command: `" + command + "`",
        f"- machine: {machine['cores']} cores, Python {machine['python']}, `{machine['uname']}`",
        f"- date: {machine['date']} (load average at the end {machine['load']}: the machine "
        "was shared with other work)",
        f"- wall time of the study: {study.wall_seconds:.0f} s ({study.unit_count} units built "
        f"or taken from the cache, {study.build_seconds:.0f} s of building; "
        f"{study.run_seconds:.0f} s of unit runs)",
        "",
        "Every formulation runs as an FMI 2.0 unit through FMPy (Co-Simulation, the unit's "
        "Radau IIA order 5 solver, rtol = atol = 1e-8 scaled by the state nominals, "
        f"output every {settings.output_interval:g} s) with {settings.inplane_modes} in-plane "
        "bending modes; formulations with an axial field get as many axial modes as bending "
        "modes when their strain couples u' with ½v'² (`hanagud_sarkar`, `nonlinear`, complete "
        f"axial basis) and {settings.decoupled_axial_modes} rod modes otherwise. The reference "
        "is the geometrically exact planar beam of `fmubeam.studies.reference`, refined "
        f"(elements and time step halved per level, from {settings.reference_elements} "
        f"elements and {settings.reference_dt:g} s) until its estimated relative error is below "
        f"{settings.reference_tolerance:g}. Errors are taken on the reference's output times. "
        "The residual amplitude is half the peak-to-peak tip deflection after the spin-up "
        "(t ≥ T_s).",
        "",
        "The free-hub case drives a hub of inertia J = 400 kg·m² with the torque that spins "
        "the rigid beam and hub along Kane's profile, τ = (J + ρAL³/3) ω̇_Kane(t), zero after "
        "T_s; the unit holds the torque over each communication step at its mid-step value.",
        "",
    ]
    if study.failures:
        lines += ["Failed runs:", ""] + [f"- {f}" for f in study.failures] + [""]
    lines += ["## Reading", ""]
    for paragraph in _reading(study):
        lines += [paragraph, ""]
    lines += ["## Cases", ""]
    for case_key in settings.cases:
        figure = figures / f"{case_key}.{figure_format}"
        plot_case(study, case_key, figure)
        lines += [
            f"### {CASES_BY_KEY[case_key].title}",
            "",
            f"![{case_key}]({FIGURES_FOLDER}/{figure.name})",
            "",
            *case_table(study, case_key),
            "",
        ]
    if study.mode_runs:
        plot_modes(study, figures / f"modes.{figure_format}")
        reference = study.references[MODES_CASE]
        reference_peak, _ = metrics.peak(reference.t, reference.tip_v)
        counts = sorted({n for v in study.mode_runs.values() for n in v})
        lines += [
            f"## Error against the number of modes ({CASES_BY_KEY[MODES_CASE].title})",
            "",
            f"![modes]({FIGURES_FOLDER}/modes.{figure_format})",
            "",
            f"Largest |tip v − reference| over 0-{settings.stop_time:g} s (m); in brackets the "
            "peak error. "
            f"`conventional` is left out (it diverges for any number of modes); the units of "
            f"{', '.join(f'`{k}`' for k in COSTLY)} grow fastest with the modes (quartic strain "
            "energy, third-order kinetic energy), their study stops at "
            f"{settings.costly_mode_limit} in-plane modes.",
            "",
            "| formulation | " + " | ".join(str(n) for n in counts) + " |",
            "|---|" + "---:|" * len(counts),
        ]
        for key, by_count in study.mode_runs.items():
            cells = [
                f"{_number(m.max_error, 2)} ({_percent(m.peak, reference_peak)})"
                if (m := by_count.get(n))
                else ""
                for n in counts
            ]
            lines.append(f"| {key} | " + " | ".join(cells) + " |")
        lines.append("")
    if study.locking.get(ROD.name):
        plot_locking(study, figures / f"locking.{figure_format}")
        lines += [
            "## Membrane locking of DF-1 with rod axial modes",
            "",
            f"![locking]({FIGURES_FOLDER}/locking.{figure_format})",
            "",
            "| axial basis | axial modes | peak tip v (m) | peak vs reference "
            "| max abs error (m) |",
            "|---|---:|---:|---:|---:|",
        ]
        reference = study.references[MODES_CASE]
        reference_peak, _ = metrics.peak(reference.t, reference.tip_v)
        for basis, by_count in study.locking.items():
            for count in settings.locking_axial_counts:
                values = by_count.get(count)
                if values is None:
                    lines.append(f"| {basis} | {count} | the unit's solver failed | | |")
                    continue
                lines.append(
                    f"| {basis} | {count} | {values.peak:.6f} "
                    f"| {_percent(values.peak, reference_peak)} | {_number(values.max_error, 3)} |"
                )
        lines.append("")
    lines += _frequency_section(study, figures, figure_format)
    path = out_dir / "validation.md"
    kept = kept_sections(path.read_text(encoding="utf-8")) if path.exists() else ""
    path.write_text("\n".join(lines) + "\n" + kept, encoding="utf-8")
    return path


# Sections other generators write into validation.md and accuracy.md (benchmarks/accuracy.py:
# every formulation's floor against the number of modes; benchmarks/response_3d.py: the 3D
# time-response table, in both files); rewriting a report keeps them.
KEPT_BEGIN, KEPT_END = "<!-- accuracy floors: begin -->", "<!-- accuracy floors: end -->"
RESPONSE_3D = ("<!-- 3D time response: begin -->", "<!-- 3D time response: end -->")
KEPT_SECTIONS = ((KEPT_BEGIN, KEPT_END), RESPONSE_3D)


def kept_section(text: str, markers: tuple[str, str] = (KEPT_BEGIN, KEPT_END)) -> str:
    """The section of ``text`` between ``markers`` with them (and a newline), or ""."""
    begin, end_marker = markers
    start, end = text.find(begin), text.find(end_marker)
    if start < 0 or end < start:
        return ""
    return "\n" + text[start : end + len(end_marker)] + "\n"


def kept_sections(text: str) -> str:
    """Every marked section of ``text`` (:data:`KEPT_SECTIONS`), in that order."""
    return "".join(kept_section(text, markers) for markers in KEPT_SECTIONS)


def replace_section(text: str, markers: tuple[str, str], lines: list[str]) -> str:
    """``text`` with its section between ``markers`` replaced by ``lines`` (wrapped in the
    markers), or with them appended when it has none."""
    old = kept_section(text, markers)
    if old:
        text = text.replace(old, "")
    section = "\n".join([markers[0], "", *lines, "", markers[1]])
    return text.rstrip("\n") + "\n\n" + section + "\n"


def _frequency_section(study: Study, figures: Path, figure_format: str) -> list[str]:
    check = study.frequencies
    plot_frequencies(study, figures / f"frequencies.{figure_format}")
    keys = formulation_registry().KEYS
    lines = [
        "## Rotating-beam frequencies",
        "",
        f"![frequencies]({FIGURES_FOLDER}/frequencies.{figure_format})",
        "",
        "First natural frequency at steady spin, ω·√(ρA L⁴/EI) against λ = Ω·√(ρA L⁴/EI), "
        f"from the linearised models ({study.settings.frequency_modes} bending modes; "
        "`likins` with its nominal spin equal to the spin). Flapwise (out of plane) against "
        "the published table (Wright et al. 1982; Hodges & Rutkowski 1981):",
        "",
        "| λ | published | " + " | ".join(keys) + " |",
        "|---:|---:|" + "---:|" * len(keys),
    ]
    for i, rate in enumerate(check.spin_rates):
        cells = [f"{check.flapwise[k][i]:.4f}" for k in keys]
        lines.append(f"| {rate} | {check.published_flapwise[i]:.4f} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Chordwise (in plane) against the reference's steady-spin frequencies (gyroscopic "
        "coupling with the axial motion included) and against √(ω_f² − λ²) with the "
        "published flapwise ω_f; 0 means the model has buckled (divergence):",
        "",
        "| λ | reference | √(ω_f² − λ²) | " + " | ".join(keys) + " |",
        "|---:|---:|---:|" + "---:|" * len(keys),
    ]
    for i, rate in enumerate(check.spin_rates):
        expected = math.sqrt(max(check.published_flapwise[i] ** 2 - rate**2, 0.0))
        cells = [f"{check.chordwise[k][i]:.4f}" for k in keys]
        lines.append(
            f"| {rate} | {check.reference_chordwise[i]:.4f} | {expected:.4f} | "
            + " | ".join(cells)
            + " |"
        )
    return [*lines, ""]
