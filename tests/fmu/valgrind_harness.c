/* valgrind_harness.c -- instantiate / step / get-set state / reset / free an FMI 2 FMU built from its
 * sources (linked statically into this program), for tests/fmu/test_valgrind.py. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
    (void)env; (void)name; (void)cat;
    if (st >= fmi2Discard) fprintf(stderr, "[%d] %s\n", (int)st, msg);
}

int main(int argc, char **argv) {
    if (argc < 2) return 2;
    const char *guid = argv[1];
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    int failures = 0;
    for (int rep = 0; rep < 2; rep++) {
        fmi2Component c = fmi2Instantiate("cs", fmi2CoSimulation, guid, "file:///tmp", &cb, fmi2False, fmi2False);
        if (!c) return 3;
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        fmi2ValueReference vr_in = (fmi2ValueReference)atoi(argv[2]);
        fmi2Real one = 1.0;
        fmi2SetReal(c, &vr_in, 1, &one);
        double t = 0.0;
        fmi2FMUstate s = NULL;
        for (int k = 0; k < 40; k++) {
            if (fmi2DoStep(c, t, 1e-3, fmi2True) != fmi2OK) failures++;
            t += 1e-3;
            if (k == 20) fmi2GetFMUstate(c, &s);
        }
        size_t n = 0;
        fmi2SerializedFMUstateSize(c, s, &n);
        char buf[65536];
        if (n > sizeof buf) return 4;
        fmi2SerializeFMUstate(c, s, buf, n);
        fmi2FMUstate s2 = NULL;
        fmi2DeSerializeFMUstate(c, buf, n, &s2);
        fmi2SetFMUstate(c, s2);
        fmi2FreeFMUstate(c, &s);
        fmi2FreeFMUstate(c, &s2);
        /* bad calls must be clean too */
        fmi2Real nan = 0.0 / 0.0, v;
        fmi2SetReal(c, &vr_in, 1, &nan);
        fmi2ValueReference bad = 999999;
        fmi2GetReal(c, &bad, 1, &v);
        fmi2DoStep(c, 123.0, 1e-3, fmi2True);
        fmi2Reset(c);
        fmi2Terminate(c);
        fmi2FreeInstance(c);

        if (argc > 4 && strcmp(argv[4], "cs-only") == 0) continue;
        fmi2Component me = fmi2Instantiate("me", fmi2ModelExchange, guid, "file:///tmp", &cb, fmi2False, fmi2False);
        if (!me) return 5;
        fmi2SetupExperiment(me, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(me);
        fmi2ExitInitializationMode(me);
        fmi2EnterContinuousTimeMode(me);
        double x[64], dx[64];
        size_t nx = (size_t)atoi(argv[3]);
        fmi2GetContinuousStates(me, x, nx);
        fmi2GetDerivatives(me, dx, nx);
        fmi2ValueReference unk = 1 + (fmi2ValueReference)nx, kn = 1;
        fmi2Real seed = 1.0, sens;
        fmi2GetDirectionalDerivative(me, &unk, 1, &kn, 1, &seed, &sens);
        fmi2FreeInstance(me);
    }
    fmi2Instantiate("bad", fmi2CoSimulation, "{not-the-token}", "", &cb, fmi2False, fmi2False);
    return failures ? 6 : 0;
}
