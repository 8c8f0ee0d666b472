"""What the validation tables show for one run: peak, errors against the reference,
residual vibration, stretch, drift; and the rotating-beam frequencies of every model.

The numbers are those of :mod:`fmubeam.studies.metrics`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fmubeam.model.beam import BeamProperties, preset
from fmubeam.studies import metrics
from fmubeam.studies.published import ROTATING_FLAPWISE_FIRST

if TYPE_CHECKING:
    pass

from fmubeam.studies.validation.cases import ReferenceRun, StudySettings, formulation_registry


@dataclass
class Measures:
    """What the tables show for one formulation on one case."""

    peak: float
    peak_time: float
    max_error: float
    rms_error: float
    residual_amplitude: float
    tip_u_mean: float | None  # mean axial tip displacement after spin-up
    final_omega: float
    energy_drift: float | None = None  # free hub: relative change of E from T_s to the end
    momentum_drift: float | None = None  # free hub: the same for H


def measure(histories: dict[str, np.ndarray], reference: ReferenceRun, T_s: float) -> Measures:
    """Peak, errors on the reference's output times, residual vibration, mean stretch and,
    for a free hub, the drift of energy and angular momentum once the torque is off."""
    t, tip_v, tip_u = histories["time"], histories["tip.v"], histories.get("tip.u")
    peak, peak_time = metrics.peak(t, tip_v)
    after = t >= T_s
    tip_u_mean = float(np.mean(tip_u[after])) if tip_u is not None and np.any(after) else None
    energy = None
    if "energy.kinetic" in histories:
        energy = histories["energy.kinetic"] + histories["energy.strain"]
    return Measures(
        peak=peak,
        peak_time=peak_time,
        max_error=metrics.max_difference(t, tip_v, reference.t, reference.tip_v),
        rms_error=metrics.rms_difference(t, tip_v, reference.t, reference.tip_v),
        residual_amplitude=metrics.residual_amplitude(t, tip_v, T_s),
        tip_u_mean=tip_u_mean,
        final_omega=float(histories["hub.omega"][-1]),
        energy_drift=None if energy is None else metrics.drift(t, energy, T_s),
        momentum_drift=metrics.drift(t, histories["H"], T_s) if "H" in histories else None,
    )


def closed_form_stretch(beam: BeamProperties, Omega: float) -> float:
    """Tip stretch of a bar in steady spin, ρAΩ²L³/(3EA) (R = 0, first order)."""
    return beam.rhoA * Omega**2 * beam.L**3 / (3.0 * beam.EA)


@dataclass
class FrequencyCheck:
    """First flapwise and chordwise frequencies, dimensionless ω·√(ρA L⁴/EI), against λ."""

    spin_rates: tuple[int, ...]
    flapwise: dict[str, list[float]]  # formulation -> per λ
    chordwise: dict[str, list[float]]
    published_flapwise: list[float]
    reference_chordwise: list[float]
    seconds: float


def frequency_check(settings: StudySettings) -> FrequencyCheck:
    """Steady-spin frequencies of every model (no time integration) and of the reference."""
    from fmubeam.model.assembly import build_model
    from fmubeam.model.hub import HubMotion
    from fmubeam.model.linear import natural_frequencies
    from fmubeam.model.modes import Modes
    from fmubeam.studies.reference import natural_frequencies as reference_frequencies

    published = ROTATING_FLAPWISE_FIRST
    beam = preset("kane1987")
    scale = math.sqrt(beam.rhoA * beam.L**4 / beam.EI)
    started = time.perf_counter()
    flapwise: dict[str, list[float]] = {}
    chordwise: dict[str, list[float]] = {}
    n = settings.frequency_modes
    for key in formulation_registry().KEYS:
        axial = max(settings.axial_modes(key, n), 1)
        flap_model = build_model(
            key, beam, HubMotion(kind="constant"), Modes(inplane=0, outofplane=n, axial=axial)
        )
        chord_model = build_model(
            key, beam, HubMotion(kind="constant"), Modes(inplane=n, axial=axial)
        )
        flapwise[key], chordwise[key] = [], []
        for spin_rate in settings.frequency_spin_rates:
            omega = spin_rate / scale
            parameters = {"hub.Omega": omega}
            if key == "likins":
                parameters["likins.Omega"] = omega
            flapwise[key].append(float(natural_frequencies(flap_model, parameters)[0]) * scale)
            chordwise[key].append(float(natural_frequencies(chord_model, parameters)[0]) * scale)
    reference = [
        float(reference_frequencies(beam, Omega=rate / scale).chordwise[0]) * scale
        for rate in settings.frequency_spin_rates
    ]
    return FrequencyCheck(
        tuple(settings.frequency_spin_rates),
        flapwise,
        chordwise,
        [published[rate] for rate in settings.frequency_spin_rates],
        reference,
        time.perf_counter() - started,
    )
