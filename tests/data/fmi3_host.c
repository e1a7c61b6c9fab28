/* A minimal FMI 3.0 co-simulation master in C (no FMPy, no Python): loads an extracted FMU's
 * binary with dlopen, instantiates it, runs N steps of size H and prints the Float64 outputs
 * with value references 1000.. after each step. Used by tests/test_fmi.py to check that an
 * exported FMU runs in a C host with nothing but the C library.
 *
 *   fmi3_host LIB RESOURCES TOKEN N H NOUT
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *inst_t;
typedef void (*log_t)(void *, int, const char *, const char *);
typedef inst_t (*instantiate_t)(const char *, const char *, const char *, bool, bool, bool, bool,
                                const uint32_t *, size_t, void *, log_t, void *);
typedef int (*enter_t)(inst_t, bool, double, double, bool, double);
typedef int (*exit_t)(inst_t);
typedef int (*dostep_t)(inst_t, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*getf64_t)(inst_t, const uint32_t *, size_t, double *, size_t);
typedef void (*free_t)(inst_t);

static void logger(void *env, int status, const char *category, const char *message) {
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", status, category, message);
}

int main(int argc, char **argv) {
    if (argc != 7) {
        fprintf(stderr, "usage: fmi3_host LIB RESOURCES TOKEN N H NOUT\n");
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 3;
    }
    instantiate_t inst = (instantiate_t)dlsym(lib, "fmi3InstantiateCoSimulation");
    enter_t enter = (enter_t)dlsym(lib, "fmi3EnterInitializationMode");
    exit_t exitinit = (exit_t)dlsym(lib, "fmi3ExitInitializationMode");
    dostep_t dostep = (dostep_t)dlsym(lib, "fmi3DoStep");
    getf64_t get = (getf64_t)dlsym(lib, "fmi3GetFloat64");
    exit_t term = (exit_t)dlsym(lib, "fmi3Terminate");
    free_t freei = (free_t)dlsym(lib, "fmi3FreeInstance");
    if (!inst || !enter || !exitinit || !dostep || !get || !term || !freei) {
        fprintf(stderr, "missing symbol\n");
        return 4;
    }
    int n = atoi(argv[4]);
    double h = atof(argv[5]);
    size_t nout = (size_t)atoi(argv[6]);
    inst_t c = inst("host", argv[3], argv[2], false, true, false, false, NULL, 0, NULL, logger, NULL);
    if (!c) return 5;
    if (enter(c, false, 0.0, 0.0, true, n * h) != 0 || exitinit(c) != 0) return 6;
    uint32_t vr[64];
    double v[64];
    for (size_t j = 0; j < nout && j < 64; j++) vr[j] = 1000 + (uint32_t)j;
    double t = 0.0;
    for (int k = 0; k < n; k++) {
        bool ev, te, er;
        double last;
        if (dostep(c, t, h, true, &ev, &te, &er, &last) != 0) return 7;
        t = (k + 1) * h;
        if (get(c, vr, nout, v, nout) != 0) return 8;
        printf("%.17g", t);
        for (size_t j = 0; j < nout; j++) printf(" %.17g", v[j]);
        printf("\n");
    }
    /* a bad step (not at the FMU's time) must be an error, not a crash */
    bool ev, te, er;
    double last;
    int bad = dostep(c, 0.0, h, true, &ev, &te, &er, &last);
    term(c);
    freei(c);
    return bad == 3 ? 0 : 9;
}
