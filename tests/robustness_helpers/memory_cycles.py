"""Resident memory over many instantiate/free cycles of one unit (run as its own process).

    python memory_cycles.py UNIT_DIR FMI_VERSION ROUNDS

Each round instantiates the unit (Co-Simulation), initializes it, takes two steps, saves,
serializes, deserializes, restores and frees the FMU state, terminates and frees the
instance. After 100 warm-up rounds (caches, allocator arenas) it prints the resident
memory (``/proc/self/statm``) at the start, after half the rounds and at the end, in bytes.
"""

from __future__ import annotations

import os
import sys

import fmpy
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


def resident_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def main() -> None:
    directory, version, rounds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    description = fmpy.read_model_description(directory)
    identifier = description.coSimulation.modelIdentifier
    kind = FMU2Slave if version == 2 else FMU3Slave
    fmu = kind(guid=description.guid, unzipDirectory=directory, modelIdentifier=identifier,
               instanceName="memory")  # fmt: skip
    free = fmu.fmi2FreeInstance if version == 2 else fmu.fmi3FreeInstance

    def one_round() -> None:
        fmu.instantiate()
        if version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 0.05)
        fmu.doStep(0.05, 0.05)
        state = fmu.getFMUState()
        copy = fmu.deserializeFMUState(fmu.serializeFMUState(state)) if version == 3 else (
            fmu.deSerializeFMUstate(fmu.serializeFMUState(state)))  # fmt: skip
        fmu.setFMUState(copy)
        fmu.freeFMUState(copy)
        fmu.freeFMUState(state)
        fmu.terminate()
        free(fmu.component)  # FMPy's freeInstance would also unload the library

    for _ in range(100):
        one_round()
    sizes = [resident_bytes()]
    for _ in range(2):
        for _ in range(rounds // 2):
            one_round()
        sizes.append(resident_bytes())
    print(*sizes)


if __name__ == "__main__":
    main()
