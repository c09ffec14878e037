/* main.c -- ECU replay harness: feeds the recorded calls (replay_data.c, written by the host
 * tool ecu/ecu_tool.py) to the library and prints every output exactly (doubles as the hex of
 * their IEEE-754 bits). All printing is here, through semihosting; the library never prints.
 *
 * Output, one line each:
 *   F <resmpc_sets_fingerprint> <fingerprint the vectors were recorded with>
 *   D <NX> <NU> <NQ> <N> <has_df> <has_ff> <default_feedback> <has_control> <records>
 *   C <instructions> <SysTick ticks>     (calibration loop: ticks -> instructions under -icount)
 *   R <index> <kind> <return value> <fields of the kind, see ecu_tool.py output_fields>
 *   T <index> <SysTick ticks of the library call>   (after each R line)
 *   M <stack peak bytes> <stack reserved bytes>     (max over the records)
 *   K <kind> <stack peak bytes of that record kind> (the stack is repainted before every record)
 *   END <records> <harness errors>
 * CONTROL / CONTROL_INIT lines end with the caller-owned controller state after the call.
 * A harness error (malformed record) prints "E ..." and the run exits with failure. */
#include <stdint.h>

#include "resmpc.h"
#include "resmpc_data.h"
#include "replay.h"
#include "semihost.h"
#include "startup.h"

#define ECU_LINE 3072

#ifdef RESMPC_CONTROLLER_MAGIC
#define ECU_HAVE_CONTROL 1
#define ECU_MAX_ARGS (RESMPC_NX * (RESMPC_SUBSTEPS + 2))
#else
#define ECU_HAVE_CONTROL 0
#define ECU_MAX_ARGS RESMPC_NX
#endif

static char line[ECU_LINE];
static uint32_t line_len;
static int line_overflow;

static void put_c(char c)
{
    if (line_len + 2U < ECU_LINE) {          /* room for '\n' and NUL */
        line[line_len++] = c;
    } else {
        line_overflow = 1;
    }
}

static void put_s(const char *s)
{
    while (*s != '\0') {
        put_c(*s++);
    }
}

static void put_u(uint32_t v)
{
    char d[10];
    int n = 0;
    do {
        d[n++] = (char)('0' + (int)(v % 10U));
        v /= 10U;
    } while (v != 0U && n < 10);
    while (n > 0) {
        put_c(d[--n]);
    }
}

static void put_i(int32_t v)
{
    put_c(' ');
    if (v < 0) {
        put_c('-');
        put_u((uint32_t)0 - (uint32_t)v);    /* also right for INT32_MIN */
    } else {
        put_u((uint32_t)v);
    }
}

static void put_x64(uint64_t v)
{
    static const char hex[] = "0123456789abcdef";
    int i;
    put_c(' ');
    for (i = 15; i >= 0; --i) {
        put_c(hex[(unsigned)(v >> (4 * i)) & 0xFU]);
    }
}

typedef union {
    double d;
    uint64_t u;
} ecu_bits;

static void put_d(double d)
{
    ecu_bits b;
    b.d = d;
    put_x64(b.u);
}

static void flush(void)
{
    line[line_len++] = '\n';
    line[line_len] = '\0';
    sh_write0(line);
    line_len = 0;
}

/* Poison an output struct first, so a field the library does not write shows in the comparison. */
static void poison(void *p, uint32_t n)
{
    unsigned char *b = (unsigned char *)p;
    uint32_t i;
    for (i = 0; i < n; ++i) {
        b[i] = 0xA5U;
    }
}

/* SysTick as a free-running 24-bit down counter on the processor clock (no interrupt): the ticks of
 * each library call. Under `qemu-system-arm -icount shift=0` (1 ns of virtual time per instruction,
 * the AN386 processor clock 25 MHz) a tick is 40 instructions; without -icount it is host time. */
#define ECU_SYST_CSR (*(volatile uint32_t *)0xE000E010UL)
#define ECU_SYST_RVR (*(volatile uint32_t *)0xE000E014UL)
#define ECU_SYST_CVR (*(volatile uint32_t *)0xE000E018UL)
#define ECU_SYST_MASK 0x00FFFFFFUL
static uint32_t t_start, t_ticks;

static void timer_init(void)
{
    ECU_SYST_CSR = 0U;
    ECU_SYST_RVR = ECU_SYST_MASK;
    ECU_SYST_CVR = 0U;
    ECU_SYST_CSR = 5U;                       /* ENABLE | CLKSOURCE = processor clock, no TICKINT */
}

static void timer_start(void)
{
    t_start = ECU_SYST_CVR;
}

static void timer_stop(void)
{
    t_ticks = (t_start - ECU_SYST_CVR) & ECU_SYST_MASK;
}

/* Calibration: ticks of a loop of exactly 2 * ECU_CAL_LOOPS instructions (subs + bne), printed as
 * "C <instructions> <ticks>" so the host converts ticks to instructions without assuming a clock. */
#define ECU_CAL_LOOPS 100000UL

static uint32_t calibrate(void)
{
    uint32_t n = ECU_CAL_LOOPS;
    timer_start();
    __asm__ volatile("1:\n\tsubs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    timer_stop();
    return t_ticks;
}

/* outputs and argument buffer: static, so the measured stack peak is the library's own use */
/* the recorded arguments (doubles) in the controller's type: rounded to nearest in a float build, as the host
   binding (runtime/control/cbinding.py) rounds them */
static resmpc_real args[ECU_MAX_ARGS];

static void put_step(const resmpc_step_result *out)
{
    int k;
    for (k = 0; k < RESMPC_NU; ++k) {
        put_d(out->u[k]);
    }
    put_i(out->n_t);
    put_i(out->status);
    put_i(out->q);
    put_d(out->cost);
    for (k = 0; k < RESMPC_N; ++k) {
        put_i(out->status_h[k]);
    }
    for (k = 0; k < RESMPC_N; ++k) {
        put_d(out->cost_h[k]);
    }
}

static int replay_step(const ecu_record *r)
{
    static resmpc_step_result out;
    int ret;
    if (r->n != RESMPC_NX) {
        return -1;
    }
    poison(&out, (uint32_t)sizeof out);
    timer_start();
    ret = resmpc_step(r->i0, args, &out);
    timer_stop();
    put_i(ret);
    put_step(&out);
    return 0;
}

static int replay_solve(const ecu_record *r)
{
    static resmpc_solution out;
    int ret, k;
    if (r->n != RESMPC_NX) {
        return -1;
    }
    poison(&out, (uint32_t)sizeof out);
    timer_start();
    ret = resmpc_solve(r->i0, r->i1, args, &out);
    timer_stop();
    put_i(ret);
    for (k = 0; k < RESMPC_NU; ++k) {
        put_d(out.u[k]);
    }
    put_d(out.cost);
    put_i(out.status);
    put_i(out.iterations);
    return 0;
}

#if ECU_HAVE_CONTROL
static resmpc_controller slots[ECU_SLOTS];   /* zero (never initialised) until a CONTROL_INIT */

static void put_state(const resmpc_controller *c)
{
    int i, j;
    put_c(' ');
    put_u(c->magic);
    put_i(c->started);
    put_i(c->n_flags);
    put_i(c->head);
    for (i = 0; i < RESMPC_NX; ++i) {
        put_d(c->x[i]);
    }
    for (i = 0; i < RESMPC_NX; ++i) {
        for (j = 0; j < RESMPC_NX; ++j) {
            put_d(c->P[i][j]);
        }
    }
    for (i = 0; i < RESMPC_NU; ++i) {
        put_d(c->u_prev[i]);
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        put_i(c->alarm[i]);
    }
    for (i = 0; i < RESMPC_WARM_POOLS; ++i) {
        put_i(c->warm.h[i].n_cuts);
    }
    put_i(c->warm.n_t_last);
}

static int replay_control_init(const ecu_record *r)
{
    int ret;
    if (r->n != 0 || r->i0 < 0 || r->i0 >= ECU_SLOTS) {
        return -1;
    }
    timer_start();
    ret = resmpc_controller_init(&slots[r->i0]);
    timer_stop();
    put_i(ret);
    put_state(&slots[r->i0]);
    return 0;
}

static int replay_control(const ecu_record *r)
{
    static resmpc_control_result out;
    int ret, k, s, n_sub;
    if (r->i0 < 0 || r->i0 >= ECU_SLOTS || r->i1 < 0 || r->i1 > RESMPC_SUBSTEPS + 1
        || r->n != (uint32_t)(RESMPC_NX * (1 + r->i1))) {
        return -1;
    }
    poison(&out, (uint32_t)sizeof out);
    timer_start();
    ret = resmpc_control(&slots[r->i0], args, args + RESMPC_NX, r->i1, &out);
    timer_stop();
    put_i(ret);
    for (k = 0; k < RESMPC_NU; ++k) {
        put_d(out.u[k]);
    }
    put_i(out.status);
    put_i(out.n_t);
    put_i(out.q);
    put_i(out.flags);
    put_d(out.cost);
    put_d(out.omega_hat);
    put_d(out.omega);
    put_d(out.ynorm);
    put_i(out.n_sub);
    n_sub = out.n_sub < 0 ? 0 : (out.n_sub > RESMPC_SUBSTEPS ? RESMPC_SUBSTEPS : out.n_sub);
    for (k = 0; k < n_sub; ++k) {
        put_d(out.statistic[k]);
    }
    for (k = 0; k < n_sub; ++k) {
        put_i(out.alarm[k]);
    }
    for (k = 0; k < n_sub; ++k) {
        for (s = 0; s < RESMPC_NX; ++s) {
            put_d(out.residual[k][s]);
        }
    }
    put_step(&out.step);
    put_state(&slots[r->i0]);
    return 0;
}
#endif

static int replay_one(uint32_t index, const ecu_record *r)
{
    uint32_t s;
    if (r->n > ECU_MAX_ARGS || r->off > ecu_n_args || ecu_n_args - r->off < r->n) {
        return -1;
    }
    for (s = 0; s < r->n; ++s) {
        ecu_bits b;
        b.u = ecu_args[r->off + s];
        args[s] = (resmpc_real)b.d;
    }
    put_s("R ");
    put_u(index);
    put_i(r->kind);
    switch (r->kind) {
    case ECU_REC_STEP:
        return replay_step(r);
    case ECU_REC_SOLVE:
        return replay_solve(r);
#if ECU_HAVE_CONTROL
    case ECU_REC_CONTROL_INIT:
        return replay_control_init(r);
    case ECU_REC_CONTROL:
        return replay_control(r);
#endif
    default:
        return -1;
    }
}

#define ECU_KINDS 8
static uint32_t kind_peak[ECU_KINDS];

int main(void)
{
    uint32_t i, errors = 0, peak = 0, p;
    int32_t k;

    timer_init();
    put_s("F ");
    put_s(resmpc_sets_fingerprint);
    put_c(' ');
    put_s(ecu_replay_fingerprint);
    flush();
    put_c('D');
    put_i(RESMPC_NX);
    put_i(RESMPC_NU);
    put_i(RESMPC_NQ);
    put_i(RESMPC_N);
    put_i(resmpc_has_df());
    put_i(resmpc_has_ff());
    put_i(resmpc_default_feedback());
    put_i(ECU_HAVE_CONTROL);
    put_i((int32_t)ecu_n_records);
    flush();
    p = calibrate();
    put_s("C ");
    put_u(2U * ECU_CAL_LOOPS);
    put_i((int32_t)p);
    flush();
    for (i = 0; i < ecu_n_records; ++i) {
        int bad;
        ecu_stack_paint();
        t_ticks = 0U;
        bad = replay_one(i, &ecu_records[i]) != 0 || line_overflow;
        p = ecu_stack_peak();
        peak = p > peak ? p : peak;
        k = ecu_records[i].kind;
        if (k >= 0 && k < ECU_KINDS && p > kind_peak[k]) {
            kind_peak[k] = p;
        }
        if (bad) {
            line_len = 0;
            line_overflow = 0;
            put_s("E bad record ");
            put_u(i);
            ++errors;
        }
        flush();
        put_s("T ");
        put_u(i);
        put_i((int32_t)t_ticks);
        flush();
    }
    p = ecu_stack_peak();
    put_c('M');
    put_i((int32_t)(p > peak ? p : peak));
    put_i((int32_t)ecu_stack_size());
    flush();
    for (k = 0; k < ECU_KINDS; ++k) {
        if (kind_peak[k] != 0U) {
            put_c('K');
            put_i(k);
            put_i((int32_t)kind_peak[k]);
            flush();
        }
    }
    put_s("END");
    put_i((int32_t)ecu_n_records);
    put_i((int32_t)errors);
    flush();
    return errors == 0U ? 0 : 1;
}
