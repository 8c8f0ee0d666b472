"""Simulate a unit with FMPy, reusing one extracted unit and one instance across runs.

    from fmubeam.simulate import UnitRunner, simulate

    result = simulate("beam.fmu", stop_time=30.0, start_values={"spinup.Omega_s": 6.0})
    result["tip.v"]                       # structured numpy array, one field per variable

    with UnitRunner("beam.fmu") as runner:  # extract and load once, reset between runs
        for omega in (4.0, 6.0, 10.0):
            runs.append(runner.simulate(start_values={"spinup.Omega_s": omega}))

Extracting, parsing and loading a unit costs about 16 ms; a reused instance costs well
under a millisecond per run.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Model, FMU2Slave

FmiType = Literal["CoSimulation", "ModelExchange"]


class UnitRunner:
    """An extracted unit, its model description and one instance, reused across runs.

    ``fmu_path`` is a .fmu file (extracted to a temporary folder) or an extracted folder.

    Each :meth:`simulate` after the first calls ``fmi2Reset`` so that every run starts
    from the state right after instantiation.
    """

    def __init__(
        self,
        fmu_path: str | os.PathLike,
        fmi_type: FmiType = "CoSimulation",
        *,
        validate: bool = True,
        instance_name: str = "fmubeam",
    ) -> None:
        if fmi_type not in ("CoSimulation", "ModelExchange"):
            raise ValueError(
                f"fmi_type must be 'CoSimulation' or 'ModelExchange', not {fmi_type!r}"
            )
        self.fmu_path = Path(fmu_path)
        self.fmi_type: FmiType = fmi_type
        # an already extracted unit is used in place and left alone by close()
        self._owns_directory = not (self.fmu_path / "modelDescription.xml").is_file()
        if self._owns_directory:
            self.unzip_dir = Path(fmpy.extract(str(self.fmu_path)))
        else:
            self.unzip_dir = self.fmu_path
        try:
            self.model_description = fmpy.read_model_description(
                str(self.unzip_dir), validate=validate
            )
            interface = (
                self.model_description.coSimulation
                if fmi_type == "CoSimulation"
                else self.model_description.modelExchange
            )
            if interface is None:
                raise ValueError(f"{self.fmu_path} does not support {fmi_type}")
            unit_class = FMU2Slave if fmi_type == "CoSimulation" else FMU2Model
            self.instance = unit_class(
                guid=self.model_description.guid,
                unzipDirectory=str(self.unzip_dir),
                modelIdentifier=interface.modelIdentifier,
                instanceName=instance_name,
            )
            self.instance.instantiate()
        except BaseException:
            self._remove_directory()
            raise
        self._runs = 0

    @property
    def variable_names(self) -> list[str]:
        return [v.name for v in self.model_description.modelVariables]

    def simulate(
        self,
        start_values: dict[str, float] | None = None,
        stop_time: float | None = None,
        output_interval: float | None = None,
        input: np.ndarray | None = None,
        output: Sequence[str] | None = None,
        *,
        start_time: float | None = None,
        relative_tolerance: float | None = None,
    ) -> np.ndarray:
        """Run once from the start values; returns fmpy's structured result array.

        ``start_values`` may set states, inputs and parameters (including solver.*);
        ``input`` is an fmpy input signal table (structured array with ``time`` first);
        ``output`` lists the variables to record (default: all outputs).
        """
        if self._runs > 0:
            self.instance.reset()
        self._runs += 1
        return fmpy.simulate_fmu(
            str(self.unzip_dir),
            validate=False,
            start_time=start_time,
            stop_time=stop_time,
            output_interval=output_interval,
            relative_tolerance=relative_tolerance,
            fmi_type=self.fmi_type,
            start_values=dict(start_values or {}),
            input=input,
            output=list(output) if output is not None else None,
            model_description=self.model_description,
            fmu_instance=self.instance,
        )

    def close(self) -> None:
        """Free the instance and delete the extracted files."""
        instance = getattr(self, "instance", None)
        if instance is not None:
            instance.freeInstance()
            self.instance = None
        self._remove_directory()

    def _remove_directory(self) -> None:
        if self._owns_directory:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self) -> UnitRunner:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def simulate(
    fmu: str | os.PathLike | UnitRunner,
    start_values: dict[str, float] | None = None,
    stop_time: float | None = None,
    output_interval: float | None = None,
    input: np.ndarray | None = None,
    fmi_type: FmiType = "CoSimulation",
    output: Sequence[str] | None = None,
    *,
    start_time: float | None = None,
    relative_tolerance: float | None = None,
) -> np.ndarray:
    """Simulate a unit (a path, or a :class:`UnitRunner` to reuse) and return the result.

    The result is fmpy's structured array: ``result["time"]``, ``result["<output>"]``.
    With a runner, ``fmi_type`` is the runner's.
    """
    options = dict(
        start_values=start_values,
        stop_time=stop_time,
        output_interval=output_interval,
        input=input,
        output=output,
        start_time=start_time,
        relative_tolerance=relative_tolerance,
    )
    if isinstance(fmu, UnitRunner):
        return fmu.simulate(**options)
    with UnitRunner(fmu, fmi_type) as runner:
        return runner.simulate(**options)
