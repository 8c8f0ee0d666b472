"""Hub motion: the prescribed spin profiles and the description of how the hub moves.

``HubMotion.kind`` names a registered :class:`HubKind` (:data:`HUB_KINDS`), each a class
that owns its scene keys, checks, profile parameters and motion; the kinds are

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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import casadi as ca
import numpy as np

from fmubeam.model.contract import Variable
from fmubeam.model.mount import Mount

if TYPE_CHECKING:
    from fmubeam.model.beam import BeamProperties


@dataclass(frozen=True)
class SteadySpin:
    """Where a kind of hub holds a steady spin ω (for a linearisation): the parameters,
    inputs and states to set, and the parameter whose value is the time from which the
    spin is steady (None: from t = 0)."""

    parameters: dict[str, float] = field(default_factory=dict)
    inputs: dict[str, float] = field(default_factory=dict)
    states: dict[str, float] = field(default_factory=dict)
    time_parameter: str | None = None


class HubKind:
    """A kind of hub motion (``[hub] kind = NAME``): its own scene keys, checks, the
    parameters of its prescribed profile and the planar motion it gives the beam.
    Each kind is one subclass, registered in :data:`HUB_KINDS` by :func:`register`."""

    name: ClassVar[str]
    keys: ClassVar[tuple[str, ...]] = ()  # its [hub] keys besides kind, J and R
    planar: ClassVar[bool] = True  # spin about z only (False: three-axis base motion)
    prescribed: ClassVar[bool] = False  # θ(t), ω(t) closed forms: outputs hub.theta, hub.omega
    free: ClassVar[bool] = False  # spin angle and rate are states, the torque an input
    theta_state: ClassVar[bool] = False  # the unit integrates θ from the ω input
    rate_is_alpha: ClassVar[bool] = False  # dω/dt is the motion's α (prescribed or input)
    spins_up: ClassVar[bool] = False  # a spin-up over T_s: the default stop time is 2 T_s
    mountable: ClassVar[bool] = False  # the beam's root may sit anywhere on a bus
    spin_parameter: ClassVar[str] = "spinup.Omega_s"  # the parameter of its (final) spin rate

    def check(self, hub: HubMotion) -> None:
        """Raise ValueError for settings this kind does not allow."""
        if hub.drive != INPUT_DRIVE.name:
            raise ValueError(f"drive = {hub.drive!r} applies to a free hub, not {self.name!r}")

    def profile_parameters(self, hub: HubMotion) -> tuple[str, ...]:
        """The parameters of the prescribed profile the unit computes (none by default)."""
        return ()

    def final_rate_parameter(self, hub: HubMotion) -> str | None:
        """The parameter of the profile's final spin rate, None without a profile."""
        return None

    def nominal_spin(self, hub: HubMotion) -> float:
        """The spin rate a steady axial load is taken at."""
        return hub.Omega_s

    def default_stop_time(self, hub: HubMotion) -> float:
        return 2 * hub.T_s if self.spins_up else 10.0

    def planar_motion(self, t: ca.MX, u: ca.MX, value: dict[str, ca.MX]):
        """(θ, ω, ω̇) about z from time, the inputs ``u`` and the profile's parameters."""
        zero = ca.MX(0)
        return zero, zero, zero

    def alpha_rate(self, t: ca.MX, alpha: ca.MX) -> ca.MX:
        """dα/dt of the motion's α (an input's own rate is unknown: zero)."""
        return ca.MX.zeros(alpha.sparsity())

    def inputs(self, hub: HubMotion) -> tuple[Variable, ...]:
        """The unit's inputs of this kind of motion (none for a prescribed one)."""
        return ()

    def steady_spin(self, spin: float) -> SteadySpin:
        raise NotImplementedError


HUB_KINDS: dict[str, HubKind] = {}


def register(kind: type[HubKind]) -> HubKind:
    """Register a kind of hub motion under its name; the one instance is returned."""
    if kind.name in HUB_KINDS:
        raise ValueError(f"hub kind {kind.name!r} is registered twice")
    HUB_KINDS[kind.name] = kind()
    return HUB_KINDS[kind.name]


def hub_kind(name: str) -> HubKind:
    """The registered kind ``name``, or a ValueError listing the kinds."""
    try:
        return HUB_KINDS[name]
    except KeyError:
        raise ValueError(f"unknown hub motion {name!r}; allowed: {', '.join(HUB_KINDS)}") from None


@dataclass(frozen=True)
class Drive:
    """What drives a free hub: its torque input only, or that plus the rigid spin-up
    torque the unit computes from its own parameters (:func:`rigid_spinup_torque`)."""

    name: str
    adds_rigid_torque: bool
    description: str

    def profile_parameters(self) -> tuple[str, ...]:
        return ("spinup.Omega_s", "spinup.T_s") if self.adds_rigid_torque else ()

    def final_rate_parameter(self) -> str | None:
        return "spinup.Omega_s" if self.adds_rigid_torque else None


INPUT_DRIVE = Drive("input", False, "its torque input only")
SPINUP_DRIVE = Drive("spinup", True, "its torque input plus the rigid spin-up torque")
DRIVES_BY_NAME: dict[str, Drive] = {d.name: d for d in (INPUT_DRIVE, SPINUP_DRIVE)}


@register
class SpinUp(HubKind):
    """Kane's smooth spin-up to ``Omega_s`` over ``T_s``, then steady."""

    name = "spinup"
    keys = ("Omega_s", "T_s")
    prescribed = rate_is_alpha = spins_up = True

    def profile_parameters(self, hub: HubMotion) -> tuple[str, ...]:
        return ("spinup.Omega_s", "spinup.T_s")

    def final_rate_parameter(self, hub: HubMotion) -> str | None:
        return "spinup.Omega_s"

    def planar_motion(self, t, u, value):
        return kane_spinup(t, value["spinup.Omega_s"], value["spinup.T_s"])

    def alpha_rate(self, t, alpha):
        return ca.jtimes(alpha, t, ca.MX(1))

    def steady_spin(self, spin: float) -> SteadySpin:
        return SteadySpin(parameters={"spinup.Omega_s": spin}, time_parameter="spinup.T_s")


@register
class Constant(HubKind):
    """Steady spin at ``hub.Omega`` from t = 0."""

    name = "constant"
    keys = ("Omega",)
    prescribed = True
    spin_parameter = "hub.Omega"

    def profile_parameters(self, hub: HubMotion) -> tuple[str, ...]:
        return ("hub.Omega",)

    def final_rate_parameter(self, hub: HubMotion) -> str | None:
        return "hub.Omega"

    def nominal_spin(self, hub: HubMotion) -> float:
        return hub.Omega

    def planar_motion(self, t, u, value):
        return value["hub.Omega"] * t, value["hub.Omega"], ca.MX(0)

    def steady_spin(self, spin: float) -> SteadySpin:
        return SteadySpin(parameters={"hub.Omega": spin})


@register
class Input(HubKind):
    """Planar spin rate and acceleration as the inputs ``hub.omega``, ``hub.alpha``."""

    name = "input"
    keys = ("Omega_s",)  # Omega_s: the nominal spin rate of likins' steady load
    theta_state = rate_is_alpha = True

    def planar_motion(self, t, u, value):
        return ca.MX(0), u[0], u[1]

    def inputs(self, hub: HubMotion) -> tuple[Variable, ...]:
        return (
            Variable("hub.omega", 0.0, "rad/s", "hub spin rate"),
            Variable(
                "hub.alpha", 0.0, "rad/s2", "hub spin acceleration", derivative_of="hub.omega"
            ),
        )

    def steady_spin(self, spin: float) -> SteadySpin:
        return SteadySpin(inputs={"hub.omega": spin})


@register
class Input3d(HubKind):
    """General base motion as the nine inputs ``hub.omega/alpha/accel[1..3]``."""

    name = "input3d"
    keys = ("Omega_s",)
    planar = False
    rate_is_alpha = mountable = True

    def inputs(self, hub: HubMotion) -> tuple[Variable, ...]:
        return motion_inputs(
            "hub angular velocity",
            "hub angular acceleration",
            "inertial acceleration of the hub origin, hub axis",
        )

    def steady_spin(self, spin: float) -> SteadySpin:
        return SteadySpin(inputs={"hub.omega[3]": spin})


@register
class Free(HubKind):
    """Spin angle and rate as states, ``hub.torque`` an input, ``hub.J`` > 0."""

    name = "free"
    keys = ("Omega_s", "T_s", "drive")  # T_s: the default stop time is 2 T_s
    free = spins_up = True

    def check(self, hub: HubMotion) -> None:
        if hub.J <= 0:
            raise ValueError(f"a free hub needs an inertia J > 0, got {hub.J!r}")

    def profile_parameters(self, hub: HubMotion) -> tuple[str, ...]:
        return hub.drive_type.profile_parameters()

    def final_rate_parameter(self, hub: HubMotion) -> str | None:
        return hub.drive_type.final_rate_parameter()

    def inputs(self, hub: HubMotion) -> tuple[Variable, ...]:
        besides = " besides the rigid spin-up torque" if hub.drive_type.adds_rigid_torque else ""
        return (Variable("hub.torque", 0.0, "N.m", f"torque applied to the hub{besides}"),)

    def steady_spin(self, spin: float) -> SteadySpin:
        return SteadySpin(states={"hub.theta": 0.0, "hub.omega": spin})


KINDS = tuple(HUB_KINDS)
DRIVES = tuple(DRIVES_BY_NAME)
SPINUP = HUB_KINDS["spinup"]


@dataclass(frozen=True)
class HubMotion:
    """How the hub moves, with the default values of its parameters. ``kind`` names a
    registered :class:`HubKind` (:attr:`type`), ``drive`` a :class:`Drive`."""

    kind: str = SpinUp.name
    Omega_s: float = 4.0
    T_s: float = 15.0
    Omega: float = 4.0
    J: float = 0.0
    R: float = 0.0
    drive: str = INPUT_DRIVE.name
    mount: Mount | None = None

    def __post_init__(self) -> None:
        kind = hub_kind(self.kind)
        if self.drive not in DRIVES_BY_NAME:
            raise ValueError(f"unknown drive {self.drive!r}; allowed: {', '.join(DRIVES)}")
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
        kind.check(self)
        if self.mount is not None:
            if not isinstance(self.mount, Mount):
                raise TypeError(f"hub mount must be a Mount or None, got {self.mount!r}")
            if not kind.mountable:
                allowed = ", ".join(k.name for k in HUB_KINDS.values() if k.mountable)
                raise ValueError(
                    f"a mount needs the bus's motion as inputs: hub kind {allowed}, "
                    f"got {self.kind!r}"
                )

    @property
    def type(self) -> HubKind:
        """The registered kind of this motion."""
        return HUB_KINDS[self.kind]

    @property
    def drive_type(self) -> Drive:
        return DRIVES_BY_NAME[self.drive]

    @property
    def planar(self) -> bool:
        return self.type.planar

    @property
    def profile_parameters(self) -> tuple[str, ...]:
        """The parameters of the prescribed profile the unit computes: a spin-up's (also
        of a free hub driven by the rigid spin-up torque), a constant spin's, or none."""
        return self.type.profile_parameters(self)

    @property
    def final_rate_parameter(self) -> str | None:
        return self.type.final_rate_parameter(self)

    @property
    def default_stop_time(self) -> float:
        return self.type.default_stop_time(self)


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
