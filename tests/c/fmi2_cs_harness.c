/* A minimal FMI 2.0 co-simulation importer in C, with no Python anywhere in the process:
 * the test (tests/test_native_controller.py) runs it to show that MRControllerNative.fmu loads
 * and runs as any FMU does in a non-Python tool.
 *
 * Usage: fmi2_cs_harness UNZIPPED_FMU_DIR STEPS STEP_S INTEGER_VR=VALUE|- N_INPUTS OUT_VR...
 *
 * Reads modelIdentifier and guid from UNZIPPED_FMU_DIR/modelDescription.xml, loads
 * binaries/linux64/<modelIdentifier>.so, instantiates, optionally sets one Integer parameter
 * (e.g. 9=3: the strategy), initialises, then for k = 0..STEPS-1 sets the inputs with value
 * references 0..N_INPUTS-1 to u_i(t_k) = A_i sin(2 pi f_i t_k + i) and calls fmi2DoStep(t_k, h),
 * printing "k,u_0..u_{n-1},y_0..y_{m-1}" with %.17g (every double exactly). Exit code 0 on
 * success, 1 on any FMI error (the FMU's messages are printed to stderr). */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s %d: ", category, name, (int)status);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static int attribute(const char *xml, const char *element, const char *attr, char *out, size_t len) {
    const char *e = strstr(xml, element), *a, *end;
    char key[64];
    if (!e) return 1;
    snprintf(key, sizeof key, " %s=\"", attr);
    a = strstr(e, key);
    if (!a) return 1;
    a += strlen(key);
    end = strchr(a, '"');
    if (!end || (size_t)(end - a) >= len) return 1;
    memcpy(out, a, (size_t)(end - a));
    out[end - a] = '\0';
    return 0;
}

#define LOAD(name) \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 1; }

#define CHECK(call) \
    if ((call) > fmi2Warning) { fprintf(stderr, "%s failed\n", #call); return 1; }

int main(int argc, char **argv) {
    char path[4096], id[256], guid[256], *xml;
    FILE *f;
    long size;
    void *lib;
    int steps, n_in, n_out, k, i, int_vr = -1, int_value = 0;
    double h;
    fmi2ValueReference in_vr[64], out_vr[256];
    double u[64], y[256];
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c;

    if (argc < 7) {
        fprintf(stderr, "usage: %s DIR STEPS STEP_S INT_VR=VALUE|- N_INPUTS OUT_VR...\n", argv[0]);
        return 2;
    }
    steps = atoi(argv[2]);
    h = atof(argv[3]);
    if (strcmp(argv[4], "-") != 0 && sscanf(argv[4], "%d=%d", &int_vr, &int_value) != 2) return 2;
    n_in = atoi(argv[5]);
    n_out = argc - 6;
    if (n_in > 64 || n_out > 256) return 2;
    for (i = 0; i < n_in; i++) in_vr[i] = (fmi2ValueReference)i;
    for (i = 0; i < n_out; i++) out_vr[i] = (fmi2ValueReference)atoi(argv[6 + i]);

    snprintf(path, sizeof path, "%s/modelDescription.xml", argv[1]);
    f = fopen(path, "rb");
    if (!f) { perror(path); return 1; }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    xml = (char *)malloc((size_t)size + 1);
    if (!xml || fread(xml, 1, (size_t)size, f) != (size_t)size) return 1;
    xml[size] = '\0';
    fclose(f);
    if (attribute(xml, "<CoSimulation", "modelIdentifier", id, sizeof id)
        || attribute(xml, "<fmiModelDescription", "guid", guid, sizeof guid)) {
        fprintf(stderr, "no modelIdentifier/guid in %s\n", path);
        return 1;
    }
    free(xml);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], id);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 1; }
    {
        LOAD(fmi2Instantiate)
        LOAD(fmi2SetupExperiment)
        LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode)
        LOAD(fmi2SetInteger)
        LOAD(fmi2SetReal)
        LOAD(fmi2GetReal)
        LOAD(fmi2DoStep)
        LOAD(fmi2Terminate)
        LOAD(fmi2FreeInstance)
        char uri[4200];
        snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
        c = fmi2Instantiate("harness", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        CHECK(fmi2EnterInitializationMode(c))
        if (int_vr >= 0) {
            fmi2ValueReference vr = (fmi2ValueReference)int_vr;
            fmi2Integer v = int_value;
            CHECK(fmi2SetInteger(c, &vr, 1, &v))
        }
        CHECK(fmi2ExitInitializationMode(c))
        for (k = 0; k < steps; k++) {
            double t = k * h;
            for (i = 0; i < n_in; i++) {
                /* displacements ~ mm, velocities ~ 0.1 m/s, force ~ 500 N, accelerations ~ m/s2 */
                double amp = i < 2 ? 5e-3 : (i < 4 ? 0.1 : (i == 5 ? 500.0 : 3.0));
                u[i] = amp * sin(2.0 * 3.141592653589793 * (1.1 + 0.37 * i) * t + i);
            }
            CHECK(fmi2SetReal(c, in_vr, (size_t)n_in, u))
            CHECK(fmi2DoStep(c, t, h, fmi2True))
            CHECK(fmi2GetReal(c, out_vr, (size_t)n_out, y))
            printf("%d", k);
            for (i = 0; i < n_in; i++) printf(",%.17g", u[i]);
            for (i = 0; i < n_out; i++) printf(",%.17g", y[i]);
            printf("\n");
        }
        CHECK(fmi2Terminate(c))
        fmi2FreeInstance(c);
    }
    dlclose(lib);
    return 0;
}
