"""The symbolic models against physics: analytic and published frequencies, closed forms,
conservation laws and Kane's spin-up."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import BeamProperties, preset
from fmubeam.model.hub import HubMotion, kane_spinup
from fmubeam.model.linear import equilibrium, natural_frequencies
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies import metrics
from fmubeam.studies.published import CLAMPED_FREE_BETA_L, ROTATING_FLAPWISE_FIRST

KANE = preset("kane1987")
SPIN_SCALE = math.sqrt(KANE.rhoA * KANE.L**4 / KANE.EI)  # λ = Ω · SPIN_SCALE
STIFFENING = [k for k in formulations.KEYS if formulations.get(k).stiffens]
WITH_AXIAL = [k for k in formulations.KEYS if formulations.get(k).has_axial_field]


def spin(key: str, omega: float) -> dict[str, float]:
    """Parameters for steady spin at ``omega``; Likins' nominal spin is the spin itself."""
    return {"hub.Omega": omega, **({"likins.Omega": omega} if key == "likins" else {})}


@pytest.mark.parametrize("key", formulations.KEYS)
def test_non_rotating_frequencies(key: str) -> None:
    model = build_model(
        key, hub=HubMotion(kind="constant", Omega=0.0), modes=Modes(inplane=5, axial=3)
    )
    frequencies = natural_frequencies(model)
    scale = math.sqrt(KANE.EI / (KANE.rhoA * KANE.L**4))
    for n, beta_l in enumerate(CLAMPED_FREE_BETA_L):
        assert frequencies[n] == pytest.approx(beta_l**2 * scale, rel=1e-3)
    if formulations.get(key).has_axial_field:
        # a quasi-static axial field has no frequencies of its own; as states it has the bar's
        if model.summary.axial_field == "quasi_static":
            assert len(frequencies) == 5
            model = build_model(
                key,
                hub=HubMotion(kind="constant", Omega=0.0),
                modes=Modes(inplane=5, axial=3, axial_field="dynamic"),
            )
            frequencies = natural_frequencies(model)
        axial = math.sqrt(KANE.EA / (KANE.rhoA * KANE.L**2))
        for n in (1, 2):
            expected = (2 * n - 1) * math.pi / 2 * axial
            assert np.min(np.abs(frequencies / expected - 1)) < 1e-3


@pytest.mark.parametrize("key", formulations.KEYS)
def test_rotating_flapwise_frequency_against_published_table(key: str) -> None:
    model = build_model(
        key, hub=HubMotion(kind="constant"), modes=Modes(inplane=0, outofplane=5, axial=4)
    )
    for spin_rate in (1, 3, 6, 9, 12):
        omega = spin_rate / SPIN_SCALE
        first = natural_frequencies(model, parameters=spin(key, omega))[0] * SPIN_SCALE
        if key == "conventional":  # no geometric stiffening at all
            assert first == pytest.approx(ROTATING_FLAPWISE_FIRST[0], rel=1e-3)
        else:
            assert first == pytest.approx(ROTATING_FLAPWISE_FIRST[spin_rate], rel=5e-3)


def test_conventional_chordwise_frequency_vanishes_at_first_bending_frequency() -> None:
    model = build_model(
        "conventional", hub=HubMotion(kind="constant"), modes=Modes(inplane=4, axial=2)
    )
    omega_1 = KANE.first_bending_frequency()
    below = natural_frequencies(model, parameters={"hub.Omega": 0.6 * omega_1})[0]
    assert below == pytest.approx(math.sqrt(1 - 0.6**2) * omega_1, rel=1e-2)
    assert natural_frequencies(model, parameters={"hub.Omega": 0.99 * omega_1})[0] < 0.2 * omega_1
    assert natural_frequencies(model, parameters={"hub.Omega": 1.02 * omega_1})[0] == 0.0


@pytest.mark.parametrize("key", ["kane", "vigneron", "banerjee", "likins", "exact"])
def test_chordwise_frequency_of_stiffening_formulations(key: str) -> None:
    """In-plane, inextensible: ω_c² = ω_f(λ)² − Ω² with the published flapwise ω_f."""
    model = build_model(key, hub=HubMotion(kind="constant"), modes=Modes(inplane=5, axial=2))
    for spin_rate in (2, 6, 12):
        omega = spin_rate / SPIN_SCALE
        first = natural_frequencies(model, parameters=spin(key, omega))[0] * SPIN_SCALE
        expected = math.sqrt(ROTATING_FLAPWISE_FIRST[spin_rate] ** 2 - spin_rate**2)
        assert first == pytest.approx(expected, rel=5e-3)


@pytest.mark.parametrize("key", WITH_AXIAL)
@pytest.mark.parametrize("omega", [4.0, 10.0])
def test_steady_spin_axial_tip_stretch(key: str, omega: float) -> None:
    model = build_model(key, hub=HubMotion(kind="constant"), modes=Modes(inplane=2, axial=4))
    params = spin(key, omega)
    state = equilibrium(model, parameters=params)
    outputs = model.output_function(0.0, state, [], model.parameter_values(params))
    tip_u = float(outputs[model.output_names.index("tip.u")])
    closed_form = KANE.rhoA * omega**2 * KANE.L**3 / (3 * KANE.EA)
    k = math.sqrt(KANE.rhoA * omega**2 / KANE.EA)
    exact = math.tan(k * KANE.L) / k - KANE.L  # EA u'' = −ρΩ²(x + u), u(0) = 0, u'(L) = 0
    assert tip_u == pytest.approx(closed_form, rel=2e-3)
    assert tip_u == pytest.approx(exact, rel=2e-3)


@pytest.fixture(scope="module")
def kane_spinup_runs() -> dict[tuple[str, float], np.ndarray]:
    runs = {}
    for omega_s in (1.0, 4.0):
        for key in formulations.KEYS:
            model = build_model(
                key, hub=HubMotion(Omega_s=omega_s), modes=Modes(inplane=3, axial=2)
            )
            runs[key, omega_s] = simulate_model(
                model, stop_time=30.0, output_interval=0.05, rtol=1e-7, atol=1e-7
            )
    return runs


@pytest.mark.slow
def test_conventional_diverges_in_kane_spinup(kane_spinup_runs) -> None:
    result = kane_spinup_runs["conventional", 4.0]
    before_end = result["time"] < 15.0
    assert np.max(np.abs(result["tip.v"][before_end])) > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("key", STIFFENING)
def test_stiffening_formulations_stay_bounded_and_lag(key: str, kane_spinup_runs) -> None:
    result = kane_spinup_runs[key, 4.0]
    assert np.all(np.isfinite(result["tip.v"]))
    assert np.max(np.abs(result["tip.v"])) < 1.0
    during = (result["time"] > 2.0) & (result["time"] < 10.0)
    assert np.all(result["tip.v"][during] < 0.0)  # the beam lags the hub


# Kane's beam spun up to 1 rad/s: the peak of the converged geometrically exact reference
# (fmubeam.studies.reference, 8/16/32 elements and 0.02/0.01/0.005 s, as docs/validation.md
# lists it), and the spin rate when it happens.
SLOW_REFERENCE_PEAK, SLOW_PEAK_TIME = -0.104443, 7.693


def slow_spinup_expectations() -> dict[str, tuple[float, float, float]]:
    """Each formulation's expected relative peak change at the slow spin-up: (lowest,
    highest) allowed, from physics that does not come from the models under test.

    - truncated at second order in the deflection (and kaza_kvaternik at third): the model
      error is of order (v/L)², about 1e-4 here: within ±2 (v/L)²;
    - hanagud_sarkar and nonlinear with two axial shapes for three bending modes: the axial
      field locks part of the bending, which can only stiffen it: between -2 % and +2 (v/L)²;
    - conventional (no stiffening) and likins (the steady load of the final spin): the
      quasi-static ratio of chordwise stiffnesses at the spin rate λ of the peak, with the
      stiffening of the published rotating-beam frequency, ω_f² = ω₁² + c λ² (c from λ = 1):
      the consistent models have ω₁² + (c − 1) λ², conventional ω₁² − λ², likins
      ω₁² + c λ_s² − λ²; the dynamics of the spin-up shift the peak a little from that
      estimate (half a point for conventional, one point for likins).
    """
    order = 2 * (SLOW_REFERENCE_PEAK / KANE.L) ** 2
    _, rate, _ = kane_spinup(SLOW_PEAK_TIME, 1.0, 15.0)
    lam, lam_s = float(rate) * SPIN_SCALE, 1.0 * SPIN_SCALE
    omega_1 = CLAMPED_FREE_BETA_L[0] ** 2
    c = ROTATING_FLAPWISE_FIRST[1] ** 2 - ROTATING_FLAPWISE_FIRST[0] ** 2
    consistent = omega_1**2 + (c - 1) * lam**2
    conventional = consistent / (omega_1**2 - lam**2) - 1
    likins = consistent / (omega_1**2 + c * lam_s**2 - lam**2) - 1
    band = {key: (-order, order) for key in ("kane", "vigneron", "laskin", "banerjee")}
    band["kaza_kvaternik"] = band["exact"] = (-order, order)
    band["hanagud_sarkar"] = band["nonlinear"] = (-0.02, order)
    band["conventional"] = (conventional - 0.005, conventional + 0.005)
    band["likins"] = (likins - 0.01, likins + 0.01)
    return band


@pytest.mark.slow
@pytest.mark.parametrize("key", formulations.KEYS)
def test_each_formulation_meets_the_reference_at_slow_spinup(key: str, kane_spinup_runs) -> None:
    result = kane_spinup_runs[key, 1.0]
    peak, _ = metrics.peak(result["time"], result["tip.v"])
    lowest, highest = slow_spinup_expectations()[key]
    assert lowest <= peak / SLOW_REFERENCE_PEAK - 1 <= highest


@pytest.mark.parametrize("key", formulations.KEYS)
def test_free_hub_conserves_angular_momentum_and_energy(key: str) -> None:
    model = build_model(key, hub=HubMotion(kind="free", J=40.0), modes=Modes(inplane=2, axial=1))
    result = simulate_model(
        model,
        stop_time=4.0,
        output_interval=0.1,
        rtol=1e-12,
        atol=1e-12,
        start_values={"hub.omega": 1.5, "q.v[1]": 0.05},
    )
    momentum = result["H"]
    assert np.max(np.abs(momentum - momentum[0])) < 1e-8 * abs(momentum[0])
    if formulations.get(key).energy_conserving:
        energy = result["energy.kinetic"] + result["energy.strain"]
        assert np.max(np.abs(energy - energy[0])) < 1e-8 * abs(energy[0])


@pytest.mark.parametrize("key", formulations.KEYS)
def test_mass_matrix_symmetric_positive_definite(key: str) -> None:
    model = build_model(
        key, hub=HubMotion(kind="free", J=40.0), modes=Modes(inplane=3, outofplane=2, axial=2)
    )
    mechanics = model.mechanics
    assert mechanics.motion_names == ("torque",)
    rng = np.random.default_rng(1)
    n = len(mechanics.coordinates)
    for _ in range(3):
        q = rng.normal(scale=0.05, size=n)
        mass = np.array(mechanics(q, rng.normal(size=n), torque=rng.normal())[0])
        assert np.allclose(mass, mass.T, rtol=1e-12, atol=1e-12 * np.abs(mass).max())
        assert np.linalg.eigvalsh(mass).min() > 0


@pytest.mark.parametrize(
    "name, rho_a, ei, ea, first_bending",
    [
        # Kane, Ryan & Banerjee: ρ 3000 kg/m³, E 7e10 Pa, A 4e-4 m², I 2e-7 m⁴; 3.80 rad/s
        ("kane1987", 1.2, 1.4e4, 2.8e7, 3.80),
        # Wu & Haug: ρ 2766.67 kg/m³, E 6.8952e10 Pa, A 7.2968e-5 m², I 8.2189e-9 m⁴; 2.91 rad/s
        ("wu_haug1988", 0.20187838, 566.70959, 5.0312895e6, 2.91),
    ],
)
def test_presets_are_the_products_of_their_cited_section_data(
    name: str, rho_a: float, ei: float, ea: float, first_bending: float
) -> None:
    """ρA, EI, EA as the cited density, modulus, area and second moment give them (not the
    rounded 0.20188 kg/m, which moves Wu & Haug's tip by 4e-6 m over the spin-up), and the
    published first bending frequency."""
    beam = preset(name)
    assert (beam.rhoA, beam.EI, beam.EA) == pytest.approx((rho_a, ei, ea), rel=1e-7)
    assert beam.first_bending_frequency() == pytest.approx(first_bending, abs=0.005)


def test_bad_input_is_rejected_with_a_clear_message() -> None:
    with pytest.raises(ValueError, match=r"unknown formulation 'kain'.*kane"):
        build_model("kain")
    with pytest.raises(ValueError, match="L must be a finite number > 0"):
        BeamProperties(L=-1.0, rhoA=1.0, EI=1.0, EA=1.0)
    with pytest.raises(ValueError, match="EI must be a finite number > 0"):
        BeamProperties(L=1.0, rhoA=1.0, EI=float("nan"), EA=1.0)
    with pytest.raises(ValueError, match="at least one bending mode"):
        Modes(inplane=0, outofplane=0)
    with pytest.raises(ValueError, match="give >= 1 axial mode"):
        build_model("hanagud_sarkar", modes=Modes(axial=0))
    with pytest.raises(ValueError, match="unknown output"):
        build_model("kane", outputs=["tip.x"])
    with pytest.raises(ValueError, match="unknown beam preset"):
        build_model("kane", beam="kane1988")
    with pytest.raises(ValueError, match="free hub needs an inertia"):
        HubMotion(kind="free", J=0.0)


def test_expression_size_grows_at_most_like_the_quartic_tensor() -> None:
    """Modal tensors keep the equations polynomial in the number of modes: doubling the
    bending modes of the quartic-strain model multiplies its instructions by less than
    2⁴, the growth of its largest tensor (timings are in benchmarks/fmu_build.py)."""
    sizes = {
        n: build_model(
            "hanagud_sarkar",
            modes=Modes(inplane=n, outofplane=n, axial=3, axial_basis="complete"),
        ).mechanics.instructions
        for n in (5, 10)
    }
    assert sizes[10] < 2**4 * sizes[5]


@pytest.mark.parametrize("key", formulations.KEYS)
def test_base_acceleration_gives_the_static_cantilever_deflection(key: str) -> None:
    """3D base motion: a uniform origin acceleration a loads the beam with −ρA·a, so the tip
    deflects by −ρA a L⁴/(8 EI) in both bending planes and the root pushes back with −m a."""
    model = build_model(
        key, hub=HubMotion(kind="input3d"), modes=Modes(inplane=4, outofplane=4, axial=2)
    )
    accel = {"hub.accel[2]": 0.02, "hub.accel[3]": -0.03}
    params = {"likins.Omega": 0.0} if key == "likins" else {}  # its load is frozen otherwise
    state = equilibrium(model, parameters=params, inputs=accel)
    inputs = [accel.get(v.name, 0.0) for v in model.inputs]
    values = model.output_function(0.0, state, inputs, model.parameter_values(params))
    outputs = dict(zip(model.output_names, np.array(values).ravel(), strict=True))
    load = KANE.rhoA * KANE.L**4 / (8 * KANE.EI)
    assert outputs["tip.v"] == pytest.approx(-load * 0.02, rel=1e-3)
    assert outputs["tip.w"] == pytest.approx(load * 0.03, rel=1e-3)
    mass = KANE.rhoA * KANE.L
    assert outputs["root.force[2]"] == pytest.approx(-mass * 0.02, rel=1e-9)
    assert outputs["root.force[3]"] == pytest.approx(mass * 0.03, rel=1e-9)


@pytest.mark.parametrize("key", ["kane", "hanagud_sarkar", "vigneron"])
def test_torque_needed_matches_the_free_hub(key: str) -> None:
    """The torque a prescribed hub needs along the motion of a free hub is the torque that
    drove the free hub, and J θ̈ = τ + root moment: one set of equations, two views."""
    modes = Modes(inplane=3, axial=2)
    free = build_model(key, hub=HubMotion(kind="free", J=40.0), modes=modes)
    driven = build_model(key, hub=HubMotion(kind="input", J=40.0), modes=modes)
    rng = np.random.default_rng(7)
    n = len(free.states) // 2  # θ, elastic coordinates; then their rates
    for _ in range(3):
        state = rng.normal(scale=0.02, size=2 * n)
        torque = float(rng.normal(scale=50.0))
        p_free = free.parameter_values()
        derivative = np.array(free.ode_function(0.0, state, [torque], p_free)).ravel()
        omega, alpha = state[n], derivative[n]
        free_out = dict(
            zip(
                free.output_names,
                np.array(free.output_function(0.0, state, [torque], p_free)).ravel(),
                strict=True,
            )
        )
        assert 40.0 * alpha == pytest.approx(torque + free_out["root.moment[3]"], rel=1e-9)
        elastic = np.concatenate([state[1:n], state[n + 1 :], [state[0]]])
        driven_out = dict(
            zip(
                driven.output_names,
                np.array(
                    driven.output_function(0.0, elastic, [omega, alpha], driven.parameter_values())
                ).ravel(),
                strict=True,
            )
        )
        assert driven_out["hub.torque"] == pytest.approx(torque, rel=1e-9, abs=1e-9)
        assert driven_out["tip.v"] == pytest.approx(free_out["tip.v"], rel=1e-12)


def test_an_automatic_axial_basis_switch_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    """A tip mass's tension needs a strain at the tip: "auto" then takes the complete basis
    instead of the rod modes, and says so at info level."""
    from fmubeam.model.tip import TipBody

    with caplog.at_level(logging.INFO, logger="fmubeam.model.assembly"):
        model = build_model("kane", tip=TipBody(mass=1.0), modes=Modes(inplane=2, axial=2))
    assert model.summary.axial_basis == "complete"
    (record,) = [r for r in caplog.records if "axial basis" in r.getMessage()]
    assert record.levelno == logging.INFO and "took 'complete'" in record.getMessage()
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="fmubeam.model.assembly"):
        build_model("kane", modes=Modes(inplane=2, axial=2))  # no tip: no switch
    assert not [r for r in caplog.records if "axial basis" in r.getMessage()]


def test_axial_bases_and_fields_are_registered_types() -> None:
    """Each axial basis and field is one registered class owning its name and behaviour; a
    wrong name is refused naming the allowed ones; the modal shapes are the closed forms."""
    from fmubeam.model.axial import AXIAL_BASES, AXIAL_FIELDS, axial_basis, axial_field
    from fmubeam.model.modes import axial_shapes

    assert set(AXIAL_BASES) == {"auto", "rod", "complete", "strain"}
    assert set(AXIAL_FIELDS) == {"auto", "dynamic", "quasi_static"}
    assert axial_field("quasi_static").quasi_static and not axial_field("auto").quasi_static
    assert axial_basis("strain").pointwise and not axial_basis("complete").pointwise
    with pytest.raises(ValueError, match="allowed: auto, rod, complete, strain"):
        Modes(axial_basis="modal")
    with pytest.raises(ValueError, match="allowed: auto, dynamic, quasi_static"):
        Modes(axial_field="static")
    with pytest.raises(ValueError, match="no modal shapes; allowed: rod, complete"):
        axial_shapes(2, np.array([0.5]), "strain")
    # fixed-free rod: ψ(0) = 0, ψ'(1) = 0; the complete set holds them at its odd indices
    psi, slope = axial_shapes(3, np.array([0.0, 1.0]), "rod")
    assert np.abs(psi[:, 0]).max() == 0.0 and np.abs(slope[:, 1]).max() < 1e-14 * 5 * np.pi
    rod = axial_shapes(3, np.linspace(0, 1, 7), "rod")
    complete = axial_shapes(6, np.linspace(0, 1, 7), "complete")
    assert np.allclose(complete[:, ::2], rod, rtol=0, atol=1e-14 * 5 * np.pi)


def test_hub_kinds_are_registered_types_that_own_their_keys_and_checks() -> None:
    """Each kind of hub motion is one registered class: its scene keys, its profile's
    parameters, its checks; an unknown kind or drive names the registered ones."""
    from fmubeam.model.hub import HUB_KINDS, SPINUP, HubMotion, hub_kind

    assert set(HUB_KINDS) == {"spinup", "constant", "input", "input3d", "free"}
    assert hub_kind("spinup") is SPINUP and HubMotion().type is SPINUP
    assert HubMotion().profile_parameters == ("spinup.Omega_s", "spinup.T_s")
    assert HubMotion("constant").profile_parameters == ("hub.Omega",)
    assert HubMotion("free", J=1.0).profile_parameters == ()
    driven = HubMotion("free", J=1.0, drive="spinup")
    assert driven.profile_parameters == ("spinup.Omega_s", "spinup.T_s")
    assert driven.final_rate_parameter == "spinup.Omega_s"
    assert HubMotion(T_s=7.0).default_stop_time == 14.0
    assert HubMotion("constant").default_stop_time == 10.0
    with pytest.raises(ValueError, match="unknown hub motion 'spin'; allowed: spinup, constant"):
        HubMotion("spin")
    with pytest.raises(ValueError, match="allowed: input, spinup"):
        HubMotion("free", J=1.0, drive="torque")
    with pytest.raises(ValueError, match="applies to a free hub"):
        HubMotion("constant", drive="spinup")
    with pytest.raises(ValueError, match="needs an inertia J > 0"):
        HubMotion("free")
