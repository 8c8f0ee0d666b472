"""The spin-up as an NLP: collocation or multiple shooting, solved by IPOPT through
:class:`casadi.Opti`, warm-started from Kane's profile.
"""

from __future__ import annotations

import math
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from fmubeam.model.contract import Model
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.optimal.problem import (
    OptimalControlError,
    SpinupProblem,
    SpinupResult,
    Transcription,
    communication_step,
    held_samples,
    kane_torque,
    piecewise_linear,
    residual_measure,
)


@dataclass
class _Scaling:
    state_nominal: np.ndarray
    row_scale: np.ndarray  # velocity rows: M0_ii · nominal rate
    n_positions: int
    torque: float  # the torque represented by u = 1


def _scaling(model: Model, Omega_s: float, T: float, torque_max: float) -> _Scaling:
    """Nominals: the model's for the beam, Ω_s·T and Ω_s for the hub angle and rate."""
    n = len(model.states) // 2
    nominal = np.array([v.nominal for v in model.states], dtype=float)
    nominal[0] = max(Omega_s * T, 1.0)
    nominal[n] = Omega_s
    mass, _ = model.mechanics(np.zeros(n), np.zeros(n), model.parameter_values(), torque=0.0)
    diagonal = np.abs(np.diag(np.array(mass)))
    return _Scaling(nominal, diagonal * nominal[n:], n, torque_max)


def _collocation_interval(
    model: Model, scaling: _Scaling, transcription: Transcription
) -> ca.Function:
    """(z0, zc, u0, u1, T, h) -> (defects, z_end): one interval, scaled states, implicit form.

    The torque is linear from u0 to u1 over the interval; the velocity rows are
    M(Q)·Q̈ − rhs = 0, each divided by its diagonal mass times its nominal rate.
    """
    degree, n = transcription.degree, scaling.n_positions
    tau = np.append(0.0, ca.collocation_points(degree, transcription.scheme))
    derivative = np.zeros((degree + 1, degree + 1))
    continuity = np.zeros(degree + 1)
    for j in range(degree + 1):
        basis = np.poly1d([1.0])
        for r in range(degree + 1):
            if r != j:
                basis *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        continuity[j] = basis(1.0)
        slope = np.polyder(basis)
        for r in range(degree + 1):
            derivative[j, r] = slope(tau[r])

    mechanics = model.mechanics
    p = model.parameter_values()
    nominal = scaling.state_nominal
    z0 = ca.SX.sym("z0", 2 * n)
    zc = ca.SX.sym("zc", 2 * n, degree)
    u0, u1 = ca.SX.sym("u0"), ca.SX.sym("u1")  # torque / torque_max at the interval's ends
    duration = ca.SX.sym("T")
    h = ca.SX.sym("h")  # interval length as a fraction of T
    points = ca.horzcat(z0, zc)
    step = h * duration
    defects = []
    for j in range(1, degree + 1):
        slope = ca.mtimes(points, derivative[:, j])  # dz/dσ, σ ∈ [0, 1] across the interval
        x = points[:, j] * nominal
        Q, Qd = x[:n], x[n:]
        torque = ((1 - tau[j]) * u0 + tau[j] * u1) * scaling.torque
        M, rhs = mechanics(Q, Qd, p, torque=torque)
        defects.append(slope[:n] - step * Qd / nominal[:n])
        defects.append((ca.mtimes(M, slope[n:] * nominal[n:]) - step * rhs) / scaling.row_scale)
    z_end = ca.mtimes(points, continuity)
    return ca.Function(
        "collocation_interval",
        [z0, ca.vec(zc), u0, u1, duration, h],
        [ca.vertcat(*defects), z_end],
    )


def _shooting_interval(model: Model, scaling: _Scaling, substeps: int) -> ca.Function:
    """(z0, u0, u1, T, h) -> z_end by ``substeps`` RK4 steps of q̈ = M⁻¹ rhs."""
    n = scaling.n_positions
    mechanics = model.mechanics
    p = model.parameter_values()
    nominal = scaling.state_nominal
    z = ca.SX.sym("z", 2 * n)
    u0, u1, duration, h = ca.SX.sym("u0"), ca.SX.sym("u1"), ca.SX.sym("T"), ca.SX.sym("h")
    sigma = ca.SX.sym("sigma")  # where the step starts, as a fraction of the interval

    def ode(state, fraction):
        x = state * nominal
        torque = ((1 - fraction) * u0 + fraction * u1) * scaling.torque
        M, rhs = mechanics(x[:n], x[n:], p, torque=torque)
        return duration * ca.vertcat(x[n:], ca.solve(M, rhs)) / nominal

    dt, ds = h / substeps, 1.0 / substeps
    k1 = ode(z, sigma)
    k2 = ode(z + dt / 2 * k1, sigma + ds / 2)
    k3 = ode(z + dt / 2 * k2, sigma + ds / 2)
    k4 = ode(z + dt * k3, sigma + ds)
    rk4 = ca.Function(
        "rk4", [z, sigma, u0, u1, duration, h], [z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)]
    )
    steps = rk4.mapaccum("rk4_steps", substeps, [0], [0])
    z0 = ca.MX.sym("z0", z.numel())
    v0, v1, Tm, hm = ca.MX.sym("u0"), ca.MX.sym("u1"), ca.MX.sym("T"), ca.MX.sym("h")
    fractions = ca.DM(np.arange(substeps) / substeps).T
    ones = ca.DM.ones(1, substeps)
    trajectory = steps(z0, fractions, v0 * ones, v1 * ones, Tm * ones, hm * ones)
    return ca.Function("shooting_interval", [z0, v0, v1, Tm, hm], [trajectory[:, -1]])


def _stable_substeps(model: Model, problem: SpinupProblem, interval: float) -> int:
    """RK4 steps per interval keeping ω_max·Δt ≤ 2 (RK4's stability limit is 2.8)."""
    n = len(model.states) // 2
    mechanics = model.mechanics
    p = model.parameter_values()
    q = ca.SX.sym("q", n - 1)
    fastest = 0.0
    for rate in (0.0, problem.Omega_s):
        M, rhs = mechanics(ca.vertcat(0, q), ca.vertcat(rate, ca.SX.zeros(n - 1)), p, torque=0.0)
        jacobian = ca.Function("j", [q], [M[1:, 1:], ca.jacobian(rhs[1:], q)])
        mass, stiffness = (np.array(v) for v in jacobian(np.zeros(n - 1)))
        eigenvalues = np.linalg.eigvals(np.linalg.solve(mass, -stiffness))
        fastest = max(fastest, float(np.sqrt(np.max(np.abs(eigenvalues)))))
    return max(1, math.ceil(interval * fastest / 2.0))


def simulate_torque(
    model: Model, torque, stop_time: float, step: float, rtol: float = 1e-9, atol: float = 1e-11
) -> np.ndarray:
    """IDAS run of the model driven by τ(t), held per step at its average over the step.

    (IDAS: CVODES stops at the first step change of the torque at tight tolerances.)
    """
    table = held_samples(torque, stop_time, step)

    def held(t):
        index = np.clip(np.round(np.asarray(t) / step).astype(int), 0, table.size - 1)
        return table["hub.torque"][index]

    return simulate_model(
        model, stop_time=stop_time, output_interval=step, inputs={"hub.torque": held},
        rtol=rtol, atol=atol, method="idas",
    )  # fmt: skip


def _warm_start(model: Model, problem: SpinupProblem, mesh: np.ndarray, refine: int = 8):
    """Kane's torque at the nodes and the simulated states of the flexible model under it."""
    torque = np.clip(kane_torque(mesh, problem, mesh[-1]), -problem.torque_max, problem.torque_max)
    torque[0] = torque[-1] = 0.0
    step = (mesh[1] - mesh[0]) / refine
    result = simulate_torque(model, piecewise_linear(mesh, torque), mesh[-1], step)
    states = np.array([result[name][::refine] for name in model.state_names])
    return torque, states


def _ipopt_status_error(status: str, problem: SpinupProblem) -> OptimalControlError:
    if status in ("Infeasible_Problem_Detected", "Restoration_Failed"):
        limits = f"|τ| ≤ {problem.torque_max:g} N·m"
        if problem.torque_rate_max is not None:
            limits += f" and |τ̇| ≤ {problem.torque_rate_max:g} N·m/s"
        within = "within" if problem.minimum_time else "in"
        target = f"{problem.Omega_s:g} rad/s {within} {problem.T:g} s"
        if problem.minimum_time:
            target += f" with a residual energy ≤ {problem.residual_bound:g} J"
        return OptimalControlError(
            f"infeasible: IPOPT found no torque with {limits} reaching {target} "
            f"(IPOPT status {status})"
        )
    return OptimalControlError(f"IPOPT did not converge: status {status}")


def solve_spinup(
    problem: SpinupProblem | None = None,
    transcription: Transcription | None = None,
    model: Model | None = None,
    progress: Callable[[str], None] | None = None,
) -> SpinupResult:
    """Solve the spin-up optimal-control problem; ``progress`` is called once per IPOPT
    iteration (a progress bar).

    Raises :class:`OptimalControlError` at once when the torque bound cannot reach Ω_s in
    T even for a rigid system, and after IPOPT when it reports infeasibility or fails.
    """
    problem = problem or SpinupProblem()
    transcription = transcription or Transcription()
    problem.check_feasible()
    model = model or problem.model()
    measure = residual_measure(model, problem.Omega_s, problem.residual)
    scaling = _scaling(model, problem.Omega_s, problem.T, problem.torque_max)
    n, N = scaling.n_positions, transcription.intervals
    nx = 2 * n
    fractions = np.linspace(0.0, 1.0, N + 1)
    h = 1.0 / N

    # warm start from Kane's profile over the longest allowed time
    torque_guess, states_guess = _warm_start(model, problem, problem.T * fractions)
    kane_run = simulate_torque(
        model, lambda t: kane_torque(t, problem), problem.T, communication_step(problem.T, N, 0.01)
    )
    kane_energy = measure.energy(np.array([kane_run[name][-1] for name in model.state_names]))
    energy_reference = max(kane_energy, 1e-12)

    opti = ca.Opti()
    Z = opti.variable(nx, N + 1)
    U = opti.variable(1, N + 1)
    if problem.minimum_time:
        T_low = problem.T_min if problem.T_min is not None else problem.least_time
        T_scaled = opti.variable()
        duration = T_scaled * problem.T
        opti.subject_to(opti.bounded(T_low / problem.T, T_scaled, 1.0))
        opti.set_initial(T_scaled, 1.0)
    else:
        duration = problem.T

    substeps = None
    if transcription.method == "collocation":
        interval = _collocation_interval(model, scaling, transcription)
        d = transcription.degree
        Zc = opti.variable(nx * d, N)
        defects, z_end = interval.map(N)(Z[:, :N], Zc, U[:N], U[1:], duration, h)
        opti.subject_to(ca.vec(defects) == 0)
        tau = np.asarray(ca.collocation_points(d, transcription.scheme))
        z_nodes = states_guess / scaling.state_nominal[:, None]
        guess = np.vstack([(1 - s) * z_nodes[:, :N] + s * z_nodes[:, 1:] for s in tau])
        opti.set_initial(Zc, guess)
    else:
        substeps = transcription.substeps or _stable_substeps(model, problem, problem.T * h)
        interval = _shooting_interval(model, scaling, substeps)
        z_end = interval.map(N)(Z[:, :N], U[:N], U[1:], duration, h)
    opti.subject_to(ca.vec(Z[:, 1:] - z_end) == 0)

    opti.subject_to(Z[:, 0] == 0)  # at rest
    opti.subject_to(Z[n, N] == 1.0)  # hub rate Ω_s at the end
    opti.subject_to(U[0] == 0)  # the torque rises from zero ...
    opti.subject_to(U[N] == 0)  # ... and is back to zero at T: nothing jumps
    opti.subject_to(opti.bounded(-1.0, U, 1.0))
    if problem.torque_rate_max is not None:
        largest_step = problem.torque_rate_max * h * duration / problem.torque_max
        opti.subject_to(opti.bounded(-largest_step, ca.diff(U, 1, 1), largest_step))

    residual = measure.energy(Z[:, N] * scaling.state_nominal)
    torque_reference = problem.rigid_inertia * problem.Omega_s / problem.T
    effort = (
        h
        / 3
        * ca.sum2(U[:N] ** 2 + U[:N] * U[1:] + U[1:] ** 2)
        * (problem.torque_max / torque_reference) ** 2
    )
    # ∫(τ̇ T / τ_ref)² dt / T: keeps the torque smooth on the scale of the mesh, where the
    # transcription is accurate, instead of letting it exploit the discretisation error
    roughness = ca.sumsqr(ca.diff(U, 1, 1)) / h * (problem.torque_max / torque_reference) ** 2
    regularisation = problem.effort_weight * effort + problem.smoothness_weight * roughness
    if problem.minimum_time:
        opti.minimize(T_scaled + 1e-4 * regularisation)
        opti.subject_to(residual / energy_reference <= problem.residual_bound / energy_reference)
    else:
        opti.minimize(residual / energy_reference + regularisation)

    opti.set_initial(Z, states_guess / scaling.state_nominal[:, None])
    opti.set_initial(U, torque_guess / problem.torque_max)
    opti.solver(
        "ipopt",
        {"print_time": False},
        {
            "print_level": transcription.print_level,
            "max_iter": transcription.max_iter,
            "tol": transcription.tol,
            "sb": "yes",
            "mu_strategy": "adaptive",
        },
    )
    if progress is not None:
        opti.callback(lambda iteration: progress(f"IPOPT iteration {iteration}"))
    start = wallclock.perf_counter()
    try:
        solution = opti.solve()
    except RuntimeError as error:
        status = opti.stats().get("return_status", str(error))
        raise _ipopt_status_error(status, problem) from None
    seconds = wallclock.perf_counter() - start
    stats = opti.stats()

    T_opt = float(solution.value(duration))
    states = np.array(solution.value(Z)).reshape(nx, N + 1) * scaling.state_nominal[:, None]
    torque = np.array(solution.value(U)).ravel() * problem.torque_max
    mesh = T_opt * fractions
    output = model.output_function.map(N + 1)
    y = np.array(output(mesh[None, :], states, torque[None, :], model.parameter_values()))
    return SpinupResult(
        problem=problem,
        transcription=transcription,
        T=T_opt,
        mesh=mesh,
        torque=torque,
        state_names=model.state_names,
        states=states,
        tip_deflection=y[model.output_names.index("tip.v")],
        residual_energy=measure.energy(states[:, -1]),
        effort=float(solution.value(effort)),
        kane_residual_energy=kane_energy,
        measure=measure,
        stats={
            "return_status": stats.get("return_status"),
            "success": bool(stats.get("success")),
            "iterations": int(stats.get("iter_count", -1)),
            "seconds": seconds,
            "objective": float(solution.value(opti.f)),
            "variables": int(opti.nx),
            "constraints": int(opti.ng),
            "substeps": substeps,
        },
    )


def predict(
    model: Model,
    mesh: np.ndarray,
    torque: np.ndarray,
    transcription: Transcription,
    torque_max: float,
    Omega_s: float,
) -> np.ndarray:
    """States at the nodes of ``mesh`` under a given piecewise-linear torque, by the same
    collocation equations the optimiser uses (to measure their error on finer meshes)."""
    scaling = _scaling(model, Omega_s, float(mesh[-1]), torque_max)
    n, N, d = scaling.n_positions, mesh.size - 1, transcription.degree
    interval = _collocation_interval(model, scaling, transcription)
    h = np.diff(mesh) / mesh[-1]
    opti = ca.Opti()
    Z = opti.variable(2 * n, N + 1)
    Zc = opti.variable(2 * n * d, N)
    u = (np.asarray(torque, dtype=float) / torque_max)[None, :]
    defects, z_end = interval.map(N)(Z[:, :N], Zc, u[:, :N], u[:, 1:], mesh[-1], h[None, :])
    opti.subject_to(ca.vec(defects) == 0)
    opti.subject_to(ca.vec(Z[:, 1:] - z_end) == 0)
    opti.subject_to(Z[:, 0] == 0)
    opti.minimize(0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-12})
    solution = opti.solve()
    return np.array(solution.value(Z)) * scaling.state_nominal[:, None]
