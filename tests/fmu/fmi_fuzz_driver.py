"""Run one sequence of raw FMI 2 calls on an FMU binary (ctypes only) and print the statuses as JSON.

Used by test_fmi_sequences.py in a subprocess, so that a crash is a failed test, not a dead pytest:

    python fmi_fuzz_driver.py SEQUENCE.json

SEQUENCE: ``{"lib": path.so, "guid": str, "kind": 0|1 (ME|CS), "nx": n, "calls": [[op, *args], ...]}``.
Output: ``{"statuses": [...], "nonfinite_outputs": [...]}`` (getReal values that were not finite
although the call returned OK).
"""

import ctypes as C
import json
import math
import sys

LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)


class Callbacks(C.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", C.c_void_p), ("freeMemory", C.c_void_p),
                ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]


class EventInfo(C.Structure):
    _fields_ = [("newDiscreteStatesNeeded", C.c_int), ("terminateSimulation", C.c_int),
                ("nominalsOfContinuousStatesChanged", C.c_int), ("valuesOfContinuousStatesChanged", C.c_int),
                ("nextEventTimeDefined", C.c_int), ("nextEventTime", C.c_double)]


def main(path):
    seq = json.load(open(path))
    lib = C.CDLL(seq["lib"])
    messages = []
    logger = LOGGER(lambda env, name, st, cat, msg: messages.append(st))
    cb = Callbacks(logger, None, None, None, None)
    for fn in ("fmi2Instantiate",):
        getattr(lib, fn).restype = C.c_void_p
    lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.POINTER(Callbacks), C.c_int, C.c_int]
    c = lib.fmi2Instantiate(b"fuzz", seq["kind"], seq["guid"].encode(), b"file:///tmp", C.byref(cb), 0, 0)
    if not c:
        print(json.dumps({"statuses": [], "nonfinite_outputs": [], "instantiated": False}))
        return 0
    c = C.c_void_p(c)
    D = C.c_double
    nx = seq["nx"]
    statuses, bad = [], []
    states = []
    for call in seq["calls"]:
        op, args = call[0], call[1:]
        if op == "setup":
            st = lib.fmi2SetupExperiment(c, int(args[0]), D(args[1]), D(args[2]), int(args[3]), D(args[4]))
        elif op == "enter_init":
            st = lib.fmi2EnterInitializationMode(c)
        elif op == "exit_init":
            st = lib.fmi2ExitInitializationMode(c)
        elif op == "terminate":
            st = lib.fmi2Terminate(c)
        elif op == "reset":
            st = lib.fmi2Reset(c)
        elif op == "do_step":
            t = D()
            lib.fmi2GetReal(c, (C.c_uint * 1)(0), C.c_size_t(1), C.byref(t))
            t0 = t.value if args[0] is None else args[0]
            st = lib.fmi2DoStep(c, D(t0), D(args[1]), 1)
        elif op == "set_real":
            st = lib.fmi2SetReal(c, (C.c_uint * 1)(args[0]), C.c_size_t(1), (D * 1)(args[1]))
        elif op == "get_real":
            v = (D * 1)()
            st = lib.fmi2GetReal(c, (C.c_uint * 1)(args[0]), C.c_size_t(1), v)
            if st == 0 and not math.isfinite(v[0]):
                bad.append([args[0], v[0]])
        elif op == "get_state":
            s = C.c_void_p()
            st = lib.fmi2GetFMUstate(c, C.byref(s))
            if st == 0:
                states.append(s)
        elif op == "set_state":
            st = lib.fmi2SetFMUstate(c, states[-1]) if states else 0
        elif op == "serialize":
            if states:
                n = C.c_size_t()
                st = lib.fmi2SerializedFMUstateSize(c, states[-1], C.byref(n))
                buf = (C.c_char * max(n.value + int(args[0]), 1))()
                st = max(st, lib.fmi2SerializeFMUstate(c, states[-1], buf, C.c_size_t(n.value + int(args[0]))))
                s2 = C.c_void_p()
                st = max(st, lib.fmi2DeSerializeFMUstate(c, buf, C.c_size_t(n.value + int(args[0])), C.byref(s2)))
                if s2.value:
                    states.append(s2)
            else:
                st = 0
        elif op == "dir":
            sens = (D * 1)()
            st = lib.fmi2GetDirectionalDerivative(c, (C.c_uint * 1)(args[0]), C.c_size_t(1), (C.c_uint * 1)(args[1]),
                                                  C.c_size_t(1), (D * 1)(args[2]), sens)
        elif op == "enter_cont":
            st = lib.fmi2EnterContinuousTimeMode(c)
        elif op == "enter_event":
            st = lib.fmi2EnterEventMode(c)
        elif op == "new_discrete":
            ei = EventInfo()
            st = lib.fmi2NewDiscreteStates(c, C.byref(ei))
        elif op == "set_time":
            st = lib.fmi2SetTime(c, D(args[0]))
        elif op == "set_states":
            n = int(args[1])
            st = lib.fmi2SetContinuousStates(c, (D * max(n, 1))(*([args[0]] * max(n, 1))), C.c_size_t(n))
        elif op == "get_derivatives":
            n = int(args[0])
            buf = (D * max(n, 1))()
            st = lib.fmi2GetDerivatives(c, buf, C.c_size_t(n))
            if st == 0 and not all(math.isfinite(v) for v in buf[:n]):
                bad.append(["der", list(buf[:n])])
        elif op == "completed":
            a, b = C.c_int(), C.c_int()
            st = lib.fmi2CompletedIntegratorStep(c, 1, C.byref(a), C.byref(b))
        else:
            raise ValueError(op)
        statuses.append(int(st))
    for s in states:
        lib.fmi2FreeFMUstate(c, C.byref(s))
    lib.fmi2FreeInstance(c)
    print(json.dumps({"statuses": statuses, "nonfinite_outputs": bad, "instantiated": True, "n_log": len(messages),
                      "nx": nx}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
