"""The variable table of a unit: every scalar the unit exposes, with its value reference.

Both the modelDescription.xml and the generated C configuration header are written from
this one table, so they cannot disagree. Value references are unique across types and
follow the order of ModelVariables (index = value reference + 1):

    time, states, der(states), inputs, parameters, outputs, solver.* (Real, then Integer)
"""

from __future__ import annotations

from dataclasses import dataclass

from fmubeam.fmu.solver import SOLVER_PARAMETERS, SolverSettings, start_values
from fmubeam.fmu.units import derivative_unit
from fmubeam.model.contract import Model


@dataclass(frozen=True)
class UnitVariable:
    """One ScalarVariable of the unit."""

    name: str
    value_reference: int
    kind: str  # time, state, derivative, input, parameter, output, solver
    index: int  # position within its kind
    type: str  # Real or Integer
    causality: str
    variability: str
    initial: str | None
    start: float | int | None
    unit: str = ""
    nominal: float | None = None
    min: float | None = None
    max: float | None = None
    description: str = ""
    derivative: int | None = None  # ModelVariables index of the state (der(x) only)
    min_exclusive: bool = False  # inputs and parameters: the value must be greater than min
    follows: int | None = None  # parameters: index of the parameter it follows until set
    derivative_of: int | None = None  # inputs: index of the input it is the derivative of

    @property
    def model_variables_index(self) -> int:
        """1-based index in ModelVariables, as used by ModelStructure."""
        return self.value_reference + 1


def unit_variables(
    model: Model, solver: SolverSettings | dict[str, float] | None = None
) -> list[UnitVariable]:
    """All variables of the unit built from ``model``, in ModelVariables order."""
    variables: list[UnitVariable] = []

    def add(**fields) -> UnitVariable:
        variable = UnitVariable(value_reference=len(variables), **fields)
        variables.append(variable)
        return variable

    add(name="time", kind="time", index=0, type="Real", causality="independent",
        variability="continuous", initial=None, start=None, unit="s",
        description="simulation time")  # fmt: skip
    state_indices = []
    for i, state in enumerate(model.states):
        added = add(
            name=state.name, kind="state", index=i, type="Real", causality="output",
            variability="continuous", initial="exact", start=state.start, unit=state.unit,
            nominal=state.nominal, min=state.min, max=state.max,
            description=state.description,
        )  # fmt: skip
        state_indices.append(added.model_variables_index)
    for i, state in enumerate(model.states):
        add(
            name=f"der({state.name})", kind="derivative", index=i, type="Real",
            causality="local", variability="continuous", initial=None, start=None,
            unit=derivative_unit(state.unit), description=f"time derivative of {state.name}",
            derivative=state_indices[i],
        )  # fmt: skip
    input_index = {v.name: i for i, v in enumerate(model.inputs)}
    for i, variable in enumerate(model.inputs):
        of = variable.derivative_of
        add(
            name=variable.name, kind="input", index=i, type="Real", causality="input",
            variability="continuous", initial=None, start=variable.start, unit=variable.unit,
            nominal=variable.nominal, min=variable.min, max=variable.max,
            description=variable.description, min_exclusive=variable.min_exclusive,
            derivative_of=None if of is None else input_index[of],
        )  # fmt: skip
    parameter_index = {v.name: i for i, v in enumerate(model.parameters)}
    for i, variable in enumerate(model.parameters):
        variability = variable.variability if variable.variability != "continuous" else "fixed"
        description = variable.description
        if variable.follows is not None:
            description += f"; takes the value of {variable.follows} unless set itself"
        if variability not in ("fixed", "tunable"):
            raise ValueError(
                f"parameter {variable.name!r}: variability {variable.variability!r} "
                "must be 'fixed' or 'tunable'"
            )
        add(
            name=variable.name, kind="parameter", index=i, type="Real", causality="parameter",
            variability=variability, initial="exact", start=variable.start, unit=variable.unit,
            nominal=variable.nominal, min=variable.min, max=variable.max,
            description=description, min_exclusive=variable.min_exclusive,
            follows=None if variable.follows is None else parameter_index[variable.follows],
        )  # fmt: skip
    for i, variable in enumerate(model.outputs):
        add(
            name=variable.name, kind="output", index=i, type="Real", causality="output",
            variability="continuous", initial=None, start=None, unit=variable.unit,
            nominal=variable.nominal, min=variable.min, max=variable.max,
            description=variable.description,
        )  # fmt: skip
    starts = start_values(solver)
    for i, parameter in enumerate(SOLVER_PARAMETERS):
        add(
            name=parameter.name, kind="solver", index=i, type=parameter.type,
            causality="parameter", variability="tunable", initial="exact",
            start=starts[parameter.name], unit=parameter.unit, min=parameter.minimum,
            max=parameter.maximum, description=parameter.description,
        )  # fmt: skip
    names = [v.name for v in variables]
    if len(set(names)) != len(names):
        clash = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"model {model.name!r}: names clash with the unit's own: {clash}")
    return variables
