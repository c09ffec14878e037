/* Decoding of a libFuzzer input into controller arguments (test code, C99).
 *
 * Bytes are consumed in order; a short input reads as zero padding, so every byte string
 * is a valid input. Doubles come either raw (every IEEE bit pattern: NaN with any payload,
 * +-Inf, huge, denormal, -0.0) or through a "mode" byte that maps the payload into the
 * state box X, onto its boundary (+- multiples of RESMPC_OUTSIDE_TOL), onto a table of
 * special values or into a small ball around the origin, so the fuzzer also reaches the
 * feasible interior where the clip / DF solvers run. tests/fuzz/fuzz.py `seeds` writes the
 * deterministic seed corpus in this format. */
#ifndef RESMPC_FUZZ_INPUT_H
#define RESMPC_FUZZ_INPUT_H

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include "resmpc.h"
#include "resmpc_data.h"

#if defined(__GNUC__) || defined(__clang__)
#define FZ_INPUT_UNUSED __attribute__((unused))   /* not every harness decodes q / n_t */
#else
#define FZ_INPUT_UNUSED
#endif

typedef struct {
    const uint8_t *d;
    size_t n, pos;
} fz_reader;

static uint8_t fz_u8(fz_reader *r)
{
    return r->pos < r->n ? r->d[r->pos++] : (uint8_t)0;
}

static uint32_t fz_u32(fz_reader *r)          /* little endian */
{
    uint32_t v = 0;
    int i;
    for (i = 0; i < 4; ++i) {
        v |= (uint32_t)fz_u8(r) << (8 * i);
    }
    return v;
}

static uint64_t fz_u64(fz_reader *r)
{
    uint64_t v = 0;
    int i;
    for (i = 0; i < 8; ++i) {
        v |= (uint64_t)fz_u8(r) << (8 * i);
    }
    return v;
}

static int32_t fz_i32(fz_reader *r)           /* two's complement without implementation-defined casts */
{
    uint32_t u = fz_u32(r);
    return u <= 0x7fffffffu ? (int32_t)u : (int32_t)(u - 0x80000000u) - 0x7fffffff - 1;
}

static double fz_bits_double(uint64_t b)
{
    double x;
    memcpy(&x, &b, sizeof x);
    return x;
}

static double fz_unit(uint64_t b)             /* [0, 1) from the top 53 bits */
{
    return (double)(b >> 11) * (1.0 / 9007199254740992.0);
}

#define FZ_N_SPECIAL 32
static double fz_special(int s, unsigned k)
{
    const double lo = resmpc_x_min[s], hi = resmpc_x_max[s], tol = RESMPC_OUTSIDE_TOL;
    switch (k % FZ_N_SPECIAL) {
    case 0: return NAN;
    case 1: return -NAN;
    case 2: return HUGE_VAL;
    case 3: return -HUGE_VAL;
    case 4: return DBL_MAX;
    case 5: return -DBL_MAX;
    case 6: return DBL_MIN;
    case 7: return -DBL_MIN;
    case 8: return fz_bits_double(1u);                        /* smallest denormal */
    case 9: return -fz_bits_double(1u);
    case 10: return fz_bits_double(0x000fffffffffffffull);   /* largest denormal */
    case 11: return 0.0;
    case 12: return -0.0;
    case 13: return 1e300;
    case 14: return -1e300;
    case 15: return lo;
    case 16: return hi;
    case 17: return nextafter(lo, -HUGE_VAL);
    case 18: return nextafter(hi, HUGE_VAL);
    case 19: return lo - tol;
    case 20: return hi + tol;
    case 21: return nextafter(lo - tol, -HUGE_VAL);
    case 22: return nextafter(hi + tol, HUGE_VAL);
    case 23: return 0.5 * (lo + hi);
    case 24: return fz_bits_double(0x7ff0000000000001ull);   /* signalling NaN */
    case 25: return fz_bits_double(0xfff8deadbeef0001ull);   /* negative NaN with payload */
    case 26: return 1e-300;
    case 27: return -1e-300;
    case 28: return 1e154;                                    /* squares overflow */
    case 29: return -1e154;
    case 30: return (double)FLT_MAX;
    default: return 2147483648.0;                             /* casts to int overflow */
    }
}

/* one state coordinate: a mode byte, then 8 payload bytes */
static double fz_coord(fz_reader *r, int s)
{
    const double lo = resmpc_x_min[s], hi = resmpc_x_max[s];
    uint8_t mode = fz_u8(r);
    uint64_t b = fz_u64(r);
    switch (mode % 6) {
    case 0: return fz_bits_double(b);                                   /* raw bits */
    case 1: return lo + (hi - lo) * (1.2 * fz_unit(b) - 0.1);           /* X, 10 % beyond each side */
    case 2: {                                                           /* a bound +- k tol/4 */
        int k = (int)(b & 0xffu) - 128;
        return ((b >> 8) & 1u ? hi : lo) + (double)k * 0.25 * RESMPC_OUTSIDE_TOL;
    }
    case 3: return fz_special(s, (unsigned)(b & 0xffu));
    case 4: {                                                           /* ball around 0, 10^-k of X */
        double scale = 0.5 * (hi - lo) * pow(10.0, -(double)((b & 0xffu) % 10u));
        return scale * (2.0 * fz_unit(b) - 1.0);
    }
    default: {                                                          /* raw float bits */
        float f;
        uint32_t u = (uint32_t)(b & 0xffffffffu);
        memcpy(&f, &u, sizeof f);
        return (double)f;
    }
    }
}

static void fz_state(fz_reader *r, double *x)
{
    int s;
    for (s = 0; s < RESMPC_NX; ++s) {
        x[s] = fz_coord(r, s);
    }
}

/* q: 4 payload bytes read as a raw int32 or folded by the mode (flags & 3) */
FZ_INPUT_UNUSED static int fz_q(fz_reader *r, unsigned mode)
{
    int32_t raw = fz_i32(r);
    uint32_t u = (uint32_t)raw;
    int k, n = 0;
    switch (mode & 3u) {
    case 0: return (int)raw;
    case 1: return (int)(u % (uint32_t)(RESMPC_NQ + 4)) - 2;           /* -2 .. NQ + 1 */
    case 2:                                                             /* the certified points */
        for (k = 0; k < RESMPC_NQ; ++k) {
            n += resmpc_certified[k] ? 1 : 0;
        }
        if (n == 0) {
            return 0;
        }
        n = (int)(u % (uint32_t)n);
        for (k = 0; k < RESMPC_NQ; ++k) {
            if (resmpc_certified[k] && n-- == 0) {
                return k;
            }
        }
        return 0;
    default: return (int)(u % (uint32_t)RESMPC_NQ);
    }
}

/* n_t: raw int32, -1 .. N + 1, or a valid 1 .. N (mode & 3) */
FZ_INPUT_UNUSED static int fz_nt(fz_reader *r, unsigned mode)
{
    int32_t raw = fz_i32(r);
    uint32_t u = (uint32_t)raw;
    switch (mode & 3u) {
    case 0: return (int)raw;
    case 1: return (int)(u % (uint32_t)(RESMPC_N + 3)) - 1;
    default: return 1 + (int)(u % (uint32_t)RESMPC_N);
    }
}

#endif /* RESMPC_FUZZ_INPUT_H */
