"""Companion units of a spacecraft attitude study: bus, controller, reaction wheel, sensor.

Each function returns a :class:`fmubeam.model.contract.Model`, so ``build_fmu`` turns it
into an FMI 2.0 or FMI 3.0 unit exactly as it does a beam (the built-in studies build FMI
2.0 units). The names connect to the beam units of
:func:`fmubeam.model.assembly.build_model` with ``HubMotion(kind="input")``: the bus outputs
``bus.omega`` and ``bus.alpha`` (to the beam's ``hub.omega`` and ``hub.alpha``) and takes
``appendage[i].moment`` (from the beam's ``root.moment[3]``).

Limits use smooth saturations (``L·tanh(x/L)`` and a smooth clip between two bounds) so
that the implicit and adaptive solvers inside the units see smooth right-hand sides.

- :func:`bus_model`: rigid bus about one axis, J ω̇ = τ_external + τ_wheel + Σ M_i.
- :func:`bus3d_model`: rigid bus in three axes, quaternion attitude and Euler's equations.
- :func:`controller_model`: PD or PID attitude (or rate) controller with rate and torque
  limits.
- :func:`wheel_model`: reaction wheel with torque and speed limits, viscous and smoothed
  Coulomb friction.
- :func:`rate_sensor_model`: rate gyro with bias and seeded, repeatable noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from fmubeam.model.contract import Model, Variable


def smooth_saturation(value: ca.MX, limit: ca.MX) -> ca.MX:
    """``limit·tanh(value/limit)``: slope 1 at zero, bounded by ±limit, smooth everywhere."""
    return limit * ca.tanh(value / limit)


def smooth_clip(value: ca.MX, lower: ca.MX, upper: ca.MX) -> ca.MX:
    """Smoothly clip ``value`` into [lower, upper] (a tanh centred between the bounds)."""
    middle = 0.5 * (upper + lower)
    half_width = 0.5 * (upper - lower)
    return middle + half_width * ca.tanh((value - middle) / half_width)


def companion_model(
    name: str,
    description: str,
    states: Sequence[tuple[Variable, ca.MX]],
    inputs: Sequence[Variable],
    parameters: Sequence[Variable],
    outputs: Sequence[tuple[Variable, ca.MX]],
    t: ca.MX,
    x: ca.MX,
    u: ca.MX,
    p: ca.MX,
    stop_time: float = 10.0,
    output_interval: float = 0.01,
) -> Model:
    """Assemble a Model from (variable, expression) pairs; keeps the builders short."""
    return Model(
        name=name,
        description=description,
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=ca.vertcat(*[expression for _, expression in states]),
        y=ca.vertcat(*[expression for _, expression in outputs]) if outputs else ca.MX(0, 1),
        states=tuple(variable for variable, _ in states),
        inputs=tuple(inputs),
        parameters=tuple(parameters),
        outputs=tuple(variable for variable, _ in outputs),
        stop_time=stop_time,
        output_interval=output_interval,
    )


def tunable_parameter(
    name: str,
    value: float,
    unit: str,
    description: str,
    smallest_nominal: float = 1.0,
    minimum: float | None = 0.0,
) -> Variable:
    """A tunable parameter whose nominal is its magnitude (at least ``smallest_nominal``)."""
    return Variable(
        name,
        value,
        unit,
        description,
        nominal=max(abs(value), smallest_nominal),
        min=minimum,
        variability="tunable",
    )


def bus_model(inertia: float = 400.0, appendages: int = 2, name: str = "bus") -> Model:
    """Rigid bus spinning about one axis: states θ, ω; output α = ω̇ (direct feedthrough).

    J ω̇ = τ_external + τ_wheel + Σᵢ appendage[i].moment. ``bus.alpha`` depends on every
    torque input at the same instant, and the unit's ModelStructure says so; a beam unit
    needs it as its ``hub.alpha`` input. ``bus.H`` is the bus's own angular momentum J ω.
    """
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 2)
    u = ca.MX.sym("u", 2 + appendages)
    p = ca.MX.sym("p", 1)
    inertia_symbol = p[0]
    omega = x[1]
    torque = u[0] + u[1] + sum((u[2 + i] for i in range(appendages)), ca.MX(0))
    alpha = torque / inertia_symbol
    inputs = [
        Variable("torque.external", 0.0, "N.m", "external torque about the spin axis"),
        Variable("torque.wheel", 0.0, "N.m", "reaction torque of the wheel on the bus"),
    ]
    inputs += [
        Variable(f"appendage[{i + 1}].moment", 0.0, "N.m", "moment of appendage on the bus")
        for i in range(appendages)
    ]
    return companion_model(
        name,
        f"rigid spacecraft bus about one axis with {appendages} appendage moment inputs",
        states=[
            (Variable("bus.theta", 0.0, "rad", "attitude angle"), omega),
            (Variable("bus.omega", 0.0, "rad/s", "angular rate"), alpha),
        ],
        inputs=inputs,
        parameters=[
            Variable(
                "bus.J",
                inertia,
                "kg.m2",
                "bus inertia about the spin axis",
                nominal=max(inertia, 1.0),
                min=0.0,
                variability="tunable",
            ),
        ],
        outputs=[
            (Variable("bus.alpha", unit="rad/s2", description="angular acceleration"), alpha),
            (
                Variable("bus.H", unit="kg.m2/s", description="bus angular momentum J·ω"),
                inertia_symbol * omega,
            ),
        ],
        t=t,
        x=x,
        u=u,
        p=p,
    )


def quaternion_rate(q: ca.MX, omega: ca.MX) -> ca.MX:
    """q̇ = ½ q ⊗ (0, ω) for q = (q0, q1, q2, q3), scalar first, ω in body axes."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    w1, w2, w3 = omega[0], omega[1], omega[2]
    return 0.5 * ca.vertcat(
        -q1 * w1 - q2 * w2 - q3 * w3,
        q0 * w1 + q2 * w3 - q3 * w2,
        q0 * w2 + q3 * w1 - q1 * w3,
        q0 * w3 + q1 * w2 - q2 * w1,
    )


def rotation_matrix(q: ca.MX) -> ca.MX:
    """Body-to-inertial rotation matrix of the unit quaternion q (scalar first)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (q2**2 + q3**2), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
        ca.horzcat(2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1**2 + q3**2), 2 * (q2 * q3 - q0 * q1)),
        ca.horzcat(2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1**2 + q2**2)),
    )


def bus3d_model(
    inertia: tuple[float, float, float] = (400.0, 300.0, 500.0),
    appendages: int = 0,
    name: str = "bus3d",
) -> Model:
    """Rigid bus in three axes: quaternion attitude, Euler's equations J ω̇ = τ − ω × Jω.

    Principal axes (diagonal J). Inputs: ``torque[1..3]`` and, per appendage,
    ``appendage[i].moment[1..3]`` (body axes). Outputs: ``bus.alpha[1..3]``, the inertial
    angular momentum ``bus.H[1..3]`` and the kinetic energy ``bus.energy``. The quaternion
    derivative carries a small term k(1 − |q|²)q that keeps |q| = 1 without changing an
    exact solution.
    """
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 7)
    u = ca.MX.sym("u", 3 + 3 * appendages)
    p = ca.MX.sym("p", 3)
    q = x[0:4]
    omega = x[4:7]
    inertia_matrix = ca.diag(p)
    torque = u[0:3]
    for i in range(appendages):
        torque = torque + u[3 + 3 * i : 6 + 3 * i]
    momentum_body = inertia_matrix @ omega
    alpha = (torque - ca.cross(omega, momentum_body)) / p
    norm_correction = 1.0 * (1 - ca.dot(q, q)) * q
    q_dot = quaternion_rate(q, omega) + norm_correction
    momentum_inertial = rotation_matrix(q) @ momentum_body
    quaternion_names = ("bus.q[1]", "bus.q[2]", "bus.q[3]", "bus.q[4]")
    states = [
        (Variable(n, 1.0 if i == 0 else 0.0, "1", "attitude quaternion, scalar first"), q_dot[i])
        for i, n in enumerate(quaternion_names)
    ]
    states += [
        (Variable(f"bus.omega[{i + 1}]", 0.0, "rad/s", "body angular rate"), alpha[i])
        for i in range(3)
    ]
    inputs = [
        Variable(f"torque[{i + 1}]", 0.0, "N.m", "external torque, body axes") for i in range(3)
    ]
    inputs += [
        Variable(f"appendage[{a + 1}].moment[{i + 1}]", 0.0, "N.m", "appendage moment, body axes")
        for a in range(appendages)
        for i in range(3)
    ]
    parameters = [
        Variable(
            f"bus.J[{i + 1}]",
            value,
            "kg.m2",
            "principal inertia",
            nominal=max(value, 1.0),
            min=0.0,
            variability="tunable",
        )
        for i, value in enumerate(inertia)
    ]
    outputs = [
        (
            Variable(f"bus.alpha[{i + 1}]", unit="rad/s2", description="angular acceleration"),
            alpha[i],
        )
        for i in range(3)
    ]
    outputs += [
        (
            Variable(f"bus.H[{i + 1}]", unit="kg.m2/s", description="angular momentum, inertial"),
            momentum_inertial[i],
        )
        for i in range(3)
    ]
    outputs.append(
        (
            Variable("bus.energy", unit="J", description="rotational kinetic energy"),
            0.5 * ca.dot(omega, momentum_body),
        )
    )
    return companion_model(
        name,
        "rigid spacecraft bus in three axes (quaternion, Euler's equations)",
        states,
        inputs,
        parameters,
        outputs,
        t,
        x,
        u,
        p,
    )


def controller_model(
    mode: str = "attitude",
    kp: float = 100.0,
    kd: float = 400.0,
    ki: float = 0.0,
    rate_limit: float = 1.0,
    torque_limit: float = 10.0,
    name: str | None = None,
) -> Model:
    """PD or PID controller with smooth rate and torque limits.

    ``mode="attitude"``: error e = θ_ref − θ; commanded rate ω_c = ω_max·tanh((kp/kd)e/ω_max);
    torque τ = τ_max·tanh((kd(ω_c − ω) + ki∫e)/τ_max). For small signals τ ≈ kp e − kd ω
    + ki∫e: with a rigid bus J, a PD loop is the second-order system ωn = √(kp/J),
    ζ = kd/(2√(kp J)).
    ``mode="rate"``: e = ω_ref − ω, τ = τ_max·tanh((kd e + ki∫e)/τ_max) (kp unused).
    The error integral is always a state, so ``ki = 0`` is the PD controller and the same
    unit becomes a PID controller by setting ``control.ki``.
    """
    if mode not in ("attitude", "rate"):
        raise ValueError(f"controller mode must be 'attitude' or 'rate', not {mode!r}")
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 1)
    u = ca.MX.sym("u", 3)
    p = ca.MX.sym("p", 5)
    reference, theta, omega = u[0], u[1], u[2]
    gain_p, gain_d, gain_i, rate_max, torque_max = (p[i] for i in range(5))
    if mode == "attitude":
        error = reference - theta
        rate_command = smooth_saturation(gain_p / gain_d * error, rate_max)
        raw = gain_d * (rate_command - omega)
    else:
        error = reference - omega
        raw = gain_d * smooth_saturation(error, rate_max)
    raw = raw + gain_i * x[0]
    integral_unit = "rad.s" if mode == "attitude" else "rad"
    states = [(Variable("control.integral", 0.0, integral_unit, "integral of the error"), error)]
    torque = smooth_saturation(raw, torque_max)
    reference_unit = "rad" if mode == "attitude" else "rad/s"

    def tunable(key: str, value: float, unit: str, description: str) -> Variable:
        return Variable(
            key,
            value,
            unit,
            description,
            nominal=max(abs(value), 1.0),
            min=0.0,
            variability="tunable",
        )

    return companion_model(
        name or f"controller_{mode}",
        f"PID {mode} controller (PD with ki = 0) with smooth rate and torque limits",
        states,
        inputs=[
            Variable("reference", 0.0, reference_unit, f"reference {mode}"),
            Variable("measured.theta", 0.0, "rad", "measured attitude"),
            Variable("measured.omega", 0.0, "rad/s", "measured rate"),
        ],
        parameters=[
            tunable("control.kp", kp, "N.m/rad", "proportional gain (attitude mode)"),
            tunable("control.kd", kd, "N.m.s/rad", "rate gain"),
            tunable("control.ki", ki, "N.m/(rad.s)", "integral gain"),
            tunable("control.rate_limit", rate_limit, "rad/s", "largest commanded rate"),
            tunable("control.torque_limit", torque_limit, "N.m", "largest commanded torque"),
        ],
        outputs=[(Variable("torque.command", unit="N.m", description="torque command"), torque)],
        t=t,
        x=x,
        u=u,
        p=p,
    )


def wheel_model(
    inertia: float = 0.5,
    torque_limit: float = 10.0,
    speed_limit: float = 600.0,
    viscous: float = 1e-3,
    coulomb: float = 0.0,
    coulomb_speed: float = 0.1,
    name: str = "wheel",
) -> Model:
    """Reaction wheel on the bus axis; state: absolute wheel rate Ω_w (inertial).

    The command is the torque wanted on the bus, so the motor drives the wheel with the
    opposite torque: τ_m = smooth clip of −command into [−τ_max·g₋, τ_max·g₊], where
    g± = ½(1 + tanh((s_max − 3b ∓ s)/b)), b = 1 % of s_max, fades the torque that would
    drive the wheel speed s = Ω_w − ω_bus past ±s_max (g = 0.25 % at the limit). Friction
    f = c·s + τ_c·tanh(s/s_c). J_w Ω̇_w = τ_m − f and the bus feels −(τ_m − f), so
    J_bus ω + J_w Ω_w is conserved exactly.
    """
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 1)
    u = ca.MX.sym("u", 2)
    p = ca.MX.sym("p", 6)
    command, bus_omega = u[0], u[1]
    wheel_J, torque_max, speed_max, c_viscous, tau_coulomb, speed_coulomb = (p[i] for i in range(6))
    speed = x[0] - bus_omega
    band = 0.01 * speed_max
    fade_start = speed_max - 3 * band
    upper = torque_max * 0.5 * (1 + ca.tanh((fade_start - speed) / band))
    lower = -torque_max * 0.5 * (1 + ca.tanh((fade_start + speed) / band))
    motor = smooth_clip(-command, lower, upper)
    friction = c_viscous * speed + tau_coulomb * ca.tanh(speed / speed_coulomb)
    net = motor - friction

    def tunable(key: str, value: float, unit: str, description: str) -> Variable:
        return Variable(
            key,
            value,
            unit,
            description,
            nominal=max(abs(value), 1e-3),
            min=0.0,
            variability="tunable",
        )

    return companion_model(
        name,
        "reaction wheel with smooth torque and speed limits and friction",
        states=[
            (
                Variable(
                    "wheel.Omega",
                    0.0,
                    "rad/s",
                    "wheel rate, inertial",
                    nominal=max(speed_limit, 1.0),
                ),
                net / wheel_J,
            )
        ],
        inputs=[
            Variable("torque.command", 0.0, "N.m", "commanded torque on the bus"),
            Variable("bus.omega", 0.0, "rad/s", "bus rate (the wheel spins relative to it)"),
        ],
        parameters=[
            tunable("wheel.J", inertia, "kg.m2", "wheel inertia about its axis"),
            tunable("wheel.torque_limit", torque_limit, "N.m", "largest motor torque"),
            tunable("wheel.speed_limit", speed_limit, "rad/s", "largest speed relative to bus"),
            tunable("wheel.viscous", viscous, "N.m.s/rad", "viscous friction coefficient"),
            tunable("wheel.coulomb", coulomb, "N.m", "Coulomb friction torque"),
            tunable("wheel.coulomb_speed", coulomb_speed, "rad/s", "Coulomb smoothing speed"),
        ],
        outputs=[
            (Variable("torque.bus", unit="N.m", description="reaction torque on the bus"), -net),
            (Variable("wheel.torque", unit="N.m", description="motor torque on the wheel"), motor),
            (Variable("wheel.speed", unit="rad/s", description="speed relative to the bus"), speed),
            (
                Variable("wheel.H", unit="kg.m2/s", description="wheel angular momentum"),
                wheel_J * x[0],
            ),
        ],
        t=t,
        x=x,
        u=u,
        p=p,
    )


def hash_noise(k: ca.MX, seed: ca.MX) -> ca.MX:
    """A repeatable pseudo-random number in (−1, 1) for integer ``k`` and ``seed``."""
    s = ca.sin(12.9898 * k + 78.233 * seed) * 43758.5453
    return 2 * (s - ca.floor(s)) - 1


def rate_sensor_model(
    bias: float = 1e-4,
    noise: float = 1e-5,
    sample_time: float = 0.01,
    seed: float = 1.0,
    bandwidth: float = 100.0,
    name: str = "rate_sensor",
) -> Model:
    """Rate gyro: measured = ω_f + bias + noise, the noise held over each sample period.

    ω_f is the true rate through a first-order filter of ``bandwidth`` (rad/s), the
    sensor's own dynamics: ω̇_f = b(ω − ω_f).

    The noise is a uniform pseudo-random sequence in ±``noise``·√3 (standard deviation
    ``noise``), a function of the sample index and ``sensor.seed`` only: the same seed
    gives the same measurement in every run and every tool.
    """
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 1)
    u = ca.MX.sym("u", 1)
    p = ca.MX.sym("p", 5)
    bias_symbol, noise_symbol, sample_symbol, seed_symbol, bandwidth_symbol = (
        p[i] for i in range(5)
    )
    sample_index = ca.floor(t / sample_symbol + 1e-9)
    measured = x[0] + bias_symbol + noise_symbol * 3**0.5 * hash_noise(sample_index, seed_symbol)

    def tunable(key: str, value: float, unit: str, description: str) -> Variable:
        return Variable(
            key, value, unit, description, nominal=max(abs(value), 1e-6), variability="tunable"
        )

    return companion_model(
        name,
        "rate sensor with bias and seeded noise",
        states=[
            (
                Variable("sensor.filtered", 0.0, "rad/s", "filtered true rate"),
                bandwidth_symbol * (u[0] - x[0]),
            )
        ],
        inputs=[Variable("omega", 0.0, "rad/s", "true rate")],
        parameters=[
            tunable("sensor.bias", bias, "rad/s", "constant bias"),
            tunable("sensor.noise", noise, "rad/s", "noise standard deviation"),
            tunable("sensor.sample_time", sample_time, "s", "noise sample period"),
            tunable("sensor.seed", seed, "1", "noise seed"),
            tunable("sensor.bandwidth", bandwidth, "rad/s", "bandwidth of the sensor filter"),
        ],
        outputs=[(Variable("measured", unit="rad/s", description="measured rate"), measured)],
        t=t,
        x=x,
        u=u,
        p=p,
    )
