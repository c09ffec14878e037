/* resmpc_fmi2.c -- FMI 2.0 co-simulation interface of one generated ResMPC controller (fixed source:
 * codegen/fmi/resmpc_fmi2.c; packaged by resmpc.codegen.fmu, `resmpc fmu`; docs/GUIDE.md "FMU").
 *
 * One FMU instance owns one resmpc_controller (the caller-owned state of resmpc_control) and runs
 * resmpc_control once per communication step, the control period tau. Inputs: y (the measurement now),
 * y_sub and n_sub (the sub-step samples of the period that just ended); outputs: u, q, n_t, status, flags,
 * cost, omega_hat. The outputs depend directly on the inputs at the same communication point:
 *   - after an input was set, reading an output runs resmpc_control on a copy of the state (tentative);
 *     setting an input again discards it, so a master may iterate;
 *   - fmi2DoStep(t, tau) commits the period: the tentative result when there is one, else resmpc_control
 *     on the inputs as they are; afterwards the outputs hold that period's values until an input is set.
 * So a master that sets y, reads u and then steps applies u in the same period (the loop of
 * runtime/sim/simulator.py); one that sets, steps and then reads gets the same sequence of u one period
 * later. Either way every period runs the controller exactly once.
 *
 * The value references and the GUID come from resmpc_fmu.h, written by resmpc.codegen.fmu beside the
 * modelDescription.xml it describes. Memory comes from the master's allocateMemory callback only.
 * The FMI headers (fmi2Functions.h, ...) are the standard's, taken at build time from a package. */
#include <stddef.h>

#include "fmi2Functions.h"
#include "resmpc.h"
#include "resmpc_fmu.h"

#define NX RESMPC_NX
#define NU RESMPC_NU
#define NS RESMPC_SUBSTEPS

typedef enum { PHASE_INSTANTIATED, PHASE_INIT, PHASE_STEP, PHASE_TERMINATED } fmu_phase;

typedef struct {
    fmi2CallbackFunctions cb;
    fmi2Char *name;
    int logging;
    fmu_phase phase;
    double time;
    resmpc_real y[NX];             /* the controller's real type (resmpc_real.h); fmi2Real is double */
    resmpc_real y_sub[NS][NX];
    int n_sub;
    resmpc_controller ctrl;        /* the state after the last committed period */
    resmpc_controller next;        /* the state after the tentative period (valid when computed) */
    resmpc_control_result res;     /* the tentative period's result (valid when computed) */
    resmpc_control_result held;    /* the last committed period's result */
    int computed;                  /* next / res follow from ctrl and the current inputs */
    int fresh;                     /* an input was set since the last commit: outputs follow the inputs */
} fmu_instance;

static const resmpc_control_result zero_result;   /* all zero: the outputs before the first period */

static void log_error(const fmu_instance *f, const char *msg)
{
    if (f != NULL && f->cb.logger != NULL) {
        f->cb.logger(f->cb.componentEnvironment, f->name != NULL ? f->name : "resmpc", fmi2Error,
                     "logStatusError", msg);
    }
}

static int same_string(const char *a, const char *b)
{
    size_t i = 0;
    if (a == NULL || b == NULL) {
        return 0;
    }
    while (a[i] != '\0' && a[i] == b[i]) {
        ++i;
    }
    return a[i] == b[i];
}

static void reset_inputs(fmu_instance *f)
{
    int i, k;
    for (i = 0; i < NX; ++i) {
        f->y[i] = 0.0;
        for (k = 0; k < NS; ++k) {
            f->y_sub[k][i] = 0.0;
        }
    }
    f->n_sub = NS;
    f->computed = 0;
    f->fresh = 1;          /* the first period's outputs follow the start values until set */
}

static fmi2Status start(fmu_instance *f)
{
    reset_inputs(f);
    f->time = 0.0;
    if (resmpc_controller_init(&f->ctrl) != RESMPC_OK) {
        log_error(f, "resmpc_controller_init failed");
        return fmi2Error;
    }
    f->held = zero_result;
    f->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* the tentative period: resmpc_control on a copy of the committed state and the current inputs */
static void compute(fmu_instance *f)
{
    if (!f->computed) {
        f->next = f->ctrl;
        (void)resmpc_control(&f->next, f->y, &f->y_sub[0][0], f->n_sub, &f->res);
        f->computed = 1;
    }
}

/* the result the outputs show now */
static const resmpc_control_result *shown(fmu_instance *f)
{
    if (f->fresh) {
        compute(f);
        return &f->res;
    }
    return &f->held;
}

/* phases in which getting (values of any variable) and setting (inputs) are allowed: FMI 2.0, section 4.2.4 */
#define MAY_GET ((1u << PHASE_INIT) | (1u << PHASE_STEP) | (1u << PHASE_TERMINATED))
#define MAY_SET ((1u << PHASE_INSTANTIATED) | (1u << PHASE_INIT) | (1u << PHASE_STEP))

static fmu_instance *allowed(fmi2Component c, unsigned int phases, const char *what)
{
    fmu_instance *f = (fmu_instance *)c;
    if (f != NULL && ((1u << f->phase) & phases) == 0u) {
        log_error(f, what);
        return NULL;
    }
    return f;
}

/* a Get/Set of a type this FMU has no variables of: fmi2OK for an empty request, else log `what`, fmi2Error */
static fmi2Status no_variables(const fmu_instance *f, size_t nvr, const char *what)
{
    if (f == NULL || nvr > 0) {
        log_error(f, what);
        return fmi2Error;
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------- common */
const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    fmu_instance *f = (fmu_instance *)c;
    (void)nCategories;
    (void)categories;
    if (f == NULL) {
        return fmi2Error;
    }
    f->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    fmu_instance *f;
    size_t n = 0, i;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation || !same_string(fmuGUID, RESMPC_FMU_GUID)) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName != NULL ? instanceName : "resmpc",
                              fmi2Error, "logStatusError", fmuType != fmi2CoSimulation
                              ? "this FMU supports co-simulation only"
                              : "the GUID does not match this FMU's modelDescription.xml");
        }
        return NULL;
    }
    f = (fmu_instance *)functions->allocateMemory(1, sizeof(fmu_instance));
    if (f == NULL) {
        return NULL;
    }
    f->cb = *functions;
    f->logging = loggingOn ? 1 : 0;
    if (instanceName != NULL) {
        while (instanceName[n] != '\0') {
            ++n;
        }
        f->name = (fmi2Char *)functions->allocateMemory(n + 1, 1);
        if (f->name != NULL) {
            for (i = 0; i <= n; ++i) {
                f->name[i] = instanceName[i];
            }
        }
    }
    if (start(f) != fmi2OK) {
        if (f->name != NULL) {
            functions->freeMemory(f->name);
        }
        functions->freeMemory(f);
        return NULL;
    }
    return f;
}

void fmi2FreeInstance(fmi2Component c)
{
    fmu_instance *f = (fmu_instance *)c;
    fmi2CallbackFreeMemory release;
    if (f == NULL) {
        return;
    }
    release = f->cb.freeMemory;
    if (f->name != NULL) {
        release(f->name);
    }
    release(f);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    fmu_instance *f = (fmu_instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (f == NULL || f->phase != PHASE_INSTANTIATED) {
        log_error(f, "fmi2SetupExperiment is allowed only after fmi2Instantiate");
        return fmi2Error;
    }
    f->time = startTime;
    return fmi2OK;
}

/* one transition of the FMI 2.0 state machine (section 4.2.4): from `from` to `to`, else log `what`, fmi2Error */
static fmi2Status transition(fmi2Component c, fmu_phase from, fmu_phase to, const char *what)
{
    fmu_instance *f = (fmu_instance *)c;
    if (f == NULL || f->phase != from) {
        log_error(f, what);
        return fmi2Error;
    }
    f->phase = to;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return transition(c, PHASE_INSTANTIATED, PHASE_INIT, "fmi2EnterInitializationMode is allowed only after fmi2Instantiate");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return transition(c, PHASE_INIT, PHASE_STEP, "fmi2ExitInitializationMode is allowed only in initialization mode");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return transition(c, PHASE_STEP, PHASE_TERMINATED, "fmi2Terminate is allowed only after initialization");
}

fmi2Status fmi2Reset(fmi2Component c)
{
    fmu_instance *f = (fmu_instance *)c;
    if (f == NULL) {
        return fmi2Error;
    }
    return start(f);
}

/* ---------------------------------------------------------------------------------------- values */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    fmu_instance *f = allowed(c, MAY_GET, "fmi2GetReal is not allowed in this state");
    const resmpc_control_result *r;
    size_t i;
    if (f == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        fmi2ValueReference v = vr[i];
        if (v < RESMPC_FMU_VR_Y + NX) {
            value[i] = (fmi2Real)f->y[v - RESMPC_FMU_VR_Y];
        } else if (v >= RESMPC_FMU_VR_YSUB && v < RESMPC_FMU_VR_YSUB + NS * NX) {
            value[i] = (fmi2Real)f->y_sub[(v - RESMPC_FMU_VR_YSUB) / NX][(v - RESMPC_FMU_VR_YSUB) % NX];
        } else if (v >= RESMPC_FMU_VR_U && v < RESMPC_FMU_VR_U + NU) {
            r = shown(f);
            value[i] = (fmi2Real)r->u[v - RESMPC_FMU_VR_U];
        } else if (v == RESMPC_FMU_VR_OMEGA_HAT) {
            value[i] = (fmi2Real)shown(f)->omega_hat;
        } else if (v == RESMPC_FMU_VR_COST) {
            value[i] = (fmi2Real)shown(f)->cost;
        } else {
            log_error(f, "fmi2GetReal: unknown value reference");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    fmu_instance *f = allowed(c, MAY_GET, "fmi2GetInteger is not allowed in this state");
    size_t i;
    if (f == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == RESMPC_FMU_VR_NSUB) {
            value[i] = f->n_sub;
        } else if (vr[i] == RESMPC_FMU_VR_Q) {
            value[i] = shown(f)->q;
        } else if (vr[i] == RESMPC_FMU_VR_NT) {
            value[i] = shown(f)->n_t;
        } else if (vr[i] == RESMPC_FMU_VR_STATUS) {
            value[i] = shown(f)->status;
        } else if (vr[i] == RESMPC_FMU_VR_FLAGS) {
            value[i] = shown(f)->flags;
        } else {
            log_error(f, "fmi2GetInteger: unknown value reference");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return no_variables(allowed(c, MAY_GET, "fmi2GetBoolean is not allowed in this state"), nvr,
                        "fmi2GetBoolean: this FMU has no Boolean variables");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr;
    (void)value;
    return no_variables(allowed(c, MAY_GET, "fmi2GetString is not allowed in this state"), nvr,
                        "fmi2GetString: this FMU has no String variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    fmu_instance *f = allowed(c, MAY_SET, "fmi2SetReal is not allowed in this state");
    size_t i;
    if (f == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        fmi2ValueReference v = vr[i];
        if (v < RESMPC_FMU_VR_Y + NX) {
            f->y[v - RESMPC_FMU_VR_Y] = (resmpc_real)value[i];
        } else if (v >= RESMPC_FMU_VR_YSUB && v < RESMPC_FMU_VR_YSUB + NS * NX) {
            f->y_sub[(v - RESMPC_FMU_VR_YSUB) / NX][(v - RESMPC_FMU_VR_YSUB) % NX] = (resmpc_real)value[i];
        } else {
            log_error(f, "fmi2SetReal: not an input (y, y_sub)");
            return fmi2Error;
        }
        f->computed = 0;
        f->fresh = 1;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    fmu_instance *f = allowed(c, MAY_SET, "fmi2SetInteger is not allowed in this state");
    size_t i;
    if (f == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != RESMPC_FMU_VR_NSUB) {
            log_error(f, "fmi2SetInteger: not an input (n_sub)");
            return fmi2Error;
        }
        if (value[i] < 0 || value[i] > NS) {
            log_error(f, "fmi2SetInteger: n_sub must be 0..RESMPC_SUBSTEPS (modelDescription.xml: min, max)");
            return fmi2Error;
        }
        f->n_sub = value[i];
        f->computed = 0;
        f->fresh = 1;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return no_variables(allowed(c, MAY_SET, "fmi2SetBoolean is not allowed in this state"), nvr,
                        "fmi2SetBoolean: this FMU has no Boolean variables");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr;
    (void)value;
    return no_variables(allowed(c, MAY_SET, "fmi2SetString is not allowed in this state"), nvr,
                        "fmi2SetString: this FMU has no String variables");
}

/* ---------------------------------------------------------------------------------------- not provided
 * (modelDescription.xml: canGetAndSetFMUstate, canSerializeFMUstate, providesDirectionalDerivative,
 * canInterpolateInputs, canRunAsynchronuously are false; maxOutputDerivativeOrder is 0) */
static fmi2Status not_provided(fmi2Component c, const char *what)
{
    log_error((const fmu_instance *)c, what);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return not_provided(c, "fmi2GetFMUstate is not provided (canGetAndSetFMUstate=false)");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return not_provided(c, "fmi2SetFMUstate is not provided (canGetAndSetFMUstate=false)");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return not_provided(c, "fmi2FreeFMUstate is not provided (canGetAndSetFMUstate=false)");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return not_provided(c, "fmi2SerializedFMUstateSize is not provided (canSerializeFMUstate=false)");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return not_provided(c, "fmi2SerializeFMUstate is not provided (canSerializeFMUstate=false)");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return not_provided(c, "fmi2DeSerializeFMUstate is not provided (canSerializeFMUstate=false)");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return not_provided(c, "fmi2GetDirectionalDerivative is not provided (providesDirectionalDerivative=false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return not_provided(c, "fmi2SetRealInputDerivatives is not provided (canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return not_provided(c, "fmi2GetRealOutputDerivatives is not provided (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return not_provided(c, "fmi2CancelStep is not provided (canRunAsynchronuously=false)");
}

/* ---------------------------------------------------------------------------------------- stepping */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    fmu_instance *f = (fmu_instance *)c;
    double dh;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (f == NULL || f->phase != PHASE_STEP) {
        log_error(f, "fmi2DoStep is allowed only after fmi2ExitInitializationMode");
        return fmi2Error;
    }
    dh = communicationStepSize - RESMPC_FMU_TAU;
    if (dh < 0.0) {
        dh = -dh;
    }
    if (!(dh <= 1e-9 * RESMPC_FMU_TAU)) {
        log_error(f, "fmi2DoStep: the communication step size must be the control period tau "
                     "(DefaultExperiment stepSize in modelDescription.xml)");
        return fmi2Error;
    }
    compute(f);
    f->ctrl = f->next;
    f->held = f->res;
    f->computed = 0;
    f->fresh = 0;
    f->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return not_provided(c, "fmi2GetStatus: fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    fmu_instance *f = (fmu_instance *)c;
    if (f == NULL || value == NULL || s != fmi2LastSuccessfulTime) {
        log_error(f, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided");
        return fmi2Error;
    }
    *value = f->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return not_provided(c, "fmi2GetIntegerStatus is not provided");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s;
    (void)value;
    return not_provided(c, "fmi2GetBooleanStatus is not provided");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return not_provided(c, "fmi2GetStringStatus is not provided");
}
