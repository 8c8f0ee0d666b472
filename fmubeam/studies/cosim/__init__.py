"""Co-simulation of FMI 2.0 Co-Simulation units.

A :class:`System` names its units (paths of .fmu files), the connections between them and
start values; it is stored as an SSP file (:mod:`~.ssp`) so that other tools, ``fmpy.ssp``
among them, load the same system. :class:`CoSimulation` (:mod:`~.master`) steps the units
together; :mod:`~.results` writes what it recorded.

    system = System("craft", units={"bus": bus_fmu, "beam": beam_fmu},
                    connections=[Connection("bus", "bus.omega", "beam", "hub.omega"), ...])
    write_ssp(system, "craft.ssp")
    result = cosimulate(read_ssp("craft.ssp"), stop_time=20.0, step_size=0.01,
                        method="iterative")
    result["bus.bus.omega"]            # "<unit>.<variable>", one row per communication point
"""

from fmubeam.studies.cosim.master import (
    AndersonSolver,
    CoSimulation,
    CoSimulationError,
    CoSimulationStatistics,
    cosimulate,
)
from fmubeam.studies.cosim.monolithic import compose_models, monolithic_start_values
from fmubeam.studies.cosim.results import (
    compare_results,
    plot_result,
    read_csv,
    renamed,
    result_units,
    write_csv,
)
from fmubeam.studies.cosim.ssp import (
    MASTER_ANNOTATION,
    OSP_ANNOTATION,
    SSPError,
    parameter_file,
    read_ssp,
    write_ssp,
)
from fmubeam.studies.cosim.system import EXTRAPOLATIONS, METHODS, Connection, System

__all__ = [
    "EXTRAPOLATIONS",
    "MASTER_ANNOTATION",
    "METHODS",
    "OSP_ANNOTATION",
    "AndersonSolver",
    "CoSimulation",
    "CoSimulationError",
    "CoSimulationStatistics",
    "Connection",
    "SSPError",
    "System",
    "compare_results",
    "compose_models",
    "cosimulate",
    "monolithic_start_values",
    "parameter_file",
    "plot_result",
    "read_csv",
    "read_ssp",
    "renamed",
    "result_units",
    "write_csv",
    "write_ssp",
]
