/* Two controllers generated from different configs (prefixes acc and di) in one binary
 * (tests/c/test_c_prefix.py): each one's tables and entry points under its own names. */
#include <stdio.h>

int run_acc(double x0_scale, double *u_step, int *q, int *status, double *u_ctl);
int run_di(double x0_scale, double *u_step, int *q, int *status, double *u_ctl);
extern const int acc_dimensions[8];
extern const int di_dimensions[8];
const char *acc_status_name(int status);
const char *di_status_name(int status);

int main(void)
{
    double u = 0.0, uc = 0.0;
    int q = -1, st = -1, rc;
    rc = run_acc(0.05, &u, &q, &st, &uc);
    printf("acc nx=%d rc=%d q=%d status=%s u=%.17g u_control=%.17g\n", acc_dimensions[0], rc, q,
           acc_status_name(st), u, uc);
    if (rc != 0) {
        return 1;
    }
    rc = run_di(0.05, &u, &q, &st, &uc);
    printf("di nx=%d rc=%d q=%d status=%s u=%.17g u_control=%.17g\n", di_dimensions[0], rc, q,
           di_status_name(st), u, uc);
    return rc != 0;
}
