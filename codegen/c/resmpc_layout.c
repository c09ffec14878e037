/* resmpc_layout.c -- sizeof / offsetof of the public result and state structs (fixed source:
 * codegen/c/). A binding (runtime/control/cbinding.py) compares its own struct layouts with these and refuses
 * a library whose layout differs (other dimensions, compiler packing, an edited header). */
#include <stddef.h>
#include "resmpc.h"

const resmpc_layout_entry resmpc_layout[] = {
    {"solution", sizeof(resmpc_solution)},
    {"solution.u", offsetof(resmpc_solution, u)},
    {"solution.cost", offsetof(resmpc_solution, cost)},
    {"solution.status", offsetof(resmpc_solution, status)},
    {"solution.iterations", offsetof(resmpc_solution, iterations)},
    {"step_result", sizeof(resmpc_step_result)},
    {"step_result.u", offsetof(resmpc_step_result, u)},
    {"step_result.n_t", offsetof(resmpc_step_result, n_t)},
    {"step_result.status", offsetof(resmpc_step_result, status)},
    {"step_result.q", offsetof(resmpc_step_result, q)},
    {"step_result.cost", offsetof(resmpc_step_result, cost)},
    {"step_result.status_h", offsetof(resmpc_step_result, status_h)},
    {"step_result.cost_h", offsetof(resmpc_step_result, cost_h)},
    {"controller", sizeof(resmpc_controller)},
    {"controller.magic", offsetof(resmpc_controller, magic)},
    {"controller.started", offsetof(resmpc_controller, started)},
    {"controller.n_flags", offsetof(resmpc_controller, n_flags)},
    {"controller.head", offsetof(resmpc_controller, head)},
    {"controller.x", offsetof(resmpc_controller, x)},
    {"controller.P", offsetof(resmpc_controller, P)},
    {"controller.u_prev", offsetof(resmpc_controller, u_prev)},
    {"controller.alarm", offsetof(resmpc_controller, alarm)},
    {"controller.lag", offsetof(resmpc_controller, lag)},
    {"controller.warm", offsetof(resmpc_controller, warm)},
    {"controller.budget", offsetof(resmpc_controller, budget)},
    {"budget", sizeof(resmpc_budget)},
    {"budget.rounds", offsetof(resmpc_budget, rounds)},
    {"budget.work", offsetof(resmpc_budget, work)},
    {"warm", sizeof(resmpc_warm)},
    {"warm.h", offsetof(resmpc_warm, h)},
    {"warm.n_t_last", offsetof(resmpc_warm, n_t_last)},
    {"df_warm", sizeof(resmpc_df_warm)},
    {"df_warm.q", offsetof(resmpc_df_warm, q)},
    {"df_warm.n_t", offsetof(resmpc_df_warm, n_t)},
    {"df_warm.n_cuts", offsetof(resmpc_df_warm, n_cuts)},
    {"df_warm.row", offsetof(resmpc_df_warm, row)},
    {"df_warm.signs", offsetof(resmpc_df_warm, signs)},
    {"df_warm.y", offsetof(resmpc_df_warm, y)},
    {"const.df_warm_cuts", RESMPC_DF_WARM_CUTS},
    {"control_result", sizeof(resmpc_control_result)},
    {"control_result.u", offsetof(resmpc_control_result, u)},
    {"control_result.status", offsetof(resmpc_control_result, status)},
    {"control_result.n_t", offsetof(resmpc_control_result, n_t)},
    {"control_result.q", offsetof(resmpc_control_result, q)},
    {"control_result.flags", offsetof(resmpc_control_result, flags)},
    {"control_result.cost", offsetof(resmpc_control_result, cost)},
    {"control_result.omega_hat", offsetof(resmpc_control_result, omega_hat)},
    {"control_result.omega", offsetof(resmpc_control_result, omega)},
    {"control_result.ynorm", offsetof(resmpc_control_result, ynorm)},
    {"control_result.n_sub", offsetof(resmpc_control_result, n_sub)},
    {"control_result.statistic", offsetof(resmpc_control_result, statistic)},
    {"control_result.alarm", offsetof(resmpc_control_result, alarm)},
    {"control_result.residual", offsetof(resmpc_control_result, residual)},
    {"control_result.step", offsetof(resmpc_control_result, step)},
};

const int resmpc_layout_count = (int)(sizeof(resmpc_layout) / sizeof(resmpc_layout[0]));

/* sizeof(resmpc_real): 8 (double) or 4 (float, RESMPC_SINGLE_PRECISION), for a binding's real type */
const int resmpc_real_bytes = (int)sizeof(resmpc_real);
