"""The Radau IIA integrator of the reference, its refinement estimate, and the converged
trajectories shipped with the package."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.linalg

from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion, kane_spinup, rigid_inertia
from fmubeam.studies.reference import RadauIIA, refinement_study, simulate_reference
from fmubeam.studies.reference.converged import CASES, load_converged
from fmubeam.studies.reference.integrators import BandedMatrix, RadauStepper

KANE = preset("kane1987")
TARGET = 2e-6  # m: the estimated error the stored tip histories must stay below


# --- the method ----------------------------------------------------------------------------


@pytest.mark.parametrize("stages", [1, 2, 3, 4])
def test_radau_coefficients_satisfy_the_order_conditions(stages):
    """Quadrature of order 2s − 1 (bᵀc^(k−1) = 1/k), stage order s (A c^(k−1) = c^k/k),
    last node 1 and stiff decay R(∞) = 1 − bᵀA⁻¹1 = 0 (L-stability)."""
    method = RadauIIA(stages)
    c, A = method.nodes, method.matrix
    b = A[-1]
    for k in range(1, 2 * stages):
        assert b @ c ** (k - 1) == pytest.approx(1.0 / k, rel=1e-12)
    for k in range(1, stages + 1):
        np.testing.assert_allclose(A @ c ** (k - 1), c**k / k, rtol=1e-12, atol=1e-15)
    assert c[-1] == pytest.approx(1.0, abs=1e-14)
    assert 1.0 - b @ np.linalg.solve(A, np.ones(stages)) == pytest.approx(0.0, abs=1e-12)
    if stages == 3:  # the published nodes (4 ∓ √6)/10
        np.testing.assert_allclose(c[:2], [(4 - math.sqrt(6)) / 10, (4 + math.sqrt(6)) / 10])


def radau_steps(M, C, K, z0, zd0, h: float, steps: int) -> np.ndarray:
    """(z, ż) after ``steps`` Radau IIA steps of M z̈ + C ż + K z = 0."""

    def residual(z, zd, zdd, t):
        return M @ zdd + C @ zd + K @ z

    n = len(z0)
    K_band, C_band, M_band = (BandedMatrix.from_dense(A, n - 1) for A in (K, C, M))
    stepper = RadauStepper(
        residual,
        lambda z, zd, zdd, t: (residual(z, zd, zdd, t), K_band, C_band, M_band),
        np.ones(n),
        (z0, zd0, np.linalg.solve(M, -(C @ zd0 + K @ z0))),
        method=RadauIIA(3),
        tolerance=1e-14,
        max_iterations=10,
    )
    for k in range(steps):
        stepper.step(k * h, h)
    return np.concatenate([stepper.z, stepper.zd])


def test_radau_converges_with_order_five_on_an_oscillator():
    """Two coupled, damped masses against the matrix exponential of the first-order form."""
    M = np.diag([1.0, 2.0])
    K = 4.0 * np.array([[2.0, -1.0], [-1.0, 1.0]])
    C = 0.1 * K
    z0, zd0 = np.array([1.0, -0.5]), np.array([0.0, 0.3])
    first_order = np.block(
        [[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]]
    )
    exact = scipy.linalg.expm(2.0 * first_order) @ np.concatenate([z0, zd0])
    errors = [
        np.max(np.abs(radau_steps(M, C, K, z0, zd0, h, round(2.0 / h)) - exact))
        for h in (0.2, 0.1, 0.05)
    ]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(4.7 < p < 5.3 for p in orders), orders


def test_radau_damps_an_unresolved_stiff_mode():
    """An undamped mode with ω h = 2000 shrinks per step by |R(iωh)|, R(z) = 1 +
    z bᵀ(I − zA)⁻¹1 the stability function, instead of being carried along with a wrong
    frequency. For three stages R(z) = (1 + 2z/5 + z²/20)/(1 − 3z/5 + 3z²/20 − z³/60),
    so |R| → 3/|z| as |z| → ∞ (L-stability)."""
    omega, h = 4e4, 0.05
    method = RadauIIA(3)
    A, b = method.matrix, method.matrix[-1]
    z = 1j * omega * h
    decay = abs(1 + z * b @ np.linalg.solve(np.eye(3) - z * A, np.ones(3)))
    closed_form = abs((1 + 2 * z / 5 + z**2 / 20) / (1 - 3 * z / 5 + 3 * z**2 / 20 - z**3 / 60))
    assert decay == pytest.approx(closed_form, rel=1e-9)
    assert decay == pytest.approx(3 / (omega * h), rel=1e-3)
    state = radau_steps(
        np.eye(1), np.zeros((1, 1)), np.full((1, 1), omega**2), np.ones(1), np.zeros(1), h, 1
    )
    amplitude = math.hypot(state[0], state[1] / omega)
    assert amplitude == pytest.approx(decay, rel=0.05)


def test_beam_time_error_converges_with_order_four_to_five():
    """Kane's beam, 8 elements, spin-up to 6 rad/s for 4 s: halving the step cuts the tip
    error by 2⁴ or more. (Radau IIA is of order 5; the stiff axial modes of the beam reduce
    it towards its stage order plus one, 4.)"""
    runs = [
        simulate_reference(
            KANE,
            HubMotion("spinup", Omega_s=6.0),
            t_end=4.0,
            n_elements=8,
            dt=h,
            output_interval=0.08,
            newton_tolerance=1e-13,
        )
        for h in (0.08, 0.04, 0.02)
    ]
    changes = [np.max(np.abs(b.tip_v - a.tip_v)) for a, b in itertools.pairwise(runs)]
    assert math.log2(changes[0] / changes[1]) > 3.8
    assert changes[1] < 1e-8


def test_free_hub_without_torque_conserves_momentum_and_energy():
    """Hub of 40 kg·m² pushed by a torque pulse for 2 s, then free: H and E must stay. Radau
    keeps both to the integration error of an order-5 method (7e-9 of E and 4e-11 of H at
    h = 0.02 s) and a halved step cuts the drift by 2⁴ or more."""

    def torque(t: float) -> float:
        return 200.0 * math.sin(math.pi * t / 2) ** 2 if t < 2.0 else 0.0

    drift = {}
    for h in (0.04, 0.02):
        result = simulate_reference(
            KANE,
            HubMotion("free", J=40.0),
            t_end=10.0,
            n_elements=8,
            dt=h,
            torque=torque,
            output_interval=0.04,
        )
        after = result.t >= 2.0
        H, E = result.H[after], result.total_energy[after]
        assert H[0] == pytest.approx(200.0, rel=1e-8)  # ∫τ dt = 200 N·m·s
        drift[h] = np.max(np.abs(H - H[0])) / H[0], np.max(np.abs(E - E[0])) / E[0]
        np.testing.assert_allclose(result.work, result.total_energy, atol=1e-6 * E[0])
    assert drift[0.02][0] < 1e-10 and drift[0.02][1] < 1e-7
    assert drift[0.02][0] < drift[0.04][0] / 16 and drift[0.02][1] < drift[0.04][1] / 16


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"elements": (8, 16)}, "at least 3"),
        ({"elements": (8, 12, 24)}, "twice"),
        ({"time_levels": 2}, "time_levels"),
        ({"dt": 0.003}, "whole number of steps"),
        ({"dt": 0.01, "t_end": 1.01}, "divide"),
    ],
)
def test_refinement_study_names_bad_levels(options, message):
    with pytest.raises(ValueError, match=message):
        refinement_study(KANE, HubMotion("spinup"), **options)


# --- the stored data -------------------------------------------------------------------------


def test_loader_names_the_known_cases():
    with pytest.raises(ValueError, match="known cases: kane_4, kane_6, kane_10, wu_haug_4"):
        load_converged("kane_5")


@pytest.mark.parametrize("case", list(CASES))
def test_stored_data_are_converged_to_the_target(case):
    stored = load_converged(case)
    np.testing.assert_allclose(stored.t, np.linspace(0.0, 30.0, 3001), atol=1e-12)
    estimate = stored.error
    assert estimate.error["tip_v"] < TARGET and estimate.error["tip_u"] < TARGET
    # Three levels each, in their asymptotic range: cubic elements O(h⁴) in space; in time
    # Radau IIA of order 5, reduced towards 4 and below by the stiff axial modes.
    assert len(estimate.space.levels) >= 3 and len(estimate.time.levels) >= 3
    assert 3.5 < estimate.space.observed_order["tip_v"] < 5.0
    assert 3.0 < estimate.time.observed_order["tip_v"] < 5.5
    assert stored.provenance["case"] == case and stored.provenance["fmubeam_version"]
    assert np.max(np.abs(stored.total_energy - stored.work)) < 1e-8 * np.max(stored.total_energy)


@pytest.mark.parametrize("case", [name for name, spec in CASES.items() if spec.free_hub_J is None])
def test_stored_prescribed_hub_follows_kane_profile(case):
    stored = load_converged(case)
    spec = CASES[case]
    theta, omega, _ = kane_spinup(stored.t, spec.Omega_s, spec.T_s)
    np.testing.assert_allclose(stored.theta, theta, atol=1e-12)
    np.testing.assert_allclose(stored.omega, omega, atol=1e-12)


def test_stored_free_hub_conserves_momentum_once_the_torque_stops():
    stored = load_converged("kane_free_hub")
    spec = CASES["kane_free_hub"]
    after = stored.t >= spec.T_s
    H = stored.H[after]
    # The torque's impulse is the rigid system's momentum at Ω_s.
    assert H[0] == pytest.approx(rigid_inertia(spec.beam, spec.hub) * spec.Omega_s, rel=1e-9)
    assert np.max(np.abs(H - H[0])) < 1e-10 * H[0]
    assert np.all(stored.torque[after] == 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_stored_data_agree_with_a_fresh_coarse_run(case):
    """A fresh refinement study on coarse levels (4, 8, 16 elements; steps 0.08, 0.04,
    0.02 s) agrees with the stored histories within the two runs' estimated errors: a stale
    or wrong data file, or an estimator that promises too much, fails here."""
    spec = CASES[case]
    stored = load_converged(case)
    options = spec.simulate_options() | {"output_interval": 0.02}
    # The coarsest time level steps 4 dt = 0.08 s; at 0.12 s the Newton iterations of the
    # Wu & Haug Ω_s = 10 case no longer converge.
    fresh = refinement_study(spec.beam, spec.hub, elements=(4, 8, 16), dt=0.02, **options)
    np.testing.assert_allclose(fresh.t, stored.t[::2], atol=1e-12)
    for key in ("tip_v", "tip_u", "theta", "omega", "torque"):
        difference = np.max(np.abs(getattr(fresh, key) - getattr(stored, key)[::2]))
        round_off = 1e-12 * np.max(np.abs(getattr(stored, key)))
        allowed = fresh.error.error[key] + stored.error.error[key] + round_off
        assert difference <= allowed, (key, difference, allowed)
