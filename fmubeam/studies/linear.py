"""A scene's linear models and the Campbell diagram of its formulations.

    from fmubeam.studies.linear import campbell, linearize_scene, plot_campbell

    scene = load_scene("kane_spinup")
    models = linearize_scene(scene)                 # steady spin at the scene's rate
    models["kane"].save("kane.mat")                 # A, B, C, D with names, for MATLAB
    diagram = campbell(scene, np.arange(0.0, 12.5, 0.5))
    plot_campbell(diagram, "campbell.png")

The linearisation itself (exact Jacobians, the steady spin with its equilibrium
deformation, the modes) is :mod:`fmubeam.model.linear`. A Campbell diagram is the
frequency of each mode against the spin rate: here the lowest bending modes of every
formulation of the scene, in the plane of spin and out of it, with the published
frequencies of the uniform rotating cantilever as points (Wright et al., the first
flapwise frequency, :mod:`fmubeam.studies.published`). In the plane of spin an
inextensible uniform beam on a hub of radius 0 has ω_in² = ω_flap² − Ω² (the same
equation but for the centrifugal −Ω² v of the in-plane motion), so the same table gives
the in-plane points.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fmubeam.model.hub import kane_spinup
from fmubeam.model.linear import Linearization, LinearModel, Mode, operating_point
from fmubeam.studies.published import ROTATING_FLAPWISE_FIRST
from fmubeam.studies.scenes import Scene

BENDING_FIELDS = ("in-plane", "out-of-plane")


def scene_spin_rate(scene: Scene) -> float:
    """The spin rate a scene is about: its constant rate, or the final rate of its spin-up
    (of the hub motion's settings; a run-time parameter of the scene takes precedence)."""
    name = scene.hub.type.spin_parameter
    if name in scene.parameters:
        return float(scene.parameters[name])
    return float(scene.hub.type.nominal_spin(scene.hub))


def driven(scene: Scene) -> Scene:
    """The scene with a prescribed hub (spin-up or constant spin) replaced by its drive as
    inputs, ``hub.omega`` and ``hub.alpha`` (hub kind ``input``): the same beam, whose
    linear model then has the hub's rate and acceleration as the columns of B. Other hubs
    (input, free) already have theirs."""
    if not scene.hub.type.prescribed:
        return scene
    return replace(scene, hub=replace(scene.hub, kind="input"))


def _drive_at(scene: Scene, time: float) -> dict[str, float]:
    """The prescribed hub's rate and acceleration at ``time``."""
    if scene.hub.kind == "constant":
        return {"hub.omega": scene_spin_rate(scene), "hub.alpha": 0.0}
    T_s = float(scene.parameters.get("spinup.T_s", scene.hub.T_s))
    _, omega, alpha = kane_spinup(time, scene_spin_rate(scene), T_s)
    return {"hub.omega": float(omega), "hub.alpha": float(alpha)}


def _parameters(scene: Scene, linearization: Linearization) -> dict[str, float]:
    names = linearization.model.parameter_names
    return {k: float(v) for k, v in scene.parameters.items() if k in names}


def linearize_scene(
    scene: Scene,
    *,
    spin: float | None = None,
    states: Mapping[str, float] | None = None,
    inputs: Mapping[str, float] | None = None,
    time: float = 0.0,
) -> dict[str, LinearModel]:
    """The linear model of every formulation of the scene.

    Without ``states`` and ``inputs``: the steady spin at ``spin`` (default
    :func:`scene_spin_rate`) with each model's equilibrium deformation. With them: that
    state and those inputs at ``time`` (states and inputs not given keep their start
    values; a name no model has is refused). The scene's run-time parameters apply. A
    prescribed hub's drive becomes the inputs ``hub.omega``, ``hub.alpha`` (:func:`driven`;
    at a given point they default to the prescribed values at ``time``).
    """
    given = states is not None or inputs is not None
    if given and scene.hub.type.prescribed:
        inputs = {**_drive_at(scene, time), **(inputs or {})}
    rate = scene_spin_rate(scene) if spin is None else float(spin)
    # the scene's names were checked against its own hub when it was read; the driven
    # scene's models keep those of its outputs they have
    scene = driven(scene)
    models = {key: scene.model(key) for key in scene.formulations}
    if given:
        _check_given(models, states or {}, "state_names", "state")
        _check_given(models, inputs or {}, "input_names", "input")
    result = {}
    for key, model in models.items():
        linearization = Linearization(model)
        parameters = _parameters(scene, linearization)
        if given:
            own_states = {k: v for k, v in (states or {}).items() if k in model.state_names}
            own_inputs = {k: v for k, v in (inputs or {}).items() if k in model.input_names}
            point = operating_point(model, own_states, own_inputs, parameters, time)
        else:
            point = linearization.steady_spin(rate, parameters)
        result[key] = linearization.at(point)
    return result


def _check_given(models: Mapping, values: Mapping[str, float], attribute: str, what: str) -> None:
    known = sorted({n for m in models.values() for n in getattr(m, attribute)})
    unknown = [name for name in values if name not in known]
    if unknown:
        raise KeyError(
            f"no model of the scene has the {what} {', '.join(map(repr, unknown))}; the "
            f"{what}s are: {', '.join(known) or 'none'}"
        )


def write_linear_models(models: Mapping[str, LinearModel], directory: str | Path) -> list[Path]:
    """Each model as ``<name>.npz`` and ``<name>.mat`` in ``directory``."""
    written = []
    for linear in models.values():
        for suffix in (".npz", ".mat"):
            written.append(linear.save(Path(directory) / f"{linear.name}{suffix}"))
    return written


def mode_table(linear: LinearModel, count: int = 8) -> str:
    """The lowest ``count`` modes as text: label, kind, frequency, damping ratio."""
    lines = [f"{'mode':<16} {'kind':<12} {'rad/s':>11} {'Hz':>10} {'damping':>9}"]
    for mode in linear.modes()[:count]:
        damping = "-" if math.isnan(mode.damping_ratio) else f"{mode.damping_ratio + 0.0:.2e}"
        lines.append(
            f"{mode.label:<16} {mode.kind:<12} {mode.frequency:>11.5f} {mode.hertz:>10.5f} "
            f"{damping:>9}"
        )
    return "\n".join(lines)


@dataclass
class Campbell:
    """Frequencies of the lowest bending modes against the spin rate, per formulation.

    ``frequencies[key][field]`` is an array (spin rate, branch) in rad/s: branch 0 is the
    field's lowest mode; 0 where the mode diverges; NaN where the steady spin could not be
    solved (listed in ``failures``).
    """

    scene: str
    spins: np.ndarray
    frequencies: dict[str, dict[str, np.ndarray]]
    published: dict[str, tuple[np.ndarray, np.ndarray]]  # field -> (spin rates, frequencies)
    first_bending: float  # rad/s, non-rotating, of the uniform beam
    failures: list[str] = field(default_factory=list)


def _bending(modes: list[Mode], name: str, branches: int) -> np.ndarray:
    found = [m.frequency for m in modes if m.field == name][:branches]
    return np.array(found + [math.nan] * (branches - len(found)))


def campbell(
    scene: Scene,
    spins: Sequence[float],
    branches: int = 1,
    progress: Callable[[str], None] | None = None,
) -> Campbell:
    """The Campbell diagram of every formulation of ``scene`` over the spin rates ``spins``;
    ``progress`` is called once per formulation and spin rate (a line or a bar)."""
    spins = np.asarray(spins, dtype=float)
    if spins.ndim != 1 or spins.size == 0 or not np.all(np.isfinite(spins)):
        raise ValueError("the spin rates must be a non-empty list of finite numbers")
    if isinstance(branches, bool) or int(branches) != branches or branches < 1:
        raise ValueError(f"branches must be a whole number >= 1, not {branches!r}")
    fields = [f for f, n in zip(BENDING_FIELDS, (scene.modes.inplane, scene.modes.outofplane),
                                strict=True) if n > 0]  # fmt: skip
    frequencies: dict[str, dict[str, np.ndarray]] = {}
    failures: list[str] = []
    for key, model in scene.models().items():
        linearization = Linearization(model)
        parameters = _parameters(scene, linearization)
        table = {name: np.full((spins.size, branches), math.nan) for name in fields}
        for i, rate in enumerate(spins):
            if progress is not None:
                progress(f"{key} at {rate:g} rad/s")
            try:
                modes = linearization.at(linearization.steady_spin(rate, parameters)).modes()
            except RuntimeError as problem:
                failures.append(f"{key} at {rate:g} rad/s: {problem}")
                continue
            for name in fields:
                table[name][i] = _bending(modes, name, branches)
        frequencies[key] = table
    return Campbell(
        scene.name, spins, frequencies, published_points(scene, spins, fields),
        scene.beam.first_bending_frequency(), failures,
    )  # fmt: skip


def published_points(
    scene: Scene, spins: np.ndarray, fields: Sequence[str]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Wright et al.'s first flapwise frequency scaled to the scene's beam, at the table's
    spin rates within ``spins``: flapwise with EI_w, in-plane (ω² − Ω²) with EI; none for a
    tapered beam or a hub radius other than 0 (the table is for neither)."""
    beam = scene.beam
    radius = scene.fixed_values().get("hub.R", scene.hub.R)
    if not beam.uniform or radius != 0.0:
        return {}
    points = {}
    stiffness = {"out-of-plane": beam.EI_w, "in-plane": beam.EI}
    for name in fields:
        scale = math.sqrt(beam.rhoA * beam.L**4 / stiffness[name])  # λ = Ω · scale
        rates = np.array(sorted(ROTATING_FLAPWISE_FIRST)) / scale
        flap = np.array([ROTATING_FLAPWISE_FIRST[k] for k in sorted(ROTATING_FLAPWISE_FIRST)])
        flap = flap / scale
        keep = (rates >= spins.min() - 1e-12) & (rates <= spins.max() + 1e-12)
        values = flap if name == "out-of-plane" else np.sqrt(np.maximum(flap**2 - rates**2, 0))
        points[name] = (rates[keep], values[keep])
    return points


def write_campbell_csv(diagram: Campbell, path: str | Path) -> Path:
    """One row per formulation, field, branch and spin rate; ``status`` is ``failed`` (and
    the frequency ``nan``) where the steady spin could not be solved, else ``ok``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            ["formulation", "field", "branch", "spin [rad/s]", "frequency [rad/s]", "status"]
        )
        for key, table in diagram.frequencies.items():
            for name, values in table.items():
                for branch in range(values.shape[1]):
                    for rate, value in zip(diagram.spins, values[:, branch], strict=True):
                        status = "failed" if math.isnan(value) else "ok"
                        row = [key, name, branch + 1, f"{rate:.10g}", f"{value:.10g}", status]
                        writer.writerow(row)
    return path


def plot_campbell(diagram: Campbell, path: str | Path) -> Path:
    """Frequency against spin rate: every formulation, the 1P line, the published points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure, axes = plt.subplots(figsize=(8.5, 5.5))
    colors = plt.get_cmap("tab10")
    styles = {"in-plane": "-", "out-of-plane": "--"}
    highest = 0.0
    for index, (key, table) in enumerate(diagram.frequencies.items()):
        for name, values in table.items():
            for branch in range(values.shape[1]):
                label = f"{key} ({name})" if branch == 0 else None
                axes.plot(diagram.spins, values[:, branch], styles[name], color=colors(index % 10),
                          lw=1.4, label=label)  # fmt: skip
                if np.any(np.isfinite(values[:, branch])):
                    highest = max(highest, float(np.nanmax(values[:, branch])))
    markers = {"in-plane": "o", "out-of-plane": "s"}
    for name, (rates, values) in diagram.published.items():
        direction = "flapwise" if name == "out-of-plane" else "in-plane"
        axes.plot(rates, values, markers[name], color="black", ms=5, mfc="none",
                  label=f"Wright et al. ({direction})")  # fmt: skip
        if values.size:
            highest = max(highest, float(np.max(values)))
    axes.plot(diagram.spins, diagram.spins, ":", color="grey", lw=1.0, label="1P (ω = Ω)")
    axes.axvline(diagram.first_bending, color="#d62728", lw=0.8, ls="-.")
    axes.annotate(
        f" ω₁ = {diagram.first_bending:.2f} rad/s",
        (diagram.first_bending, 0.03 * max(highest, 1.0)),
        color="#d62728",
        fontsize=8,
    )
    axes.set_xlim(float(diagram.spins.min()), float(diagram.spins.max()))
    axes.set_ylim(0.0, 1.08 * max(highest, float(diagram.spins.max()), 1e-9))
    axes.set_xlabel("spin rate Ω [rad/s]")
    axes.set_ylabel("frequency [rad/s]")
    axes.set_title(f"Campbell diagram, scene {diagram.scene}: lowest bending modes in steady spin")
    axes.grid(alpha=0.3)
    axes.legend(fontsize=7, ncol=2, loc="upper left")
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)
    return path
