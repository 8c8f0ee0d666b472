"""Scenes: TOML files that say which beam, hub motion, formulations, modes, outputs,
solver and simulation a study needs.

    from fmubeam.studies.scenes import build_scene_units, load_scene, simulate_scene

    scene = load_scene("kane_spinup")    # a shipped scene by name, or a file
    model = scene.model("kane")          # pruned to what the scene needs
    units = build_scene_units(scene, "out/kane_spinup")  # {formulation: UnitRun}
    simulate_scene(scene, units)         # fills units[key].result

A scene file::

    name = "kane_spinup"                 # optional, default: the file name
    description = "Kane's spin-up beam"  # optional
    formulation = "all"                  # a key, a list of keys, or "all"
    outputs = ["tip.u", "tip.v", "hub.omega", "hub.torque"]  # default: all but tip.attitude
    fixed = ["hub.R", "hub.J"]           # optional: folded into the code as numbers

    [beam]                               # a preset, or L, rhoA, EI, EA (EI_w), or both
    preset = "kane1987"                  # (values given next to a preset override it)

    [hub]
    kind = "constant"                    # a registered kind (fmubeam.model.hub.HUB_KINDS):
    Omega = 4.0                          # spinup, constant, input, input3d, free, each
                                         # with its own keys (Omega_s, T_s; Omega; drive)

    [modes]                              # optional
    inplane = 4
    axial = 4

    [solver]                             # optional: start values of the unit's solver.*
    method = "radau"                     # rk4, dopri5, radau
    rtol = 1e-8

    [simulation]                         # optional
    stop_time = 30.0
    output_interval = 0.01
    start = "rest"                       # or "steady": from the equilibrium at t = 0
    start_values = { "q.v[1]" = 0.01 }   # states (added to the equilibrium if steady)
    parameters = { "beam.EI" = 1.5e4 }   # unit parameters

    [simulation.inputs]                  # input signals (input, input3d and free hubs)
    "hub.torque" = { kind = "sine", amplitude = 5.0, frequency = 2.0 }

A free hub's ``[hub]`` may name a ``drive`` (:data:`fmubeam.model.hub.DRIVES`): with the
spin-up drive the unit adds the rigid spin-up torque itself, from its own parameters (see
:mod:`fmubeam.model.hub`). A Co-Simulation unit holds each input over a communication
step: :meth:`Scene.input_table` gives it each signal's mean over the step
(:meth:`Signal.step_averages`), not the value at its start.

The modules: :mod:`~.scene` (the checked scene, signals), :mod:`~.reading` (files,
checks, the shipped scenes of the top-level ``models/`` folder), :mod:`~.running` (units,
runs, CSV, figure).
"""

from fmubeam.studies.scenes.reading import load_scene, parse_scene, shipped_scenes
from fmubeam.studies.scenes.running import (
    UnitRun,
    build_scene_units,
    plot_scene,
    simulate_scene,
    write_result_csv,
)
from fmubeam.studies.scenes.scene import Scene, SceneError, Signal, check_names

__all__ = [
    "Scene",
    "SceneError",
    "Signal",
    "UnitRun",
    "build_scene_units",
    "check_names",
    "load_scene",
    "parse_scene",
    "plot_scene",
    "shipped_scenes",
    "simulate_scene",
    "write_result_csv",
]
