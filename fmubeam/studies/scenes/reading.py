"""Reading a scene file: every value checked, an error (:class:`SceneError`) naming the
file, the key, the value and what is allowed. Unknown keys are errors, so a misspelt key
is never ignored. A bare name is a scene shipped with fmubeam (package data).
"""

from __future__ import annotations

import difflib
import logging
import math
import re
import reprlib
import sys
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from fmubeam.fmu.solver import SOLVER_PARAMETERS, SolverMethod, SolverSettings
from fmubeam.model import formulations
from fmubeam.model.axial import AXIAL_BASES, AXIAL_FIELDS
from fmubeam.model.beam import PRESETS, BeamProperties, Damping
from fmubeam.model.hub import DRIVES, HUB_KINDS, KINDS, SPINUP, HubMotion, hub_kind
from fmubeam.model.modes import MAX_MODES, Modes
from fmubeam.model.mount import Mount
from fmubeam.model.outputs import ALL_OUTPUTS
from fmubeam.model.parameters import PARAMETER_NAMES
from fmubeam.model.tip import TipBody
from fmubeam.studies.scenes.scene import SIGNAL_KINDS, Scene, SceneError, Signal, constant_signal

SHIPPED = "fmubeam.models"  # the shipped scenes: the top-level models/ folder, installed as this
_TOP_KEYS = (
    "name",
    "description",
    "formulation",
    "outputs",
    "fixed",
    "beam",
    "tip",
    "damping",
    "hub",
    "mount",
    "modes",
    "solver",
    "simulation",
)


_BEAM_NUMBERS = ("L", "rhoA", "EI", "EA", "EI_w", "GJ", "rhoIp")
_LOG = logging.getLogger(__name__)
_BEAM_OPTIONAL = ("EI_w", "GJ", "rhoIp")
_BEAM_SHAPES = ("rhoA_shape", "EI_shape", "EA_shape")


_MISSING = object()  # marks a key that is absent (None and 0 are values)
MAX_SCENE_BYTES = 4 * 2**20  # a scene is a few kB; a long table signal a few hundred
MAX_KEY_PARTS = 32  # a scene's keys have at most four parts (simulation.inputs."x".kind)
# A dotted key of more than MAX_KEY_PARTS parts, anywhere (possessive and look-behind:
# linear in the length of the text). Python's TOML reader takes time and memory quadratic
# in a key's parts: 8000 parts take 0.26 GB, 100 000 parts more than 23 GB.
_KEY = r"""(?:(?<![A-Za-z0-9_-])[A-Za-z0-9_-]++|"[^"\n]*+"|'[^'\n]*+')"""
_LONG_KEY = re.compile(_KEY + r"(?:[ \t]*+\.[ \t]*+" + _KEY + f"){{{MAX_KEY_PARTS}}}")
MAX_NAME_LENGTH = 64  # a scene's name starts its units' file names (at most 255 bytes)
_SHOWN = reprlib.Repr()  # values in messages: nesting and length cut short
_SHOWN.maxlevel, _SHOWN.maxstring, _SHOWN.maxother, _SHOWN.maxlong = 3, 60, 60, 40


def _is_number(value: object) -> bool:
    """An int or float (not a bool) that converts to a float (not a 5000-digit integer)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


class _Checker:
    """Reads values out of the parsed TOML, raising SceneError naming file, key and value."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, value: object, allowed: str) -> SceneError:
        shown = "missing" if value is _MISSING else f"= {_SHOWN.repr(value)}"
        return SceneError(f"{self.source}: {key} {shown}: allowed: {allowed}")

    def table(self, data: dict, key: str, allowed_keys: tuple[str, ...], required: bool) -> dict:
        value = data.get(key.rsplit(".", 1)[-1], _MISSING)
        if value is _MISSING:
            if required:
                raise self.fail(key, value, f"a table [{key}] (this key is required)")
            return {}
        if not isinstance(value, dict):
            raise self.fail(key, value, f"a table [{key}]")
        self.known_keys(value, key, allowed_keys)
        return value

    def known_keys(self, table: dict, where: str, allowed_keys: tuple[str, ...]) -> None:
        for name in table:
            if name not in allowed_keys:
                raise SceneError(
                    f"{self.source}: {where + '.' if where else ''}{name}: unknown key; "
                    f"allowed keys{' in [' + where + ']' if where else ''}: "
                    f"{', '.join(allowed_keys)}"
                )

    def number(
        self,
        table: dict,
        key: str,
        default: float | object = None,
        minimum: float | None = None,
        positive: bool = False,
        name: str | None = None,
    ) -> float:
        """The number ``table[name]`` (name: the last part of ``key`` unless given)."""
        value = table.get(name or key.rsplit(".", 1)[-1], _MISSING)
        if value is _MISSING:
            if default is _MISSING:
                raise self.fail(key, value, "a number (this key is required)")
            return default  # type: ignore[return-value]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, value, "a number")
        if not _is_number(value):
            raise self.fail(key, value, "a finite number")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, value, "a finite number")
        if positive and value <= 0:
            raise self.fail(key, value, "a number > 0")
        if minimum is not None and value < minimum:
            raise self.fail(key, value, f"a number >= {minimum:g}")
        return value

    def integer(self, table: dict, key: str, default: int, low: int, high: int | None) -> int:
        name = key.rsplit(".", 1)[-1]
        value = table.get(name, _MISSING)
        if value is _MISSING:
            return default
        top = "" if high is None else f" and <= {high}"
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, value, f"an integer >= {low}{top}")
        if value < low or (high is not None and value > high):
            raise self.fail(key, value, f"an integer >= {low}{top}")
        return value

    def choice(self, table: dict, key: str, choices, default: object = _MISSING) -> str:
        name = key.rsplit(".", 1)[-1]
        value = table.get(name, _MISSING)
        if value is _MISSING and default is not _MISSING:
            return default  # type: ignore[return-value]
        if not isinstance(value, str) or value not in choices:
            raise self.fail(key, value, ", ".join(f'"{c}"' for c in choices))
        return value

    def triple(
        self, table: dict, key: str, default: tuple[float, float, float], minimum=None
    ) -> tuple[float, float, float]:
        """Three numbers ``table[name]`` (a list), each checked like :meth:`number`."""
        value = table.get(key.rsplit(".", 1)[-1], _MISSING)
        if value is _MISSING:
            return default
        floor = "" if minimum is None else f", each >= {minimum:g}"
        if not isinstance(value, list) or len(value) != 3:
            raise self.fail(key, value, f"a list of three numbers{floor}")
        return tuple(  # type: ignore[return-value]
            self.number({"v": v}, key, _MISSING, minimum=minimum, name="v") for v in value
        )

    def text(self, table: dict, key: str, default: str) -> str:
        value = table.get(key, default)
        if not isinstance(value, str):
            raise self.fail(key, value, "a string")
        return value

    def names(self, value: object, key: str, allowed, allow_all: bool = False) -> tuple[str, ...]:
        """A string (or "all") or a list of strings, each among ``allowed``."""
        listed = ", ".join(allowed)
        if allow_all and value == "all":
            return tuple(allowed)
        if isinstance(value, str) and allow_all:
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            what = 'a name, a list of names or "all"' if allow_all else "a list of names"
            raise self.fail(key, value, f"{what} from {listed}")
        if allow_all and not value:
            raise self.fail(key, value, f"at least one of {listed}")
        for item in value:
            if item not in allowed:
                raise SceneError(f"{self.source}: {key}: unknown name {item!r}; allowed: {listed}")
        if len(set(value)) != len(value):
            raise self.fail(key, value, "each name once")
        return tuple(value)

    def values(self, table: dict, key: str) -> dict[str, float]:
        """A table of variable name -> number."""
        value = table.get(key.rsplit(".", 1)[-1], {})
        if not isinstance(value, dict):
            raise self.fail(key, value, "a table of variable names and numbers")
        return {name: self.number(value, f'{key}."{name}"', _MISSING, name=name) for name in value}


def _read_beam(check: _Checker, data: dict) -> BeamProperties:
    table = check.table(data, "beam", ("preset", "name", *_BEAM_NUMBERS, *_BEAM_SHAPES), True)
    values: dict[str, object] = {}
    name = "custom"
    if "preset" in table:
        preset_name = check.choice(table, "beam.preset", tuple(PRESETS))
        base = PRESETS[preset_name]
        name = preset_name
        values = {k: getattr(base, k) for k in (*_BEAM_NUMBERS, *_BEAM_SHAPES)}
    for key in _BEAM_NUMBERS:
        required = "preset" not in table and key not in _BEAM_OPTIONAL
        if key in table or required:
            values[key] = check.number(table, f"beam.{key}", _MISSING, positive=True)
    for key in _BEAM_SHAPES:
        if key in table:
            shape = table[key]
            if not (isinstance(shape, list) and shape) or not all(map(_is_number, shape)):
                raise check.fail(f"beam.{key}", shape, "a list of polynomial coefficients in x/L")
            values[key] = tuple(float(c) for c in shape)
    if "preset" in table and any(k in table for k in (*_BEAM_NUMBERS, *_BEAM_SHAPES)):
        name = f"{name} (modified)"
    name = check.text(table, "name", name)
    try:
        beam = BeamProperties(name=name, **values)  # type: ignore[arg-type]
    except ValueError as error:
        raise SceneError(f"{check.source}: [beam]: {error}") from None
    if beam.GJ is None:
        _LOG.info("%s: [beam] has no GJ: the beam is torsionally rigid", check.source)
    return replace(beam, tip=_read_tip(check, data), damping=_read_damping(check, data))


def _read_tip(check: _Checker, data: dict) -> TipBody | None:
    """[tip]: a rigid body at the free end (its presence adds the ``tip.*`` parameters)."""
    if "tip" not in data:
        return None
    table = check.table(data, "tip", ("mass", "offset", "inertia"), False)
    return TipBody(
        mass=check.number(table, "tip.mass", 0.0, minimum=0.0),
        offset=check.triple(table, "tip.offset", (0.0, 0.0, 0.0)),
        inertia=check.triple(table, "tip.inertia", (0.0, 0.0, 0.0), minimum=0.0),
    )


def _read_damping(check: _Checker, data: dict) -> Damping | None:
    """[damping]: eta (the retardation time), or ratio at frequency (η = 2 ratio/frequency)."""
    if "damping" not in data:
        return None
    table = check.table(data, "damping", ("eta", "ratio", "frequency"), False)
    if ("eta" in table) == ("ratio" in table) or ("ratio" in table) != ("frequency" in table):
        raise check.fail(
            "damping", table, "eta = <s>, or ratio = <1> with frequency = <rad/s> (not both)"
        )
    if "eta" in table:
        return Damping(eta=check.number(table, "damping.eta", _MISSING, minimum=0.0))
    ratio = check.number(table, "damping.ratio", _MISSING, minimum=0.0)
    frequency = check.number(table, "damping.frequency", _MISSING, positive=True)
    return Damping.from_ratio(ratio, frequency)


def _read_hub(check: _Checker, data: dict) -> HubMotion:
    """[hub]: the kind's own keys (:class:`~fmubeam.model.hub.HubKind` ``keys``) besides
    kind, J and R."""
    kinds_keys = sorted({k for kind in HUB_KINDS.values() for k in kind.keys})
    table = check.table(data, "hub", ("kind", "J", "R", *kinds_keys), True)
    kind = hub_kind(check.choice(table, "hub.kind", KINDS))
    for key in table:
        if key in kinds_keys and key not in kind.keys:
            raise SceneError(
                f"{check.source}: hub.{key}: does not apply to hub kind {kind.name!r}; "
                f"keys for this kind: kind, J, R, {', '.join(kind.keys)}"
            )
    defaults = HubMotion()
    values = {
        "Omega_s": check.number(table, "hub.Omega_s", defaults.Omega_s, minimum=0.0),
        "T_s": check.number(table, "hub.T_s", defaults.T_s, positive=True),
        "Omega": check.number(table, "hub.Omega", defaults.Omega),
        "R": check.number(table, "hub.R", 0.0, minimum=0.0),
    }
    if kind.free:
        values["J"] = check.number(table, "hub.J", _MISSING, positive=True)
        values["drive"] = check.choice(table, "hub.drive", DRIVES, defaults.drive)
    else:
        values["J"] = check.number(table, "hub.J", 0.0, minimum=0.0)
    return HubMotion(kind=kind.name, mount=_read_mount(check, data, kind.name), **values)


def _read_mount(check: _Checker, data: dict, kind: str) -> Mount | None:
    """[mount]: where the beam's root sits on a three-axis bus (hub kind input3d)."""
    if "mount" not in data:
        return None
    table = check.table(data, "mount", ("position", "angles"), False)
    if not hub_kind(kind).mountable:
        allowed = " or ".join(f'"{k.name}"' for k in HUB_KINDS.values() if k.mountable)
        raise check.fail("mount", table, f"hub kind = {allowed} (the bus's motion as inputs)")
    return Mount(
        position=check.triple(table, "mount.position", (0.0, 0.0, 0.0)),
        angles=check.triple(table, "mount.angles", (0.0, 0.0, 0.0)),
    )


def _read_modes(check: _Checker, data: dict) -> Modes:
    keys = ("inplane", "outofplane", "axial", "torsion", "axial_basis", "axial_field")
    table = check.table(data, "modes", keys, False)
    defaults = Modes()
    modes = {
        key: check.integer(table, f"modes.{key}", getattr(defaults, key), 0, MAX_MODES)
        for key in keys[:4]
    }
    basis = check.choice(table, "modes.axial_basis", tuple(AXIAL_BASES), defaults.axial_basis)
    field = check.choice(table, "modes.axial_field", tuple(AXIAL_FIELDS), defaults.axial_field)
    if modes["inplane"] + modes["outofplane"] == 0:
        raise SceneError(
            f"{check.source}: modes: inplane = outofplane = 0: allowed: at least one bending mode"
        )
    return Modes(axial_basis=basis, axial_field=field, **modes)


def _read_solver(check: _Checker, data: dict) -> SolverSettings:
    """The [solver] table: each setting checked against the unit's own ranges."""
    keys = tuple(parameter.key for parameter in SOLVER_PARAMETERS)
    table = check.table(data, "solver", keys, False)
    settings: dict[str, object] = {}
    for parameter in SOLVER_PARAMETERS:
        key = parameter.key
        if key not in table:
            continue
        if key == "method":
            methods = tuple(method.key for method in SolverMethod)
            settings[key] = SolverMethod.from_key(check.choice(table, "solver.method", methods))
            continue
        value = table[key]
        number = _is_number(value)
        if parameter.type == "Integer":
            number = number and isinstance(value, int)
        if not (number and parameter.allows(value)):
            raise check.fail(f"solver.{key}", value, parameter.rule())
        settings[key] = parameter.check(value)
    return SolverSettings(**settings)


def _read_signal(check: _Checker, value: object, key: str) -> Signal:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return constant_signal(check.number({"v": value}, key + ".v", _MISSING))
    if not isinstance(value, dict):
        raise check.fail(key, value, f"a number or a signal table with kind = {SIGNAL_KINDS}")
    kind = check.choice(value, f"{key}.kind", SIGNAL_KINDS)
    if kind == SPINUP.name:
        check.known_keys(value, key, ("kind", "Omega_s", "T_s", "derivative", "scale"))
        settings = {
            "Omega_s": check.number(value, f"{key}.Omega_s", _MISSING, minimum=0.0),
            "T_s": check.number(value, f"{key}.T_s", _MISSING, positive=True),
            "derivative": check.integer(value, f"{key}.derivative", 0, 0, 1),
            "scale": check.number(value, f"{key}.scale", 1.0),
        }
    elif kind == "sine":
        check.known_keys(
            value, key, ("kind", "amplitude", "frequency", "phase", "offset", "derivative")
        )
        settings = {
            "amplitude": check.number(value, f"{key}.amplitude", _MISSING),
            "frequency": check.number(value, f"{key}.frequency", _MISSING, minimum=0.0),
            "phase": check.number(value, f"{key}.phase", 0.0),
            "offset": check.number(value, f"{key}.offset", 0.0),
            "derivative": check.integer(value, f"{key}.derivative", 0, 0, 1),
        }
    else:
        check.known_keys(value, key, ("kind", "time", "value"))
        times, values = value.get("time", _MISSING), value.get("value", _MISSING)
        for part, column in (("time", times), ("value", values)):
            if not (isinstance(column, list) and len(column) >= 1) or not all(
                _is_number(c) and math.isfinite(c) for c in column
            ):
                raise check.fail(f"{key}.{part}", column, "a list of finite numbers")
        if len(times) != len(values) or np.any(np.diff(times) <= 0):
            raise check.fail(
                f"{key}.time", times, "increasing times, as many as the values in 'value'"
            )
        settings = {"time": tuple(map(float, times)), "value": tuple(map(float, values))}
    return Signal(kind, tuple(settings.items()))


def _read_simulation(check: _Checker, data: dict, hub: HubMotion) -> dict:
    keys = ("stop_time", "output_interval", "start", "start_values", "parameters", "inputs")
    table = check.table(data, "simulation", keys, False)
    default_stop = hub.default_stop_time
    stop_time = check.number(table, "simulation.stop_time", default_stop, positive=True)
    interval = check.number(table, "simulation.output_interval", 0.01, positive=True)
    if interval > stop_time:
        raise check.fail("simulation.output_interval", interval, f"<= stop_time ({stop_time})")
    parameters = check.values(table, "simulation.parameters")
    for name in parameters:
        if name.startswith("solver."):
            raise SceneError(
                f"{check.source}: simulation.parameters.{name}: solver settings belong in "
                "[solver] (method, rtol, atol, step, substeps, max_steps)"
            )
    inputs = table.get("inputs", {})
    if not isinstance(inputs, dict):
        raise check.fail("simulation.inputs", inputs, "a table of input names and signals")
    return {
        "stop_time": stop_time,
        "output_interval": interval,
        "start": check.choice(table, "simulation.start", ("rest", "steady"), "rest"),
        "start_values": check.values(table, "simulation.start_values"),
        "parameters": parameters,
        "inputs": {
            name: _read_signal(check, signal, f"simulation.inputs.{name}")
            for name, signal in inputs.items()
        },
    }


def parse_scene(data: dict, source: str = "<scene>", default_name: str = "scene") -> Scene:
    """A :class:`Scene` from parsed TOML (``source`` names the file in error messages)."""
    check = _Checker(source)
    check.known_keys(data, "", _TOP_KEYS)
    if "formulation" not in data:
        raise check.fail(
            "formulation", _MISSING, f'a key, a list of keys or "all" from {formulations.KEYS}'
        )
    chosen = check.names(data["formulation"], "formulation", formulations.KEYS, allow_all=True)
    outputs = None
    if "outputs" in data:
        outputs = check.names(data["outputs"], "outputs", ALL_OUTPUTS)
    fixed = check.names(data.get("fixed", []), "fixed", PARAMETER_NAMES)
    name = check.text(data, "name", default_name)
    if not (name.isascii() and name.isidentifier() and len(name) <= MAX_NAME_LENGTH):
        origin = "" if "name" in data else " (the scene has no name, so its file's is used)"
        raise check.fail(
            "name",
            name,
            f"a name of at most {MAX_NAME_LENGTH} ASCII letters, digits and _, not starting "
            f"with a digit{origin}",
        )
    hub = _read_hub(check, data)
    scene = Scene(
        name=name,
        description=check.text(data, "description", ""),
        formulations=chosen,
        beam=_read_beam(check, data),
        hub=hub,
        modes=_read_modes(check, data),
        outputs=outputs,
        fixed=fixed,
        solver=_read_solver(check, data),
        source=source,
        **_read_simulation(check, data, hub),
    )
    for parameter in scene.parameters:
        if parameter in fixed:
            raise SceneError(
                f"{source}: simulation.parameters.{parameter}: the parameter is fixed by this "
                "scene (key 'fixed'), so it is a constant of the unit and cannot be set at run time"
            )
    return scene


def _shipped(name: str):
    """The shipped scene file ``name`` (``kane_spinup`` or ``kane_spinup.toml``), or None."""
    file = name if name.endswith(".toml") else f"{name}.toml"
    resource = resources.files(SHIPPED).joinpath(file)
    return resource if resource.is_file() else None


def load_scene(path: str | Path) -> Scene:
    """Read and check a scene file; a bare name is a scene shipped with fmubeam."""
    path = Path(path)
    if not path.exists() and path.parent == Path("."):
        resource = _shipped(path.name)
        if resource is not None:
            data = _parse_toml(resource.read_text(encoding="utf-8"), resource.name)
            return parse_scene(data, source=f"{resource.name} (shipped)", default_name=path.stem)
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_SCENE_BYTES + 1)
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file{_shipped_hint(path)}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"{path}: cannot read the scene file: {error}") from None
    if len(data) > MAX_SCENE_BYTES:
        raise SceneError(
            f"{path}: the scene file is larger than {MAX_SCENE_BYTES // 2**20} MiB: "
            "allowed: a TOML file of at most that size"
        )
    return parse_scene(_parse_toml(text, str(path)), source=str(path), default_name=path.stem)


def _parse_toml(text: str, source: str) -> dict:
    """The parsed TOML; SceneError for text that is not TOML, nests arrays or tables
    deeper than Python's recursion limit, or has an integer of more than
    ``sys.get_int_max_str_digits()`` digits (4300 by default), or a dotted key of more
    than :data:`MAX_KEY_PARTS` parts (checked first: the reader is quadratic in them)."""
    deep = _LONG_KEY.search(text)
    if deep:
        line = text.count("\n", 0, deep.start()) + 1
        raise SceneError(
            f"{source}: line {line}: a dotted key of more than {MAX_KEY_PARTS} parts: "
            f"allowed: at most {MAX_KEY_PARTS} (a scene's keys have at most four)"
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{source}: not valid TOML: {error}") from None
    except RecursionError:
        raise SceneError(
            f"{source}: not a scene: arrays or tables nested too deeply for the reader "
            f"(a scene nests a few levels)"
        ) from None
    except ValueError as error:  # an integer longer than Python converts
        raise SceneError(
            f"{source}: not a scene: an integer with more digits than the "
            f"{sys.get_int_max_str_digits()} Python reads: {error}"
        ) from None


def _shipped_hint(path: Path) -> str:
    """For a bare name that is neither a file nor shipped: the shipped names, closest first."""
    if path.parent != Path("."):
        return ""
    names = shipped_scenes()
    close = difflib.get_close_matches(path.stem, names, n=2)
    hint = f"did you mean {' or '.join(close)}? " if close else ""
    return f" nor a shipped scene ({hint}shipped: {', '.join(names)})"


def shipped_scenes() -> list[str]:
    """The names of the scenes shipped with fmubeam (``load_scene`` takes each)."""
    folder = resources.files(SHIPPED)
    return sorted(
        entry.name[: -len(".toml")] for entry in folder.iterdir() if entry.name.endswith(".toml")
    )
