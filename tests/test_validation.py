"""The validation study: the DF-1 formulations against the exact reference, the quick study."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fmubeam.fmu import build_fmu
from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion, kane_spinup, rigid_inertia, rigid_spinup_torque
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import simulate
from fmubeam.studies.reference import convergence_study, peak_of
from fmubeam.studies.validation import (
    SOLVER,
    StudySettings,
    run_study,
    write_report,
)

KANE = preset("kane1987")
SPINUP_6 = HubMotion(kind="spinup", Omega_s=6.0)
SHORT_RUN = 10.0  # covers the peak at 6.76 s


@pytest.fixture(scope="module")
def reference_peak() -> tuple[float, float]:
    """Kane's peak at Ω_s = 6 from two refinement levels (8 → 16 elements), checked
    converged by its own error estimate."""
    result = convergence_study(KANE, SPINUP_6, t_end=SHORT_RUN, n_elements=8, dt=0.02, levels=2)
    assert result.error.peak_relative_error < 1e-4
    return result.peak_tip_v()


@pytest.mark.parametrize("key", ["nonlinear", "hanagud_sarkar"])
def test_df1_formulations_match_the_reference_peak(key, reference_peak, fmu_cache_dir) -> None:
    model = build_model(key, KANE, SPINUP_6, Modes(inplane=4, axial=4), outputs=["tip.v"])
    path = build_fmu(model, cache_dir=fmu_cache_dir, solver=SOLVER)
    result = simulate(path, stop_time=SHORT_RUN, output_interval=0.01, output=["tip.v"])
    peak, when = peak_of(result["time"], result["tip.v"])
    assert peak == pytest.approx(reference_peak[0], rel=0.01)
    assert when == pytest.approx(reference_peak[1], abs=0.1)


def test_rigid_spinup_torque_reaches_the_final_spin() -> None:
    """∫τ dt over the spin-up is the angular momentum of the rigid system at Ω_s."""
    J, omega_s, t_s = 400.0, 6.0, 15.0
    torque = rigid_spinup_torque(KANE, HubMotion("free", J=J, Omega_s=omega_s, T_s=t_s))
    times = np.linspace(0.0, t_s, 3001)
    impulse = np.trapezoid([torque(t) for t in times], times)
    inertia = J + KANE.rhoA * KANE.L**3 / 3
    assert impulse == pytest.approx(inertia * omega_s, rel=1e-6)
    assert torque(t_s + 1.0) == 0.0
    assert torque(0.3 * t_s) == pytest.approx(inertia * kane_spinup(0.3 * t_s, omega_s, t_s)[2])


def test_rigid_inertia_of_an_offset_tapered_beam() -> None:
    """J + ∫ρA(R + x)² dx in closed form: uniform, ρA[(R + L)³ − R³]/3; linear taper
    ρA(1 − x/2L), its integral term by term."""
    hub = HubMotion("free", J=5.0, R=0.5)
    L, rho, R = KANE.L, KANE.rhoA, 0.5
    assert rigid_inertia(KANE, hub) == pytest.approx(5.0 + rho * ((R + L) ** 3 - R**3) / 3)
    tapered = replace(KANE, rhoA_shape=(1.0, -0.5))
    minus = rho / (2 * L) * ((R + L) ** 4 / 4 - R * (R + L) ** 3 / 3 - R**4 / 4 + R**4 / 3)
    assert rigid_inertia(tapered, hub) == pytest.approx(rigid_inertia(KANE, hub) - minus)


@pytest.mark.slow
def test_quick_study_writes_its_tables_and_figures(tmp_path, fmu_cache_dir) -> None:
    settings = StudySettings.quick(cache_dir=str(fmu_cache_dir))
    messages: list[str] = []
    study = run_study(settings, progress=messages.append)
    assert not study.failures
    assert set(study.measures["kane_6"]) == set(formulations.KEYS)
    run_lines = [m for m in messages if m.startswith("[")]
    for key in formulations.KEYS:  # a progress line per run
        assert any(f" {key} " in line for line in run_lines)
    kane = study.measures["kane_6"]["kane"]
    reference = study.references["kane_6"]
    assert math.isclose(kane.peak, peak_of(reference.t, reference.tip_v)[0], rel_tol=0.02)

    path = write_report(study, tmp_path)
    text = path.read_text(encoding="utf-8")
    assert "| **reference** |" in text
    # the prose states the numbers of this study, not those of the default one
    assert f"{KANE.first_bending_frequency():.3g} rad/s for Kane's beam" in text
    assert f"by {settings.stop_time:g} s" in text and f"over 0-{settings.stop_time:g} s" in text
    for key in formulations.KEYS:
        assert f"| {key} |" in text
    for name in ("kane_6", "modes", "locking", "frequencies"):
        figure = tmp_path / "validation" / f"{name}.png"
        assert f"validation/{name}.png" in text
        assert figure.stat().st_size > 10_000
    text = write_report(study, tmp_path / "svg", figure_format="svg").read_text(encoding="utf-8")
    for name in ("kane_6", "modes", "locking", "frequencies"):
        assert f"validation/{name}.svg" in text and ".png" not in text
        figure = tmp_path / "svg" / "validation" / f"{name}.svg"
        assert figure.read_text().lstrip().startswith("<?xml")
