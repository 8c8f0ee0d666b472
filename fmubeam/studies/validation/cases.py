"""The cases of the validation study, its settings and the reference of each case.

Kane's beam spun up to Ω_s = 1, 4, 6 and 10 rad/s, Wu & Haug's beam to 4 rad/s, and
Kane's beam on a free hub driven by the torque of the rigid spin-up; the reference of a
case is the geometrically exact beam of :mod:`fmubeam.studies.reference`, refined until
its own error estimate is small.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.beam import BeamProperties, preset

if TYPE_CHECKING:
    from fmubeam.model.hub import HubMotion
    from fmubeam.model.modes import Modes


SOLVER = SolverSettings(method=SolverMethod.RADAU5, rtol=1e-8, atol=1e-8)

# Formulations whose axial strain couples u' and ½v'²: they need as many axial shapes
# of the complete basis as bending modes (fewer lock the bending).
COUPLED_STRAIN = ("hanagud_sarkar", "nonlinear")

# Formulations whose units grow fastest with the number of modes (quartic strain energy
# or third-order kinetic energy): the mode study stops earlier for them.
COSTLY = ("hanagud_sarkar", "nonlinear", "kaza_kvaternik")


@dataclass(frozen=True)
class Case:
    """One benchmark: a beam, a hub motion and how long to run."""

    key: str
    title: str
    beam: str
    Omega_s: float
    T_s: float = 15.0
    free_hub_J: float | None = None  # a free hub of this inertia, driven by the rigid torque

    @property
    def beam_properties(self) -> BeamProperties:
        return preset(self.beam)

    @property
    def free(self) -> bool:
        return self.free_hub_J is not None

    @property
    def hub(self) -> HubMotion:
        from fmubeam.model.hub import SPINUP, HubMotion

        if self.free:
            return HubMotion(kind="free", J=self.free_hub_J, Omega_s=self.Omega_s, T_s=self.T_s)
        return HubMotion(kind=SPINUP.name, Omega_s=self.Omega_s, T_s=self.T_s)

    def torque(self) -> Callable[[float], float] | None:
        """Free hub: the torque that spins the rigid beam and hub along Kane's profile."""
        if not self.free:
            return None
        from fmubeam.model.hub import rigid_spinup_torque

        return rigid_spinup_torque(self.beam_properties, self.hub)


CASES: tuple[Case, ...] = (
    Case("kane_1", "Kane's beam, Ω_s = 1 rad/s", "kane1987", 1.0),
    Case("kane_4", "Kane's beam, Ω_s = 4 rad/s", "kane1987", 4.0),
    Case("kane_6", "Kane's beam, Ω_s = 6 rad/s", "kane1987", 6.0),
    Case("kane_10", "Kane's beam, Ω_s = 10 rad/s", "kane1987", 10.0),
    Case("wu_haug_4", "Wu & Haug's beam, Ω_s = 4 rad/s", "wu_haug1988", 4.0),
    Case(
        "free_hub_6",
        "Kane's beam on a free hub, J = 400 kg·m², rigid spin-up torque to 6 rad/s",
        "kane1987",
        6.0,
        free_hub_J=400.0,
    ),
)


CASES_BY_KEY = {case.key: case for case in CASES}
MODES_CASE = "kane_6"


def formulation_registry():
    """The formulation registry, :mod:`fmubeam.model.formulations`."""
    from fmubeam.model import formulations

    return formulations


@dataclass(frozen=True)
class StudySettings:
    """How big the study is. The defaults are the full study; :meth:`quick` a smoke run."""

    cases: tuple[str, ...] = tuple(case.key for case in CASES)
    stop_time: float = 30.0
    output_interval: float = 0.01
    inplane_modes: int = 5
    decoupled_axial_modes: int = 3  # axial modes where the axial strain is not coupled
    mode_counts: tuple[int, ...] = tuple(range(1, 11))
    costly_mode_limit: int = 5
    locking_inplane_modes: int = 4
    locking_axial_counts: tuple[int, ...] = (1, 2, 4, 8)
    frequency_spin_rates: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12)
    frequency_modes: int = 5
    reference_elements: int = 8  # coarsest level; each level halves elements and step
    reference_dt: float = 0.02
    reference_tolerance: float = 1e-4
    reference_levels: int = 3
    workers: int = 2
    cache_dir: str | None = None
    quick_run: bool = False

    @staticmethod
    def quick(**changes) -> StudySettings:
        """A reduced study (one spin-up case, few modes) that runs in about a minute."""
        settings = StudySettings(
            cases=("kane_6",),
            inplane_modes=2,
            decoupled_axial_modes=2,
            mode_counts=(2,),
            costly_mode_limit=2,
            locking_inplane_modes=2,
            locking_axial_counts=(2,),
            frequency_spin_rates=(0, 6, 12),
            frequency_modes=3,
            reference_levels=2,
            quick_run=True,
        )
        return replace(settings, **changes)

    def axial_modes(self, formulation: str, inplane: int) -> int:
        """Axial modes that go with ``inplane`` bending modes (0 without an axial field)."""
        if not formulation_registry().get(formulation).has_axial_field:
            return 0
        if formulation in COUPLED_STRAIN:
            return inplane
        return self.decoupled_axial_modes

    def modes(self, formulation: str, inplane: int | None = None) -> Modes:
        from fmubeam.model.modes import Modes

        inplane = self.inplane_modes if inplane is None else inplane
        return Modes(inplane=inplane, axial=max(self.axial_modes(formulation, inplane), 1))

    def mode_study_counts(self, formulation: str) -> tuple[int, ...]:
        limit = self.costly_mode_limit if formulation in COSTLY else max(self.mode_counts)
        return tuple(n for n in self.mode_counts if n <= limit)


@dataclass
class ReferenceRun:
    """The converged reference of one case (histories on the reference's output times)."""

    case: str
    t: np.ndarray
    tip_v: np.ndarray
    tip_u: np.ndarray
    omega: np.ndarray
    H: np.ndarray
    energy: np.ndarray
    levels: tuple[tuple[int, float], ...]
    peak_error: float
    tip_v_error: float
    seconds: float


def run_reference(case_key: str, settings: StudySettings) -> ReferenceRun:
    """Refine the exact beam elements and the time step until the case is converged."""
    import warnings

    from fmubeam.studies.reference import converged_reference

    case = CASES_BY_KEY[case_key]
    torque = case.torque()
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = converged_reference(
            case.beam_properties,
            case.hub,
            t_end=settings.stop_time,
            tolerance=settings.reference_tolerance,
            n_elements=settings.reference_elements,
            dt=settings.reference_dt,
            max_levels=settings.reference_levels,
            **({"torque": torque} if torque else {}),
        )
    return ReferenceRun(
        case_key,
        result.t,
        result.tip_v,
        result.tip_u,
        result.omega,
        result.H,
        result.total_energy,
        result.error.levels,
        result.error.peak_error,
        result.error.tip_v_error,
        time.perf_counter() - started,
    )
