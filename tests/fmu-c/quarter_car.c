/*
 * An FMI 3.0 Co-Simulation FMU written independently of vbi's exporter, to
 * test how vbi hosts FMUs that tools other than vbi produce.
 *
 * A quarter car (body and wheel, suspension and tyre spring–dampers) on a
 * surface: input `road.z` (surface elevation, m, up) and `road.dz` (its rate,
 * m/s), output `tyre.Fz` (tyre force on the surface, N, downward, gravity
 * included; no tension). It follows the FMI convention for inputs: the
 * values set before fmi3DoStep(t, h) are those at t, and the FMU extrapolates
 * them linearly with the rate over the step. It integrates with classical
 * Runge–Kutta (four sub-steps per communication step), starts in static
 * equilibrium on the surface set before fmi3EnterInitializationMode, supports
 * fmi3GetFMUState/fmi3SetFMUState, and logs through the importer's callback.
 * Its variable names follow no vbi convention and it declares no body
 * monitors.
 *
 * Self-contained: the few FMI 3.0 types are declared here (the ABI of the
 * standard headers).
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(void);

#define EXPORT __attribute__((visibility("default")))

enum { VR_TIME = 0, VR_MB = 1, VR_MW, VR_KS, VR_CS, VR_KT, VR_CT, VR_G, VR_Z = 10, VR_DZ = 11,
       VR_FZ = 20 };

typedef struct {
    double p[8];       /* parameters by value reference 1…7 */
    double z, dz;      /* inputs */
    double y[4];       /* body height, body velocity, wheel height, wheel velocity */
    double t;
    int phase;         /* 0 instantiated, 1 initialization, 2 step mode */
} State;

typedef struct {
    State s;
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
    bool logging;
    char name[64];
} Instance;

static void say(Instance *c, fmi3Status st, const char *cat, const char *msg) {
    if (c->log && (c->logging || st >= fmi3Error)) c->log(c->env, st, cat, msg);
}

static void defaults(State *s) {
    memset(s, 0, sizeof *s);
    s->p[VR_MB] = 1000.0; s->p[VR_MW] = 100.0; s->p[VR_KS] = 1e5; s->p[VR_CS] = 1e3;
    s->p[VR_KT] = 1e6; s->p[VR_CT] = 0.0; s->p[VR_G] = 9.81;
}

/* Tyre force (compression, N) and the accelerations at time offset tau. */
static double tyre(const State *s, const double *y, double tau) {
    double z = s->z + tau * s->dz;
    double f = s->p[VR_KT] * (z - y[2]) + s->p[VR_CT] * (s->dz - y[3]);
    return f > 0.0 ? f : 0.0;
}

static void rhs(const State *s, const double *y, double tau, double *d) {
    double fs = s->p[VR_KS] * (y[2] - y[0]) + s->p[VR_CS] * (y[3] - y[1]);
    double ft = tyre(s, y, tau);
    d[0] = y[1];
    d[1] = fs / s->p[VR_MB] - s->p[VR_G];
    d[2] = y[3];
    d[3] = (ft - fs) / s->p[VR_MW] - s->p[VR_G];
}

static void equilibrium(State *s) {
    double g = s->p[VR_G];
    s->y[2] = s->z - (s->p[VR_MB] + s->p[VR_MW]) * g / s->p[VR_KT];
    s->y[0] = s->y[2] - s->p[VR_MB] * g / s->p[VR_KS];
    s->y[1] = s->y[3] = 0.0;
}

/* canBeInstantiatedOnlyOncePerProcess = true, and meant: a second live
 * instance of this library is refused. */
static int live_instances = 0;

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference *required, size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    (void)resources; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)required; (void)nRequired; (void)update;
    if (!token || strcmp(token, "{8c4e810f-3df3-4a00-8276-176fa3c9f003}") != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "IndependentQuarterCar: wrong instantiation token");
        return NULL;
    }
    if (live_instances > 0) {
        if (log) log(env, fmi3Error, "logStatusError", "IndependentQuarterCar: already instantiated in this process (canBeInstantiatedOnlyOncePerProcess)");
        return NULL;
    }
    Instance *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    live_instances++;
    defaults(&c->s);
    c->log = log; c->env = env; c->logging = loggingOn;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "?");
    char msg[160];
    snprintf(msg, sizeof msg, "IndependentQuarterCar instance `%s` created (RK4, inputs at the start of the step)", c->name);
    say(c, fmi3OK, "logEvents", msg);
    return c;
}

EXPORT void fmi3FreeInstance(fmi3Instance i) {
    if (i) live_instances--;
    free(i);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[]) {
    (void)n; (void)c; ((Instance *)i)->logging = on; return fmi3OK;
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean tolDef, fmi3Float64 tol,
                                              fmi3Float64 start, fmi3Boolean stopDef, fmi3Float64 stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    Instance *c = i;
    for (int k = VR_MB; k <= VR_KT; k++) {
        if (!(c->s.p[k] > 0.0)) {
            char msg[120];
            snprintf(msg, sizeof msg, "parameter %d must be > 0, is %g", k, c->s.p[k]);
            say(c, fmi3Error, "logStatusError", msg);
            return fmi3Error;
        }
    }
    c->s.t = start;
    c->s.phase = 1;
    equilibrium(&c->s);
    return fmi3OK;
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance i) {
    ((Instance *)i)->s.phase = 2;
    return fmi3OK;
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                             fmi3Boolean *event, fmi3Boolean *terminate, fmi3Boolean *early,
                             fmi3Float64 *last) {
    (void)noSetPrior;
    Instance *c = i;
    State *s = &c->s;
    if (s->phase != 2 || fabs(t - s->t) > 1e-9 * (1.0 + fabs(t))) {
        say(c, fmi3Error, "logStatusError", "fmi3DoStep: not at the FMU's time");
        return fmi3Error;
    }
    const int n = 4;
    double dt = h / n, k1[4], k2[4], k3[4], k4[4], y[4];
    for (int m = 0; m < n; m++) {
        double tau = m * dt;
        rhs(s, s->y, tau, k1);
        for (int j = 0; j < 4; j++) y[j] = s->y[j] + 0.5 * dt * k1[j];
        rhs(s, y, tau + 0.5 * dt, k2);
        for (int j = 0; j < 4; j++) y[j] = s->y[j] + 0.5 * dt * k2[j];
        rhs(s, y, tau + 0.5 * dt, k3);
        for (int j = 0; j < 4; j++) y[j] = s->y[j] + dt * k3[j];
        rhs(s, y, tau + dt, k4);
        for (int j = 0; j < 4; j++) s->y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    /* The inputs, extrapolated to the step's end, until the importer sets new ones. */
    s->z += h * s->dz;
    s->t = t + h;
    *event = false; *terminate = false; *early = false; *last = s->t;
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Float64 v[], size_t nv) {
    Instance *c = i;
    if (nv < nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] >= VR_MB && vr[k] <= VR_G) {
            if (c->s.phase == 2) {
                say(c, fmi3Error, "logStatusError", "parameters are fixed after initialization");
                return fmi3Error;
            }
            c->s.p[vr[k]] = v[k];
        } else if (vr[k] == VR_Z) {
            c->s.z = v[k];
        } else if (vr[k] == VR_DZ) {
            c->s.dz = v[k];
        } else {
            char msg[80];
            snprintf(msg, sizeof msg, "fmi3SetFloat64: value reference %u is not settable", vr[k]);
            say(c, fmi3Error, "logStatusError", msg);
            return fmi3Error;
        }
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr,
                                 fmi3Float64 v[], size_t nv) {
    Instance *c = i;
    if (nv < nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        switch (vr[k]) {
            case VR_TIME: v[k] = c->s.t; break;
            case VR_Z: v[k] = c->s.z; break;
            case VR_DZ: v[k] = c->s.dz; break;
            case VR_FZ: v[k] = tyre(&c->s, c->s.y, 0.0); break;
            default:
                if (vr[k] >= VR_MB && vr[k] <= VR_G) { v[k] = c->s.p[vr[k]]; break; }
                return fmi3Error;
        }
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance i) { (void)i; return fmi3OK; }

EXPORT fmi3Status fmi3Reset(fmi3Instance i) {
    Instance *c = i;
    defaults(&c->s);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance i, fmi3FMUState *state) {
    Instance *c = i;
    if (!*state) *state = malloc(sizeof(State));
    if (!*state) return fmi3Error;
    memcpy(*state, &c->s, sizeof(State));
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance i, fmi3FMUState state) {
    if (!state) return fmi3Error;
    memcpy(&((Instance *)i)->s, state, sizeof(State));
    return fmi3OK;
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance i, fmi3FMUState *state) {
    (void)i;
    free(*state);
    *state = NULL;
    return fmi3OK;
}
