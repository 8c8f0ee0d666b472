"""The geometrically exact reference solver against analytic limits, published numbers,
conservation laws and its own refinement."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from fmubeam.model.beam import BeamProperties, preset
from fmubeam.model.hub import HubMotion, kane_spinup
from fmubeam.studies.published import CLAMPED_FREE_BETA_L, ROTATING_FLAPWISE_FIRST
from fmubeam.studies.reference import (
    GeneralizedAlpha,
    converged_reference,
    convergence_study,
    natural_frequencies,
    simulate_reference,
    steady_spin_state,
)
from fmubeam.studies.reference.element import build_mesh, internal_force_and_tangent, strain_energy

KANE = preset("kane1987")
BETA_L = np.array(CLAMPED_FREE_BETA_L)
PUBLISHED_FLAPWISE = ROTATING_FLAPWISE_FIRST


def spin_time_scale(beam: BeamProperties) -> float:
    """√(ρA L⁴/EI): frequencies times it are dimensionless."""
    return math.sqrt(beam.rhoA * beam.L**4 / beam.EI)


# --- the element ----------------------------------------------------------------------------


def test_elastic_force_and_tangent_match_finite_differences():
    mesh = build_mesh(KANE, R=0.5, n_elements=3)
    rng = np.random.default_rng(1)
    q = mesh.undeformed() + 0.05 * rng.standard_normal(mesh.n_dofs)
    force, tangent = internal_force_and_tangent(mesh, q)
    step = 1e-6
    basis = np.eye(mesh.n_dofs)
    force_fd = np.array(
        [
            (strain_energy(mesh, q + step * e) - strain_energy(mesh, q - step * e)) / (2 * step)
            for e in basis
        ]
    )
    tangent_fd = np.array(
        [
            (
                internal_force_and_tangent(mesh, q + step * e)[0]
                - internal_force_and_tangent(mesh, q - step * e)[0]
            )
            / (2 * step)
            for e in basis
        ]
    )
    assert np.max(np.abs(force_fd - force)) < 1e-7 * np.max(np.abs(force))
    assert np.max(np.abs(tangent_fd - tangent)) < 1e-7 * np.max(np.abs(tangent))


def test_rigid_rotation_of_the_straight_beam_is_strain_free():
    mesh = build_mesh(KANE, R=1.0, n_elements=4)
    q = mesh.undeformed()
    angle = 0.7
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    rotated = (q.reshape(-1, 2) @ rotation.T).ravel()
    assert strain_energy(mesh, rotated) < 1e-20
    assert np.max(np.abs(internal_force_and_tangent(mesh, rotated)[0])) < 1e-6


def test_tapered_beam_mass_and_small_spin_stretch():
    """Variable ρA and EA: qᵀMq of a rigid unit translation is the mass, and the stretch at a
    small spin is ∫₀ᴸ N/EA dx with N(x) = Ω²∫ₓᴸ ρA (R + s) ds (centrifugal load of the
    undeformed beam; the stretch itself changes the load by a relative k²L² ≈ 1e-5)."""
    beam = KANE.with_values(rhoA_shape=(1.0, -0.5), EA_shape=(1.0, -0.6, 0.2))
    mesh = build_mesh(beam, R=1.0, n_elements=8)
    translation = np.zeros(mesh.n_dofs)
    translation[0::4] = 1.0
    assert translation @ mesh.mass @ translation == pytest.approx(beam.mass, rel=1e-12)
    assert beam.mass == pytest.approx(0.75 * KANE.rhoA * KANE.L)

    Omega, R, L = 4.0, 1.0, beam.L

    def rho_a(x):
        return beam.rhoA * (1 - 0.5 * x / L)

    def ea(x):
        return beam.EA * (1 - 0.6 * x / L + 0.2 * (x / L) ** 2)

    def axial_force(x):
        return Omega**2 * scipy.integrate.quad(lambda s: rho_a(s) * (R + s), x, L)[0]

    expected = scipy.integrate.quad(lambda x: axial_force(x) / ea(x), 0.0, L)[0]
    state = steady_spin_state(beam, Omega=Omega, R=R, n_elements=8)
    assert state.tip_u == pytest.approx(expected, rel=1e-4)


# --- analytic limits --------------------------------------------------------------------------


def test_non_rotating_bending_frequencies():
    frequencies = natural_frequencies(KANE, Omega=0.0, n_elements=16)
    expected = BETA_L**2 * math.sqrt(KANE.EI / (KANE.rhoA * KANE.L**4))
    np.testing.assert_allclose(frequencies.chordwise[:3], expected, rtol=5e-3)
    # The published β_n L carry five digits; the elements agree to that precision.
    np.testing.assert_allclose(frequencies.chordwise[:3], expected, rtol=1e-4)


def test_non_rotating_axial_frequencies():
    frequencies = natural_frequencies(KANE, Omega=0.0, n_elements=16)
    n = np.arange(1, 4)
    expected = (2 * n - 1) * math.pi / 2 * math.sqrt(KANE.EA / (KANE.rhoA * KANE.L**2))
    np.testing.assert_allclose(frequencies.axial[:3], expected, rtol=5e-3)
    assert frequencies.axial[0] == pytest.approx(KANE.first_axial_frequency(), rel=1e-6)


@pytest.mark.parametrize("R", [0.0, 2.0])
@pytest.mark.parametrize("Omega", [4.0, 10.0, 200.0])
def test_steady_spin_axial_stretch(Omega, R):
    # EA u'' + ρAΩ²(R + x + u) = 0, u(0) = 0, u'(L) = 0: u = A sin kx + R cos kx − R − x.
    L = KANE.L
    k = math.sqrt(KANE.rhoA * Omega**2 / KANE.EA)
    amplitude = (1 + R * k * math.sin(k * L)) / (k * math.cos(k * L))
    exact_tip = amplitude * math.sin(k * L) + R * math.cos(k * L) - R - L
    state = steady_spin_state(KANE, Omega=Omega, R=R, n_elements=8)
    assert state.tip_u == pytest.approx(exact_tip, rel=1e-6)
    if R == 0.0 and Omega <= 10.0:
        small_spin = KANE.rhoA * Omega**2 * L**3 / (3 * KANE.EA)
        assert state.tip_u == pytest.approx(small_spin, rel=5e-3)


def chebyshev_flapwise(spin: float, n_points: int = 32) -> float:
    """First root of EI w'''' − (P w')' = ρA ω² w, P = ½ρAΩ²(L² − x²), clamped-free, by
    Chebyshev collocation; returns ω·√(ρA L⁴/EI) for λ = ``spin``."""
    nodes = np.cos(np.pi * np.arange(n_points + 1) / n_points)
    weights = np.hstack([2.0, np.ones(n_points - 1), 2.0]) * (-1.0) ** np.arange(n_points + 1)
    difference = nodes[:, None] - nodes[None, :]
    D = np.outer(weights, 1 / weights) / (difference + np.eye(n_points + 1))
    D -= np.diag(D.sum(axis=1))
    xi = (1 - nodes) / 2  # ξ = x/L from 0 to 1
    D1 = -2 * D
    D2, D3 = D1 @ D1, D1 @ D1 @ D1
    D4 = D2 @ D2
    A = D4 - spin**2 * (np.diag(0.5 * (1 - xi**2)) @ D2 - np.diag(xi) @ D1)
    B = np.eye(n_points + 1)
    last = n_points
    # w(0) = w'(0) = 0 at ξ = 0 (index 0); w''(1) = w'''(1) = 0 at ξ = 1.
    A[0], A[1], A[last - 1], A[last] = np.eye(n_points + 1)[0], D1[0], D3[last], D2[last]
    B[[0, 1, last - 1, last]] = 0.0
    eigenvalues = scipy.linalg.eig(A, B, right=False)
    eigenvalues = eigenvalues[np.isfinite(eigenvalues)].real
    return float(math.sqrt(np.min(eigenvalues[eigenvalues > 0])))


@pytest.mark.parametrize("spin", [0, 6, 12])
def test_published_flapwise_values_independently(spin):
    assert chebyshev_flapwise(spin) == pytest.approx(PUBLISHED_FLAPWISE[spin], abs=1e-4)


def test_chordwise_frequency_of_a_spinning_beam():
    """ω_c² = ω_f(λ)² − Ω² (inextensible, R = 0); the elements keep the axial field and its
    Coriolis coupling, which lowers ω_c by far less than 0.5 %."""
    scale = spin_time_scale(KANE)
    for spin, flapwise in PUBLISHED_FLAPWISE.items():
        expected = math.sqrt(flapwise**2 - spin**2)
        frequencies = natural_frequencies(KANE, Omega=spin / scale, n_elements=12)
        assert frequencies.chordwise[0] * scale == pytest.approx(expected, rel=5e-3), spin


# --- time integration ------------------------------------------------------------------------


def test_generalized_alpha_parameters():
    scheme = GeneralizedAlpha(0.9)
    assert scheme.gamma == pytest.approx(0.5 + scheme.alpha_f - scheme.alpha_m)
    undamped = GeneralizedAlpha(1.0)
    assert (undamped.alpha_m, undamped.alpha_f, undamped.gamma, undamped.beta) == pytest.approx(
        (0.5, 0.5, 0.5, 0.25)
    )


@pytest.mark.slow
def test_kane_spinup_peak_converges():
    """Halving the element length and the time step moves the peak lag by < 0.1 %."""
    hub = HubMotion("spinup", Omega_s=4.0, T_s=15.0)
    result = convergence_study(KANE, hub, t_end=10.0, n_elements=8, dt=0.02, levels=2)
    coarse, fine = result.error.peak_tip_v
    assert abs(fine - coarse) < 1e-3 * abs(fine)
    assert 6.0 < result.error.peak_time[-1] < 8.0
    assert result.error.peak_relative_error < 1e-4


@pytest.mark.slow
def test_kane_spinup_lags_and_stays_bounded():
    hub = HubMotion("spinup", Omega_s=4.0, T_s=15.0)
    result = simulate_reference(KANE, hub, t_end=30.0, n_elements=8, dt=0.02)
    assert np.max(np.abs(result.tip_v)) < 1.0
    accelerating = (result.t > 0.0) & (result.t < 14.0)
    assert np.all(result.tip_v[accelerating] < 0.0)
    peak, when = result.peak_tip_v()
    assert -0.5 < peak < -0.3 and when < hub.T_s
    # Foreshortening: the tip moves inwards while the beam bends.
    assert np.min(result.tip_u) < 0.0
    # Energy balance: the work of the driving torque is the beam's energy.
    assert np.max(np.abs(result.total_energy - result.work)) < 1e-5 * np.max(result.total_energy)
    np.testing.assert_array_equal(result.node_v[:, -1], result.tip_v)
    np.testing.assert_allclose(result.node_u[:, 0], 0.0, atol=1e-15)
    theta, omega, _ = kane_spinup(result.t, 4.0, 15.0)
    np.testing.assert_allclose(result.theta, theta, atol=1e-12)
    np.testing.assert_allclose(result.omega, omega, atol=1e-12)


@pytest.mark.slow
def test_root_load_balances_the_hub_torque():
    """The torque needed is the moment of the beam's root load about the spin axis; after
    the spin-up the beam pulls the hub outwards with its centrifugal force."""
    hub = HubMotion("spinup", Omega_s=4.0, T_s=15.0, R=0.5)
    result = simulate_reference(KANE, hub, t_end=20.0, n_elements=8, dt=0.02)
    moment_about_axis = hub.R * result.root_force[:, 1] + result.root_moment
    # An identity of the equations: it holds as far as Newton's method satisfies them.
    np.testing.assert_allclose(
        result.torque, -moment_about_axis, atol=1e-10 * np.max(np.abs(result.torque))
    )
    centrifugal = KANE.rhoA * 4.0**2 * (hub.R * KANE.L + KANE.L**2 / 2)
    assert result.root_force[-1, 0] == pytest.approx(centrifugal, rel=2e-3)
    assert np.all(result.root_moment[(result.t > 0) & (result.t < 14.0)] < 0.0)


def test_input_hub_matches_the_built_in_profile():
    def omega(t):
        return float(kane_spinup(t, 4.0, 15.0)[1])

    def alpha(t):
        return float(kane_spinup(t, 4.0, 15.0)[2])

    options = dict(t_end=6.0, n_elements=6, dt=0.02)
    built_in = simulate_reference(KANE, HubMotion("spinup", Omega_s=4.0), **options)
    given = simulate_reference(KANE, HubMotion("input"), omega=omega, alpha=alpha, **options)
    np.testing.assert_allclose(given.tip_v, built_in.tip_v, atol=1e-12)
    np.testing.assert_allclose(given.theta, built_in.theta, atol=1e-9)


def test_steady_spin_start_stays_in_equilibrium():
    hub = HubMotion("constant", Omega=6.0)
    result = simulate_reference(KANE, hub, t_end=2.0, n_elements=6, dt=0.02, initial="steady")
    stretch = steady_spin_state(KANE, Omega=6.0, n_elements=6).tip_u
    np.testing.assert_allclose(result.tip_u, stretch, rtol=1e-8)
    assert np.max(np.abs(result.tip_v)) < 1e-12
    assert np.max(np.abs(result.torque)) < 1e-6


def free_hub_run(dt: float, method: str = "generalized-alpha"):
    """Hub of 40 kg·m² pushed by a torque pulse for 2 s, then left to itself."""

    def torque(t: float) -> float:
        return 200.0 * math.sin(math.pi * t / 2) ** 2 if t < 2.0 else 0.0

    hub = HubMotion("free", J=40.0)
    return simulate_reference(
        KANE, hub, t_end=10.0, n_elements=8, dt=dt, torque=torque, method=method
    )


@pytest.mark.slow
def test_free_hub_conserves_angular_momentum_and_energy():
    """Generalised-α conserves neither exactly: both errors are integration errors of a
    second-order method, a few 1e-8 at h = 0.02 s (ω h ≈ 0.2 for the first mode of the
    beam on this light hub), and must shrink by about 4 when h is halved. Numerical
    damping (ρ∞ = 0.9) removes energy only from modes with ω h near 1 and above, which the
    pulse hardly excites."""
    drift = {}
    for dt in (0.02, 0.01):
        result = free_hub_run(dt)
        after = result.t >= 2.0
        H, E = result.H[after], result.total_energy[after]
        # Momentum given by the pulse: ∫τ dt = 200 N·m·s.
        assert H[0] == pytest.approx(200.0, rel=1e-5)
        drift[dt] = (np.max(np.abs(H - H[0])) / H[0], np.max(np.abs(E - E[0])) / E[0])
        assert drift[dt][0] < 1e-6
        assert drift[dt][1] < 1e-5
    assert drift[0.01][0] < drift[0.02][0] / 2.5
    assert drift[0.01][1] < drift[0.02][1] / 2.5


def test_prescribed_hub_needs_the_torque_that_drove_the_free_hub():
    """Driving the hub with the rate history of a free-hub run must reproduce the beam
    motion and need exactly the torque applied to the free hub. Generalised-α evaluates the
    equations at the step ends only, where the interpolated rate samples are exact."""
    free = free_hub_run(0.02)

    def omega(t: float) -> float:
        return float(np.interp(t, free.t, free.omega))

    def alpha(t: float) -> float:
        return float(np.interp(t, free.t, free.alpha))

    driven = simulate_reference(
        KANE,
        HubMotion("input", J=40.0),
        t_end=10.0,
        n_elements=8,
        dt=0.02,
        omega=omega,
        alpha=alpha,
        method="generalized-alpha",
    )
    np.testing.assert_allclose(driven.tip_v, free.tip_v, atol=1e-9)
    # θ of the driven hub is a quadrature of the rate samples, the free hub's comes from
    # the Newmark update: both second-order accurate, they differ by O(h²).
    np.testing.assert_allclose(driven.theta, free.theta, atol=1e-4)
    np.testing.assert_allclose(driven.torque, free.torque, atol=1e-6 * np.max(free.torque))


def test_stiff_beam_needs_the_rigid_body_torque():
    stiff = KANE.with_values(EI=1e9, EA=1e12)
    hub = HubMotion("spinup", Omega_s=2.0, T_s=15.0, R=0.5, J=3.0)
    result = simulate_reference(stiff, hub, t_end=15.0, n_elements=4, dt=0.05)
    inertia = hub.J + stiff.rhoA * ((hub.R + stiff.L) ** 3 - hub.R**3) / 3
    np.testing.assert_allclose(result.torque, inertia * result.alpha, atol=1e-4 * inertia)
    np.testing.assert_allclose(result.H, inertia * result.omega, atol=1e-4 * inertia)


def test_converged_reference_meets_its_tolerance():
    hub = HubMotion("spinup", Omega_s=6.0, T_s=15.0)
    result = converged_reference(
        KANE, hub, t_end=8.0, tolerance=1e-3, n_elements=4, dt=0.04, max_levels=3
    )
    assert result.error is not None
    assert result.error.peak_relative_error < 1e-3
    assert len(result.error.levels) >= 2


# --- input checks ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("hub", "options", "message"),
    [
        (HubMotion("input3d"), {}, "planar"),
        (HubMotion("input"), {}, "callable omega"),
        (HubMotion("spinup"), {"n_elements": 0}, "n_elements"),
        (HubMotion("spinup"), {"dt": -1.0}, "dt"),
        (HubMotion("spinup"), {"rho_inf": 1.5}, "rho_inf"),
        (HubMotion("spinup"), {"initial": "bent"}, "initial"),
        (HubMotion("spinup"), {"torque": lambda t: 0.0}, "free hub"),
    ],
)
def test_bad_input_is_named(hub, options, message):
    with pytest.raises(ValueError, match=message):
        simulate_reference(KANE, hub, t_end=0.1, **options)
