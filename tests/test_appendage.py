"""Realistic appendages against closed forms: a body at the tip, Kelvin–Voigt damping of the
bending, and a beam mounted anywhere on a three-axis bus.

The numbers the models are checked against come from the beam equation itself (the
frequency equation of a cantilever with a tip body, the static cantilever under uniform
load, tip force and tip moment, the stretch of a spinning bar with an end mass, the
rotating cantilever solved by a polynomial Ritz method of its own), from the damping
model's exact modal decay ζω = ηω²/2, from conservation of angular momentum and from the
rigid-body loads of a rod.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import Damping, preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.linear import equilibrium, natural_frequencies
from fmubeam.model.modes import Modes
from fmubeam.model.mount import Mount, rotation
from fmubeam.model.tip import TipBody
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.rod import Rod
from fmubeam.studies.reference.rod_run import hub_rates, simulate_rod

# The formulations that can carry a tip body, damping and a mount: every one (hanagud_sarkar
# and nonlinear take their modal basis, exact its mass points).
APPENDAGE_KEYS = list(formulations.KEYS)

KANE = preset("kane1987")
EI, RHOA, L, EA = KANE.EI, KANE.rhoA, KANE.L, KANE.EA
TIP_MASS = 0.5 * RHOA * L  # half the beam's mass
SPIN_SCALE = math.sqrt(RHOA * L**4 / EI)  # λ = Ω · SPIN_SCALE
AT_REST = HubMotion(kind="constant", Omega=0.0)


def outputs_at(model, state, inputs=None, parameters=None) -> dict[str, float]:
    """The model's computed outputs at a state, inputs by name (others at their start)."""
    u = [dict(inputs or {}).get(v.name, v.start) for v in model.inputs]
    p = model.parameter_values(parameters)
    values = np.array(model.output_function(0.0, state, u, p)).ravel()
    return dict(zip(model.output_names, values, strict=True))


def nominal(key: str, omega: float = 0.0) -> dict[str, float]:
    """Likins' nominal spin set to the spin itself (its load is frozen otherwise)."""
    return {"likins.Omega": omega} if key == "likins" else {}


# -- closed forms -------------------------------------------------------------------------


def tip_body_determinant(omega: float, mass: float, offset: float, inertia: float) -> float:
    """The frequency equation of a cantilever carrying a rigid body at its tip.

    w = A(cosh βx − cos βx) + B(sinh βx − sin βx) is clamped at x = 0; with the body's
    centre of mass a distance ``offset`` beyond the tip along the axis and ``inertia`` its
    moment about that centre, its equations of motion are the tip conditions
    EI w''' + m ω²(w + e w') = 0 and EI w'' − ω²(m e w + (J + m e²) w') = 0, and the
    frequencies are the zeros of their 2×2 determinant (scaled to stay finite).
    """
    beta = (RHOA * omega**2 / EI) ** 0.25
    x = beta * L
    ch, sh, c, s = math.cosh(x), math.sinh(x), math.cos(x), math.sin(x)
    shapes = (
        (ch - c, beta * (sh + s), beta**2 * (ch + c), beta**3 * (sh - s)),
        (sh - s, beta * (ch - c), beta**2 * (sh + s), beta**3 * (ch + c)),
    )
    rows = [
        (
            EI * w3 + mass * omega**2 * (w + offset * w1),
            EI * w2 - omega**2 * (offset * mass * w + (inertia + mass * offset**2) * w1),
        )
        for w, w1, w2, w3 in shapes
    ]
    return (rows[0][0] * rows[1][1] - rows[0][1] * rows[1][0]) / ch**2


def first_frequency(mass: float, offset: float = 0.0, inertia: float = 0.0) -> float:
    """The lowest root of :func:`tip_body_determinant` (below the bare beam's)."""
    bare = 1.875104068711961**2 * math.sqrt(EI / (RHOA * L**4))
    grid = np.linspace(0.05 * bare, 1.001 * bare, 400)
    values = [tip_body_determinant(w, mass, offset, inertia) for w in grid]
    for low, high, f_low, f_high in zip(grid, grid[1:], values, values[1:], strict=False):
        if f_low * f_high < 0:
            args = (mass, offset, inertia)
            return brentq(tip_body_determinant, low, high, args=args, xtol=1e-14)
    raise AssertionError("no root of the frequency equation")


def rotating_first_frequency(
    lam: float, mu: float, inertia: tuple[float, float, float], chordwise: bool
) -> float:
    """First frequency ω·√(ρA L⁴/EI) of a uniform rotating cantilever (hub radius 0) with a
    rigid body at its tip (mass μ ρA L, principal moments ``inertia`` · ρA L³ about the
    beam axis, the out-of-plane and the in-plane bending axis), by a Ritz method in the
    polynomials ξ², …, ξ¹¹. T = ½∫ρA ẇ² + ½M ẇ(L)² + ½J ẇ'(L)² with J = J₃ in the plane
    of spin and J₂ out of it; U = ½∫EI w''² + ½∫P w'² with the tension of beam and body,
    P = ρAΩ²(L² − x²)/2 + MΩ²L; in the plane of spin − ½Ω²(∫ρA w² + M w(L)²), out of it
    the spin energy of the tilted body, ½Ω²(J₁ sin² w' + J₃ cos² w'), adds (J₃ − J₁)Ω² w'²/2.
    """
    nodes, weights = np.polynomial.legendre.leggauss(60)
    xi, weights = 0.5 * (nodes + 1), 0.5 * weights
    powers = np.arange(2, 12)

    def basis(points: np.ndarray, derivative: int) -> np.ndarray:
        factor = np.ones(powers.size)
        for j in range(derivative):
            factor = factor * (powers - j)
        return factor[:, None] * points[None, :] ** (powers - derivative)[:, None]

    phi, slope, curvature = basis(xi, 0), basis(xi, 1), basis(xi, 2)
    at_tip, tip_slope = basis(np.array([1.0]), 0)[:, 0], basis(np.array([1.0]), 1)[:, 0]
    tension = lam**2 * (0.5 * (1 - xi**2) + mu)
    mass = (phi * weights) @ phi.T + mu * np.outer(at_tip, at_tip)
    stiffness = (curvature * weights) @ curvature.T + (slope * weights * tension) @ slope.T
    tilt = np.outer(tip_slope, tip_slope)
    if chordwise:
        stiffness = stiffness - lam**2 * mass
        mass = mass + inertia[2] * tilt
    else:
        mass = mass + inertia[1] * tilt
        stiffness = stiffness + (inertia[2] - inertia[0]) * lam**2 * tilt
    return math.sqrt(scipy.linalg.eigh(stiffness, mass, eigvals_only=True)[0])


# -- zero values change nothing -------------------------------------------------------------


@pytest.mark.parametrize("key", APPENDAGE_KEYS)
def test_zero_tip_body_and_damping_reproduce_the_bare_beam(key: str) -> None:
    """A tip body of zero mass and inertia, zero damping and a mount at the bus's reference
    point without rotation give the bare beam's equations and outputs (3D base motion, every
    term present) to round-off."""
    hub, modes = HubMotion(kind="input3d"), Modes(inplane=2, outofplane=2, axial=2)
    if formulations.get(key).axial_strain in ("moderate", "green"):  # the appended beam's basis
        modes = Modes(inplane=2, outofplane=2, axial=2, axial_basis="complete")
    bare = build_model(key, hub=hub, modes=modes)
    full = build_model(key, hub=hub, modes=modes, tip=TipBody(), damping=Damping(), mount=Mount())
    added = {"tip.mass", "damping.eta"} | {
        f"{part}[{i}]"
        for part in ("tip.offset", "tip.inertia", "mount.position", "mount.angle")
        for i in (1, 2, 3)
    }
    assert set(full.parameter_names) - set(bare.parameter_names) == added
    assert full.output_names == bare.output_names and full.state_names == bare.state_names
    rng = np.random.default_rng(3)
    p_bare, p_full = (
        bare.parameter_values(nominal(key, 1.0)),
        full.parameter_values(nominal(key, 1.0)),
    )
    for _ in range(3):
        x = rng.normal(scale=0.02, size=len(bare.states))
        u = rng.normal(scale=0.5, size=len(bare.inputs))
        for bare_f, full_f in (
            (bare.ode_function, full.ode_function),
            (bare.output_function, full.output_function),
        ):
            expected = np.array(bare_f(0.0, x, u, p_bare)).ravel()
            got = np.array(full_f(0.0, x, u, p_full)).ravel()
            assert np.allclose(got, expected, rtol=1e-11, atol=1e-11 * np.abs(expected).max())


def test_appendage_parameters_are_rejected_with_a_clear_message() -> None:
    with pytest.raises(ValueError, match="tip body mass must be finite and >= 0"):
        TipBody(mass=-1.0)
    with pytest.raises(ValueError, match="tip body inertia must be finite and >= 0"):
        TipBody(inertia=(1.0, -1.0, 0.0))
    with pytest.raises(ValueError, match="tip body offset must be three numbers"):
        TipBody(offset=(1.0, 2.0))
    with pytest.raises(ValueError, match="damping eta must be finite and >= 0"):
        Damping(eta=-0.1)
    with pytest.raises(ValueError, match="needs the bus's motion as inputs"):
        HubMotion(kind="spinup", mount=Mount())
    with pytest.raises(ValueError, match="tip is given twice"):
        build_model("kane", beam=KANE.with_values(tip=TipBody(1.0)), tip=TipBody(2.0))


# -- the tip body ----------------------------------------------------------------------------


@pytest.mark.parametrize("key", APPENDAGE_KEYS)
def test_first_frequency_with_a_tip_mass_solves_the_frequency_equation(key: str) -> None:
    """1 + cos βL cosh βL + μβL (cos βL sinh βL − sin βL cosh βL) = 0 with μ = m/(ρA L); the
    assumed modes satisfy no tip condition, so they converge to it from above (``exact``'s
    bending basis holds the deflections under tip loads: 8.1e-12 measured with six)."""
    mu = TIP_MASS / (RHOA * L)

    def equation(beta_l: float) -> float:
        c, s, ch, sh = math.cos(beta_l), math.sin(beta_l), math.cosh(beta_l), math.sinh(beta_l)
        return (1 + c * ch + mu * beta_l * (c * sh - s * ch)) / ch

    beta_l = brentq(equation, 0.5, 1.875, xtol=1e-15)
    expected = beta_l**2 * math.sqrt(EI / (RHOA * L**4))
    assert expected == pytest.approx(first_frequency(TIP_MASS), rel=1e-12)
    model = build_model(key, hub=AT_REST, modes=Modes(inplane=6, axial=2), tip=TipBody(TIP_MASS))
    first = natural_frequencies(model, parameters=nominal(key))[0]
    assert 0 < first / expected - 1 < (1e-9 if key == "exact" else 1e-4)  # 4.3e-5: six modes


@pytest.mark.parametrize("key", ["kane", "nonlinear", "banerjee", "exact"])
def test_first_frequencies_with_offset_and_rotary_inertia_in_both_planes(key: str) -> None:
    """A body with its centre of mass 0.5 m beyond the tip and 5 kg·m² about it, in the
    plane of spin (J₃) and out of it (J₂): both first frequencies solve the tip-body
    frequency equation; a moment at the tip converges more slowly (3.4e-4 measured; exact
    1.4e-11, its basis holds the tip loads' deflections)."""
    offset, inertia = 0.5, 5.0
    body = TipBody(TIP_MASS, offset=(offset, 0.0, 0.0), inertia=(1.0, inertia, inertia))
    model = build_model(key, hub=AT_REST, modes=Modes(inplane=6, outofplane=6, axial=2), tip=body)
    frequencies = natural_frequencies(model, parameters=nominal(key))
    expected = first_frequency(TIP_MASS, offset, inertia)
    for plane in (0, 1):
        assert 0 < frequencies[plane] / expected - 1 < (1e-9 if key == "exact" else 5e-4)


@pytest.mark.parametrize("key", APPENDAGE_KEYS)
def test_static_deflection_with_a_tip_body_under_base_acceleration(key: str) -> None:
    """A transverse acceleration a of the origin loads the beam with −ρA a and the body with
    −m a at e₁ beyond the tip: v(L) = −a (ρA L⁴/8EI + m L³/3EI + m e₁ L²/2EI); the root
    pushes back with −(ρA L + m) a and the moment −(ρA L²/2 + m (L + e₁)) a."""
    offset, a = 0.4, 0.02
    body = TipBody(TIP_MASS, offset=(offset, 0.0, 0.0), inertia=(0.0, 0.0, 3.0))
    model = build_model(
        key, hub=HubMotion(kind="input3d"), modes=Modes(inplane=6, axial=2), tip=body
    )
    inputs = {"hub.accel[2]": a}
    state = equilibrium(model, parameters=nominal(key), inputs=inputs)
    out = outputs_at(model, state, inputs, nominal(key))
    flexibility = RHOA * L**4 / (8 * EI) + TIP_MASS * L**3 / (3 * EI)
    flexibility += TIP_MASS * offset * L**2 / (2 * EI)
    rel = 1e-6 if key == "exact" else 5e-4  # 2.2e-4 to 2.8e-4 measured, exact 2.5e-7
    assert out["tip.v"] == pytest.approx(-a * flexibility, rel=rel)
    assert out["root.force[2]"] == pytest.approx(-(RHOA * L + TIP_MASS) * a, rel=1e-12)
    moment = -(RHOA * L**2 / 2 + TIP_MASS * (L + offset)) * a
    assert out["root.moment[3]"] == pytest.approx(moment, rel=1e-6)


@pytest.mark.parametrize("key", ["kane", "vigneron", "banerjee", "nonlinear", "exact"])
def test_a_lateral_offset_turns_an_axial_load_into_a_tip_moment(key: str) -> None:
    """An acceleration a along the beam pulls the body, e₂ off the axis, with −m a: a tip
    moment m a e₂ that bends the beam by v(L) = m a e₂ L²/(2EI) (modes converge like N⁻²
    for a tip moment: 3.5e-3 with six; exact, whose basis holds it, 2.8e-5: the axial load
    on the beam's own mass, which the linear closed form leaves out)."""
    offset, a = 0.3, 1e-3
    body = TipBody(TIP_MASS, offset=(0.0, offset, 0.0))
    model = build_model(
        key, hub=HubMotion(kind="input3d"), modes=Modes(inplane=6, axial=4), tip=body
    )
    inputs = {"hub.accel[1]": a}
    out = outputs_at(model, equilibrium(model, inputs=inputs), inputs)
    assert out["tip.v"] == pytest.approx(TIP_MASS * a * offset * L**2 / (2 * EI), rel=5e-3)


@pytest.mark.parametrize("key", [k for k in APPENDAGE_KEYS if formulations.get(k).has_axial_field])
def test_steady_spin_stretch_with_an_end_mass(key: str) -> None:
    """EA u'' = −ρΩ²(x + u), u(0) = 0, EA u'(L) = mΩ²(L + e₁ + u(L)): u = A sin kx − x with
    A = (EA + mΩ²e₁)/(EA k cos kL − mΩ² sin kL), k² = ρΩ²/EA. The tip tension needs a tip
    strain, so a tip body takes the complete axial basis (rod modes: −3.1 %), ``exact`` the
    slopes of its shapes as strain functions."""
    offset = 0.5
    model = build_model(
        key,
        hub=HubMotion(kind="constant"),
        modes=Modes(inplane=2, axial=4),
        tip=TipBody(TIP_MASS, offset=(offset, 0.0, 0.0)),
    )
    assert model.summary.axial_basis == ("strain" if key == "exact" else "complete")
    for omega in (4.0, 10.0):
        parameters = {"hub.Omega": omega}
        out = outputs_at(model, equilibrium(model, parameters=parameters), None, parameters)
        k = math.sqrt(RHOA * omega**2 / EA)
        pull = TIP_MASS * omega**2
        amplitude = (EA + pull * offset) / (EA * k * math.cos(k * L) - pull * math.sin(k * L))
        assert out["tip.u"] == pytest.approx(amplitude * math.sin(k * L) - L, rel=1e-3)


@pytest.mark.parametrize("key", [k for k in APPENDAGE_KEYS if k != "conventional"])
def test_rotating_frequencies_with_a_tip_body(key: str) -> None:
    """Every stiffening formulation carries the tip body's tension into its stiffening (in
    the kinematics, the strain or the given axial load), and the spinning body's moments of
    inertia stiffen the out-of-plane tilt: the first chordwise and flapwise frequencies at
    steady spin match the rotating cantilever with that body (at most 8.5e-4 and 2.3e-4
    measured with five bending modes and four axial; exact 3.6e-4 and 1.1e-5)."""
    mu, lam, inertia = 0.5, 6.0, (1.0, 4.0, 3.0)
    model = build_model(
        key,
        hub=HubMotion(kind="constant"),
        modes=Modes(inplane=5, outofplane=5, axial=4),
        tip=TipBody(mu * RHOA * L, inertia=inertia),
    )
    omega = lam / SPIN_SCALE
    parameters = {"hub.Omega": omega, **nominal(key, omega)}
    frequencies = natural_frequencies(model, parameters=parameters) * SPIN_SCALE
    scaled = tuple(j / (RHOA * L**3) for j in inertia)
    for chordwise in (True, False):
        expected = rotating_first_frequency(lam, mu, scaled, chordwise)
        assert np.min(np.abs(frequencies[:3] / expected - 1)) < 2e-3


# -- damping ---------------------------------------------------------------------------------


@pytest.mark.parametrize("key", APPENDAGE_KEYS)
def test_every_bending_mode_decays_at_eta_omega_squared_over_two(key: str) -> None:
    """Kelvin–Voigt damping of the curvature is proportional to the bending stiffness, so
    each mode of the beam at rest, with a tip mass too, decays at ζω = ηω²/2 with ω = |λ|;
    the axial modes are not damped."""
    eta = 0.004
    model = build_model(
        key,
        hub=AT_REST,
        modes=Modes(inplane=4, axial=2),
        tip=TipBody(TIP_MASS),
        damping=Damping(eta),
    )
    p = model.parameter_values(nominal(key))
    jacobian = ca.Function(
        "A", [model.t, model.x, model.u, model.p], [ca.jacobian(model.xdot, model.x)]
    )
    eigenvalues = np.linalg.eigvals(np.array(jacobian(0.0, np.zeros(len(model.states)), [], p)))
    pairs = sorted(eigenvalues[eigenvalues.imag > 0], key=abs)
    for eigenvalue in pairs[:4]:  # the bending modes
        assert -eigenvalue.real == pytest.approx(eta * abs(eigenvalue) ** 2 / 2, rel=1e-9)
    for eigenvalue in pairs[4:]:  # axial
        assert abs(eigenvalue.real) < 1e-9 * abs(eigenvalue)
    assert abs(pairs[0]) == pytest.approx(first_frequency(TIP_MASS), rel=2e-4)


def test_damped_free_vibration_decays_at_zeta_omega() -> None:
    """The peaks of a released tip (tip mass, ζ = 0.5 % in the first mode) fall like
    exp(−ζω t) with ζω = ηω₁²/2 and ω₁ from the frequency equation."""
    omega_1 = first_frequency(TIP_MASS)
    damping = Damping.from_ratio(0.005, omega_1)
    model = build_model(
        "vigneron", hub=AT_REST, modes=Modes(inplane=4), tip=TipBody(TIP_MASS), damping=damping
    )
    run = simulate_model(model, stop_time=30.0, output_interval=0.01, start_values={"q.v[1]": 0.05})
    t, v = run["time"], run["tip.v"]
    peaks = np.where((v[1:-1] > v[:-2]) & (v[1:-1] > v[2:]))[0] + 1
    y0, y1, y2 = v[peaks - 1], v[peaks], v[peaks + 1]  # parabola through each peak
    heights = y1 - (y0 - y2) ** 2 / (8 * (y0 - 2 * y1 + y2))
    rate = -np.polyfit(t[peaks], np.log(heights), 1)[0]
    assert rate == pytest.approx(0.005 * omega_1, rel=5e-3)


@pytest.mark.parametrize(
    "key", ["kane", "nonlinear", pytest.param("exact", marks=pytest.mark.slow)]
)
def test_damping_never_adds_energy_and_spares_the_rigid_rotation(key: str) -> None:
    """A free hub spinning with a vibrating damped beam and a tip body: the angular momentum
    stays, the energy never grows, and it falls towards that of the rigid rotation with the
    same angular momentum, H²/2I, not below it."""
    body = TipBody(2.0, offset=(0.3, 0.1, 0.0), inertia=(0.0, 0.0, 0.5))
    model = build_model(
        key,
        hub=HubMotion(kind="free", J=40.0),
        modes=Modes(inplane=2, axial=1),
        tip=body,
        damping=Damping(0.05),
    )
    released = {"hub.omega": 1.5, "q.v[1]": 0.05}
    run = simulate_model(model, 6.0, 0.05, start_values=released, rtol=1e-11, atol=1e-12)
    momentum = run["H"]
    assert np.max(np.abs(momentum - momentum[0])) < 1e-8 * abs(momentum[0])
    energy = run["energy.kinetic"] + run["energy.strain"]
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    inertia = 40.0 + RHOA * L**3 / 3 + body.mass * ((L + 0.3) ** 2 + 0.1**2) + 0.5
    rigid = momentum[0] ** 2 / (2 * inertia)
    assert energy[-1] - rigid < 0.2 * (energy[0] - rigid)
    assert energy[-1] > (1 - 1e-4) * rigid


# -- the mount on a bus ----------------------------------------------------------------------


def rigid_loads(mount: Mount, body: TipBody, omega, alpha, accel) -> dict[str, np.ndarray]:
    """Force and moment (about the bus's reference point) a rigid rod with a rigid body at
    its end puts on the bus, and its angular momentum and kinetic energy relative to the
    reference point's translation, all in bus axes."""
    matrix = np.array(rotation(ca.DM(mount.angles)))
    nodes, weights = np.polynomial.legendre.leggauss(8)
    x, w = 0.5 * L * (nodes + 1), 0.5 * L * weights * RHOA
    points = [np.asarray(mount.position) + matrix @ np.array([xi, 0.0, 0.0]) for xi in x]
    masses = list(w)
    points.append(np.asarray(mount.position) + matrix @ (np.array([L, 0.0, 0.0]) + body.offset))
    masses.append(body.mass)
    own = matrix @ np.diag(body.inertia) @ matrix.T  # the body's inertia about its centre
    force, moment, momentum, energy = np.zeros(3), np.zeros(3), np.zeros(3), 0.0
    for point, mass in zip(points, masses, strict=True):
        velocity = np.cross(omega, point)
        acceleration = accel + np.cross(alpha, point) + np.cross(omega, velocity)
        force += mass * acceleration
        moment += mass * np.cross(point, acceleration)
        momentum += mass * np.cross(point, velocity)
        energy += 0.5 * mass * velocity @ velocity
    moment += own @ alpha + np.cross(omega, own @ omega)
    momentum += own @ omega
    energy += 0.5 * omega @ own @ omega
    return {"force": -force, "moment": -moment, "H": momentum, "energy": energy}


def mounted_model(key: str, mount: Mount, body: TipBody, stiff: float = 1.0):
    beam = KANE.with_values(EI=KANE.EI * stiff, EI_w=KANE.EI_w * stiff, EA=KANE.EA * stiff)
    modes = Modes(inplane=3, outofplane=3, axial=2)
    return build_model(
        key, beam=beam, hub=HubMotion(kind="input3d"), modes=modes, tip=body, mount=mount
    )


BUS_MOTION = {
    "omega": np.array([0.1, -0.2, 0.3]),
    "alpha": np.array([0.05, 0.02, -0.04]),
    "accel": np.array([0.1, 0.2, -0.3]),
}


def bus_inputs(motion: dict[str, np.ndarray]) -> dict[str, float]:
    return {
        f"hub.{name}[{i + 1}]": float(value[i]) for name, value in motion.items() for i in range(3)
    }


@pytest.mark.parametrize("key", ["kane", "nonlinear", "exact"])
def test_a_stiff_mounted_beam_puts_the_rigid_rod_loads_on_the_bus(key: str) -> None:
    """Mounted at r with all three angles non-zero, a beam 10⁴ times stiffer than Kane's
    under constant bus rates, acceleration and reference-point acceleration settles where
    its loads on the bus, its angular momentum and energy are the rigid rod's with the
    origin acceleration a + α × r + ω × (ω × r) of its root."""
    mount = Mount(position=(0.3, -0.2, 0.5), angles=(0.2, -0.4, 0.9))
    body = TipBody(2.0, offset=(0.2, 0.1, -0.1), inertia=(0.3, 0.5, 0.4))
    model = mounted_model(key, mount, body, stiff=1e4)
    inputs = bus_inputs(BUS_MOTION)
    out = outputs_at(model, equilibrium(model, inputs=inputs), inputs)
    rigid = rigid_loads(mount, body, **BUS_MOTION)
    scale = np.abs(rigid["force"]).max(), np.abs(rigid["moment"]).max()
    tolerance = 5e-6  # the deflection's share, 1/stiffness: 6.2e-7 measured
    for i in range(3):
        force, moment = out[f"root.force[{i + 1}]"], out[f"root.moment[{i + 1}]"]
        assert force == pytest.approx(rigid["force"][i], abs=tolerance * scale[0])
        assert moment == pytest.approx(rigid["moment"][i], abs=tolerance * scale[1])
    assert out["hub.torque"] == pytest.approx(-rigid["moment"][2], abs=tolerance * scale[1])
    assert out["H"] == pytest.approx(rigid["H"][2], rel=tolerance)
    assert out["energy.kinetic"] == pytest.approx(rigid["energy"], rel=tolerance)


@pytest.mark.parametrize("key", ["kane", "exact"])
def test_turning_the_mount_about_the_bus_z_axis_turns_the_loads(key: str) -> None:
    """The same beam state on a mount turned by 90° about the bus z axis (position, angles
    and the bus motion turned with it) puts the turned loads on the bus:
    (F₁, F₂, F₃) → (−F₂, F₁, F₃), likewise the moment; the beam's own outputs stay."""
    body = TipBody(2.0, offset=(0.2, 0.1, -0.1), inertia=(0.3, 0.5, 0.4))
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    first = Mount(position=(0.4, 0.1, -0.2), angles=(0.3, 0.2, -0.5))
    turned = Mount(
        position=tuple(quarter @ np.array(first.position)),
        angles=(first.angles[0], first.angles[1], first.angles[2] + math.pi / 2),
    )
    models = [mounted_model(key, m, body) for m in (first, turned)]
    motions = [BUS_MOTION, {name: quarter @ value for name, value in BUS_MOTION.items()}]
    rng = np.random.default_rng(5)
    state = rng.normal(scale=0.02, size=len(models[0].states))
    out = [
        outputs_at(m, state, bus_inputs(motion)) for m, motion in zip(models, motions, strict=True)
    ]
    for load in ("root.force", "root.moment"):
        before = np.array([out[0][f"{load}[{i}]"] for i in (1, 2, 3)])
        after = np.array([out[1][f"{load}[{i}]"] for i in (1, 2, 3)])
        assert np.allclose(after, [-before[1], before[0], before[2]], rtol=1e-12, atol=1e-12)
    for name in ("tip.u", "tip.v", "tip.w", "energy.kinetic", "energy.strain", "H"):
        assert out[1][name] == pytest.approx(out[0][name], rel=1e-12, abs=1e-14)


# -- scenes and units ------------------------------------------------------------------------

APPENDAGE_SCENE = """\
formulation = "kane"
outputs = ["tip.v", "tip.w", "root.force[1]", "root.moment[2]", "H"]
fixed = ["hub.R", "hub.J"]

[beam]
preset = "kane1987"

[tip]
mass = 6.0
offset = [0.2, 0.05, 0.0]
inertia = [0.5, 2.0, 2.0]

[damping]
ratio = 0.01
frequency = 2.2

[hub]
kind = "input3d"

[mount]
position = [1.0, 0.5, 0.0]
angles = [0.0, 0.0, 1.5707963267948966]

[modes]
inplane = 2
outofplane = 2
axial = 1

[solver]
method = "radau"
rtol = 1e-10
atol = 1e-10

[simulation]
stop_time = 3.0
output_interval = 0.05
parameters = { "tip.mass" = 8.0 }
inputs = { "hub.omega[3]" = 0.2, "hub.alpha[2]" = 0.01, "hub.accel[1]" = 0.05 }
"""


@pytest.mark.parametrize("key", ["kane", pytest.param("exact", marks=pytest.mark.slow)])
def test_a_scene_with_tip_damping_and_mount_gives_a_unit_that_matches_the_model(
    tmp_path, fmu_cache_dir, key: str
) -> None:
    import os

    from fmpy.validation import validate_fmu

    from fmubeam.studies.scenes import build_scene_units, load_scene, simulate_scene

    path = tmp_path / "array.toml"
    path.write_text(APPENDAGE_SCENE.replace('"kane"', f'"{key}"', 1))
    scene = load_scene(path)
    assert scene.beam.tip == TipBody(6.0, (0.2, 0.05, 0.0), (0.5, 2.0, 2.0))
    assert scene.beam.damping == Damping(eta=2 * 0.01 / 2.2)
    assert scene.hub.mount == Mount((1.0, 0.5, 0.0), (0.0, 0.0, math.pi / 2))
    model = scene.model(key)
    starts = {v.name: v.start for v in model.parameters}
    assert starts["tip.offset[2]"] == 0.05 and starts["mount.angle[3]"] == math.pi / 2
    assert starts["damping.eta"] == pytest.approx(2 * 0.01 / 2.2)
    units = build_scene_units(scene, cache_dir=os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir)
    assert validate_fmu(str(units[key].path)) == []
    simulate_scene(scene, units)
    unit = units[key].result
    oracle = simulate_model(
        model,
        stop_time=3.0,
        output_interval=0.05,
        parameters=scene.parameters,
        inputs=scene.input_functions(model),
    )
    assert np.max(np.abs(oracle["tip.w"])) > 1e-4  # the bus's rotation bends the array
    for name in ("tip.v", "tip.w", "root.force[1]", "root.moment[2]", "H"):
        scale = np.max(np.abs(oracle[name]))
        assert np.max(np.abs(unit[name] - oracle[name])) < 1e-6 * scale, name


BAD_APPENDAGE_SCENES = [
    ("mount without input3d", ('kind = "input3d"', 'kind = "spinup"'), ["mount", "input3d"]),
    ("unknown tip key", ("mass = 6.0", "masss = 6.0"), ["tip.masss", "unknown key"]),
    ("offset of two", ("offset = [0.2, 0.05, 0.0]", "offset = [0.2, 0.05]"), ["tip.offset"]),
    ("negative inertia", ("[0.5, 2.0, 2.0]", "[0.5, -2.0, 2.0]"), ["tip.inertia", ">= 0"]),
    ("two dampings", ("ratio = 0.01", "eta = 0.01\nratio = 0.01"), ["damping", "not both"]),
    ("ratio alone", ("frequency = 2.2", ""), ["damping", "frequency"]),
    ("unknown mount key", ("angles = [", "angle = ["), ["mount.angle", "unknown key"]),
]


@pytest.mark.parametrize(
    ("case", "edit", "words"), BAD_APPENDAGE_SCENES, ids=[c[0] for c in BAD_APPENDAGE_SCENES]
)
def test_bad_appendage_tables_name_the_key(tmp_path, case, edit, words) -> None:
    from fmubeam.studies.scenes import SceneError, load_scene

    path = tmp_path / "bad.toml"
    path.write_text(APPENDAGE_SCENE.replace(*edit))
    with pytest.raises(SceneError) as error:
        load_scene(path)
    message = str(error.value)
    for word in (str(path), *words):
        assert word in message, (case, message)


@pytest.mark.parametrize("key", ["kane", "laskin", "banerjee", "exact"])
def test_every_appendage_parameter_acts(key: str) -> None:
    """No parameter of a body, damping or mount is offered that the equations ignore: each
    is a symbol of the state derivatives or of the outputs, in 3D and in the plane."""
    body = TipBody(2.0, offset=(0.2, 0.1, -0.1), inertia=(0.3, 0.5, 0.4))
    for hub, mount in ((HubMotion(kind="input3d"), Mount((0.3, 0.0, 0.1))), (AT_REST, None)):
        model = build_model(
            key,
            hub=hub,
            modes=Modes(inplane=2, axial=1),
            tip=body,
            damping=Damping(0.01),
            mount=mount,
        )
        jacobian = ca.jacobian(ca.vertcat(model.xdot, model.y), model.p)
        acting = set(jacobian.sparsity().get_col())
        for i, variable in enumerate(model.parameters):
            if variable.name.split(".")[0] in ("tip", "damping", "mount"):
                assert i in acting, variable.name
        planar = {"tip.offset[3]", "tip.inertia[1]", "tip.inertia[2]"}
        assert planar.isdisjoint(model.parameter_names) == (mount is None)


def test_the_reference_refuses_an_appendage_it_does_not_model() -> None:
    from fmubeam.studies.reference.solver import simulate_reference

    with pytest.raises(ValueError, match="reference models the bare beam"):
        simulate_reference(KANE.with_values(tip=TipBody(1.0)), HubMotion(), t_end=0.1)


@pytest.mark.parametrize("key", ["kane", "exact"])
def test_fixed_appendage_parameters_fold_into_the_same_equations(key: str) -> None:
    """Fixing the mount's and body's parameters folds their values into the code (they are
    no longer parameters) and changes no output."""
    body = TipBody(2.0, offset=(0.2, 0.1, -0.1), inertia=(0.3, 0.5, 0.4))
    mount = Mount(position=(0.4, 0.1, -0.2), angles=(0.3, 0.2, -0.5))
    free = mounted_model(key, mount, body)
    names = ["mount.angle[3]", "mount.position[1]", "tip.mass", "tip.inertia[2]"]
    starts = {v.name: v.start for v in free.parameters}
    folded = build_model(
        key,
        hub=HubMotion(kind="input3d"),
        modes=Modes(inplane=3, outofplane=3, axial=2),
        tip=body,
        mount=mount,
        fixed={name: starts[name] for name in names},
    )
    assert set(names).isdisjoint(folded.parameter_names)
    state = np.random.default_rng(2).normal(scale=0.02, size=len(free.states))
    inputs = bus_inputs(BUS_MOTION)
    for name, value in outputs_at(folded, state, inputs).items():
        assert value == pytest.approx(outputs_at(free, state, inputs)[name], rel=1e-12, abs=1e-13)


def test_df1_mass_points_refuse_an_appendage_with_a_clear_message() -> None:
    """The DF-1 kinematics at mass points have no tip angles: asked for explicitly, their
    strain basis refuses a tip body, damping or a mount and names what is allowed."""
    for appendage in ({"tip": TipBody(1.0)}, {"damping": Damping(0.01)}):
        with pytest.raises(ValueError, match="cannot carry a tip body, damping or a mount") as e:
            build_model("nonlinear", modes=Modes(axial_basis="strain"), **appendage)
        assert "formulation exact" in str(e.value) and '"complete"' in str(e.value)


@pytest.mark.slow
def test_exact_carries_a_panel_across_the_axis_through_the_torsionally_rigid_beam() -> None:
    """Kane's spin-up with a 5 kg panel 0.5 m above the axis: the tangential acceleration of
    its centre puts a moment about the tip tangent that the bent, torsionally rigid beam
    carries into out-of-plane bending, and the twist-free frame of the tangent turns by
    χ = −∫ψ' sin θ dX from the section. Against the 3D reference rod with GJ = 1000 EI (8
    elements, 0–8 s): tip.w and tip.u within 2e-5 m, the sum of the rod's mesh error (about 3e-6 m),
    the effect of its residual twist (about 5e-6 m) and exact's own; with the body in the
    tangent's twist-free frame the error was 2.2e-3 m."""
    kane = preset("kane1987")
    panel = TipBody(mass=5.0, offset=(0.0, 0.0, 0.5), inertia=(1.0, 0.5, 0.5))
    beam = kane.with_values(tip=panel)
    hub = HubMotion(Omega_s=4.0)
    rod = Rod(beam, GJ=1000 * kane.EI, rhoIp=2 * kane.rhoA * kane.EI / kane.EA)
    truth = simulate_rod(rod, hub_rates(hub), t_end=8.0, n_elements=8, output_interval=0.05)
    model = build_model("exact", beam, hub, Modes(inplane=6, outofplane=6, axial=3))
    result = simulate_model(model, stop_time=8.0, output_interval=0.05, rtol=1e-10, atol=1e-10)
    assert np.max(np.abs(truth.tip_w)) > 0.1
    assert np.max(np.abs(result["tip.w"] - truth.tip_w)) < 2e-5
    # tip.u, the foreshortening of both bendings and the stretch, out of plane as well
    assert np.max(np.abs(truth.tip_u)) > 0.05
    assert np.max(np.abs(result["tip.u"] - truth.tip_u)) < 2e-5
