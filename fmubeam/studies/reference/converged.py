"""Converged reference trajectories shipped with the package, and the cases they solve.

Each case is a beam preset on a hub spun up along Kane's profile (T_s = 15 s, R = 0) from
the undeformed state at rest, simulated for 30 s with outputs every 0.01 s:

- ``kane_4``, ``kane_6``, ``kane_10``: Kane's beam, prescribed hub, Ω_s = 4, 6, 10 rad/s;
- ``wu_haug_4``, ``wu_haug_10``: Wu & Haug's beam, prescribed hub, Ω_s = 4, 10 rad/s;
- ``kane_free_hub``: Kane's beam on a free hub of inertia J = 40 kg·m², driven by the
  torque that would spin the rigid hub and beam along Kane's profile to 4 rad/s,
  τ(t) = (J + ∫ρA (R + x)² dx) ω̇_Kane(t), zero after T_s (the continuous torque, not
  sampled).

:func:`load_converged` reads a case from ``fmubeam/studies/reference/data/<case>.npz`` without
recomputing it; :func:`save_converged` writes one (``benchmarks/reference_data.py``
regenerates them all). The file holds the histories of :class:`ReferenceResult` (of the
node fields only the tip, which ``tip_u`` and ``tip_v`` already are) and, as JSON, the
mesh, step, method, the refinement estimate of every quantity's error and the provenance
(package version, date, machine, command).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fmubeam.model.beam import BeamProperties, preset
from fmubeam.model.hub import SPINUP, HubMotion, rigid_spinup_torque
from fmubeam.studies.reference.estimates import Refinement, RefinementEstimate
from fmubeam.studies.reference.solver import RECORDED, ReferenceResult

DATA_FOLDER = "data"  # next to this module, package data
T_END = 30.0
OUTPUT_INTERVAL = 0.01
_ARRAYS = (*RECORDED, "root_force", "root_moment")
_SCALARS = (
    "n_elements",
    "dt",
    "method",
    "stages",
    "rho_inf",
    "hub_kind",
    "wall_time",
    "newton_iterations",
)


@dataclass(frozen=True)
class ConvergedCase:
    """One benchmark of the stored data: a beam preset and a Kane spin-up, prescribed or,
    with ``free_hub_J``, produced by a torque on a free hub of that inertia."""

    name: str
    title: str
    beam_preset: str
    Omega_s: float
    T_s: float = 15.0
    free_hub_J: float | None = None

    @property
    def beam(self) -> BeamProperties:
        return preset(self.beam_preset)

    @property
    def hub(self) -> HubMotion:
        if self.free_hub_J is None:
            return HubMotion(SPINUP.name, Omega_s=self.Omega_s, T_s=self.T_s)
        return HubMotion("free", J=self.free_hub_J, Omega_s=self.Omega_s, T_s=self.T_s)

    def torque(self) -> Callable[[float], float] | None:
        """The free hub's torque input; None for a prescribed hub."""
        if self.free_hub_J is None:
            return None
        return rigid_spinup_torque(self.beam, self.hub, self.Omega_s, self.T_s)

    def simulate_options(self) -> dict[str, Any]:
        """Arguments of :func:`simulate_reference` beyond beam and hub for this case."""
        torque = self.torque()
        options: dict[str, Any] = {"t_end": T_END, "output_interval": OUTPUT_INTERVAL}
        return options if torque is None else {**options, "torque": torque}


CASES: dict[str, ConvergedCase] = {
    case.name: case
    for case in (
        ConvergedCase("kane_4", "Kane's beam, Ω_s = 4 rad/s", "kane1987", 4.0),
        ConvergedCase("kane_6", "Kane's beam, Ω_s = 6 rad/s", "kane1987", 6.0),
        ConvergedCase("kane_10", "Kane's beam, Ω_s = 10 rad/s", "kane1987", 10.0),
        ConvergedCase("wu_haug_4", "Wu & Haug's beam, Ω_s = 4 rad/s", "wu_haug1988", 4.0),
        ConvergedCase("wu_haug_10", "Wu & Haug's beam, Ω_s = 10 rad/s", "wu_haug1988", 10.0),
        ConvergedCase(
            "kane_free_hub",
            "Kane's beam on a free hub, J = 40 kg·m², rigid spin-up torque to 4 rad/s",
            "kane1987",
            4.0,
            free_hub_J=40.0,
        ),
    )
}


def converged_case(name: str) -> ConvergedCase:
    """The case called ``name``; a clear error listing the known ones otherwise."""
    if name not in CASES:
        raise ValueError(f"unknown reference case {name!r}; known cases: {', '.join(CASES)}")
    return CASES[name]


def _estimate_to_json(estimate: RefinementEstimate) -> dict[str, Any]:
    return dataclasses.asdict(estimate)


def _estimate_from_json(data: dict[str, Any]) -> RefinementEstimate:
    def refinement(part: dict[str, Any]) -> Refinement:
        return Refinement(
            parameter=part["parameter"],
            levels=tuple(part["levels"]),
            nominal_order=part["nominal_order"],
            changes={key: tuple(values) for key, values in part["changes"].items()},
            observed_order=part["observed_order"],
            error=part["error"],
        )

    return RefinementEstimate(
        space=refinement(data["space"]),
        time=refinement(data["time"]),
        wall_time=data["wall_time"],
        cpu_time=data["cpu_time"],
    )


def save_converged(
    result: ReferenceResult, case: str, directory: Path, provenance: dict[str, str]
) -> Path:
    """Write ``result`` (which must carry a :class:`RefinementEstimate`) as
    ``directory/<case>.npz``; ``provenance`` (version, date, machine, …) goes with it."""
    converged_case(case)
    if not isinstance(result.error, RefinementEstimate):
        raise ValueError("only a run with a refinement estimate (refinement_study) is stored")
    arrays = {key: np.asarray(getattr(result, key)) for key in _ARRAYS}
    metadata = {
        "case": case,
        "title": CASES[case].title,
        **{key: getattr(result, key) for key in _SCALARS},
        "estimate": _estimate_to_json(result.error),
        "provenance": dict(provenance),
    }
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{case}.npz"
    np.savez_compressed(path, metadata=np.array(json.dumps(metadata)), **arrays)
    return path


def read_converged(path: Path | Any) -> ReferenceResult:
    """A stored case from a file (``path`` a path or an importlib resource)."""
    with path.open("rb") as handle, np.load(handle, allow_pickle=False) as data:
        arrays = {key: data[key].copy() for key in _ARRAYS}
        metadata = json.loads(str(data["metadata"]))
    beam = converged_case(metadata["case"]).beam
    result = ReferenceResult(
        **arrays,
        node_X=np.array([beam.L]),
        node_u=arrays["tip_u"][:, None].copy(),
        node_v=arrays["tip_v"][:, None].copy(),
        **{key: metadata[key] for key in _SCALARS},
        error=_estimate_from_json(metadata["estimate"]),
        provenance={"case": metadata["case"], "title": metadata["title"]} | metadata["provenance"],
    )
    return result


def load_converged(case: str) -> ReferenceResult:
    """The converged trajectories of ``case`` (one of :data:`CASES`), read from the package
    data; ``result.error`` holds the estimated error of every quantity."""
    converged_case(case)
    resource = importlib.resources.files(__package__) / DATA_FOLDER / f"{case}.npz"
    if not resource.is_file():
        raise FileNotFoundError(
            f"the package data of reference case {case!r} is missing ({resource}); "
            "regenerate it with benchmarks/reference_data.py"
        )
    return read_converged(resource)
