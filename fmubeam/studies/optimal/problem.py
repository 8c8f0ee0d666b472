"""The spin-up problem, its transcription settings, the residual vibration measure, torque
profiles and the result.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from fmubeam.model.assembly import build_model
from fmubeam.model.beam import BeamProperties, preset
from fmubeam.model.contract import Model
from fmubeam.model.hub import HubMotion, kane_spinup, rigid_inertia
from fmubeam.model.modes import Modes
from fmubeam.studies import metrics

TRANSCRIPTIONS = ("collocation", "shooting")
COLLOCATION_SCHEMES = ("radau", "legendre")
RESIDUAL_MEASURES = ("effective", "elastic")


class OptimalControlError(RuntimeError):
    """An optimal-control request that cannot be met (infeasible, or the solver failed)."""


@dataclass(frozen=True)
class SpinupProblem:
    """A spin-up manoeuvre: beam, hub, modes, target rate, time and torque limits.

    With ``minimum_time`` the time T is free in [T_min, T] and ``residual_bound`` (J)
    bounds the residual vibration energy at the end; otherwise T is fixed.
    """

    formulation: str = "kane"
    beam: BeamProperties | str = "kane1987"
    hub_inertia: float = 400.0
    hub_radius: float = 0.0
    inplane_modes: int = 2
    axial_modes: int = 1
    Omega_s: float = 4.0
    T: float = 15.0
    torque_max: float = 500.0
    torque_rate_max: float | None = None
    effort_weight: float = 1e-2
    smoothness_weight: float = 1e-3
    residual: str = "effective"
    minimum_time: bool = False
    T_min: float | None = None
    residual_bound: float | None = None

    def __post_init__(self) -> None:
        for key in ("hub_inertia", "Omega_s", "T", "torque_max"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a finite number > 0, got {value!r}")
        if self.torque_rate_max is not None and not self.torque_rate_max > 0:
            raise ValueError(f"torque_rate_max must be > 0, got {self.torque_rate_max!r}")
        if self.effort_weight < 0 or self.smoothness_weight < 0:
            raise ValueError("effort_weight and smoothness_weight must be >= 0")
        if self.residual not in RESIDUAL_MEASURES:
            raise ValueError(
                f"residual must be one of {', '.join(RESIDUAL_MEASURES)}, got {self.residual!r}"
            )
        if self.minimum_time and (self.residual_bound is None or self.residual_bound <= 0):
            raise ValueError("a minimum-time spin-up needs a residual_bound > 0 (J)")

    @property
    def beam_properties(self) -> BeamProperties:
        return preset(self.beam) if isinstance(self.beam, str) else self.beam

    @property
    def rigid_inertia(self) -> float:
        """J_total: hub plus the undeformed beam about the spin axis (kg·m²)."""
        return rigid_inertia(
            self.beam_properties, HubMotion(kind="free", J=self.hub_inertia, R=self.hub_radius)
        )

    @property
    def least_time(self) -> float:
        """The rigid system's minimum spin-up time at full torque, J_total Ω_s / τ_max."""
        return self.rigid_inertia * self.Omega_s / self.torque_max

    def model(self) -> Model:
        """The free-hub model of the formulation (input ``hub.torque``)."""
        hub = HubMotion(
            kind="free", J=self.hub_inertia, R=self.hub_radius, Omega_s=self.Omega_s, T_s=self.T
        )
        modes = Modes(inplane=self.inplane_modes, outofplane=0, axial=max(self.axial_modes, 1))
        return build_model(
            self.formulation,
            self.beam_properties,
            hub,
            modes,
            name=f"spinup_{self.formulation}_free",
        )

    def check_feasible(self) -> None:
        """Reject at once a torque bound too low to reach Ω_s within T (rigid-body bound)."""
        needed = self.rigid_inertia * self.Omega_s / self.T
        if needed > self.torque_max * (1 + 1e-9):
            raise OptimalControlError(
                f"infeasible: reaching {self.Omega_s:g} rad/s in {self.T:g} s needs at least "
                f"J_total·Ω_s/T = {self.rigid_inertia:.1f}·{self.Omega_s:g}/{self.T:g} = "
                f"{needed:.1f} N·m, more than the torque bound {self.torque_max:g} N·m "
                f"(give a larger torque bound or a longer time)"
            )
        if self.minimum_time and self.T_min is not None and self.T_min > self.T:
            raise OptimalControlError(f"T_min = {self.T_min:g} s exceeds T = {self.T:g} s")


@dataclass(frozen=True)
class Transcription:
    """How the problem becomes an NLP, and IPOPT's settings."""

    method: str = "collocation"
    intervals: int = 120
    degree: int = 3
    scheme: str = "radau"
    substeps: int | None = None  # shooting: RK4 steps per interval (None: from stability)
    print_level: int = 5
    max_iter: int = 500
    tol: float = 1e-8

    def __post_init__(self) -> None:
        if self.method not in TRANSCRIPTIONS:
            raise ValueError(
                f"method must be one of {', '.join(TRANSCRIPTIONS)}, got {self.method!r}"
            )
        if self.scheme not in COLLOCATION_SCHEMES:
            raise ValueError(
                f"scheme must be one of {', '.join(COLLOCATION_SCHEMES)}, got {self.scheme!r}"
            )
        if self.intervals < 2 or not 1 <= self.degree <= 9:
            raise ValueError("need intervals >= 2 and a collocation degree of 1..9")


@dataclass(frozen=True)
class ResidualMeasure:
    """E_res(x) = ½ q̇ᵀ M_qq q̇ + ½ (q − q_eq)ᵀ K (q − q_eq) about the spin-rate equilibrium."""

    q_eq: np.ndarray
    mass: np.ndarray
    stiffness: np.ndarray
    measure: str
    n_positions: int  # hub angle included
    Omega_s: float
    tip_eq: float  # tip.v at the equilibrium

    def energy(self, x):
        """Residual energy of full states ``x`` (numbers: (nx,) or (nx, n); or a CasADi column)."""
        n = self.n_positions
        if isinstance(x, ca.MX | ca.SX):
            dq, qd = x[1:n] - self.q_eq, x[n + 1 : 2 * n]
            return 0.5 * (ca.bilin(self.mass, qd, qd) + ca.bilin(self.stiffness, dq, dq))
        x = np.asarray(x, dtype=float)
        dq = x[1:n] - (self.q_eq if x.ndim == 1 else self.q_eq[:, None])
        qd = x[n + 1 : 2 * n]
        if x.ndim == 1:
            return 0.5 * float(qd @ self.mass @ qd + dq @ self.stiffness @ dq)
        return 0.5 * (
            np.einsum("in,ij,jn->n", qd, self.mass, qd)
            + np.einsum("in,ij,jn->n", dq, self.stiffness, dq)
        )


def residual_measure(model: Model, Omega_s: float, measure: str = "effective") -> ResidualMeasure:
    """The relative equilibrium at spin rate Ω_s (τ = 0) and the energy about it."""
    mechanics = model.mechanics
    p = model.parameter_values()
    n = len(model.states) // 2
    q = ca.SX.sym("q", n - 1)
    Q = ca.vertcat(0, q)
    Qd = ca.vertcat(Omega_s, ca.SX.zeros(n - 1))
    M, rhs = mechanics(Q, Qd, p, torque=0.0)
    elastic_force = rhs[1:]
    solver = ca.rootfinder("equilibrium", "newton", ca.Function("f", [q], [elastic_force]))
    q_eq = np.array(solver(np.zeros(n - 1))).ravel()
    if not np.all(np.isfinite(q_eq)):
        raise OptimalControlError(f"no relative equilibrium of {model.name} at {Omega_s} rad/s")
    mass = np.array(ca.Function("m", [q], [M[1:, 1:]])(q_eq))
    if measure == "effective":
        stiffness = -np.array(ca.Function("k", [q], [ca.jacobian(elastic_force, q)])(q_eq))
    else:
        strain = ca.Function(
            "strain",
            [model.x, model.u, model.p],
            [model.y[model.output_names.index("energy.strain")]],
        )
        positions = ca.MX.sym("q", n - 1)
        state = ca.vertcat(0.0, positions, Omega_s, ca.MX.zeros(n - 1))
        hessian = ca.Function("k", [positions], [ca.hessian(strain(state, 0.0, p), positions)[0]])
        stiffness = np.array(hessian(q_eq))
    stiffness = 0.5 * (stiffness + stiffness.T)
    lowest = float(np.linalg.eigvalsh(stiffness).min())
    if lowest <= 0:
        raise OptimalControlError(
            f"the {measure} stiffness of {model.name} at {Omega_s:g} rad/s is not positive "
            f"definite (lowest eigenvalue {lowest:.3g}): the spinning beam is unstable there, "
            f"so no residual vibration energy is defined; use residual='elastic'"
        )
    x_eq = np.concatenate([[0.0], q_eq, [Omega_s], np.zeros(n - 1)])
    y_eq = np.array(model.output_function(0.0, x_eq, 0.0, p)).ravel()
    tip_eq = float(y_eq[model.output_names.index("tip.v")])
    return ResidualMeasure(q_eq, mass, stiffness, measure, n, Omega_s, tip_eq)


def kane_torque(t, problem: SpinupProblem, T: float | None = None) -> np.ndarray:
    """Torque spinning the rigid system along Kane's profile: J_total ω̇_Kane(t), 0 after T."""
    T = problem.T if T is None else T
    t = np.asarray(t, dtype=float)
    _, _, alpha = kane_spinup(t, problem.Omega_s, T)
    return np.where(t >= 0, problem.rigid_inertia * alpha, 0.0)


def bang_bang_torque(t, problem: SpinupProblem, T: float | None = None) -> np.ndarray:
    """The constant torque J_total Ω_s / T switched on at 0 and off at T (same duration)."""
    T = problem.T if T is None else T
    t = np.asarray(t, dtype=float)
    level = problem.rigid_inertia * problem.Omega_s / T
    return np.where((t >= 0) & (t < T), level, 0.0)


def piecewise_linear(mesh: np.ndarray, values: np.ndarray):
    """τ(t) interpolating ``values`` at the ``mesh`` nodes, zero outside [mesh[0], mesh[-1]]."""

    def torque(t):
        t = np.asarray(t, dtype=float)
        inside = (t >= mesh[0]) & (t <= mesh[-1])
        return np.where(inside, np.interp(t, mesh, values), 0.0)

    return torque


def held_samples(function, stop_time: float, step: float) -> np.ndarray:
    """FMPy input table for a unit that holds each input over a communication step.

    The value at each communication point k·step is the exact average of ``function``
    over [k·step, (k+1)·step] (3-point Gauss, exact for piecewise-linear torques whose
    breaks fall on communication points), so the replay sees the same impulse per step.
    """
    starts = metrics.time_grid(0.0, stop_time, step)
    nodes, weights = np.polynomial.legendre.leggauss(3)
    offsets = 0.5 * step * (nodes + 1.0)
    average = 0.5 * np.sum(weights[None, :] * function(starts[:, None] + offsets[None, :]), axis=1)
    signal = np.empty(starts.size, dtype=[("time", float), ("hub.torque", float)])
    signal["time"], signal["hub.torque"] = starts, average
    return signal


@dataclass
class SpinupResult:
    """The optimal torque, the predicted trajectory on the mesh and IPOPT's statistics."""

    problem: SpinupProblem
    transcription: Transcription
    T: float
    mesh: np.ndarray  # N + 1 node times
    torque: np.ndarray  # N + 1 node values, linear in between, zero at both ends
    state_names: list[str]
    states: np.ndarray  # (nx, N + 1) predicted states at the nodes
    tip_deflection: np.ndarray  # predicted tip.v at the nodes
    residual_energy: float  # predicted E_res(T), J
    effort: float  # ∫(τ/τ_ref)² dt / T
    kane_residual_energy: float  # E_res(T) after Kane's profile (simulated), J
    measure: ResidualMeasure
    stats: dict = field(default_factory=dict)

    @property
    def hub_rate(self) -> np.ndarray:
        return self.states[self.state_names.index("hub.omega")]

    @property
    def peak_torque(self) -> float:
        return float(np.max(np.abs(self.torque)))

    @property
    def peak_torque_rate(self) -> float:
        return float(np.max(np.abs(np.diff(self.torque) / np.diff(self.mesh))))

    def torque_function(self):
        """τ(t): the optimal torque, zero after T."""
        return piecewise_linear(self.mesh, self.torque)

    def input_signal(self) -> np.ndarray:
        """FMPy input: structured array with fields ``time``, ``hub.torque`` (linear between
        rows, held at zero after T)."""
        signal = np.empty(self.mesh.size, dtype=[("time", float), ("hub.torque", float)])
        signal["time"], signal["hub.torque"] = self.mesh, self.torque
        return signal

    def write_csv(self, path: str | os.PathLike) -> Path:
        """The torque table (time, hub.torque), linear between rows, with the prediction;
        each header names its unit."""
        path = Path(path)
        with path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(["time [s]", "hub.torque [N.m]", "hub.omega [rad/s]", "tip.v [m]"])
            for row in zip(self.mesh, self.torque, self.hub_rate, self.tip_deflection, strict=True):
                writer.writerow([f"{value:.12g}" for value in row])
        return path


def communication_step(T: float, intervals: int, largest: float = 0.025) -> float:
    """A step dividing the mesh intervals (so torque breaks fall on communication points)."""
    interval = T / intervals
    return interval / math.ceil(interval / largest - 1e-9)
