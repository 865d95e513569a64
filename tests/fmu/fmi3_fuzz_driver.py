"""Run one sequence of FMI 3 calls (through fmpy's raw function wrappers) and print the statuses as JSON.

Used by test_fmi_sequences.py in a subprocess: ``python fmi3_fuzz_driver.py SEQUENCE.json``.
SEQUENCE: ``{"fmu": path, "kind": "me"|"cs", "nx": n, "calls": [[op, *args], ...]}``.
"""

import ctypes as C
import json
import math
import sys

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave


def main(path):
    seq = json.load(open(path))
    md = read_model_description(seq["fmu"])
    cls = FMU3Model if seq["kind"] == "me" else FMU3Slave
    f = cls(guid=md.guid, unzipDirectory=extract(seq["fmu"]), modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="fuzz")
    f.instantiate()
    c = f.component
    D = C.c_double
    nx = seq["nx"]
    statuses, bad, states = [], [], []
    for op, *a in seq["calls"]:
        try:
            if op == "enter_init":
                f.fmi3EnterInitializationMode(c, int(a[0]), D(a[1]), D(a[2]), int(a[3]), D(a[4]))
            elif op == "exit_init":
                f.fmi3ExitInitializationMode(c)
            elif op == "terminate":
                f.fmi3Terminate(c)
            elif op == "reset":
                f.fmi3Reset(c)
            elif op == "do_step":
                t = (D * 1)()
                f.fmi3GetFloat64(c, (C.c_uint32 * 1)(0), 1, t, 1)
                b = [C.c_bool() for _ in range(3)]
                last = D()
                f.fmi3DoStep(c, D(t[0] if a[0] is None else a[0]), D(a[1]), True, C.byref(b[0]), C.byref(b[1]),
                             C.byref(b[2]), C.byref(last))
            elif op == "set":
                f.fmi3SetFloat64(c, (C.c_uint32 * 1)(a[0]), 1, (D * 1)(a[1]), int(a[2]))
            elif op == "get":
                v = (D * 1)()
                f.fmi3GetFloat64(c, (C.c_uint32 * 1)(a[0]), 1, v, 1)
                if not math.isfinite(v[0]):
                    bad.append([a[0], v[0]])
            elif op == "get_state":
                s = C.c_void_p()
                f.fmi3GetFMUState(c, C.byref(s))
                states.append(s)
            elif op == "set_state":
                if states:
                    f.fmi3SetFMUState(c, states[-1])
            elif op == "dir":
                sens = (D * 1)()
                f.fmi3GetDirectionalDerivative(c, (C.c_uint32 * 1)(a[0]), 1, (C.c_uint32 * 1)(a[1]), 1, (D * 1)(a[2]),
                                               1, sens, 1)
            elif op == "enter_cont":
                f.fmi3EnterContinuousTimeMode(c)
            elif op == "enter_event":
                f.fmi3EnterEventMode(c)
            elif op == "update":
                bs = [C.c_bool() for _ in range(5)]
                t = D()
                f.fmi3UpdateDiscreteStates(c, *[C.byref(b) for b in bs], C.byref(t))
            elif op == "set_time":
                f.fmi3SetTime(c, D(a[0]))
            elif op == "set_states":
                n = int(a[1])
                f.fmi3SetContinuousStates(c, (D * max(n, 1))(*([a[0]] * max(n, 1))), n)
            elif op == "get_derivatives":
                n = int(a[0])
                buf = (D * max(n, 1))()
                f.fmi3GetContinuousStateDerivatives(c, buf, n)
                if not all(math.isfinite(v) for v in buf[:n]):
                    bad.append(["der", list(buf[:n])])
            elif op == "enter_step":
                f.fmi3EnterStepMode(c)
            else:
                raise ValueError(op)
            statuses.append(0)
        except FMICallException as e:
            statuses.append(int(e.status))
    for s in states:
        try:
            f.fmi3FreeFMUState(c, C.byref(s))
        except FMICallException:
            pass
    f.fmi3FreeInstance(c)
    print(json.dumps({"statuses": statuses, "nonfinite_outputs": bad, "nx": nx}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
