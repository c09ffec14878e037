/* replay.h -- record format of the ECU replay harness (ecu/main.c).
 *
 * The host (ecu/ecu_tool.py) writes replay_data.c in this format: one ecu_record per call
 * into the library, the double arguments as IEEE-754 bit patterns in ecu_args (so NaN
 * payloads, -0.0 and denormals reach the target exactly). A new replayed entry point is a
 * new ECU_REC_* kind here, a case in main.c's dispatch and its field list in ecu_tool.py
 * (output_fields, host_outputs); the tool reads the ECU_REC_* values from this file. */
#ifndef ECU_REPLAY_H
#define ECU_REPLAY_H

#include <stdint.h>

#define ECU_REC_STEP  1   /* resmpc_step(q = i0, x0 = ecu_args[off .. off + n)), n = RESMPC_NX */
#define ECU_REC_SOLVE 2   /* resmpc_solve(q = i0, n_t = i1, x0 = ecu_args[off .. off + n)), n = RESMPC_NX */
/* online step (built when resmpc.h declares resmpc_control); i0 = controller slot (0..ECU_SLOTS-1,
 * harness-owned states, zero until a CONTROL_INIT: an uninitialised slot is a valid test input) */
#define ECU_REC_CONTROL_INIT 3   /* resmpc_controller_init(slot i0); n = 0 */
#define ECU_REC_CONTROL      4   /* resmpc_control(slot i0, y = args[0 .. NX), y_sub = args[NX ..), n_sub = i1),
                                  * n = NX (1 + n_sub); n_sub may exceed RESMPC_SUBSTEPS by one (ERR_ARG) */
#define ECU_SLOTS 2

typedef struct {
    int32_t kind;         /* ECU_REC_* */
    int32_t i0;           /* integer arguments (meaning per kind) */
    int32_t i1;
    uint32_t off;         /* first double argument in ecu_args */
    uint32_t n;           /* number of double arguments */
} ecu_record;

/* Test vectors live in their own section (.replay, linked outside the ECU flash budget). */
#define ECU_REPLAY_SECTION __attribute__((section(".replay")))

extern const ecu_record ecu_records[];
extern const uint32_t ecu_n_records;
extern const uint64_t ecu_args[];
extern const uint32_t ecu_n_args;
extern const char ecu_replay_fingerprint[65];   /* resmpc_sets_fingerprint the vectors were recorded with */

#endif /* ECU_REPLAY_H */
