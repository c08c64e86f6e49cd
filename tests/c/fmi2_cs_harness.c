/* A minimal FMI 2.0 co-simulation importer in C: the tests run it to show that the project's
 * FMUs load and run as any FMU does in a non-Python tool (tests/c/test_native_controller.py:
 * MRControllerNative.fmu with no Python in the process; tests/c/test_c_host.py: every FMU, the
 * pythonfmu ones with libpython preloaded; under wine, the win64 binary).
 *
 * Usage: fmi2_cs_harness STEPS STEP_S ROUNDS FMU [FMU...]
 *   with each FMU given by four arguments: DIR INTEGER IN OUT
 *   DIR      the unzipped FMU (modelIdentifier and guid read from DIR/modelDescription.xml;
 *            the binary is DIR/binaries/linux64/<id>.so, or binaries/win64/<id>.dll on Windows)
 *   INTEGER  VR=VALUE: one Integer parameter set in initialisation mode (e.g. the strategy), or -
 *   IN       VR:AMP[:OFFSET],... the Real inputs, or -: input i is set before every step to
 *            u_i(t_k) = OFFSET + AMP sin(2 pi (1.1 + 0.37 i) t_k + i)
 *            or VR,...@FILE: the inputs' values from FILE, STEPS rows of one little-endian
 *            double per input (no parsing, no sin: the same bits on every platform)
 *   OUT      VR,... the Real outputs read after every step, or -
 *
 * Each round loads every FMU's library, instantiates every FMU (all alive at once), sets up and
 * initialises them, steps them in lock step for k = 0..STEPS-1 (fmi2DoStep(t_k, STEP_S)),
 * terminates and frees them all and unloads the libraries; ROUNDS > 1 runs that again in the
 * same process. Printed after every step of every FMU: "round,fmu,k,u...,y..." with %.17g
 * (every double exactly). Exit code 0 on success, 1 on any FMI error (the FMUs' messages go to
 * stderr), 2 on bad arguments. */
#ifdef _WIN32
#define __USE_MINGW_ANSI_STDIO 1 /* a printf that prints %.17g exactly, as glibc's does */
#include <windows.h>
#else
#include <dlfcn.h>
#endif
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_FMUS 8
#define MAX_IN 64
#define MAX_OUT 256

#ifdef _WIN32
typedef HMODULE lib_t;
static lib_t lib_open(const char *path) { return LoadLibraryA(path); }
static void *lib_sym(lib_t lib, const char *name) { return (void *)(size_t)GetProcAddress(lib, name); }
static void lib_close(lib_t lib) { FreeLibrary(lib); }
#define PLATFORM_DIR "win64"
#define LIB_SUFFIX ".dll"
#else
typedef void *lib_t;
static lib_t lib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(lib_t lib, const char *name) { return dlsym(lib, name); }
static void lib_close(lib_t lib) { dlclose(lib); }
#define PLATFORM_DIR "linux64"
#define LIB_SUFFIX ".so"
#endif

typedef struct {
    const char *dir;
    char id[256], guid[256];
    int int_vr, int_value, n_in, n_out;
    fmi2ValueReference in_vr[MAX_IN], out_vr[MAX_OUT];
    double amp[MAX_IN], offset[MAX_IN];
    double *table; /* STEPS x n_in values read from a file, or NULL */
    lib_t lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} fmu_t;

static void log_message(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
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

static int read_description(fmu_t *m) {
    char path[4096], *xml;
    FILE *f;
    long size;
    snprintf(path, sizeof path, "%s/modelDescription.xml", m->dir);
    f = fopen(path, "rb");
    if (!f) { perror(path); return 1; }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    xml = (char *)malloc((size_t)size + 1);
    if (!xml || fread(xml, 1, (size_t)size, f) != (size_t)size) { fclose(f); free(xml); return 1; }
    xml[size] = '\0';
    fclose(f);
    if (attribute(xml, "<CoSimulation", "modelIdentifier", m->id, sizeof m->id)
        || attribute(xml, "<fmiModelDescription", "guid", m->guid, sizeof m->guid)) {
        fprintf(stderr, "no modelIdentifier/guid in %s\n", path);
        free(xml);
        return 1;
    }
    free(xml);
    return 0;
}

/* "VR,...@FILE": STEPS rows of n_in doubles */
static int read_table(fmu_t *m, const char *spec, int steps) {
    const char *p = spec;
    FILE *f;
    size_t n;
    while (*p != '@') {
        char *end;
        unsigned long vr = strtoul(p, &end, 10);
        if (end == p || m->n_in >= MAX_IN) return 1;
        m->in_vr[m->n_in++] = (fmi2ValueReference)vr;
        p = end;
        if (*p == ',') p++;
        else if (*p != '@') return 1;
    }
    n = (size_t)steps * (size_t)m->n_in;
    m->table = (double *)malloc(n * sizeof(double) + 1);
    f = fopen(p + 1, "rb");
    if (!m->table || !f) { perror(p + 1); if (f) fclose(f); return 1; }
    if (fread(m->table, sizeof(double), n, f) != n || fgetc(f) != EOF) {
        fprintf(stderr, "%s: not %lu doubles\n", p + 1, (unsigned long)n);
        fclose(f);
        return 1;
    }
    fclose(f);
    return 0;
}

/* "VR:AMP[:OFFSET],...", "VR,...@FILE" or "-" */
static int parse_inputs(fmu_t *m, const char *spec, int steps) {
    const char *p = spec;
    m->n_in = 0;
    if (strcmp(spec, "-") == 0) return 0;
    if (strchr(spec, '@')) return read_table(m, spec, steps);
    while (*p) {
        char *end;
        unsigned long vr = strtoul(p, &end, 10);
        if (end == p || *end != ':' || m->n_in >= MAX_IN) return 1;
        p = end + 1;
        m->amp[m->n_in] = strtod(p, &end);
        if (end == p) return 1;
        p = end;
        m->offset[m->n_in] = 0.0;
        if (*p == ':') {
            p++;
            m->offset[m->n_in] = strtod(p, &end);
            if (end == p) return 1;
            p = end;
        }
        m->in_vr[m->n_in++] = (fmi2ValueReference)vr;
        if (*p == ',') p++;
        else if (*p) return 1;
    }
    return 0;
}

static int parse_outputs(fmu_t *m, const char *spec) {
    const char *p = spec;
    m->n_out = 0;
    if (strcmp(spec, "-") == 0) return 0;
    while (*p) {
        char *end;
        unsigned long vr = strtoul(p, &end, 10);
        if (end == p || m->n_out >= MAX_OUT) return 1;
        m->out_vr[m->n_out++] = (fmi2ValueReference)vr;
        p = end;
        if (*p == ',') p++;
        else if (*p) return 1;
    }
    return 0;
}

#define LOAD(field, name) \
    m->field = (name##TYPE *)lib_sym(m->lib, #name); \
    if (!m->field) { fprintf(stderr, "%s: missing %s\n", m->id, #name); return 1; }

static int load(fmu_t *m) {
    char path[4400];
    snprintf(path, sizeof path, "%s/binaries/%s/%s%s", m->dir, PLATFORM_DIR, m->id, LIB_SUFFIX);
    m->lib = lib_open(path);
    if (!m->lib) {
#ifdef _WIN32
        fprintf(stderr, "LoadLibrary %s failed: error %lu\n", path, (unsigned long)GetLastError());
#else
        fprintf(stderr, "dlopen: %s\n", dlerror());
#endif
        return 1;
    }
    LOAD(instantiate, fmi2Instantiate)
    LOAD(setup, fmi2SetupExperiment)
    LOAD(enter_init, fmi2EnterInitializationMode)
    LOAD(exit_init, fmi2ExitInitializationMode)
    LOAD(set_integer, fmi2SetInteger)
    LOAD(set_real, fmi2SetReal)
    LOAD(get_real, fmi2GetReal)
    LOAD(do_step, fmi2DoStep)
    LOAD(terminate, fmi2Terminate)
    LOAD(free_instance, fmi2FreeInstance)
    return 0;
}

#define CHECK(m, call) \
    if ((call) > fmi2Warning) { fprintf(stderr, "%s: %s failed\n", (m)->id, #call); return 1; }

static fmi2CallbackFunctions callbacks = {log_message, calloc, free, NULL, NULL};

static int start(fmu_t *m, int j) {
    char uri[4200], name[32];
    snprintf(uri, sizeof uri, "file://%s/resources", m->dir);
    snprintf(name, sizeof name, "fmu%d", j);
    m->c = m->instantiate(name, fmi2CoSimulation, m->guid, uri, &callbacks, fmi2False, fmi2False);
    if (!m->c) { fprintf(stderr, "%s: fmi2Instantiate failed\n", m->id); return 1; }
    CHECK(m, m->setup(m->c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(m, m->enter_init(m->c))
    if (m->int_vr >= 0) {
        fmi2ValueReference vr = (fmi2ValueReference)m->int_vr;
        fmi2Integer v = m->int_value;
        CHECK(m, m->set_integer(m->c, &vr, 1, &v))
    }
    CHECK(m, m->exit_init(m->c))
    return 0;
}

static int step(fmu_t *m, int round, int j, int k, double h) {
    double t = k * h, u[MAX_IN], y[MAX_OUT];
    int i;
    for (i = 0; i < m->n_in; i++)
        u[i] = m->table ? m->table[(size_t)k * (size_t)m->n_in + (size_t)i]
                        : m->offset[i] + m->amp[i] * sin(2.0 * 3.141592653589793 * (1.1 + 0.37 * i) * t + i);
    if (m->n_in) CHECK(m, m->set_real(m->c, m->in_vr, (size_t)m->n_in, u))
    CHECK(m, m->do_step(m->c, t, h, fmi2True))
    if (m->n_out) CHECK(m, m->get_real(m->c, m->out_vr, (size_t)m->n_out, y))
    printf("%d,%d,%d", round, j, k);
    for (i = 0; i < m->n_in; i++) printf(",%.17g", u[i]);
    for (i = 0; i < m->n_out; i++) printf(",%.17g", y[i]);
    printf("\n");
    return 0;
}

int main(int argc, char **argv) {
    fmu_t fmus[MAX_FMUS];
    int steps, rounds, n, j, k, r;
    double h;

    if (argc < 8 || (argc - 4) % 4 != 0 || (argc - 4) / 4 > MAX_FMUS) {
        fprintf(stderr, "usage: %s STEPS STEP_S ROUNDS (DIR VR=VALUE|- VR:AMP[:OFFSET],...|- VR,...|-)...\n",
                argv[0]);
        return 2;
    }
    steps = atoi(argv[1]);
    h = atof(argv[2]);
    rounds = atoi(argv[3]);
    n = (argc - 4) / 4;
    memset(fmus, 0, sizeof fmus);
    for (j = 0; j < n; j++) {
        fmu_t *m = &fmus[j];
        char **a = argv + 4 + 4 * j;
        m->dir = a[0];
        m->int_vr = -1;
        if (strcmp(a[1], "-") != 0 && sscanf(a[1], "%d=%d", &m->int_vr, &m->int_value) != 2) return 2;
        if (parse_inputs(m, a[2], steps) || parse_outputs(m, a[3])) {
            fprintf(stderr, "bad input or output list for %s\n", a[0]);
            return 2;
        }
        if (read_description(m)) return 1;
    }
    for (r = 0; r < rounds; r++) {
        for (j = 0; j < n; j++)
            if (load(&fmus[j])) return 1;
        for (j = 0; j < n; j++)
            if (start(&fmus[j], j)) return 1;
        for (k = 0; k < steps; k++)
            for (j = 0; j < n; j++)
                if (step(&fmus[j], r, j, k, h)) return 1;
        for (j = 0; j < n; j++) {
            CHECK(&fmus[j], fmus[j].terminate(fmus[j].c))
            fmus[j].free_instance(fmus[j].c);
        }
        for (j = 0; j < n; j++) lib_close(fmus[j].lib);
    }
    for (j = 0; j < n; j++) free(fmus[j].table);
    fflush(stdout);
    return 0;
}
