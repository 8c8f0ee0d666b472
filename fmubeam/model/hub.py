"""Hub motion: the prescribed spin profiles and the description of how the hub moves.

``HubMotion.kind`` is one of

- ``"spinup"``: Kane's smooth spin-up, ω(t) = (Ω_s/T_s)[t − (T_s/2π) sin(2πt/T_s)] for
  t < T_s and Ω_s after, parameters ``spinup.Omega_s`` and ``spinup.T_s``;
- ``"constant"``: steady spin at ``hub.Omega``;
- ``"input"``: planar spin rate and acceleration as unit inputs ``hub.omega``, ``hub.alpha``;
- ``"input3d"``: general base motion as inputs: angular velocity ``hub.omega[1..3]``,
  angular acceleration ``hub.alpha[1..3]`` and origin acceleration ``hub.accel[1..3]``
  (inertial acceleration of the hub origin, hub-frame components);
- ``"free"``: the spin angle and rate are states, ``hub.torque`` is an input and the hub
  inertia ``hub.J`` a parameter. With ``drive = "spinup"`` the unit adds to that input
  the rigid spin-up torque (:func:`rigid_spinup_torque`: J + ∫ρA(R + x)² dx times Kane's
  ω̇(t), parameters
  ``spinup.Omega_s`` and ``spinup.T_s``), computed from its own parameters, so a hub
  of another inertia (``hub.J`` set at run time) still spins up to Ω_s.

``mount`` (``"input3d"`` only) puts the beam's root anywhere on a three-axis bus
(:mod:`fmubeam.model.mount`): the inputs are then the bus's motion and the loads come back
in bus axes about the bus's reference point.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from fmubeam.model.contract import Variable
from fmubeam.model.mount import Mount

if TYPE_CHECKING:
    from fmubeam.model.beam import BeamProperties

KINDS = ("spinup", "constant", "input", "input3d", "free")
DRIVES = ("input", "spinup")  # a free hub's torque: its input only, or plus the rigid spin-up


@dataclass(frozen=True)
class HubMotion:
    """How the hub moves, with the default values of its parameters."""

    kind: str = "spinup"
    Omega_s: float = 4.0
    T_s: float = 15.0
    Omega: float = 4.0
    J: float = 0.0
    R: float = 0.0
    drive: str = "input"
    mount: Mount | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown hub motion {self.kind!r}; allowed: {', '.join(KINDS)}")
        if self.drive not in DRIVES:
            raise ValueError(f"unknown drive {self.drive!r}; allowed: {', '.join(DRIVES)}")
        if self.drive != "input" and self.kind != "free":
            raise ValueError(f"drive = {self.drive!r} applies to a free hub, not {self.kind!r}")
        for key in ("Omega_s", "T_s", "Omega", "J", "R"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(f"hub motion {key} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"hub motion {key} must be finite, got {value!r}")
        if self.T_s <= 0:
            raise ValueError(f"spin-up time T_s must be > 0, got {self.T_s!r}")
        if self.J < 0 or self.R < 0:
            raise ValueError("hub inertia J and radius R must be >= 0")
        if self.kind == "free" and self.J <= 0:
            raise ValueError(f"a free hub needs an inertia J > 0, got {self.J!r}")
        if self.mount is not None:
            if not isinstance(self.mount, Mount):
                raise TypeError(f"hub mount must be a Mount or None, got {self.mount!r}")
            if self.kind != "input3d":
                raise ValueError(
                    f"a mount needs the bus's motion as inputs: hub kind 'input3d', "
                    f"got {self.kind!r}"
                )

    @property
    def planar(self) -> bool:
        return self.kind != "input3d"

    @property
    def profile(self) -> str | None:
        """The prescribed profile the motion follows: ``"spinup"`` (a prescribed spin-up,
        or a free hub driven by the rigid spin-up torque), ``"constant"``, or None."""
        if self.kind in ("spinup", "constant"):
            return self.kind
        return "spinup" if self.drive == "spinup" else None


def motion_inputs(rate: str, acceleration: str, origin: str) -> tuple[Variable, ...]:
    """The nine inputs of a 3D base motion, ``hub.omega[1..3]``, ``hub.alpha[1..3]`` and
    ``hub.accel[1..3]``, described as ``rate``, ``acceleration`` and ``origin`` + axis;
    ``hub.alpha[i]`` is the time derivative of ``hub.omega[i]``."""
    groups = (
        ("omega", "rad/s", rate, None),
        ("alpha", "rad/s2", acceleration, "omega"),
        ("accel", "m/s2", origin, None),
    )
    return tuple(
        Variable(
            f"hub.{name}[{i}]",
            0.0,
            unit,
            f"{text} {i}",
            derivative_of=None if of is None else f"hub.{of}[{i}]",
        )
        for name, unit, text, of in groups
        for i in (1, 2, 3)
    )


def kane_spinup(t, Omega_s, T_s):
    """Kane's spin-up profile: (θ, ω, ω̇) at time ``t``; numbers, arrays or CasADi symbols."""
    symbolic = any(isinstance(a, ca.MX | ca.SX) for a in (t, Omega_s, T_s))
    if symbolic:
        where, sin, cos, pi = ca.if_else, ca.sin, ca.cos, ca.pi
    else:
        where, sin, cos, pi = np.where, np.sin, np.cos, np.pi
        t = np.asarray(t, dtype=float)
    phase = 2 * pi * t / T_s
    during = t < T_s
    theta = where(
        during,
        Omega_s / T_s * (t**2 / 2 + (T_s / (2 * pi)) ** 2 * (cos(phase) - 1)),
        Omega_s * (t - T_s / 2),
    )
    omega = where(during, Omega_s / T_s * (t - T_s / (2 * pi) * sin(phase)), Omega_s)
    alpha = where(during, Omega_s / T_s * (1 - cos(phase)), 0.0)
    return theta, omega, alpha


def beam_inertia(L, rhoA, R, rhoA_shape: tuple[float, ...] = (1.0,)):
    """∫₀ᴸ ρA(x)(R + x)² dx: the straight beam about the spin axis, with
    ρA(x) = rhoA · Σ c_k (x/L)^k (``rhoA_shape`` = c). Exact; numbers or CasADi symbols,
    so a unit computes it from its own parameters."""
    moment = sum(
        c * (R**2 / (k + 1) + 2 * R * L / (k + 2) + L**2 / (k + 3))
        for k, c in enumerate(rhoA_shape)
    )
    return rhoA * L * moment


def rigid_inertia(beam: BeamProperties, hub: HubMotion) -> float:
    """J + ∫₀ᴸ ρA(x)(R + x)² dx: the hub and the undeformed beam about the spin axis."""
    return hub.J + float(beam_inertia(beam.L, beam.rhoA, hub.R, beam.rhoA_shape))


def rigid_spinup_torque(
    beam: BeamProperties, hub: HubMotion, Omega_s: float | None = None, T_s: float | None = None
):
    """τ(t) = (:func:`rigid_inertia`) · ω̇_Kane(t): the torque that spins the rigid hub and
    beam along Kane's profile to Ω_s in T_s (the hub's unless given), zero after T_s; a
    function of numbers or arrays of time. A free hub with ``drive = "spinup"`` computes
    the same torque inside the unit."""
    inertia = rigid_inertia(beam, hub)
    Omega_s = hub.Omega_s if Omega_s is None else Omega_s
    T_s = hub.T_s if T_s is None else T_s

    def torque(t):
        alpha = kane_spinup(t, Omega_s, T_s)[2]
        return float(inertia * alpha) if np.ndim(alpha) == 0 else inertia * alpha

    return torque
