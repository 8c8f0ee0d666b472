"""The 3D rod with torsion (fmubeam.studies.reference.rod) against closed forms: the static
tip twist T L / GJ, the static tip deflections P L³ / 3EI about both unequal axes, the
torsional frequency of a clamped shaft with a tip inertia, the coupled bending-torsion
frequencies of a beam with a tip mass off its axis, all to 1e-6 relative; in the plane of
spin it reproduces the planar reference (an independent implementation, hand-written
derivatives) to its Newton tolerance; its refinement study bounds the error of its finest run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.tip import TipBody
from fmubeam.studies.reference import simulate_reference
from fmubeam.studies.reference.rod import Rod, RodMesh, natural_frequencies, static_state
from fmubeam.studies.reference.rod_run import converged_rod, hub_rates, simulate_rod

KANE = preset("kane1987")
GJ = KANE.EI / 1.3  # a closed thin-walled tube
RHO_IP = 2 * KANE.rhoA * KANE.EI / KANE.EA  # ρ I_p = ρA · 2I/A of a tube


def test_static_tip_twist_is_TL_over_GJ() -> None:
    mesh = RodMesh(Rod(KANE, GJ=GJ, rhoIp=RHO_IP), 0.0, 8)
    torque = 30.0
    q = static_state(mesh, tip_load=np.array([0, 0, 0, 0, 0, 0, torque, 0.0]))
    assert mesh.tip(q)[3] == pytest.approx(torque * KANE.L / GJ, rel=1e-6)


def test_small_static_deflections_follow_the_two_unequal_stiffnesses() -> None:
    """P L³/3EI about each axis, EI_y = 10 EI_z; the load keeps w/L near 1e-5, so the
    geometric nonlinearity (of relative size (w/L)²) stays below 1e-9."""
    beam = KANE.with_values(EI_w=10 * KANE.EI)
    mesh = RodMesh(Rod(beam, GJ=GJ, rhoIp=RHO_IP), 0.0, 4)
    load = 1e-4 * 3 * KANE.EI / KANE.L**2
    q = static_state(mesh, tip_load=np.array([0, load, load, 0, 0, 0, 0, 0.0]))
    _, v, w, _ = mesh.tip(q)
    assert v == pytest.approx(load * KANE.L**3 / (3 * KANE.EI), rel=1e-6)
    assert w == pytest.approx(load * KANE.L**3 / (3 * beam.EI_w), rel=1e-6)


def test_an_accelerated_origin_loads_the_beam_as_its_weight() -> None:
    """A steady acceleration a of the hub origin across the beam is a uniform load −ρA a
    and −m a on the tip body: v(L) = −ρA a L⁴/8EI − m a L³/3EI (Hermite elements give the
    exact nodal deflection); a keeps v/L near 1e-5, so the nonlinearity stays below 1e-9."""
    m = 5.0
    beam = KANE.with_values(tip=TipBody(mass=m))
    mesh = RodMesh(Rod(beam, GJ=GJ, rhoIp=RHO_IP), 0.0, 4)
    a = 1e-5 * KANE.EI / (KANE.rhoA * KANE.L**3)
    _, v, w, _ = mesh.tip(static_state(mesh, accel=(0.0, a, 0.0)))
    L, EI = KANE.L, KANE.EI
    assert v == pytest.approx(-KANE.rhoA * a * L**4 / (8 * EI) - m * a * L**3 / (3 * EI), rel=1e-6)
    assert w == 0.0


def test_torsional_frequency_of_a_shaft_with_a_tip_inertia() -> None:
    """(ωL/c) tan(ωL/c) = ρI_p L / I_tip, c = √(GJ/ρI_p): the panel of Kane's boom."""
    inertia = 2.25
    beam = KANE.with_values(tip=TipBody(mass=5.0, inertia=(inertia, 0.0, 0.0)))
    c, L = math.sqrt(GJ / RHO_IP), KANE.L
    exact = brentq(
        lambda w: (w * L / c) * math.tan(w * L / c) - RHO_IP * L / inertia,
        1e-9,
        0.49 * math.pi * c / L,
        xtol=1e-14,
    )
    frequencies = natural_frequencies(RodMesh(Rod(beam, GJ=GJ, rhoIp=RHO_IP), 0.0, 16), 12)
    assert np.min(np.abs(frequencies / exact - 1)) < 1e-6
    assert exact == pytest.approx(math.sqrt(GJ / (L * inertia)), rel=1e-3)  # the stiff shaft


def coupled_determinant(w: float, EI: float, m: float, e: float, J1: float, J2: float) -> float:
    """The frequency determinant of out-of-plane bending coupled with twist by a tip mass
    m offset by e across the axis in the plane of spin (moments J1 about the axis, J2
    about the bending axis): w = A(sin βx − sinh βx) + B(cos βx − cosh βx), φ = E sin kx,
    and the tip's moment, shear and torque balances."""
    L = KANE.L
    beta = (KANE.rhoA * w**2 / EI) ** 0.25
    k = w * math.sqrt(RHO_IP / GJ)
    s, c, sh, ch = math.sin(beta * L), math.cos(beta * L), math.sinh(beta * L), math.cosh(beta * L)
    value = np.array([s - sh, c - ch])
    slope = beta * np.array([c - ch, -s - sh])
    moment = beta**2 * np.array([-s - sh, -c - ch])
    shear = beta**3 * np.array([-c - ch, s - sh])
    twist, twist_rate = math.sin(k * L), k * math.cos(k * L)
    matrix = np.array(
        [
            [*(EI * moment - w**2 * J2 * slope), 0.0],
            [*(EI * shear + w**2 * m * value), w**2 * m * e * twist],
            [*(-(w**2) * m * e * value), GJ * twist_rate - w**2 * (m * e**2 + J1) * twist],
        ]
    )
    return float(np.linalg.det(matrix))


def test_bending_torsion_frequencies_with_an_offset_tip_mass() -> None:
    m, e, J1, J2 = 5.0, 0.5, 1.0, 0.3
    EI_w = 10 * KANE.EI
    beam = KANE.with_values(
        EI_w=EI_w, tip=TipBody(mass=m, offset=(0.0, e, 0.0), inertia=(J1, J2, 0.2))
    )
    frequencies = natural_frequencies(RodMesh(Rod(beam, GJ=GJ, rhoIp=RHO_IP), 0.0, 32), 10)
    grid = np.linspace(1.0, 70.0, 7000)
    values = [coupled_determinant(w, EI_w, m, e, J1, J2) for w in grid]
    roots = [
        brentq(coupled_determinant, a, b, args=(EI_w, m, e, J1, J2), xtol=1e-14)
        for a, b, fa, fb in zip(grid, grid[1:], values, values[1:], strict=False)
        if fa * fb < 0
    ]
    assert len(roots) == 3  # 7.16, 27.2, 63.2 rad/s: twist and out-of-plane bending coupled
    for root in roots:
        assert np.min(np.abs(frequencies / root - 1)) < 1e-6


def test_in_the_plane_of_spin_it_is_the_planar_reference() -> None:
    hub = HubMotion(Omega_s=4.0)
    rod = simulate_rod(
        Rod(KANE, GJ=GJ, rhoIp=RHO_IP), hub_rates(hub), t_end=1.0, n_elements=4, dt=0.02,
        output_interval=0.02,
    )  # fmt: skip
    planar = simulate_reference(KANE, hub, t_end=1.0, n_elements=4, dt=0.02, output_interval=0.02)
    newton = 1e-10 * KANE.L  # both stop Newton at increments below 1e-10 L
    assert np.max(np.abs(planar.tip_v)) > 1e-2
    assert np.max(np.abs(rod.tip_v - planar.tip_v)) < 10 * newton
    assert np.max(np.abs(rod.tip_u - planar.tip_u)) < 10 * newton
    assert np.max(np.abs(rod.kinetic_energy - planar.kinetic_energy)) < 1e-8 * np.max(
        planar.kinetic_energy
    )
    assert np.all(rod.tip_w == 0.0) and np.all(rod.tip_twist == 0.0)


@pytest.mark.slow
def test_refinement_bounds_the_error_of_its_finest_run() -> None:
    """Kane's spin-up with a panel 0.5 m above the axis (twist and both bendings) over the
    first 3 s: the estimate of levels (4, 8, 16 elements) bounds the difference of their
    finest run from a run refined once more."""
    panel = TipBody(mass=5.0, offset=(0.0, 0.0, 0.5), inertia=(1.0, 0.5, 0.5))
    rod = Rod(KANE.with_values(tip=panel), GJ=KANE.EI / 10, rhoIp=RHO_IP)
    rates = hub_rates(HubMotion(Omega_s=4.0))
    options = {"t_end": 3.0, "output_interval": 0.05}
    levels = ((4, 0.02), (8, 0.01), (16, 0.005))
    estimate = converged_rod(rod, rates, levels=levels, **options)
    finer = simulate_rod(rod, rates, n_elements=32, dt=0.0025, **options)
    for key in ("tip_u", "tip_v", "tip_w", "tip_twist"):
        actual = np.max(np.abs(getattr(estimate, key) - getattr(finer, key)))
        # Newton stops at increments below 1e-10 L = 1e-9 m, converging linearly with its
        # frozen matrices: a few times that is left, the floor of any estimate.
        newton = 1e-8
        assert actual < 2 * estimate.error[key] + newton, key
        if estimate.error[key] > newton:
            assert estimate.orders[key] > 2.5, key


def test_bad_input_is_refused_with_what_is_allowed() -> None:
    with pytest.raises(ValueError, match="GJ must be a finite number > 0"):
        Rod(KANE, GJ=-1.0, rhoIp=RHO_IP)
    with pytest.raises(ValueError, match="uniform"):
        Rod(KANE.with_values(EI_shape=(1.0, -0.5)), GJ=GJ, rhoIp=RHO_IP)
    with pytest.raises(ValueError, match="hub kind 'spinup' or 'constant'"):
        hub_rates(HubMotion(kind="input"))
    with pytest.raises(ValueError, match="rates must be a callable"):
        simulate_rod(Rod(KANE, GJ=GJ, rhoIp=RHO_IP), "spinup")
    with pytest.raises(ValueError, match="each level must double"):
        converged_rod(
            Rod(KANE, GJ=GJ, rhoIp=RHO_IP), hub_rates(HubMotion()), levels=((4, 0.02), (6, 0.01))
        )
