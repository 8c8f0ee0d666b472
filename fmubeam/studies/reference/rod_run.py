"""Time histories of the 3D rod with torsion (:mod:`fmubeam.studies.reference.rod`) on a
prescribed hub, and their refinement study.

- :func:`simulate_rod`: one run at a given mesh and step, Radau IIA of order 5
  (:class:`~fmubeam.studies.reference.integrators.RadauStepper`, the planar reference's
  integrator), the beam starting straight and at rest in the hub frame;
- :func:`converged_rod`: mesh and step refined together by 2 each level, with the observed
  order and the Richardson estimate of the finest run's error for every output
  (:func:`~fmubeam.studies.reference.estimates.richardson`), so a result says how far it
  may be from the exact solution of the rod's equations;
- :func:`cached_converged_rod`: the same, kept in the unit cache's ``references/`` folder
  under a key of its content (the rod, the levels, the options, the motion sampled every
  millisecond and the source of the rod's modules), so tests and benchmarks compute a case
  once.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmubeam.fmu import default_cache_dir
from fmubeam.model.hub import SPINUP, HubMotion, kane_spinup
from fmubeam.studies.reference.estimates import richardson
from fmubeam.studies.reference.integrators import BandedLU, RadauIIA, RadauStepper
from fmubeam.studies.reference.rod import COORDINATES_PER_NODE, Rod, RodMesh

# t → (Ω, Ω̇, a): the hub's angular velocity and acceleration and the inertial acceleration
# of its origin, all in hub axes.
HubRates = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
OUTPUTS = ("tip_u", "tip_v", "tip_w", "tip_twist", "tip_pitch", "tip_yaw")
ZERO = np.zeros(3)
NOMINAL_ORDER = 4.0  # cubic Hermite elements (h⁴) refined with Radau IIA 5 (dt⁵)


@dataclass
class RodResult:
    """Histories of a run at the output times ``t``: the tip displacement (u, v, w) from
    (R + L, 0, 0) in hub axes, ``tip_twist`` (rad) the tip section's turn about the tangent
    from the tangent's twist-free frame Rz(ψ)Ry(−θ), ``tip_pitch`` and ``tip_yaw`` (rad)
    the material tip section's z-y'-x'' angles (:meth:`~.rod.RodMesh.tip_attitude`, whose
    roll is ``tip_twist``), the kinetic and strain energies;
    ``error``: for each output the estimated largest error over the run (refinement
    studies fill it) and ``orders`` the observed orders."""

    t: np.ndarray
    tip_u: np.ndarray
    tip_v: np.ndarray
    tip_w: np.ndarray
    tip_twist: np.ndarray
    tip_pitch: np.ndarray
    tip_yaw: np.ndarray
    kinetic_energy: np.ndarray
    strain_energy: np.ndarray
    n_elements: int
    dt: float
    wall_time: float
    error: dict[str, float] = field(default_factory=dict)
    orders: dict[str, float | None] = field(default_factory=dict)


def hub_rates(hub: HubMotion) -> HubRates:
    """Ω(t), Ω̇(t) about the hub z axis of a planar hub motion (``spinup`` or ``constant``),
    the origin at rest."""
    if hub.type is SPINUP:

        def rates(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            _, omega, alpha = kane_spinup(t, hub.Omega_s, hub.T_s)
            return np.array([0.0, 0.0, float(omega)]), np.array([0.0, 0.0, float(alpha)]), ZERO

        return rates
    if hub.kind == "constant":
        return lambda t: (np.array([0.0, 0.0, hub.Omega]), ZERO, ZERO)
    raise ValueError(
        f"the 3D rod takes a hub kind 'spinup' or 'constant', or rates(t) for any other "
        f"motion; got {hub.kind!r}"
    )


def simulate_rod(
    rod: Rod,
    rates: HubRates,
    *,
    R: float = 0.0,
    t_end: float = 30.0,
    n_elements: int = 16,
    dt: float = 0.01,
    output_interval: float = 0.01,
    newton_tolerance: float = 1e-10,
    jacobian_interval: int = 10,
) -> RodResult:
    """Run the rod clamped at (R, 0, 0) on a hub turning at ``rates(t)`` from rest; the
    Newton matrices are evaluated every ``jacobian_interval`` steps (they cost ten
    residuals)."""
    for name, value in (("t_end", t_end), ("dt", dt), ("output_interval", output_interval)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if not callable(rates):
        raise ValueError(f"rates must be a callable t -> (Omega, Omega_rate, accel), got {rates!r}")
    started = time.perf_counter()
    mesh = RodMesh(rod, float(R), int(n_elements))
    clamp = mesh.undeformed()
    free = mesh.free_dofs

    def full(z: np.ndarray, clamp_value: np.ndarray | None = None) -> np.ndarray:
        return mesh.full(z, np.zeros(mesh.n_dofs) if clamp_value is None else clamp_value)

    def equations(z, zd, zdd, t):
        return mesh.residual(full(z, clamp), full(zd), full(zdd), *rates(t))[free]

    def exact_linearisation(z, zd, zdd, t):
        return mesh.linearisation(full(z, clamp), full(zd), full(zdd), *rates(t))

    frozen = {"steps": 0, "matrices": None}

    def linearise(z, zd, zdd, t):
        """The Newton matrices, re-evaluated every ``jacobian_interval`` steps: they only
        steer the simplified Newton iterations, whose residual is always exact."""
        if frozen["steps"] % jacobian_interval == 0:
            frozen["matrices"] = exact_linearisation(z, zd, zdd, t)
        frozen["steps"] += 1
        return frozen["matrices"]

    n_outputs = max(1, round(t_end / output_interval))
    output_interval = t_end / n_outputs
    steps_per_output = max(1, math.ceil(output_interval / dt - 1e-9))
    h = output_interval / steps_per_output

    z = clamp[free].copy()
    zd = np.zeros(len(free))
    residual, _, _, M = exact_linearisation(z, zd, np.zeros_like(z), 0.0)
    zdd = BandedLU(M).solve(-residual)
    local = free % COORDINATES_PER_NODE
    scale = np.where(local < 3, 1.0 / rod.beam.L, 1.0)
    stepper = RadauStepper(
        equations,
        linearise,
        scale,
        (z, zd, zdd),
        method=RadauIIA(3),
        tolerance=newton_tolerance,
        max_iterations=25,
    )
    records = {key: np.empty(n_outputs + 1) for key in (*OUTPUTS, "kinetic", "strain")}
    times = output_interval * np.arange(n_outputs + 1)

    def record(index: int) -> None:
        q, qd = full(stepper.z, clamp), full(stepper.zd)
        _, pitch, yaw = mesh.tip_attitude(q)
        for key, value in zip(OUTPUTS, (*mesh.tip(q), pitch, yaw), strict=True):
            records[key][index] = value
        records["kinetic"][index], records["strain"][index] = mesh.energies(
            q, qd, rates(times[index])[0]
        )

    record(0)
    for index in range(1, n_outputs + 1):
        for sub in range(steps_per_output):
            stepper.step(times[index - 1] + sub * h, h)
        record(index)
    return RodResult(
        t=times,
        **{key: records[key] for key in OUTPUTS},
        kinetic_energy=records["kinetic"],
        strain_energy=records["strain"],
        n_elements=mesh.n_elements,
        dt=h,
        wall_time=time.perf_counter() - started,
    )


def converged_rod(
    rod: Rod,
    rates: HubRates,
    *,
    levels: tuple[tuple[int, float], ...] = ((8, 0.02), (16, 0.01), (32, 0.005)),
    **options: float,
) -> RodResult:
    """The finest of runs at ``levels`` (elements, step), each refining both by 2, with the
    estimated error of each output: the largest change between the last two levels over
    2^p − 1, p the order observed from the last three (at most 4, the nominal)."""
    if len(levels) < 2:
        raise ValueError(f"a refinement needs at least 2 levels (elements, dt), got {levels!r}")
    for (n0, dt0), (n1, dt1) in itertools.pairwise(levels):
        if n1 != 2 * n0 or not math.isclose(dt0, 2 * dt1):
            raise ValueError(f"each level must double the elements and halve dt, got {levels!r}")
    runs = [simulate_rod(rod, rates, n_elements=n, dt=dt, **options) for n, dt in levels]
    finest = runs[-1]
    for key in OUTPUTS:
        changes = tuple(
            float(np.max(np.abs(getattr(fine, key) - getattr(coarse, key))))
            for coarse, fine in itertools.pairwise(runs)
        )
        finest.orders[key], finest.error[key] = richardson(changes, NOMINAL_ORDER)
    finest.wall_time = sum(run.wall_time for run in runs)
    return finest


def _content_key(rod: Rod, rates: HubRates, levels, options: dict) -> str:
    """sha256 of everything a converged run depends on."""
    digest = hashlib.sha256()
    digest.update(repr((rod, levels, sorted(options.items()))).encode())
    for t in np.arange(0.0, float(options.get("t_end", 30.0)) + 5e-4, 1e-3):
        for value in rates(float(t)):
            digest.update(np.asarray(value, dtype=float).tobytes())
    here = Path(__file__).resolve().parent
    for module in ("rod.py", "rod_run.py", "integrators.py", "element.py", "estimates.py"):
        digest.update((here / module).read_bytes())
    return digest.hexdigest()[:24]


def cached_converged_rod(
    rod: Rod,
    rates: HubRates,
    *,
    levels: tuple[tuple[int, float], ...] = ((8, 0.02), (16, 0.01), (32, 0.005)),
    cache_dir: Path | None = None,
    **options: float,
) -> RodResult:
    """:func:`converged_rod`, read from ``cache_dir`` (default: ``references/`` in the unit
    cache, :func:`fmubeam.fmu.default_cache_dir`, which ``fmubeam cache clear`` empties)
    when a run of the same content is there, else computed and stored."""
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir() / "references"
    path = folder / f"{_content_key(rod, rates, levels, options)}.npz"
    arrays = ("t", *OUTPUTS, "kinetic_energy", "strain_energy")
    if path.is_file():
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            return RodResult(**{k: data[k] for k in arrays}, **meta)
    result = converged_rod(rod, rates, levels=levels, **options)
    meta = {k: getattr(result, k) for k in ("n_elements", "dt", "wall_time", "error", "orders")}
    folder.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{time.time_ns()}.npz")
    np.savez(partial, meta=json.dumps(meta), **{k: getattr(result, k) for k in arrays})
    partial.replace(path)  # whole files only, if two runs store the same case
    return result
