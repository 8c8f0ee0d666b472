"""Geometrically exact 3D rod elements with torsion: the reference for twist and panels.

The planar reference's extensible Kirchhoff rod, extended to three dimensions. Each node
carries the hub-frame position r = (x, y, z), the tangent r' = dr/dX and the twist angle φ
with its rate φ', eight coordinates; along an element all of them are cubic Hermite
interpolations of the two nodes, so r, r', φ and φ' are continuous.

The section frame is built exactly from the tangent t = r'/|r'| and the twist:

    d₂⁰ = e₂ − t₂/(1 + t₁) (e₁ + t),   d₃⁰ = e₃ − t₃/(1 + t₁) (e₁ + t),

the rotation of the hub axes (e₁, e₂, e₃) that takes e₁ to t about e₁ × t (regular while the
tangent does not point back along −e₁), then turned by φ about t:
d₂ = cos φ d₂⁰ + sin φ d₃⁰, d₃ = −sin φ d₂⁰ + cos φ d₃⁰. The strain measures are the exact
ones of the Kirchhoff rod (d_i' = κ × d_i, per unit undeformed length X):

- axial strain ε = |r'| − 1;
- twist κ₁ = d₂'·d₃ = φ' + (t₃ t₂' − t₂ t₃')/(1 + t₁);
- bending κ₂ = −t'·d₃ (out of the plane of spin), κ₃ = t'·d₂ (in it).

U = ½∫(EA ε² + GJ κ₁² + EI_y κ₂² + EI_z κ₃²) dX with EI_z the in-plane ``EI`` and EI_y
the out-of-plane ``EI_w`` of :class:`~fmubeam.model.beam.BeamProperties`. The kinetic
energy T = ½∫ρA |ṙ + Ω × r|² + ρI_p ω₁² dX keeps the section's rotary inertia about its
axis, ω₁ = Ω·t + φ̇ + (t₃ ṫ₂ − t₂ ṫ₃)/(1 + t₁) (the bending rotary inertia is left out,
as in Euler–Bernoulli beams). Ω(t) is the hub's angular velocity in hub axes, prescribed,
and a(t) the inertial acceleration of the hub origin in hub axes, which acts as the
potential V = ∫ρA a·r dX (and m a·r of the tip body's centre).

A rigid body at the tip (:class:`~fmubeam.model.tip.TipBody`) is clamped to the tip's
material section D = [t, d₂, d₃]: its centre at r(L) + D e, its angular velocity
Dᵀ Ω + vee(Dᵀ Ḋ) in its own axes, its principal moments about those axes. So its offset
across the axis and its inertia about the axis couple bending and twist exactly.

Lagrange's equations of each element (and of the body) are formed by CasADi's algorithmic
differentiation of T and U: R = d/dt ∂T/∂q̇ − ∂T/∂q + ∂U/∂q, with its Jacobians with
respect to q, q̇ and q̈ for Newton's method. Nothing is linearised. Everything else — the
assembly in band form, the clamp, statics, frequencies — is plain NumPy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
import scipy.linalg

from fmubeam.model.beam import BeamProperties, check_positive
from fmubeam.studies.reference.element import hermite_shapes
from fmubeam.studies.reference.integrators import BandedMatrix

COORDINATES_PER_NODE = 8  # x, y, z, x', y', z', φ, φ'
ELEMENT_COORDINATES = 16
CLAMPED_DOFS = (0, 1, 2, 4, 5, 6)  # root position, the tangent's direction, root twist
ZERO = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Rod:
    """A uniform cantilever beam with torsion: ``beam`` (its L, ρA, EA, EI = EI_z in plane,
    EI_w = EI_y out of plane and its tip body), ``GJ`` [N·m²] and ``rhoIp`` [kg·m]."""

    beam: BeamProperties
    GJ: float
    rhoIp: float

    def __post_init__(self) -> None:
        if not isinstance(self.beam, BeamProperties):
            raise TypeError(f"rod beam must be a BeamProperties, got {self.beam!r}")
        if not self.beam.uniform:
            raise ValueError("the 3D reference rod is uniform: give a beam without shapes")
        if self.beam.damping is not None:
            raise ValueError("the 3D reference rod is undamped: give a beam with damping=None")
        object.__setattr__(self, "GJ", check_positive("GJ", self.GJ))
        object.__setattr__(self, "rhoIp", check_positive("rhoIp", self.rhoIp))


# --- kinematics of the section (CasADi or NumPy arrays alike) -----------------------------


def base_frame(t):
    """(d₂⁰, d₃⁰): the hub axes e₂, e₃ turned by the rotation taking e₁ to the unit t."""
    e1_plus_t = ca.vertcat(1 + t[0], t[1], t[2])
    d2 = ca.vertcat(0, 1, 0) - t[1] / (1 + t[0]) * e1_plus_t
    d3 = ca.vertcat(0, 0, 1) - t[2] / (1 + t[0]) * e1_plus_t
    return d2, d3


def material_frame(t, phi):
    """D = [t, d₂, d₃] of the section twisted by φ from the base frame."""
    d2_0, d3_0 = base_frame(t)
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.horzcat(t, c * d2_0 + s * d3_0, -s * d2_0 + c * d3_0)


def base_twist_rate(t, t_rate):
    """d₂⁰'·d₃⁰ (or its time rate): the base frame's turn about t as t moves."""
    return (t[2] * t_rate[1] - t[1] * t_rate[2]) / (1 + t[0])


def _unit_and_rate(a, a_rate):
    """t = a/|a| and its rate (ȧ − t (t·ȧ))/|a|."""
    norm = ca.norm_2(a)
    t = a / norm
    return t, (a_rate - t * ca.dot(t, a_rate)) / norm, norm


def _vee(S):
    return ca.vertcat(S[2, 1], S[0, 2], S[1, 0])


def tip_twist(t, D):
    """The section's turn about t from the twist-free frame Rz(ψ)Ry(−θ) of the tangent."""
    psi = np.arctan2(t[1], t[0])
    theta = np.arcsin(np.clip(t[2], -1.0, 1.0))
    c2 = np.array([-np.sin(psi), np.cos(psi), 0.0])
    c3 = np.array([-np.sin(theta) * np.cos(psi), -np.sin(theta) * np.sin(psi), np.cos(theta)])
    return float(np.arctan2(D[:, 1] @ c3, D[:, 1] @ c2))


# --- the discretised rod -------------------------------------------------------------------


def _lagrange_residual(T: ca.SX, U: ca.SX, q, qd, qdd, Omega, Omega_rate) -> ca.SX:
    """d/dt ∂T/∂q̇ − ∂T/∂q + ∂U/∂q, with Ω(t) the only explicit time dependence."""
    momentum = ca.gradient(T, qd)
    rate = ca.jtimes(momentum, qd, qdd) + ca.jtimes(momentum, q, qd)
    rate += ca.jtimes(momentum, Omega, Omega_rate)
    return rate - ca.gradient(T, q) + ca.gradient(U, q)


def _linearised(name: str, residual: ca.SX, inputs: list[ca.SX], q, qd, qdd) -> ca.Function:
    jacobians = [ca.jacobian(residual, x) for x in (q, qd, qdd)]
    return ca.Function(name, inputs, [residual, *jacobians])


@dataclass(frozen=True)
class RodMesh:
    """``rod`` clamped at (R, 0, 0) along the hub x axis, in ``n_elements`` equal elements."""

    rod: Rod
    R: float
    n_elements: int
    n_gauss: int = 5

    def __post_init__(self) -> None:
        if not isinstance(self.n_elements, int) or self.n_elements < 1:
            raise ValueError(f"n_elements must be an integer >= 1, got {self.n_elements!r}")
        if not math.isfinite(self.R) or self.R < 0:
            raise ValueError(f"hub radius R must be finite and >= 0, got {self.R!r}")

    @property
    def h(self) -> float:
        return self.rod.beam.L / self.n_elements

    @property
    def n_dofs(self) -> int:
        return COORDINATES_PER_NODE * (self.n_elements + 1)

    @cached_property
    def free_dofs(self) -> np.ndarray:
        """All but the clamp's: the root's stretch x' and twist rate φ' stay free."""
        return np.setdiff1d(np.arange(self.n_dofs), CLAMPED_DOFS)

    @cached_property
    def element_dofs(self) -> np.ndarray:
        start = COORDINATES_PER_NODE * np.arange(self.n_elements)[:, None]
        return start + np.arange(ELEMENT_COORDINATES)

    def undeformed(self) -> np.ndarray:
        q = np.zeros(self.n_dofs)
        q[0::8] = self.R + np.linspace(0.0, self.rod.beam.L, self.n_elements + 1)
        q[3::8] = 1.0
        return q

    def _element_fields(self, q: ca.SX, qd: ca.SX) -> list[tuple[float, ca.SX, ...]]:
        """(weight, r, ṙ, r', ṙ', r'', φ, φ̇, φ') at each Gauss point of one element."""
        points, weights = np.polynomial.legendre.leggauss(self.n_gauss)
        xi = 0.5 * (points + 1.0)
        shape, first, second = hermite_shapes(xi, self.h)
        # Element vector: node 1 (r, r', φ, φ') then node 2; Hermite slots value/slope.
        position = [(0, 3), (8, 11)]  # (value, slope) start indices of r per node
        twist = [(6, 7), (14, 15)]
        fields = []
        for g in range(self.n_gauss):

            def interpolate(x, table, slots, width, g=g):
                total = 0
                for node, (value, slope) in enumerate(slots):
                    total += table[g, 2 * node] * x[value : value + width]
                    total += table[g, 2 * node + 1] * x[slope : slope + width]
                return total

            fields.append(
                (
                    0.5 * weights[g] * self.h,
                    interpolate(q, shape, position, 3),
                    interpolate(qd, shape, position, 3),
                    interpolate(q, first, position, 3),
                    interpolate(qd, first, position, 3),
                    interpolate(q, second, position, 3),
                    interpolate(q, shape, twist, 1),
                    interpolate(qd, shape, twist, 1),
                    interpolate(q, first, twist, 1),
                )
            )
        return fields

    @cached_property
    def _symbols(self) -> dict[str, ca.SX]:
        n = ELEMENT_COORDINATES
        return {
            "q": ca.SX.sym("q", n),
            "qd": ca.SX.sym("qd", n),
            "qdd": ca.SX.sym("qdd", n),
            "Omega": ca.SX.sym("Omega", 3),
            "Omega_rate": ca.SX.sym("Omega_rate", 3),
            "accel": ca.SX.sym("accel", 3),
        }

    @cached_property
    def _element_energies(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(T, U, V) of one element, V = ∫ρA a·r dX the potential of the hub origin's
        acceleration a (hub axes) in the hub frame."""
        beam, rod = self.rod.beam, self.rod
        s = self._symbols
        T = U = V = 0
        for weight, r, r_rate, a, a_rate, b, phi, phi_rate, phi_slope in self._element_fields(
            s["q"], s["qd"]
        ):
            t, t_rate, norm = _unit_and_rate(a, a_rate)
            t_slope = (b - t * ca.dot(t, b)) / norm
            D = material_frame(t, phi)
            kappa = ca.vertcat(
                phi_slope + base_twist_rate(t, t_slope),
                -ca.dot(t_slope, D[:, 2]),
                ca.dot(t_slope, D[:, 1]),
            )
            velocity = r_rate + ca.cross(s["Omega"], r)
            spin = ca.dot(s["Omega"], t) + phi_rate + base_twist_rate(t, t_rate)
            T += weight * 0.5 * (beam.rhoA * ca.dot(velocity, velocity) + rod.rhoIp * spin**2)
            stiffness = (rod.GJ * kappa[0] ** 2, beam.EI_w * kappa[1] ** 2, beam.EI * kappa[2] ** 2)
            U += weight * 0.5 * (beam.EA * (norm - 1) ** 2 + sum(stiffness))
            V += weight * beam.rhoA * ca.dot(s["accel"], r)
        return T, U, V

    @cached_property
    def element_function(self) -> ca.Function:
        """(q, q̇, q̈, Ω, Ω̇) of one element → (R, ∂R/∂q, ∂R/∂q̇, ∂R/∂q̈), mapped over all."""
        s = self._symbols
        T, U, V = self._element_energies
        inputs = [s["q"], s["qd"], s["qdd"], s["Omega"], s["Omega_rate"], s["accel"]]
        residual = _lagrange_residual(T, U + V, *inputs[:5])
        single = _linearised("rod_element", residual, inputs, s["q"], s["qd"], s["qdd"])
        return single.map(self.n_elements, "serial")

    @cached_property
    def element_residual(self) -> ca.Function:
        s = self._symbols
        T, U, V = self._element_energies
        inputs = [s["q"], s["qd"], s["qdd"], s["Omega"], s["Omega_rate"], s["accel"]]
        residual = _lagrange_residual(T, U + V, *inputs[:5])
        return ca.Function("rod_residual", inputs, [residual]).map(self.n_elements, "serial")

    @cached_property
    def element_energy_function(self) -> ca.Function:
        s = self._symbols
        T, U, _ = self._element_energies
        single = ca.Function("rod_energies", [s["q"], s["qd"], s["Omega"]], [T, U])
        return single.map(self.n_elements, "serial")

    @cached_property
    def _body(self) -> tuple[ca.SX, ca.SX, list[ca.SX]] | None:
        """(T, V) of the tip body in the tip node's coordinates (V = m a·r of the hub
        origin's acceleration a), or None without a body."""
        tip = self.rod.beam.tip
        if tip is None:
            return None
        n = COORDINATES_PER_NODE
        q, qd, qdd = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd"))
        Omega, Omega_rate = ca.SX.sym("Omega", 3), ca.SX.sym("Omega_rate", 3)
        accel = ca.SX.sym("accel", 3)
        t = q[3:6] / ca.norm_2(q[3:6])
        D = material_frame(t, q[6])
        D_rate = ca.reshape(ca.jtimes(ca.vec(D), q, qd), 3, 3)
        offset = ca.DM(tip.offset)
        centre = q[0:3] + D @ offset
        velocity = qd[0:3] + D_rate @ offset + ca.cross(Omega, centre)
        spin = D.T @ Omega + _vee(D.T @ D_rate)
        T = 0.5 * tip.mass * ca.dot(velocity, velocity)
        T += 0.5 * ca.dot(spin, ca.DM(tip.inertia) * spin)
        return T, tip.mass * ca.dot(accel, centre), [q, qd, qdd, Omega, Omega_rate, accel]

    @cached_property
    def body_function(self) -> ca.Function | None:
        if self._body is None:
            return None
        T, V, inputs = self._body
        residual = _lagrange_residual(T, V, *inputs[:5])
        return _linearised("tip_body", residual, inputs, *inputs[:3])

    @cached_property
    def body_energy_function(self) -> ca.Function | None:
        if self._body is None:
            return None
        T, _, inputs = self._body
        return ca.Function("tip_body_energy", [inputs[0], inputs[1], inputs[3]], [T])

    # -- assembly ----------------------------------------------------------------------------

    @cached_property
    def _band_index(self) -> tuple[np.ndarray, np.ndarray, int]:
        """Where each element matrix entry goes in the band of the free coordinates."""
        position = np.full(self.n_dofs, -1)
        position[self.free_dofs] = np.arange(len(self.free_dofs))
        local = position[self.element_dofs]
        rows = np.repeat(local[:, :, None], ELEMENT_COORDINATES, axis=2)
        cols = np.repeat(local[:, None, :], ELEMENT_COORDINATES, axis=1)
        kept = ((rows >= 0) & (cols >= 0)).ravel()
        bandwidth = ELEMENT_COORDINATES - 1
        index = ((bandwidth + rows - cols) * len(self.free_dofs) + cols).ravel()[kept]
        return kept, index, bandwidth

    def _band(self, element_matrices: np.ndarray, body_matrix: np.ndarray | None) -> BandedMatrix:
        kept, index, k = self._band_index
        n = len(self.free_dofs)
        band = np.bincount(index, element_matrices.ravel()[kept], minlength=(2 * k + 1) * n)
        band = band.reshape(2 * k + 1, n)
        if body_matrix is not None:  # the tip node's 8 coordinates are the last free ones
            tip = np.arange(n - COORDINATES_PER_NODE, n)
            for i, row in enumerate(tip):
                for j, col in enumerate(tip):
                    band[k + row - col, col] += body_matrix[i, j]
        return BandedMatrix(band)

    def _element_inputs(self, q, qd, qdd, *motion) -> list[np.ndarray]:
        dofs = self.element_dofs
        return [q[dofs].T, qd[dofs].T, qdd[dofs].T, *(np.asarray(m) for m in motion)]

    def residual(self, q, qd, qdd, Omega, Omega_rate, accel=ZERO) -> np.ndarray:
        """R of every coordinate (the clamp's rows hold the clamp's reactions) under the hub
        rates Ω, Ω̇ and the origin's acceleration ``accel`` (hub axes)."""
        motion = (Omega, Omega_rate, accel)
        element = np.asarray(self.element_residual(*self._element_inputs(q, qd, qdd, *motion)))
        total = np.bincount(self.element_dofs.ravel(), element.T.ravel(), minlength=self.n_dofs)
        if self.body_function is not None:
            tip = slice(self.n_dofs - COORDINATES_PER_NODE, self.n_dofs)
            total[tip] += np.asarray(
                self.body_function(q[tip], qd[tip], qdd[tip], *motion)[0]
            ).ravel()
        return total

    def linearisation(self, q, qd, qdd, Omega, Omega_rate, accel=ZERO):
        """(R, K, C, M) of the free coordinates, the Jacobians in band form."""
        motion = (Omega, Omega_rate, accel)
        values = self.element_function(*self._element_inputs(q, qd, qdd, *motion))
        element = np.asarray(values[0])
        n = ELEMENT_COORDINATES
        # A mapped 16×16 output is 16 × (16·n_elements), element e in columns 16e..16e+15.
        matrices = [
            np.asarray(m).reshape(n, self.n_elements, n).transpose(1, 0, 2) for m in values[1:]
        ]
        total = np.bincount(self.element_dofs.ravel(), element.T.ravel(), minlength=self.n_dofs)
        body = [None, None, None]
        if self.body_function is not None:
            tip = slice(self.n_dofs - COORDINATES_PER_NODE, self.n_dofs)
            out = self.body_function(q[tip], qd[tip], qdd[tip], *motion)
            total[tip] += np.asarray(out[0]).ravel()
            body = [np.asarray(m) for m in out[1:]]
        bands = [self._band(m, b) for m, b in zip(matrices, body, strict=True)]
        return (total[self.free_dofs], *bands)

    def energies(self, q, qd, Omega) -> tuple[float, float]:
        """(T, U) of the rod and its tip body."""
        dofs = self.element_dofs
        values = self.element_energy_function(q[dofs].T, qd[dofs].T, np.asarray(Omega))
        T, U = (float(np.sum(np.asarray(x))) for x in values)
        if self.body_energy_function is not None:
            tip = slice(self.n_dofs - COORDINATES_PER_NODE, self.n_dofs)
            T += float(self.body_energy_function(q[tip], qd[tip], Omega))
        return T, U

    def tip(self, q: np.ndarray) -> tuple[float, float, float, float]:
        """(u, v, w, twist) of the tip: displacement from (R + L, 0, 0), hub frame, and the
        section's turn about the tangent from the tangent's twist-free frame."""
        node = q[-COORDINATES_PER_NODE:]
        t = node[3:6] / np.linalg.norm(node[3:6])
        D = np.array(material_frame(ca.DM(t), float(node[6])))
        u = node[0] - self.R - self.rod.beam.L
        return float(u), float(node[1]), float(node[2]), tip_twist(t, D)

    def tip_attitude(self, q: np.ndarray) -> tuple[float, float, float]:
        """(roll, pitch, yaw) of the tip's material section D in the hub frame: the
        intrinsic z-y'-x'' angles of D = Rz(yaw)·Ry(pitch)·Rx(roll), read off D's entries
        (the convention of the units' ``tip.attitude[1..3]``)."""
        node = q[-COORDINATES_PER_NODE:]
        t = node[3:6] / np.linalg.norm(node[3:6])
        D = np.array(material_frame(ca.DM(t), float(node[6])))
        roll = math.atan2(D[2, 1], D[2, 2])
        pitch = -math.asin(float(np.clip(D[2, 0], -1.0, 1.0)))
        return roll, pitch, math.atan2(D[1, 0], D[0, 0])

    def full(self, free_values: np.ndarray, clamp_values: np.ndarray) -> np.ndarray:
        vector = clamp_values.copy()
        vector[self.free_dofs] = free_values
        return vector


# --- statics and frequencies --------------------------------------------------------------


def static_state(
    mesh: RodMesh,
    *,
    Omega: tuple[float, float, float] = ZERO,
    accel: tuple[float, float, float] = ZERO,
    tip_load: np.ndarray | None = None,
    tolerance: float = 1e-12,
    max_iterations: int = 50,
) -> np.ndarray:
    """Full coordinates of the equilibrium in steady spin Ω (hub axes), the origin
    accelerated steadily by ``accel``, under a load
    ``tip_load`` on the tip node's eight coordinates (generalised forces: a force on
    r(L), a torque T about the axis on φ(L))."""
    q = mesh.undeformed()
    zero = np.zeros(mesh.n_dofs)
    load = np.zeros(COORDINATES_PER_NODE) if tip_load is None else np.asarray(tip_load, float)
    applied = np.zeros(mesh.n_dofs)
    applied[-COORDINATES_PER_NODE:] = load
    for _ in range(max_iterations):
        residual, K, _, _ = mesh.linearisation(q, zero, zero, Omega, ZERO, accel)
        residual = residual - applied[mesh.free_dofs]
        dense = _dense(K)
        step = np.linalg.solve(dense, -residual)
        q[mesh.free_dofs] += step
        if np.max(np.abs(step)) < tolerance * max(1.0, mesh.rod.beam.L):
            return q
    raise RuntimeError(f"static equilibrium did not converge in {max_iterations} iterations")


def _dense(matrix: BandedMatrix) -> np.ndarray:
    k = matrix.bandwidth
    n = matrix.band.shape[1]
    dense = np.zeros((n, n))
    for offset in range(-k, k + 1):
        values = matrix.band[k - offset]
        if offset >= 0:
            dense[np.arange(n - offset), np.arange(offset, n)] = values[offset:]
        else:
            dense[np.arange(-offset, n), np.arange(n + offset)] = values[: n + offset]
    return dense


def natural_frequencies(mesh: RodMesh, count: int = 10) -> np.ndarray:
    """The lowest ``count`` natural frequencies (rad/s) of the rod at rest, undeformed."""
    q = mesh.undeformed()
    zero = np.zeros(mesh.n_dofs)
    _, K, _, M = mesh.linearisation(q, zero, zero, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    eigenvalues = scipy.linalg.eigh(_dense(K), _dense(M), eigvals_only=True)
    return np.sqrt(np.maximum(eigenvalues[:count], 0.0))
