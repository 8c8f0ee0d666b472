"""Assumed modes and their modal integrals, all in the dimensionless coordinate ξ = x / L.

Bending uses the clamped-free Euler-Bernoulli eigenfunctions, written with decaying
exponentials so they stay accurate for high mode numbers (the textbook form
cosh − cos − σ(sinh − sin) loses every digit beyond the eighth mode). Axial uses the
fixed-free rod modes sin((2i − 1)πξ/2). Everything is tabulated once at composite
Gauss-Legendre points; modal integrals are then plain weighted sums (``integrate``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.optimize import brentq

from fmubeam.model.axial import axial_basis, axial_field

MAX_MODES = 40


@cache
def clamped_free_roots(count: int) -> tuple[float, ...]:
    """β_n of 1 + cos β cosh β = 0, written as cos β + 1/cosh β = 0 (no overflow)."""
    if not 1 <= count <= MAX_MODES:
        raise ValueError(f"number of bending modes must be 1..{MAX_MODES}, got {count}")

    def characteristic(beta: float) -> float:
        return np.cos(beta) + 1.0 / np.cosh(beta)

    roots = []
    for n in range(1, count + 1):
        guess = (2 * n - 1) * np.pi / 2
        roots.append(brentq(characteristic, guess - 0.5, guess + 0.5, xtol=1e-15, rtol=1e-15))
    return tuple(roots)


def bending_shapes(count: int, xi: np.ndarray) -> np.ndarray:
    """Clamped-free mode shapes and derivatives: array (4, count, len(xi)) of φ, φ', φ'', φ'''.

    Derivatives are with respect to ξ. Normalised so that φ(1) = ±2 as in the textbook form
    (the tip value of cosh − cos − σ(sinh − sin) is 2 with alternating sign).
    """
    xi = np.asarray(xi, dtype=float)
    out = np.empty((4, count, xi.size))
    for n, beta in enumerate(clamped_free_roots(count)):
        e_minus = np.exp(-beta)
        # σ = (cosh β + cos β)/(sinh β + sin β) and 1 − σ, both without cancellation.
        denominator = 1.0 + 2.0 * np.sin(beta) * e_minus - e_minus**2  # 2 e^{-β}(sinh β + sin β)
        one_minus_sigma_scaled = 2.0 * (np.sin(beta) - np.cos(beta) - e_minus) / denominator
        sigma = 1.0 - one_minus_sigma_scaled * e_minus
        grow = np.exp(beta * (xi - 1.0)) * one_minus_sigma_scaled  # e^{βξ}(1 − σ)
        decay = np.exp(-beta * xi) * (1.0 + sigma)  # e^{−βξ}(1 + σ)
        c, s = np.cos(beta * xi), np.sin(beta * xi)
        # φ = ½[e^{βξ}(1−σ) + e^{−βξ}(1+σ)] − cos βξ + σ sin βξ, and its derivatives.
        out[0, n] = 0.5 * (grow + decay) - c + sigma * s
        out[1, n] = beta * (0.5 * (grow - decay) + s + sigma * c)
        out[2, n] = beta**2 * (0.5 * (grow + decay) + c - sigma * s)
        out[3, n] = beta**3 * (0.5 * (grow - decay) - s - sigma * c)
    return out


# Deflections of the uniform clamped-free beam (EI = 1, L = 1) under a uniform and a linearly
# growing distributed load, as polynomial coefficients in ξ; they satisfy the clamped-free
# conditions v(0) = v'(0) = 0, v''(1) = v'''(1) = 0 like the modes.
STATIC_LOAD_SHAPES = (
    (0.0, 0.0, 1.0 / 4.0, -1.0 / 6.0, 1.0 / 24.0),
    (0.0, 0.0, 1.0 / 6.0, -1.0 / 12.0, 0.0, 1.0 / 120.0),
)


# The static deflections under a force and a moment at the tip, ξ²(3 − ξ)/6 and ξ²/2 (up to
# scale): what a body at the tip loads the beam with.
TIP_LOAD_SHAPES = ((0.0, 0.0, 3.0, -1.0), (0.0, 0.0, 1.0))


def corrected_bending_shapes(count: int, xi: np.ndarray, tip_loads: bool = False) -> np.ndarray:
    """Clamped-free modes with static-load corrections: array (4, count, len(xi)).

    For ``count`` >= 3 the last two functions are the static deflections under a uniform
    and a linearly growing load (:data:`STATIC_LOAD_SHAPES`), made orthogonal to the
    ``count`` − 2 modes and to each other in ∫₀¹ f g dξ and scaled to ∫₀¹ f² dξ = 1 (as the
    modes are), positive at the tip. The mode series of a deflection under a distributed
    load converges only like n⁻⁴ (its fourth derivative at the root does not vanish, so the
    boundary terms of the modes' expansion do not); the two load shapes supply what it
    misses. Fewer than three functions are modes only. ``tip_loads`` (a beam carrying a
    body at its tip) and ``count`` >= 4: the last four are the deflections under a tip
    force and a tip moment (:data:`TIP_LOAD_SHAPES`) and the two distributed loads, which
    together span the polynomials ξ², …, ξ⁵.
    """
    xi = np.asarray(xi, dtype=float)
    loads = STATIC_LOAD_SHAPES
    if tip_loads and count >= 4:
        loads = TIP_LOAD_SHAPES + STATIC_LOAD_SHAPES
    n_modes = count if count < 3 else count - len(loads)
    shapes = bending_shapes(max(n_modes, 1), xi)[:, :n_modes]
    if count < 3:
        return shapes
    quad = default_quadrature()
    previous_q = list(bending_shapes(max(n_modes, 1), quad.xi)[0][:n_modes])  # for projections
    previous = [shapes[:, j] for j in range(n_modes)]  # (4, points) each
    for coefficients in loads:
        polynomial = np.polynomial.Polynomial(coefficients)
        values = np.stack([polynomial.deriv(k)(xi) for k in range(4)])
        values_q = polynomial(quad.xi)
        for base_q, base in zip(list(previous_q), list(previous), strict=True):
            projection = np.dot(quad.w, values_q * base_q)
            values_q = values_q - projection * base_q
            values = values - projection * base
        scale = np.sign(values_q[-1]) / np.sqrt(np.dot(quad.w, values_q**2))
        previous_q.append(scale * values_q)
        previous.append(scale * values)
    return np.stack(previous, axis=1)


def axial_shapes(count: int, xi: np.ndarray, basis: str = "rod") -> np.ndarray:
    """Axial shapes: array (2, count, len(xi)) of ψ and ψ'.

    ``"rod"``: the fixed-free rod modes sin((2i−1)πξ/2), whose slopes all vanish at the tip.
    ``"complete"``: sin(iπξ/2), i = 1, 2, …, which contains the rod modes and also shapes
    with a tip slope. A strain u' + ½v'² must be able to vanish at the free tip where v'
    does not; with rod modes alone it cannot, the axial field then locks the bending
    (membrane locking) and the results converge only like 1/(number of axial modes).
    """
    if not 1 <= count <= MAX_MODES:
        raise ValueError(f"number of axial modes must be 1..{MAX_MODES}, got {count}")
    k = axial_basis(basis).wavenumbers(count)
    xi = np.asarray(xi, dtype=float)
    return np.stack([np.sin(np.outer(k, xi)), k[:, None] * np.cos(np.outer(k, xi))])


@dataclass(frozen=True)
class Quadrature:
    """Composite Gauss-Legendre rule on [0, 1]: points ``xi`` and weights ``w``."""

    xi: np.ndarray
    w: np.ndarray

    @staticmethod
    def composite(panels: int = 16, order: int = 12) -> Quadrature:
        nodes, weights = np.polynomial.legendre.leggauss(order)
        edges = np.linspace(0.0, 1.0, panels + 1)
        half = np.diff(edges) / 2
        mid = (edges[:-1] + edges[1:]) / 2
        xi = (mid[:, None] + half[:, None] * nodes[None, :]).ravel()
        w = (half[:, None] * weights[None, :]).ravel()
        return Quadrature(xi, w)


@cache
def default_quadrature() -> Quadrature:
    return Quadrature.composite()


def cumulative_integral(function, xi: np.ndarray, order: int = 24) -> np.ndarray:
    """∫₀^ξ f(η) dη at each ξ, by Gauss-Legendre on [0, ξ]; ``function`` maps arrays to arrays
    with the integration variable on the last axis."""
    nodes, weights = np.polynomial.legendre.leggauss(order)
    eta = 0.5 * xi[:, None] * (nodes[None, :] + 1.0)  # (points, order)
    values = function(eta.ravel())
    values = values.reshape(*values.shape[:-1], xi.size, order)
    return np.einsum("...pk,k->...p", values, weights) * 0.5 * xi


def tail_integral(function, xi: np.ndarray, order: int = 24) -> np.ndarray:
    """∫_ξ^1 f(η) dη at each ξ."""
    nodes, weights = np.polynomial.legendre.leggauss(order)
    eta = xi[:, None] + 0.5 * (1.0 - xi[:, None]) * (nodes[None, :] + 1.0)
    values = function(eta.ravel())
    values = values.reshape(*values.shape[:-1], xi.size, order)
    return np.einsum("...pk,k->...p", values, weights) * 0.5 * (1.0 - xi)


@dataclass(frozen=True)
class Modes:
    """How many assumed modes each displacement gets.

    ``axial`` is ignored by formulations without an axial coordinate; ``outofplane = 0``
    gives a planar model (no w, no out-of-plane loads); ``torsion`` twist functions
    (with both bending planes and a beam with ``GJ``: exact in ``exact``, linear modes in
    the modal formulations; 0: torsionally rigid). ``axial_basis`` and
    ``axial_field`` say how the axial field is discretised and whether its coordinates are
    states (registered in :mod:`fmubeam.model.axial`; "auto" picks, per formulation,
    what :func:`fmubeam.model.pointwise.axial_treatment` documents).
    """

    inplane: int = 4
    outofplane: int = 0
    axial: int = 1
    torsion: int = 0
    axial_basis: str = "auto"
    axial_field: str = "auto"

    def __post_init__(self) -> None:
        axial_basis(self.axial_basis)  # a ValueError naming the allowed ones
        axial_field(self.axial_field)
        for key in ("inplane", "outofplane", "axial", "torsion"):
            value = getattr(self, key)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ValueError(f"number of {key} modes must be an integer, got {value!r}")
            if not 0 <= value <= MAX_MODES:
                raise ValueError(f"number of {key} modes must be 0..{MAX_MODES}, got {value}")
        if self.inplane + self.outofplane == 0:
            raise ValueError("a beam model needs at least one bending mode (inplane or outofplane)")
