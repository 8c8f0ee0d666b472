"""fmubeam: a flexible beam on a moving hub, every geometric-stiffening formulation, as FMI
2.0 and FMI 3.0 units.

The public API, from scene to results (each name is loaded on first use, so that
``import fmubeam`` itself loads none of the layers). Kane's beam spun up to 4 rad/s,
two seconds of it (a test runs these examples):

>>> from fmubeam import HubMotion, Modes, SolverMethod, SolverSettings
>>> from fmubeam import build_fmu, build_model, simulate
>>> model = build_model("kane", beam="kane1987", hub=HubMotion(Omega_s=4.0),
...                     modes=Modes(inplane=2, axial=1))
>>> path = build_fmu(model, solver=SolverSettings(method=SolverMethod.RADAU5, rtol=1e-8))
>>> result = simulate(path, stop_time=2.0, output_interval=0.01)
>>> len(result), float(result["time"][-1])
(201, 2.0)
>>> [name for name in result.dtype.names if name.startswith("tip.")]
['tip.u', 'tip.v']

The same model as an FMI 3.0 unit, and a shipped scene by name:

>>> path3 = build_fmu(model, fmi_version=3)
>>> from fmubeam import load_scene
>>> load_scene("kane_spinup").hub.kind
'spinup'

- the symbolic model: :func:`build_model`, :func:`unpruned_model`, :class:`BeamProperties`,
  :class:`HubMotion`, :class:`Modes`, :mod:`formulations`, :class:`Model`, :mod:`linear`
  (linear models A, B, C, D at a steady spin or a given point, and their modes); the
  appendage's :class:`TipBody`, :class:`Damping` and :class:`Mount`;
- units: :func:`build_fmu`, :class:`SolverSettings`, :class:`SolverMethod`;
- runs: :func:`simulate`, :class:`UnitInstance`, :class:`UnitRunner`,
  :class:`UnitCallError`, :func:`simulate_model` (the Python oracle), :func:`time_grid`;
- studies: :func:`load_scene`, :func:`build_scene_units`, :func:`simulate_scene`,
  :func:`run_demo`, :mod:`metrics`.

The layers behind it are described in docs/architecture.md.
"""

from __future__ import annotations

import importlib
import logging

# A library does not print: the units' messages go to the "fmubeam" loggers, which show
# nothing unless the application configures logging.
logging.getLogger(__name__).addHandler(logging.NullHandler())

_EXPORTS = {
    "BeamProperties": "fmubeam.model.beam",
    "Damping": "fmubeam.model.beam",
    "TipBody": "fmubeam.model.tip",
    "Mount": "fmubeam.model.mount",
    "HubMotion": "fmubeam.model.hub",
    "Modes": "fmubeam.model.modes",
    "Model": "fmubeam.model.contract",
    "Variable": "fmubeam.model.contract",
    "Mechanics": "fmubeam.model.contract",
    "build_model": "fmubeam.model.assembly",
    "unpruned_model": "fmubeam.model.assembly",
    "available_outputs": "fmubeam.model.outputs",
    "build_fmu": "fmubeam.fmu",
    "SolverMethod": "fmubeam.fmu.solver",
    "SolverSettings": "fmubeam.fmu.solver",
    "UnitInstance": "fmubeam.runtime",
    "UnitRunner": "fmubeam.runtime",
    "UnitCallError": "fmubeam.runtime",
    "simulate": "fmubeam.runtime",
    "simulate_model": "fmubeam.runtime",
    "time_grid": "fmubeam.runtime",
    "Scene": "fmubeam.studies.scenes",
    "SceneError": "fmubeam.studies.scenes",
    "load_scene": "fmubeam.studies.scenes",
    "build_scene_units": "fmubeam.studies.scenes",
    "simulate_scene": "fmubeam.studies.scenes",
    "run_demo": "fmubeam.studies.demo",
}
_MODULES = {
    "formulations": "fmubeam.model.formulations",
    "linear": "fmubeam.model.linear",
    "metrics": "fmubeam.studies.metrics",
}

__all__ = sorted([*_EXPORTS, *_MODULES])


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    else:
        raise AttributeError(f"module 'fmubeam' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
