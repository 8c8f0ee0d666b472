"""Beam properties and the presets of the classic spin-up cases.

Properties per unit length may vary along the beam: each one is a scale (the value at the
root, a runtime parameter of every unit) times a polynomial shape in ξ = x / L whose
coefficients are fixed when the model is built (``shape = (1.0,)`` is uniform).

An appendage is more than a bare beam: ``tip`` is a rigid body at its free end
(:class:`~fmubeam.model.tip.TipBody`) and ``damping`` its structural damping
(:class:`Damping`). Either, where given, makes its values runtime parameters of the model
(zero values included); where None, the model has no such terms at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fmubeam.model.tip import TipBody

UNIFORM: tuple[float, ...] = (1.0,)


def check_positive(name: str, value: float) -> float:
    """``value`` as a float, or a ValueError naming ``name`` when it is not a finite number > 0."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def _check_shape(name: str, coefficients: tuple[float, ...]) -> tuple[float, ...]:
    coefficients = tuple(float(c) for c in coefficients)
    if not coefficients or not all(math.isfinite(c) for c in coefficients):
        raise ValueError(f"shape of {name} must be finite polynomial coefficients in x/L")
    xi = np.linspace(0.0, 1.0, 201)
    if np.any(np.polynomial.polynomial.polyval(xi, coefficients) <= 0.0):
        raise ValueError(f"shape of {name} must stay > 0 along the beam, got {coefficients}")
    return coefficients


@dataclass(frozen=True)
class Damping:
    """Kelvin–Voigt damping of the bending: the bending moment is EI (κ + η κ̇).

    Why this model: it acts on the curvature the formulation's own bending energy is made
    of, so it means the same in every formulation; a rigid rotation and a steady
    deflection (the centrifugal stretch, a steady load) have κ̇ = 0 and are not damped,
    and the hub never feels it. Each bending mode of the non-rotating beam, bare or with a
    tip body centred on its axis, decays at ζω = η ω²/2, i.e. its damping ratio is
    ζ = η ω/2: a ratio ζ at a frequency ω is η = 2ζ/ω (:meth:`from_ratio`); a body off
    the axis couples bending and axial motion, and the rate then holds only approximately.
    The axial strain is not damped: its modes, two orders of magnitude above the bending
    ones, would be overdamped by the same η into real eigenvalues near −η ω², which
    explicit solvers step through only at a far smaller step, and a quasi-static axial
    field has no rate to damp.
    """

    eta: float = 0.0  # retardation time [s]

    def __post_init__(self) -> None:
        eta = self.eta
        if isinstance(eta, bool) or not isinstance(eta, int | float):
            raise ValueError(f"damping eta must be a number, got {eta!r}")
        if not math.isfinite(eta) or eta < 0:
            raise ValueError(f"damping eta must be finite and >= 0, got {eta!r}")
        object.__setattr__(self, "eta", float(eta))

    @classmethod
    def from_ratio(cls, ratio: float, frequency: float) -> Damping:
        """The η that gives damping ratio ``ratio`` at ``frequency`` [rad/s] (η = 2ζ/ω)."""
        if not (math.isfinite(frequency) and frequency > 0):
            raise ValueError(f"damping frequency must be a number > 0 rad/s, got {frequency!r}")
        if not (math.isfinite(ratio) and ratio >= 0):
            raise ValueError(f"damping ratio must be a number >= 0, got {ratio!r}")
        return cls(eta=2.0 * ratio / frequency)


@dataclass(frozen=True)
class BeamProperties:
    """A straight cantilever beam, clamped at the hub.

    ``EI`` is the in-plane (chordwise, v) bending stiffness EI_z; ``EI_w`` the out-of-plane
    (flapwise, w) stiffness EI_y, equal to ``EI`` unless given. ``GJ`` [N·m²] the
    torsional stiffness and ``rhoIp`` [kg·m] the torsional inertia per unit length, both
    or neither: None leaves the beam torsionally rigid (torsion takes ``Modes.torsion``
    twist functions: exact in ``exact``, linear modes in the modal formulations).
    """

    L: float
    rhoA: float
    EI: float
    EA: float
    EI_w: float | None = None
    GJ: float | None = None
    rhoIp: float | None = None
    rhoA_shape: tuple[float, ...] = UNIFORM
    EI_shape: tuple[float, ...] = UNIFORM
    EA_shape: tuple[float, ...] = UNIFORM
    name: str = "custom"
    tip: TipBody | None = None
    damping: Damping | None = None

    def __post_init__(self) -> None:
        for key in ("L", "rhoA", "EI", "EA"):
            object.__setattr__(
                self, key, check_positive(f"beam property {key}", getattr(self, key))
            )
        ei_w = self.EI if self.EI_w is None else check_positive("beam property EI_w", self.EI_w)
        object.__setattr__(self, "EI_w", ei_w)
        if (self.GJ is None) != (self.rhoIp is None):
            raise ValueError(
                f"beam GJ and rhoIp come together (torsion) or not at all (torsionally rigid), "
                f"got GJ = {self.GJ!r}, rhoIp = {self.rhoIp!r}"
            )
        for key in ("GJ", "rhoIp"):
            if getattr(self, key) is not None:
                object.__setattr__(
                    self, key, check_positive(f"beam property {key}", getattr(self, key))
                )
        for key in ("rhoA_shape", "EI_shape", "EA_shape"):
            object.__setattr__(self, key, _check_shape(key, getattr(self, key)))
        if self.tip is not None and not isinstance(self.tip, TipBody):
            raise TypeError(f"beam tip must be a TipBody or None, got {self.tip!r}")
        if self.damping is not None and not isinstance(self.damping, Damping):
            raise TypeError(f"beam damping must be a Damping or None, got {self.damping!r}")

    @property
    def uniform(self) -> bool:
        return self.rhoA_shape == UNIFORM and self.EI_shape == UNIFORM and self.EA_shape == UNIFORM

    @property
    def mass(self) -> float:
        """Total mass (kg)."""
        integral = np.polynomial.polynomial.polyval(
            1.0, np.polynomial.polynomial.polyint(self.rhoA_shape)
        )
        return self.rhoA * self.L * float(integral)

    def first_bending_frequency(self) -> float:
        """First clamped-free bending frequency of the uniform beam, rad/s."""
        return 1.875104068711961**2 * math.sqrt(self.EI / (self.rhoA * self.L**4))

    def first_axial_frequency(self) -> float:
        """First fixed-free axial frequency of the uniform bar, rad/s."""
        return 0.5 * math.pi * math.sqrt(self.EA / (self.rhoA * self.L**2))

    def with_values(self, **changes: float) -> BeamProperties:
        return replace(self, **changes)


def from_section(L: float, rho: float, E: float, A: float, I: float, name: str) -> BeamProperties:  # noqa: E741
    """The uniform beam of length ``L`` [m] made of a material of density ``rho`` [kg/m³]
    and Young's modulus ``E`` [Pa] with a cross-section of area ``A`` [m²] and second
    moment ``I`` [m⁴]: ρA, EI and EA computed from the data, not rounded by hand (at the
    micrometre level a rounded ρA alone moves the tip by several µm over a spin-up)."""
    return BeamProperties(L=L, rhoA=rho * A, EI=E * I, EA=E * A, name=name)


PRESETS: dict[str, BeamProperties] = {
    # Kane, Ryan & Banerjee (1987), the spin-up beam used by later studies: ρ = 3000 kg/m³,
    # E = 7e10 Pa, A = 4e-4 m², I = 2e-7 m⁴ (ρA = 1.2 kg/m, EI = 1.4e4 N·m², EA = 2.8e7 N).
    "kane1987": from_section(L=10.0, rho=3000.0, E=7e10, A=4e-4, I=2e-7, name="kane1987"),
    # Wu & Haug (1988): aluminium, ρ = 2766.67 kg/m³, E = 6.8952e10 Pa, A = 7.2968e-5 m²,
    # I = 8.2189e-9 m⁴ (ρA = 0.2018784 kg/m, EI = 566.709 N·m², EA = 5.031290e6 N).
    "wu_haug1988": from_section(
        L=8.0, rho=2766.67, E=6.8952e10, A=7.2968e-5, I=8.2189e-9, name="wu_haug1988"
    ),
}


def preset(name: str) -> BeamProperties:
    """A named beam of the benchmark cases (Kane, Ryan & Banerjee's; Wu & Haug's)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown beam preset {name!r}; presets are: {', '.join(sorted(PRESETS))}"
        ) from None
