/* One controller's part of the two-controller test (tests/c/test_c_prefix.py): compiled once per
 * generated directory (-I GEN -I codegen/c -DRUN_NAME=...), so the same text calls acc_* in one object
 * and di_* in the other through each directory's resmpc_prefix.h.
 * RUN_NAME(x0_scale, u, status): resmpc_step at x0 = x0_scale * x_max for the first certified q, then
 * 3 periods of resmpc_control from that state (u of the last one); returns 0 when every status is as
 * documented and every input finite and inside U. */
#include <math.h>
#include "resmpc.h"
#include "resmpc_data.h"

int RUN_NAME(double x0_scale, double *u_step, int *q_out, int *status_out, double *u_ctl);

int RUN_NAME(double x0_scale, double *u_step, int *q_out, int *status_out, double *u_ctl)
{
    double x0[RESMPC_NX];
    resmpc_step_result r;
    resmpc_controller c;
    resmpc_control_result o;
    int q = 0, i, k;
    while (q < RESMPC_NQ && !resmpc_certified[q]) {
        ++q;
    }
    if (q == RESMPC_NQ) {
        return 1;
    }
    for (i = 0; i < RESMPC_NX; ++i) {
        x0[i] = x0_scale * resmpc_x_max[i];
    }
    *q_out = q;
    *status_out = resmpc_step(q, x0, &r);
    *u_step = r.u[0];
    if (r.status != *status_out || !isfinite(r.u[0]) || r.u[0] < resmpc_u_min[0] || r.u[0] > resmpc_u_max[0]) {
        return 2;
    }
    if (resmpc_controller_init(&c) != RESMPC_OK) {
        return 3;
    }
    for (k = 0; k < 3; ++k) {
        (void)resmpc_control(&c, x0, x0, 1, &o);
        if (!isfinite(o.u[0]) || o.u[0] < resmpc_u_min[0] || o.u[0] > resmpc_u_max[0]) {
            return 4;
        }
    }
    *u_ctl = o.u[0];
    return 0;
}
