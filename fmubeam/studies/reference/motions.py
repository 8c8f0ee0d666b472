"""Prescribed three-axis hub motions and the 3D cases the rod reference and the units share.

A :class:`BaseMotion` is the hub's angular velocity ω(t), angular acceleration α(t) = ω̇
and the inertial acceleration a(t) of its origin, all in hub axes, as closed forms of time
that take numbers, arrays or CasADi symbols alike. The same closed forms drive the 3D rod
(:meth:`BaseMotion.rates`) and a unit built with the general hub motion (hub kind
``input3d``): :meth:`BaseMotion.prescribe` puts them in place of the unit's nine inputs, so
the model integrates the motion itself, without the held or interpolated samples a
co-simulation feeds it (whose lag would be larger than the errors compared).

:func:`cases_3d` names the 3D cases of the time-response table (``docs/validation.md``):
a spin-up while rolling about the beam, the shipped base-motion scene, and Kane's boom
with a 5 kg panel 0.5 m off its axis on the spin-up and on a rest-to-rest slew, each for a
closed tube (GJ = EI/1.3), an open section (GJ = EI/10) and the open section with
EI_y = 10 EI_z. The first two have no panel and a torsionally rigid section without rotary
inertia (:func:`rigid_section`), the beam of the units without torsion.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from functools import partial

import casadi as ca
import numpy as np

from fmubeam.model.assembly import build_model
from fmubeam.model.beam import BeamProperties, preset
from fmubeam.model.contract import Model
from fmubeam.model.hub import HubMotion, kane_spinup
from fmubeam.model.modes import Modes
from fmubeam.model.outputs import available_outputs
from fmubeam.model.tip import TipBody
from fmubeam.studies.reference.rod import Rod
from fmubeam.studies.reference.rod_run import HubRates, RodResult, cached_converged_rod

Signal = Callable[[object], object]  # t (number, array or CasADi) → value of the same kind
GROUPS = ("omega", "alpha", "accel")


def _where(condition, yes, no):
    if isinstance(condition, ca.MX | ca.SX):
        return ca.if_else(condition, yes, no)
    return np.where(condition, yes, no)


def _sin_cos(t):
    return (ca.sin, ca.cos) if isinstance(t, ca.MX | ca.SX) else (np.sin, np.cos)


def spinup_rate(t, Omega_s: float, T_s: float, derivative: bool = False):
    """Kane's spin-up rate ω(t) to ``Omega_s`` over ``T_s`` (or its rate ω̇)."""
    _, omega, alpha = kane_spinup(t, Omega_s, T_s)
    return alpha if derivative else omega


def slew_rate(t, angle: float, duration: float, derivative: bool = False):
    """A rest-to-rest slew by ``angle`` in ``duration``: ω = (A/T)(1 − cos 2πt/T) for
    t < T and zero after, its rate (A/T)(2π/T) sin 2πt/T; both continuous."""
    sin, cos = _sin_cos(t)
    phase = 2 * math.pi * t / duration
    if derivative:
        value = angle / duration * (2 * math.pi / duration) * sin(phase)
    else:
        value = angle / duration * (1 - cos(phase))
    return _where(t < duration, value, 0.0 * t)


def _zero(t):
    return 0.0 * t if isinstance(t, ca.MX | ca.SX) else np.zeros(np.shape(t))


@dataclass(frozen=True)
class BaseMotion:
    """The hub's motion as ``signals``: input name (``hub.omega[i]``, ``hub.alpha[i]``,
    ``hub.accel[i]``, i = 1..3) → closed form of time; a missing name is zero."""

    signals: Mapping[str, Signal]

    def __post_init__(self) -> None:
        allowed = {f"hub.{g}[{i}]" for g in GROUPS for i in (1, 2, 3)}
        unknown = sorted(set(self.signals) - allowed)
        if unknown:
            raise ValueError(
                f"a base motion has no signals {unknown}; allowed: hub.omega[i], "
                "hub.alpha[i], hub.accel[i] for i = 1, 2, 3"
            )

    def signal(self, name: str) -> Signal:
        return self.signals.get(name, _zero)

    def rates(self) -> HubRates:
        """t → (ω, α, a) as arrays, for :func:`~fmubeam.studies.reference.rod_run.simulate_rod`."""

        def rates(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return tuple(
                np.array([float(self.signal(f"hub.{g}[{i}]")(t)) for i in (1, 2, 3)])
                for g in GROUPS
            )

        return rates

    def prescribe(self, model: Model) -> Model:
        """``model`` (hub kind ``input3d``, without a mount) with its nine inputs replaced
        by the closed forms of time: a model without inputs."""
        names = [v.name for v in model.inputs]
        expected = [f"hub.{g}[{i}]" for g in GROUPS for i in (1, 2, 3)]
        if sorted(names) != sorted(expected):
            raise ValueError(
                f"a base motion is prescribed to a model whose inputs are {expected} "
                f"(hub kind 'input3d', no mount), not {names}"
            )
        values = ca.vertcat(*[self.signal(name)(model.t) for name in names])
        xdot, y = ca.substitute([model.xdot, model.y], [model.u], [values])
        return replace(model, u=ca.MX.sym("u", 0), inputs=(), xdot=xdot, y=y, origin=None)


def rotation(axis: tuple[float, float, float], rate: Callable) -> BaseMotion:
    """Rotation about a fixed hub ``axis`` (normalised here) at ``rate(t, derivative=...)``,
    the origin at rest."""
    n = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    signals: dict[str, Signal] = {}
    for i, component in enumerate(n, start=1):
        if component:
            signals[f"hub.omega[{i}]"] = partial(_scaled, rate, component, False)
            signals[f"hub.alpha[{i}]"] = partial(_scaled, rate, component, True)
    return BaseMotion(signals)


def _scaled(rate: Callable, factor: float, derivative: bool, t):
    return factor * rate(t, derivative=derivative)


@dataclass(frozen=True)
class Case3d:
    """One 3D case: the ``rod`` (beam, tip body, GJ, ρI_p) clamped at ``R`` on a hub moving
    by ``motion`` over 0–``t_end`` s; ``torsion``: whether its twist is part of the case
    (False: a torsionally stiff rod stands for the rigid section of the units);
    ``nominal_spin``: the spin rate about z the motion ends at."""

    name: str
    rod: Rod
    motion: BaseMotion
    t_end: float
    R: float = 0.0
    torsion: bool = True
    nominal_spin: float = 4.0  # the final spin rate (likins' steady load is taken at it)

    @property
    def hub(self) -> HubMotion:
        return HubMotion(kind="input3d", R=self.R, Omega_s=self.nominal_spin)

    def reference(self, cache_dir=None) -> RodResult:
        """The converged rod (levels :data:`LEVELS`, output every 0.05 s), from the cache
        when it holds the same content (:func:`~.rod_run.cached_converged_rod`)."""
        return cached_converged_rod(
            self.rod, self.motion.rates(), levels=LEVELS, cache_dir=cache_dir,
            t_end=self.t_end, output_interval=OUTPUT_INTERVAL, R=self.R,
        )  # fmt: skip

    def model(self, formulation: str, modes: Modes) -> Model:
        """The unit's model of this case with the motion prescribed, its outputs the tip
        outputs (tip.u, tip.v, tip.w, tip.twist) the formulation has; torsion (``modes.
        torsion`` > 0) takes the rod's GJ and ρI_p."""
        beam = self.rod.beam
        if modes.torsion:
            beam = beam.with_values(GJ=self.rod.GJ, rhoIp=self.rod.rhoIp)
        outputs = [n for n in TIP_OUTPUTS if n in available_outputs(formulation, self.hub, modes)]
        return self.motion.prescribe(
            build_model(formulation, beam, self.hub, modes, outputs=outputs)
        )


KANE = preset("kane1987")
RHO_IP = 2 * KANE.rhoA * KANE.EI / KANE.EA  # a thin tube: ρA · 2I/A
PANEL = TipBody(mass=5.0, offset=(0.0, 0.0, 0.5), inertia=(1.0, 0.5, 0.5))  # 0.5 m above
SECTIONS = {
    "GJ = EI/1.3": (KANE.EI / 1.3, KANE.EI),
    "GJ = EI/10": (KANE.EI / 10, KANE.EI),
    "GJ = EI/10, EI_y = 10 EI_z": (KANE.EI / 10, 10 * KANE.EI),
}
SPINUP_4 = rotation((0.0, 0.0, 1.0), partial(spinup_rate, Omega_s=4.0, T_s=15.0))
SLEW = rotation((1.0, 1.0, 1.0), partial(slew_rate, angle=1.0, duration=10.0))
ROLLING_SPINUP = BaseMotion(
    {
        "hub.omega[1]": partial(spinup_rate, Omega_s=0.5, T_s=15.0),
        "hub.alpha[1]": partial(spinup_rate, Omega_s=0.5, T_s=15.0, derivative=True),
        "hub.omega[3]": partial(spinup_rate, Omega_s=4.0, T_s=15.0),
        "hub.alpha[3]": partial(spinup_rate, Omega_s=4.0, T_s=15.0, derivative=True),
    }
)
TIP_OUTPUTS = ("tip.u", "tip.v", "tip.w", "tip.twist")
LEVELS = ((4, 0.02), (8, 0.01), (16, 0.005))  # the rod's refinement: elements, step (s)
OUTPUT_INTERVAL = 0.05
STIFF_TORSION = 1000.0  # GJ = 1000 EI: the torsionally rigid limit of the units


def rigid_section(beam: BeamProperties) -> Rod:
    """The rod of a unit without torsion: GJ = 1000 EI, and ρI_p a thousandth of the
    tube's, since those units leave the section's rotary inertia out (the tube's moves
    the tip of Kane's beam by 1e-5 m in w on the rolling spin-up)."""
    return Rod(beam, GJ=STIFF_TORSION * beam.EI, rhoIp=RHO_IP / 1000)


def cases_3d(scene_motion: BaseMotion | None = None) -> dict[str, Case3d]:
    """The 3D cases by name. ``scene_motion``: the shipped base-motion scene's inputs
    (``models/kane_base_motion_3d.toml``, 0–20 s), read by the caller; without it that case
    is left out."""
    stiff = rigid_section(KANE)
    cases = [Case3d("spin-up rolling about the beam", stiff, ROLLING_SPINUP, 15.0, torsion=False)]
    if scene_motion is not None:
        scene = Case3d("3D base-motion scene", stiff, scene_motion, 20.0, torsion=False)
        cases.append(replace(scene, nominal_spin=float(scene_motion.rates()(20.0)[0][2])))
    for label, motion, R in (("spin-up", SPINUP_4, 0.0), ("slew", SLEW, 1.0)):
        for section, (GJ, EI_y) in SECTIONS.items():
            beam = KANE.with_values(tip=PANEL, EI_w=EI_y)
            rod = Rod(beam, GJ=GJ, rhoIp=RHO_IP)
            spin = float(motion.rates()(15.0)[0][2])
            cases.append(Case3d(f"panel {label}, {section}", rod, motion, 15.0, R, True, spin))
    return {case.name: case for case in cases}
