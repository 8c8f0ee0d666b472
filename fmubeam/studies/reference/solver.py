"""Time integration of the geometrically exact beam on a spinning hub.

The beam coordinates q (see :mod:`fmubeam.studies.reference.element`) are hub-frame positions and
tangents, so the inertial velocity of the material point with coordinates r is
ṙ + ω ẑ × r, which in the coordinates is q̇ + ω Ĵ q (Ĵ turns every 2-vector by 90°).
Lagrange's equations of T = ½(q̇ + ωĴq)ᵀM(q̇ + ωĴq) and the exact strain energy U give

    M (q̈ + 2ω Ĵ q̇ + ω̇ Ĵ q − ω² q) + ∂U/∂q = 0      (Coriolis, Euler, centrifugal terms)

for the coordinates not fixed by the clamp at (R, 0) with tangent (1, 0). The angular
momentum about the spin axis is H = (J + qᵀMq) ω + qᵀĴᵀM q̇; for a free hub its balance
Ḣ = τ is the equation of the spin angle θ (ω = θ̇):

    (J + qᵀMq) θ̈ + qᵀĴᵀM q̈ + 2 (qᵀM q̇) θ̇ = τ.

For a prescribed hub the same expression Ḣ is the torque needed to drive it.

Two integrators (:mod:`fmubeam.studies.reference.integrators`) advance these equations: Radau IIA
of order 5 (the default: L-stable, so the unresolved axial and high bending modes of fine
meshes are damped; its time error at dt = 0.01 s is below 1e-8 m on the benchmark cases)
and the second-order generalised-α method. Each step is solved by Newton's method, the
Newton matrices K + c C + c² M kept in band form (bordered by the spin angle of a free hub).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from fmubeam.model.beam import BeamProperties, check_positive
from fmubeam.model.hub import SPINUP, HubMotion, kane_spinup
from fmubeam.studies.metrics import peak as peak_of
from fmubeam.studies.reference.element import (
    CLAMPED_DOFS,
    COORDINATES_PER_NODE,
    ELEMENT_COORDINATES,
    BeamMesh,
    build_mesh,
    internal_force,
    internal_force_and_element_tangents,
    internal_force_and_tangent,
    strain_energy,
)
from fmubeam.studies.reference.estimates import ConvergenceEstimate, RefinementEstimate
from fmubeam.studies.reference.integrators import (
    BandedLU,
    BandedMatrix,
    GeneralizedAlpha,
    GeneralizedAlphaStepper,
    Linearisation,
    RadauIIA,
    RadauStepper,
    Stepper,
    gauss_integral,
)

INITIAL_STATES = ("undeformed", "steady")
SUPPORTED_HUB_KINDS = (SPINUP.name, "constant", "input", "free")
METHODS = ("radau", "generalized-alpha")


@dataclass
class ReferenceResult:
    """Time histories of a reference run, sampled at the output times, hub-frame values.

    ``tip_u`` is the axial and ``tip_v`` the in-plane tip displacement relative to the
    straight beam along the hub x-axis; ``torque`` is the torque on the hub (needed for a
    prescribed motion, the input for a free hub); ``H`` the angular momentum about the spin
    axis; ``work`` the work done by the hub torque since the start. ``node_u`` and
    ``node_v`` (output time × node) are the displacement fields at the nodes ``node_X``
    (arc length along the undeformed beam). ``root_force`` (output time × (x, y)) and
    ``root_moment`` (about z) are the load the beam puts on the hub at the clamp.
    ``method``, ``stages``, ``rho_inf``, ``n_elements`` and ``dt`` say how it was computed;
    ``error`` is the estimate of a refinement study, if any, and ``provenance`` (case,
    version, source commit, date, machine) is filled for stored runs.
    """

    t: np.ndarray
    tip_u: np.ndarray
    tip_v: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    torque: np.ndarray
    H: np.ndarray
    kinetic_energy: np.ndarray
    strain_energy: np.ndarray
    work: np.ndarray
    node_X: np.ndarray
    node_u: np.ndarray
    node_v: np.ndarray
    root_force: np.ndarray
    root_moment: np.ndarray
    n_elements: int
    dt: float
    method: str
    stages: int
    rho_inf: float
    hub_kind: str
    wall_time: float
    newton_iterations: int
    error: ConvergenceEstimate | RefinementEstimate | None = field(default=None)
    provenance: dict[str, str] = field(default_factory=dict)

    @property
    def total_energy(self) -> np.ndarray:
        return self.kinetic_energy + self.strain_energy

    def peak_tip_v(self) -> tuple[float, float]:
        """Signed value and time of the largest |tip v|, refined by a parabola through the
        three samples around the largest one."""
        return peak_of(self.t, self.tip_v)


# --- hub motion -------------------------------------------------------------------------

ScalarFunction = Callable[[float], float]


def _check_callable(name: str, function: object, kind: str) -> ScalarFunction:
    if not callable(function):
        raise ValueError(f"hub kind {kind!r} needs a callable {name}(t), got {function!r}")
    return function  # type: ignore[return-value]


def _prescribed_rates(
    hub: HubMotion, omega: ScalarFunction | None, alpha: ScalarFunction | None
) -> tuple[Callable[[float], tuple[float, float]], Callable[[float], float] | None]:
    """(ω(t), ω̇(t)) of a prescribed hub, and θ(t) when it has a closed form."""
    if hub.type is SPINUP:

        def rates(t: float) -> tuple[float, float]:
            _, w, a = kane_spinup(t, hub.Omega_s, hub.T_s)
            return float(w), float(a)

        def angle(t: float) -> float:
            return float(kane_spinup(t, hub.Omega_s, hub.T_s)[0])

        return rates, angle
    if hub.kind == "constant":
        return (lambda t: (hub.Omega, 0.0)), (lambda t: hub.Omega * t)
    omega_function = _check_callable("omega", omega, hub.kind)
    alpha_function = _check_callable("alpha", alpha, hub.kind)
    return (lambda t: (float(omega_function(t)), float(alpha_function(t)))), None


# --- equations of motion ------------------------------------------------------------------

Vector = np.ndarray
# q, q̇, q̈ (all coordinates) and ω, ω̇.
HubState = tuple[np.ndarray, np.ndarray, np.ndarray, float, float]


class _BeamOnHub:
    """The discretised equations, written as a residual R(z, ż, z̈, t): :meth:`equations`
    alone (what the stages of a step need) or with its Jacobians, :meth:`linearisation`."""

    def __init__(self, mesh: BeamMesh, J: float) -> None:
        self.mesh = mesh
        self.J = J
        # The mass matrices are banded: sparse products keep long meshes cheap.
        self.mass = scipy.sparse.csr_array(mesh.mass)
        self.mass_rotation = scipy.sparse.csr_array(mesh.mass @ mesh.rotation)  # MĴ (= ĴM)
        self.rotation = scipy.sparse.csr_array(mesh.rotation)
        self.free = mesh.free_dofs
        self.q_clamped = mesh.undeformed()
        # Element matrix entry (e, i, j) goes to band[k + r − c, c] of the free coordinates
        # r, c of its row and column (k the half bandwidth); clamped rows and columns drop.
        position = np.full(mesh.n_dofs, -1)
        position[self.free] = np.arange(len(self.free))
        element_positions = position[mesh.element_dofs]  # (e, 8), −1 where clamped
        rows = np.repeat(element_positions[:, :, None], ELEMENT_COORDINATES, axis=2)
        cols = np.repeat(element_positions[:, None, :], ELEMENT_COORDINATES, axis=1)
        self.kept = ((rows >= 0) & (cols >= 0)).ravel()
        self.bandwidth = int(np.max(np.abs(rows - cols)[(rows >= 0) & (cols >= 0)]))
        band_rows = 2 * self.bandwidth + 1
        self.band_index = ((self.bandwidth + rows - cols) * len(self.free) + cols).ravel()[
            self.kept
        ]
        self.band_size = band_rows * len(self.free)
        free_block = np.ix_(self.free, self.free)
        self.mass_band = BandedMatrix.from_dense(mesh.mass[free_block], self.bandwidth)
        self.mass_rotation_band = BandedMatrix.from_dense(
            (mesh.mass @ mesh.rotation)[free_block], self.bandwidth
        )

    def stiffness_band(self, element_tangents: np.ndarray) -> BandedMatrix:
        """The elastic tangent of the free coordinates, assembled straight into band form."""
        values = element_tangents.ravel()[self.kept]
        band = np.bincount(self.band_index, weights=values, minlength=self.band_size)
        return BandedMatrix(band.reshape(2 * self.bandwidth + 1, -1))

    def full(self, free_values: np.ndarray, clamp_values: np.ndarray | None = None) -> np.ndarray:
        """Full coordinate vector from the free part (the clamp part fixed or zero)."""
        vector = np.zeros(self.mesh.n_dofs) if clamp_values is None else clamp_values.copy()
        vector[self.free] = free_values
        return vector

    def positions(self, z: np.ndarray) -> np.ndarray:
        return self.full(z[: self.n_beam], self.q_clamped)

    @property
    def n_beam(self) -> int:
        return len(self.free)

    def angular_momentum(self, q: np.ndarray, qd: np.ndarray, omega: float) -> float:
        """H = (J + qᵀMq) ω + qᵀĴᵀM q̇."""
        return float((self.J + q @ (self.mass @ q)) * omega - q @ (self.mass_rotation @ qd))

    def torque(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, w: float, a: float) -> float:
        """Ḣ = (J + qᵀMq) ω̇ + 2 (qᵀMq̇) ω + qᵀĴᵀM q̈."""
        Mq = self.mass @ q
        return float((self.J + q @ Mq) * a + 2 * (Mq @ qd) * w - q @ (self.mass_rotation @ qdd))

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray, omega: float) -> float:
        velocity = qd + omega * (self.rotation @ q)
        return float(0.5 * velocity @ (self.mass @ velocity) + 0.5 * self.J * omega**2)

    def inertia(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, w: float, a: float
    ) -> np.ndarray:
        """M (q̈ − ω² q) + MĴ (2ω q̇ + ω̇ q) for every coordinate."""
        return self.mass @ (qdd - w**2 * q) + self.mass_rotation @ (2 * w * qd + a * q)

    def root_load(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, w: float, a: float
    ) -> tuple[float, float, float]:
        """Force (x, y) and moment (z) the beam puts on the hub at the clamp, hub frame.

        The clamp rows of the equations carry the constraint forces λ the clamp applies to
        the beam: λ_x, λ_y on the root position and λ_y' on the root tangent, whose
        conjugate moment is x'(0) λ_y'. By the rotation invariance of U the torque needed
        by the hub is exactly R λ_y + x'(0) λ_y' (+ J ω̇).
        """
        generalized = self.inertia(q, qd, qdd, w, a) + internal_force(self.mesh, q)
        force_x, force_y, moment_row = generalized[list(CLAMPED_DOFS)]
        return -float(force_x), -float(force_y), -float(q[2] * moment_row)


class _PrescribedHub(_BeamOnHub):
    """Unknowns z: the free beam coordinates; ω(t), ω̇(t) given."""

    def __init__(self, mesh: BeamMesh, J: float, rates: Callable[[float], tuple[float, float]]):
        super().__init__(mesh, J)
        self.rates = rates

    def state(self, z: Vector, zd: Vector, zdd: Vector, t: float) -> HubState:
        q = self.positions(z)
        w, a = self.rates(t)
        return q, self.full(zd), self.full(zdd), w, a

    def equations(self, z: Vector, zd: Vector, zdd: Vector, t: float) -> np.ndarray:
        q, qd, qdd, w, a = self.state(z, zd, zdd, t)
        return (self.inertia(q, qd, qdd, w, a) + internal_force(self.mesh, q))[self.free]

    def linearisation(self, z: Vector, zd: Vector, zdd: Vector, t: float) -> Linearisation:
        q, qd, qdd, w, a = self.state(z, zd, zdd, t)
        force, element_tangents = internal_force_and_element_tangents(self.mesh, q)
        residual = (self.inertia(q, qd, qdd, w, a) + force)[self.free]
        M, MJ = self.mass_band, self.mass_rotation_band
        K = self.stiffness_band(element_tangents) + a * MJ - w**2 * M
        return residual, K, (2 * w) * MJ, M


class _FreeHub(_BeamOnHub):
    """Unknowns z: the free beam coordinates and the spin angle θ (last); τ(t) given."""

    def __init__(self, mesh: BeamMesh, J: float, torque: Callable[[float], float]):
        super().__init__(mesh, J)
        self.applied_torque = torque

    def state(self, z: Vector, zd: Vector, zdd: Vector, t: float) -> HubState:
        n = self.n_beam
        return self.positions(z), self.full(zd[:n]), self.full(zdd[:n]), float(zd[n]), float(zdd[n])

    def _hub_residual(
        self, q: Vector, qd: Vector, qdd: Vector, w: float, a: float, t: float
    ) -> tuple[float, Vector, Vector, float]:
        """Ḣ − τ: the balance of angular momentum, with the products it is made of."""
        Mq = self.mass @ q
        MJq = self.mass_rotation @ q
        qMqd = q @ (self.mass @ qd)
        residual = (self.J + q @ Mq) * a + MJq @ qdd + 2 * qMqd * w - self.applied_torque(t)
        return residual, Mq, MJq, qMqd

    def equations(self, z: Vector, zd: Vector, zdd: Vector, t: float) -> np.ndarray:
        q, qd, qdd, w, a = self.state(z, zd, zdd, t)
        beam = (self.inertia(q, qd, qdd, w, a) + internal_force(self.mesh, q))[self.free]
        return np.append(beam, self._hub_residual(q, qd, qdd, w, a, t)[0])

    def linearisation(self, z: Vector, zd: Vector, zdd: Vector, t: float) -> Linearisation:
        f = self.free
        q, qd, qdd, w, a = self.state(z, zd, zdd, t)
        force, element_tangents = internal_force_and_element_tangents(self.mesh, q)
        hub_residual, Mq, MJq, qMqd = self._hub_residual(q, qd, qdd, w, a, t)
        residual = np.append((self.inertia(q, qd, qdd, w, a) + force)[f], hub_residual)
        Mqd = self.mass @ qd
        MJqd = self.mass_rotation @ qd
        MJqdd = self.mass_rotation @ qdd
        M_beam, MJ_beam = self.mass_band, self.mass_rotation_band
        K_beam = self.stiffness_band(element_tangents) + a * MJ_beam - w**2 * M_beam
        M = BandedMatrix(M_beam.band, MJq[f], MJq[f], self.J + q @ Mq)
        C = BandedMatrix(2 * w * MJ_beam.band, 2 * MJqd[f] - 2 * w * Mq[f], 2 * w * Mq[f], 2 * qMqd)
        K = BandedMatrix(K_beam.band, np.zeros(len(f)), (2 * a * Mq - MJqdd + 2 * w * Mqd)[f], 0.0)
        return residual, K, C, M


# --- static equilibrium in steady spin ------------------------------------------------------


def steady_spin_coordinates(
    mesh: BeamMesh, Omega: float, *, tolerance: float = 1e-12, max_iterations: int = 50
) -> np.ndarray:
    """Full coordinates of the relative equilibrium at spin rate Ω: ∂U/∂q = Ω² M q."""
    f = mesh.free_dofs
    block = np.ix_(f, f)
    q = mesh.undeformed()
    scale = _increment_scale(mesh, with_hub=False)
    for _ in range(max_iterations):
        force, stiffness = internal_force_and_tangent(mesh, q)
        residual = (force - Omega**2 * (mesh.mass @ q))[f]
        tangent = stiffness[block] - Omega**2 * mesh.mass[block]
        step = np.linalg.solve(tangent, -residual)
        q[f] += step
        if np.max(np.abs(step) * scale) < tolerance:
            return q
    raise RuntimeError(
        f"steady-spin equilibrium at Omega = {Omega} did not converge in {max_iterations} "
        "Newton iterations (the stretch grows without bound as Ω·L·√(ρA/EA) nears π/2)"
    )


def _increment_scale(mesh: BeamMesh, *, with_hub: bool) -> np.ndarray:
    """Weights that make Newton increments dimensionless: positions / L, tangents and θ as is."""
    free = mesh.free_dofs
    scale = np.where(free % COORDINATES_PER_NODE < 2, 1.0 / mesh.beam.L, 1.0)
    return np.append(scale, 1.0) if with_hub else scale


# --- the simulation -----------------------------------------------------------------------


def simulate_reference(
    beam: BeamProperties,
    hub: HubMotion,
    *,
    t_end: float = 30.0,
    n_elements: int = 16,
    dt: float = 0.01,
    output_interval: float | None = None,
    method: str = "radau",
    stages: int = 3,
    rho_inf: float = 0.9,
    omega: ScalarFunction | None = None,
    alpha: ScalarFunction | None = None,
    torque: ScalarFunction | None = None,
    initial_omega: float = 0.0,
    initial: str = "undeformed",
    newton_tolerance: float = 1e-10,
    max_newton_iterations: int = 25,
) -> ReferenceResult:
    """Simulate the beam on its hub from t = 0 to ``t_end`` with the exact beam elements.

    ``hub.kind`` chooses the hub motion: ``spinup`` (Kane's profile with ``hub.Omega_s``,
    ``hub.T_s``), ``constant`` (``hub.Omega``), ``input`` (callables ``omega(t)`` and
    ``alpha(t)``) or ``free`` (inertia ``hub.J``, applied torque ``torque(t)``, zero if
    not given, spin rate ``initial_omega`` at t = 0). A prescribed hub may have an inertia
    ``hub.J`` too; the torque output then includes J ω̇. The beam is clamped at (``hub.R``, 0).

    The beam starts straight and at rest in the hub frame (``initial="undeformed"``) or in
    its steady-spin equilibrium at the initial spin rate (``initial="steady"``).

    ``method`` is ``"radau"`` (Radau IIA with ``stages`` stages, order 2·stages − 1) or
    ``"generalized-alpha"`` (order 2, spectral radius ``rho_inf`` at infinite frequency);
    see :mod:`fmubeam.studies.reference.integrators`. Outputs are sampled every
    ``output_interval`` (default ``dt``); the step actually used is ``dt`` reduced, if
    needed, so that a whole number of equal steps fits in each interval.
    """
    if hub.kind not in SUPPORTED_HUB_KINDS:
        raise ValueError(
            f"the reference solver is planar; hub kind {hub.kind!r} is not supported, "
            f"allowed: {', '.join(SUPPORTED_HUB_KINDS)}"
        )
    if initial not in INITIAL_STATES:
        raise ValueError(f"initial must be one of {INITIAL_STATES}, got {initial!r}")
    if beam.tip is not None or beam.damping is not None:
        raise ValueError(
            "the reference models the bare beam: a tip body or damping is not supported, "
            "give a beam with tip = damping = None"
        )
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    t_end = check_positive("t_end", t_end)
    dt = check_positive("dt", dt)
    output_interval = (
        dt if output_interval is None else check_positive("output_interval", output_interval)
    )
    if not math.isfinite(initial_omega):
        raise ValueError(f"initial_omega must be finite, got {initial_omega!r}")
    radau, alpha_scheme = RadauIIA(stages), GeneralizedAlpha(rho_inf)  # both checked

    started = time.perf_counter()
    mesh = build_mesh(beam, R=hub.R, n_elements=n_elements)
    if hub.kind == "free":
        torque_function = (
            (lambda t: 0.0) if torque is None else _check_callable("torque", torque, "free")
        )
        model: _PrescribedHub | _FreeHub = _FreeHub(mesh, hub.J, torque_function)
        angle_function = None
        spin0 = float(initial_omega)
    else:
        if torque is not None:
            raise ValueError("a torque input needs a free hub (hub kind 'free')")
        rates, angle_function = _prescribed_rates(hub, omega, alpha)
        model = _PrescribedHub(mesh, hub.J, rates)
        spin0 = rates(0.0)[0]

    n_outputs = max(1, round(t_end / output_interval))
    output_interval = t_end / n_outputs
    steps_per_output = max(1, math.ceil(output_interval / dt - 1e-9))
    h = output_interval / steps_per_output

    # Initial state: at rest in the hub frame, the acceleration from the equations.
    q0 = steady_spin_coordinates(mesh, spin0) if initial == "steady" else mesh.undeformed()
    free_hub = isinstance(model, _FreeHub)
    z = q0[model.free].copy()
    zd = np.zeros(model.n_beam)
    if free_hub:
        z = np.append(z, 0.0)
        zd = np.append(zd, spin0)
    residual, _, _, M = model.linearisation(z, zd, np.zeros_like(z), 0.0)
    zdd = BandedLU(M).solve(-residual)
    arguments = (
        model.equations,
        model.linearisation,
        _increment_scale(mesh, with_hub=free_hub),
        (z, zd, zdd),
    )
    newton = {"tolerance": newton_tolerance, "max_iterations": max_newton_iterations}
    stepper: Stepper = (
        RadauStepper(*arguments, method=radau, **newton)
        if method == "radau"
        else GeneralizedAlphaStepper(*arguments, method=alpha_scheme, **newton)
    )
    theta_prescribed = 0.0 if angle_function is None else angle_function(0.0)

    records = {key: np.empty(n_outputs + 1) for key in RECORDED}
    node_u = np.empty((n_outputs + 1, mesh.n_nodes))
    node_v = np.empty((n_outputs + 1, mesh.n_nodes))
    root_force = np.empty((n_outputs + 1, 2))
    root_moment = np.empty(n_outputs + 1)
    work = 0.0

    def torque_and_rate(z: Vector, zd: Vector, zdd: Vector, t: float) -> tuple[float, float]:
        q, qd, qdd, w, acc = model.state(z, zd, zdd, t)
        tau = model.applied_torque(t) if free_hub else model.torque(q, qd, qdd, w, acc)
        return tau, w

    def record(index: int, t: float) -> None:
        z, zd, zdd = stepper.z, stepper.zd, stepper.zdd
        q, qd, qdd, w, acc = model.state(z, zd, zdd, t)
        records["t"][index] = t
        records["tip_u"][index] = q[-4] - (mesh.R + beam.L)
        records["tip_v"][index] = q[-3]
        records["theta"][index] = z[-1] if free_hub else theta_prescribed
        records["omega"][index] = w
        records["alpha"][index] = acc
        records["torque"][index] = torque_and_rate(z, zd, zdd, t)[0]
        records["H"][index] = model.angular_momentum(q, qd, w)
        records["kinetic_energy"][index] = model.kinetic_energy(q, qd, w)
        records["strain_energy"][index] = strain_energy(mesh, q)
        records["work"][index] = work
        *root_force[index], root_moment[index] = model.root_load(q, qd, qdd, w, acc)
        node_u[index] = q[0::4] - mesh.R - mesh.nodes_X
        node_v[index] = q[1::4]

    record(0, 0.0)
    for output_index in range(1, n_outputs + 1):
        for sub_step in range(steps_per_output):
            t = (output_index - 1 + sub_step / steps_per_output) * output_interval
            nodes = stepper.step(t, h)
            work += h * sum(
                weight * math.prod(torque_and_rate(zn, zdn, zddn, tn))
                for weight, tn, zn, zdn, zddn in nodes
            )
            if angle_function is not None:
                theta_prescribed = angle_function(t + h)
            elif not free_hub:
                theta_prescribed += gauss_integral(lambda s: model.rates(s)[0], t, h)
        record(output_index, output_index * output_interval)

    return ReferenceResult(
        **records,
        node_X=mesh.nodes_X.copy(),
        node_u=node_u,
        node_v=node_v,
        root_force=root_force,
        root_moment=root_moment,
        n_elements=mesh.n_elements,
        dt=h,
        method=method,
        stages=stages,
        rho_inf=rho_inf,
        hub_kind=hub.kind,
        wall_time=time.perf_counter() - started,
        newton_iterations=stepper.iterations,
    )


# The histories every run records (attributes of ReferenceResult).
RECORDED = (
    "t",
    "tip_u",
    "tip_v",
    "theta",
    "omega",
    "alpha",
    "torque",
    "H",
    "kinetic_energy",
    "strain_energy",
    "work",
)
