/* semihost.c -- ARM semihosting (bkpt 0xAB on M-profile, operation in r0, argument in r1).
 * QEMU: -semihosting-config enable=on,target=native. */
#include "semihost.h"

#define SH_SYS_WRITE0 0x04
#define SH_SYS_EXIT   0x18
#define SH_ADP_STOPPED_APPLICATION_EXIT 0x20026UL
#define SH_ADP_STOPPED_RUNTIME_ERROR    0x20023UL

static unsigned long sh_call(unsigned long op, unsigned long arg)
{
    register unsigned long r0 __asm__("r0") = op;
    register unsigned long r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void sh_write0(const char *s)
{
    (void)sh_call(SH_SYS_WRITE0, (unsigned long)s);
}

void sh_exit(int code)
{
    (void)sh_call(SH_SYS_EXIT, code == 0 ? SH_ADP_STOPPED_APPLICATION_EXIT : SH_ADP_STOPPED_RUNTIME_ERROR);
    for (;;) {
        /* not reached under QEMU */
    }
}
