#ifndef MOCK_DF_H
#define MOCK_DF_H
#include "resmpc.h"
extern int mock_status[RESMPC_N + 1];
extern double mock_cost[RESMPC_N + 1];
extern double mock_u[RESMPC_N + 1];
extern int mock_iter[RESMPC_N + 1];
extern int mock_rounds[RESMPC_N + 1];
extern int mock_limits[RESMPC_N + 1][2];
extern int mock_calls;
extern int mock_ws_calls;
void mock_reset(int status);
#endif
